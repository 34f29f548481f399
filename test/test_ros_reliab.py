"""Reliability against a real tracker process on real (loopback) DDS: a memory budget, two
sensors on one contact, a stray odometry stamp, parameter-set logs, what a reset frees.

The inputs come from ``test/helpers/ros_reliab.py`` (a child process); the expected estimates
from the ROS-free feed over the same messages (``test/helpers/reliab_inputs.py``).
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from helpers import reliab_inputs as inputs
from helpers.configs import PPF
from helpers.result_lines import node_result

from ppf_tma.core.tracking import TrackerConfig
from ppf_tma.core.tracking.memory import contact_bytes, filters_room_bytes
from ppf_tma.interface.memory_plan import reserved_bytes
from ppf_tma.interface.params import tracker_settings
from ppf_tma.launch.nodes import config_file, node_command
from ppf_tma.launch.procs import NodeProcess, python_cmd, ros_env, start_node, stop_all
from ppf_tma.ros.tracker_runtime import LOG_PERIOD_S

HELPER = Path(__file__).parent / "helpers" / "ros_reliab.py"
pytestmark = pytest.mark.ros


def _status_kb(pid: int, key: str) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith(key + ":"):
            return int(line.split()[1])
    raise AssertionError(f"no {key}")


def _tracker(env: dict[str, str], params: dict[str, Any]) -> NodeProcess:
    """A tracker of particle filters (the memory these tests measure is the particles')."""
    cmd = node_command("tracker", config_file("tracker.yaml"), {**PPF, **params})
    node = start_node(cmd, env, name="tracker")
    assert node.wait_for("tracking with", 60.0), node.output()
    return node


def _helper(env: dict[str, str], *args: str, timeout: float) -> dict[str, Any]:
    helper = start_node(python_cmd(str(HELPER), *args), env, name=args[0])
    code = helper.wait(timeout)
    if code is None:
        stop_all([helper])
    assert code == 0, helper.output()[-3000:]
    return node_result(helper)


@pytest.fixture
def env(tmp_path: Path, ros_domain: int) -> dict[str, str]:
    return ros_env(ros_domain, log_dir=tmp_path / "ros_log")


@pytest.mark.timeout(420)
def test_a_particles_set_that_cannot_fit_is_refused_and_rss_stays_within_the_budget(
    env: dict[str, str],
) -> None:
    """Budget 400 MB, 4 contacts: 1e6 particles (4 x 216 MB) is refused with the
    arithmetic; 350 000 fits and makes 4 contacts; then 20 000 particles and 8 contacts
    are accepted, and the new contacts that would pass the budget are refused and counted
    (contacts keep the filter they were made with).
    The tracker's peak RSS stays under its budget + 200 MB."""
    budget = 400
    tracker = _tracker(env, {"memory_budget_mb": budget, "max_contacts": 4})
    try:
        bomb = _helper(env, "set", "particles=1000000", "particles=350000", timeout=60.0)
        first = _helper(env, "contacts", "--count", "4", "--bearings", "4", timeout=150.0)
        again = _helper(env, "set", "particles=20000;max_contacts=8", timeout=60.0)
        more = _helper(
            env,
            "contacts",
            "--count",
            "4",
            "--bearings",
            "4",
            "--prefix",
            "d",
            "--sequential",
            timeout=150.0,
        )
        peak_mb = _status_kb(tracker.pid, "VmHWM") / 1024.0
    finally:
        codes = stop_all([tracker])
    print("sets:", bomb["results"], again["results"])
    print(f"peak RSS {peak_mb:.0f} MB; contacts {first['estimates']} then {more['estimates']}")
    print("node:", more["node"])
    (ok_big, reason_big), (ok_fit, _) = bomb["results"]
    assert ok_big is False, (bomb, tracker.output()[-3000:])
    assert "memory_budget_mb = 400" in reason_big and "particles = 1000000" in reason_big
    assert ok_fit is True and again["results"][0][0] is True, (bomb, again)
    assert first["estimates"] == {f"c{i}": 4 for i in range(4)}, first
    # The four big contacts keep their filters: the new ones get what the budget leaves.
    config, options = tracker_settings(
        {**PPF, "memory_budget_mb": budget, "max_contacts": 8, "particles": 20_000}
    )
    room = filters_room_bytes(config, reserved_bytes(config, options))
    big = 4 * contact_bytes("ppf", replace(config.filter_config(), particles=350_000))
    fits = int((room - big) // contact_bytes("ppf", config.filter_config()))
    assert 1 <= fits < 4, fits
    assert more["estimates"] == {f"d{i}": 4 for i in range(fits)}, (fits, more)
    assert int(more["node"]["dropped memory_budget"]) == 4 * (4 - fits), more["node"]
    assert codes["tracker"] == 0, tracker.output()[-3000:]
    assert peak_mb <= budget + 200, peak_mb


@pytest.mark.timeout(120)
def test_an_impossible_memory_combination_at_start_up_exits_2(env: dict[str, str]) -> None:
    node = start_node(
        node_command("tracker", config_file("tracker.yaml"), {**PPF, "particles": 10_000_000}),
        env,
        name="tracker",
    )
    try:
        code = node.wait(30.0)
    finally:
        stop_all([node])
    out = node.output()
    print(out[-2000:])
    assert code == 2, (code, out[-3000:])
    assert "memory_budget_mb = 2048" in out and "particles = 10000000" in out, out


def _sensor_of(stamp: float) -> str:
    """The first array's stamps are whole 40 s scans, the second's 20 s after."""
    return "bow" if round(stamp - inputs.STAMP0) % 40 == 0 else "flank"


@pytest.mark.timeout(180)
def test_two_sensors_on_one_contact_are_both_used_in_stamp_order(env: dict[str, str]) -> None:
    """A second array whose bearings arrive 0.3 s after a bearing of the first stamped later
    (and a per-contact rate the two together exceed): >= 95 % of each array's bearings are
    used, and the estimates are those of the one in-order stream (of every bearing but the
    second array's first: it comes while one sensor reports the contact, so it is not held,
    after the first array's next bearing went through: stale)."""
    params = {"max_bearing_rate_hz": 3.0}
    tracker = _tracker(env, params)
    try:
        res = _helper(env, "stream", "--scale", "80", "--second-sensor", timeout=120.0)
    finally:
        codes = stop_all([tracker])
    items = inputs.schedule(second_sensor=True)
    sent = {"bow": 0, "flank": 0}
    for item in items:
        if item.kind == "bearing":
            sent[item.frame_id] += 1
    used = {"bow": 0, "flank": 0}
    for row in res["estimates"]:
        used[_sensor_of(row[0])] += 1
    print(f"sent {sent}, used {used}; node drops: {res['node'].get('drops')}")
    assert codes["tracker"] == 0, tracker.output()[-3000:]
    for sensor in sent:
        assert used[sensor] >= 0.95 * sent[sensor], (used, sent, res["node"])
    first_flank = next(
        k for k, item in enumerate(items) if item.kind == "bearing" and item.frame_id == "flank"
    )
    expected = inputs.reference(
        items[:first_flank] + items[first_flank + 1 :], TrackerConfig(**PPF)
    )
    got = np.array([row[2:] for row in res["estimates"]])
    stamps = [row[0] for row in res["estimates"]]
    want = np.array([out.state for out in expected])
    # Equal to the in-order stream up to the first bearing the node did not use.
    common = 0
    while (
        common < min(len(stamps), len(expected))
        and abs(stamps[common] - expected[common].time_s) < 1e-6
    ):
        common += 1
    assert common >= 0.95 * len(expected), (common, len(expected))
    np.testing.assert_allclose(got[:common], want[:common], rtol=1e-12, atol=1e-9)


@pytest.mark.timeout(240)
def test_a_tracker_that_lags_keeps_the_odometry_its_queued_bearings_need(
    env: dict[str, str],
) -> None:
    """A tracker slower than its input: the paper contact at 400 x real time (a bearing
    every 0.1 s wall, odometry at 400 Hz, so odom_buffer_s = 120 s of odometry is 0.3 s of
    wall time) and a PPF of 1 000 000 particles (about 0.25 s a bearing): the bearings wait
    in the intake while the odometry goes on.  Every one is tracked, scans 1 to 49 (before:
    30 of 49, 19 dropped as 'bearing stamp ... older than the oldest odometry', and the
    contact expired by the odometry that came while its bearings waited).  The odometry's
    DDS queue is the default one: at 50 (before) it held 0.125 s of this odometry, and each
    0.25 s step lost the rest (gaps > max_odom_age: 'odometry around ... is 4.000 s away')."""
    params = {
        "particles": 1_000_000,
        "max_contacts": 1,
        "contact_queue_depth": 100,
        "max_published_particles": 0,
    }
    tracker = _tracker(env, params)
    try:
        res = _helper(env, "stream", "--scale", "400", "--quiet-s", "5", timeout=180.0)
    finally:
        codes = stop_all([tracker])
    node = res["node"]
    scans = [row[1] for row in res["estimates"]]
    print(f"estimates {len(scans)} of {res['sent']}; node drops: {node.get('drops')}")
    assert codes["tracker"] == 0, tracker.output()[-3000:]
    assert int(node.get("dropped no_odometry", 0)) == 0, node
    assert scans == list(range(1, res["sent"] + 1)), (scans, node)


def _final_error(rows: list[list[float]]) -> float:
    truth = inputs.truth_of()
    stamp = rows[-1][0]
    key = min(truth, key=lambda t: abs(t - stamp))
    x, _, y, _ = rows[-1][2:]
    return math.hypot(x - truth[key][0], y - truth[key][2])


@pytest.mark.timeout(240)
def test_one_stray_odometry_stamp_resets_nothing_but_a_restart_does(
    env: dict[str, str],
) -> None:
    """One odometry sample stamped 100 s in the past after the 25th bearing is dropped and
    counted (the track goes on: the same estimates as without it); a restarted simulation
    (every stamp back to the start, and its own stray sample) still resets, and its pass is
    tracked from scan 1 with the same estimates."""
    tracker = _tracker(env, {})
    try:
        res = _helper(
            env, "stream", "--scale", "100", "--stray-after", "25", "--passes", "2", timeout=150.0
        )
    finally:
        codes = stop_all([tracker])
    rows = res["estimates"]
    passes: list[list[list[float]]] = []
    for row in rows:
        if row[1] == 1 or not passes:
            passes.append([])
        passes[-1].append(row)
    expected = inputs.reference(inputs.schedule(), TrackerConfig(**PPF))
    print(
        f"passes: {[len(p) for p in passes]}; final error {_final_error(passes[0]):.0f} m "
        f"(in-order stream {_final_error([[o.time_s, o.scans, *o.state] for o in expected]):.0f}"
        f" m); node: {res['node']}"
    )
    assert codes["tracker"] == 0, tracker.output()[-3000:]
    assert [len(p) for p in passes] == [49, 49], (rows, tracker.output()[-3000:])
    for one in passes:
        assert [int(r[1]) for r in one] == list(range(1, 50))
        np.testing.assert_allclose(
            [r[2:] for r in one], [o.state for o in expected], rtol=1e-12, atol=1e-9
        )
    assert int(res["node"]["time jumps"]) == 1, res["node"]
    assert int(res["node"]["dropped stray_stamp"]) == 2, res["node"]  # one in each pass


@pytest.mark.timeout(120)
def test_parameter_sets_are_logged_once_per_interval(env: dict[str, str]) -> None:
    """500 parameter sets in 10 s: one line per throttle period (2 s) at most, one of them
    saying how many it held.  The bound counts the periods the sets really took: under load the
    synchronous sets took 26-30 s (load 7), and a fixed bound of 8 lines failed."""
    tracker = _tracker(env, {})
    try:
        res = _helper(env, "flood-sets", "--count", "500", "--seconds", "10", timeout=90.0)
    finally:
        codes = stop_all([tracker])
    lines = [line for line in tracker.lines() if "parameters changed" in line]
    print(f"{res['successful']} sets, {len(lines)} log lines; last: {lines[-1:]}")
    assert codes["tracker"] == 0 and res["successful"] == 500, res
    periods = math.ceil(res["elapsed_s"] / LOG_PERIOD_S)
    assert len(lines) <= periods + 2, (res["elapsed_s"], lines)
    assert any("suppressed" in line for line in lines), lines


def _flood(env: dict[str, str], *args: str) -> None:
    script = str(Path(__file__).parent / "helpers" / "ros_flood.py")
    flood = start_node(python_cmd(script, *args), env, name="flood")
    code = flood.wait(240.0)
    if code is None:
        stop_all([flood])
    assert code == 0, flood.output()[-3000:]


@pytest.mark.timeout(420)
def test_a_reset_gives_back_what_a_flood_of_ids_took(env: dict[str, str]) -> None:
    """5000 new ids (64 contacts at a time, each evicting the stalest unconfirmed one), then
    ``~/reset``: the resident size comes back to within 10 MB of the idle node's (it stayed
    31 MB above: freed heap pages between live ones were never returned)."""
    tracker = _tracker(env, {})
    try:
        _flood(env, "ids", "--count", "50", "--size", "20")  # warm every code path once
        _helper(env, "reset", timeout=60.0)
        time.sleep(2.0)
        idle_mb = _status_kb(tracker.pid, "VmRSS") / 1024.0
        _flood(env, "ids", "--count", "5000", "--size", "20")
        time.sleep(2.0)
        flood_mb = _status_kb(tracker.pid, "VmRSS") / 1024.0
        reset = _helper(env, "reset", timeout=60.0)
        time.sleep(2.0)
        after_mb = _status_kb(tracker.pid, "VmRSS") / 1024.0
    finally:
        codes = stop_all([tracker])
    print(f"RSS idle {idle_mb:.1f} MB, after 5000 ids {flood_mb:.1f} MB, reset {after_mb:.1f} MB")
    assert codes["tracker"] == 0 and "dropped 64 contact(s)" in reset["message"], reset
    assert flood_mb - idle_mb > 30.0  # the flood did take memory
    assert after_mb - idle_mb < 10.0

"""Hostile and careless inputs against a real tracker process on real (loopback) DDS.

Storms, floods of junk or huge contact ids, a run-time filter change, absurd odometry, a
bearing held for odometry with ``use_sim_time`` and no ``/clock``, a looping replay whose
clock and stamps jump back.  The load comes from helper processes (``test/helpers/``).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import pytest
from helpers.best_effort import enough
from helpers.result_lines import node_result

from ppf_tma.interface.probe_lines import parse_line
from ppf_tma.launch.launch_files import node_launch_command
from ppf_tma.launch.procs import NodeProcess, python_cmd, ros_env, start_node, stop_all

HELPERS = Path(__file__).parent / "helpers"
pytestmark = pytest.mark.ros


def _rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    raise AssertionError("no VmRSS")


def _tracker(env: dict[str, str], params: dict[str, Any]) -> NodeProcess:
    work_dir = Path(env["ROS_LOG_DIR"]).parent / "launch"
    cmd = node_launch_command(env, "tracker", params, work_dir)  # as tracker.launch.xml does
    node = start_node(cmd, env, name="tracker")
    assert node.wait_for("tracking with", 60.0), node.output()
    return node


def _helper(env: dict[str, str], script: str, *args: str, timeout: float) -> NodeProcess:
    helper = start_node(python_cmd(str(HELPERS / script), *args), env, name=args[0])
    helper.wait(timeout)
    return helper


@pytest.fixture
def env(tmp_path: Path, ros_domain: int) -> dict[str, str]:
    return ros_env(ros_domain, log_dir=tmp_path / "ros_log")


@pytest.mark.timeout(180)
def test_a_storm_on_one_contact_does_not_starve_another(env: dict[str, str]) -> None:
    """2000 bearings/s on ``storm``, 1/s on ``victim`` for 30 s: >= 90 % of the victim's
    estimates, every drop counted by reason in /diagnostics."""
    tracker = _tracker(env, {})
    try:
        flood = _helper(env, "ros_flood.py", "storm", "--duration", "30", timeout=120.0)
    finally:
        codes = stop_all([tracker])
    res = node_result(flood)
    print(
        f"storm: {res['storm_sent']} sent, {res['storm_estimates']} estimates; victim "
        f"{res['victim_estimates']}/{res['victim_sent']} in {res['seconds']:.1f} s"
    )
    assert codes["tracker"] == 0, tracker.output()[-3000:]
    assert res["victim_sent"] >= 28
    assert res["victim_estimates"] >= 0.9 * res["victim_sent"], res
    node = next(s for s in res["diagnostics"] if s["name"] == "tracker: node")
    print("diagnostics:", node)
    values = node["values"]
    assert int(values["dropped rate_limited"]) > 0.5 * res["storm_sent"], values
    assert node["level"] == 1 and "dropped in the last" in node["message"]  # WARN
    contacts = {s["name"]: s for s in res["diagnostics"]}
    victim = contacts["tracker: contact victim"]["values"]
    assert int(victim["scans"]) >= 0.9 * res["victim_sent"]
    assert float(victim["processing p99 ms"]) > 0.0 and victim["drops"] == "none"
    assert int(contacts["tracker: contact storm"]["values"]["bearings received"]) > 1000
    calm = next(s for s in res["diagnostics_after"] if s["name"] == "tracker: node")
    assert calm["level"] == 0, calm  # OK again once the storm is over


@pytest.mark.timeout(240)
def test_huge_or_junk_contact_ids_bound_memory_and_log_and_lock_nobody_out(
    env: dict[str, str],
) -> None:
    """1500 bearings with 100 kB quoted ids, then 200 junk ids filling ``max_contacts``."""
    tracker = _tracker(env, {"particles": 2000, "max_contacts": 20})
    try:
        before_mb, before_log = _rss_mb(tracker.pid), len(tracker.output())
        ids = _helper(env, "ros_flood.py", "ids", "--count", "1500", timeout=150.0)
        after_mb, after_log = _rss_mb(tracker.pid), len(tracker.output())
        junk = _helper(env, "ros_flood.py", "junk", "--count", "200", timeout=120.0)
        junk_log = len(tracker.output()) - after_log
    finally:
        codes = stop_all([tracker])
    print(
        f"100 kB ids: tracker RSS {before_mb:.0f} -> {after_mb:.0f} MB, log "
        f"+{after_log - before_log} chars; 200 junk ids: log +{junk_log} chars; "
        f"{node_result(junk)}"
    )
    assert node_result(ids)["sent"] == 1500 and codes["tracker"] == 0
    assert after_mb - before_mb < 10.0
    assert after_log - before_log < 20_000
    assert "max_contact_id_bytes = 256" in tracker.output()
    assert junk_log < 20_000
    res = node_result(junk)
    assert res["real_estimates"] >= 0.8 * res["real_sent"], (res, tracker.output()[-3000:])
    assert "evicted" in tracker.output()


@pytest.mark.timeout(120)
def test_the_odometry_hold_runs_on_wall_time_with_sim_time_and_no_clock(
    env: dict[str, str],
) -> None:
    tracker = _tracker(env, {"use_sim_time": True, "particles": 500})
    try:
        helper = _helper(env, "ros_sequences.py", "hold", timeout=60.0)
    finally:
        stop_all([tracker])
    after = node_result(helper)["estimate_after_s"]
    print(f"held bearing answered after {after} s")
    assert after is not None, tracker.output()
    assert 0.4 <= after < 3.0, after  # odom_wait_s = 0.5 wall seconds, then extrapolated


@pytest.mark.timeout(120)
def test_a_contact_keeps_and_names_its_filter_and_absurd_odometry_is_logged(
    env: dict[str, str],
) -> None:
    tracker = _tracker(env, {"particles": 500, "filter": "ppf"})
    try:
        helper = _helper(env, "ros_sequences.py", "filter", timeout=60.0)
    finally:
        stop_all([tracker])
    res = node_result(helper)
    assert res["set"] is True
    assert res["old"] == ["ppf", "ppf", "ppf"], res
    assert res["new"] == ["pf"], res
    assert "odometry position.x must be within +-max_odom_position_m" in tracker.output()


@pytest.mark.timeout(300)
def test_a_looping_replay_gives_every_pass_its_estimates(
    tmp_path: Path, env: dict[str, str]
) -> None:
    """``bag play --loop --clock`` to a tracker on ``use_sim_time``: 4 passes of the 49
    bearings, each from scan 1."""
    bag = tmp_path / "sim"
    record = start_node(
        python_cmd("-m", "ppf_tma.cli", "bag", "record-sim", "--out", str(bag), "--no-clock"),
        env,
        name="record",
    )
    assert record.wait(60.0) == 0, record.output()
    tracker = _tracker(env, {"use_sim_time": True, "particles": 2000})
    probe = start_node(python_cmd("-m", "ppf_tma.ros.probe"), env, name="probe")
    nodes = [tracker, probe]

    def passes() -> list[list[int]]:
        out: list[list[int]] = []
        for line in probe.lines():
            parsed = parse_line(line)
            if parsed is not None and parsed[0] == "EST":
                scans = parsed[1]["scans"]
                if scans == 1 or not out:
                    out.append([])
                out[-1].append(scans)
        return out

    try:
        assert probe.wait_for("^READY$", 30.0), probe.output()
        play = python_cmd(
            "-m",
            "ppf_tma.cli",
            "bag",
            "play",
            str(bag),
            "--loop",
            "--clock",
            "--rate",
            "200",
            "--wait-for-subscribers",
            "20",
            "--delay",
            "2",
        )
        player = start_node(play, env, name="play")
        nodes.append(player)
        end = time.monotonic() + 200.0
        while time.monotonic() < end and len(passes()) < 5:
            time.sleep(0.2)
    finally:
        codes = stop_all(nodes)
    got = passes()
    print("estimates per pass:", [len(p) for p in got])
    if [len(p) for p in got[:4]] != [49] * 4:
        print(tracker.output())
    assert codes["tracker"] == 0, tracker.output()[-3000:]
    assert len(got) >= 4, (got, tracker.output()[-3000:])
    # every pass restarts the contact and answers its bearings in order; the bearings travel
    # best effort, so a pass may miss one (helpers.best_effort)
    for k, scans in enumerate(got[:4]):
        assert scans == list(range(1, len(scans) + 1)), (k, scans, tracker.output()[-3000:])
        assert enough(len(scans), 49), (k, scans, tracker.output()[-3000:])
    assert tracker.output().count("tracker reset") >= 3, tracker.output()[-3000:]

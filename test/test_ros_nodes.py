"""The sim and tracker nodes as real processes on real (loopback-only) DDS.

Each module fixture runs on its own ROS domain.  Needs the venv of ``make setup``.  The probe
hears the sim reliably (its history holds the whole run: ``queue_depth``), the trackers take
their bearings best effort: what a tracker answered is counted as a fraction, and compared
with the offline tracker fed the same bearings (:mod:`helpers.best_effort`).
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
from helpers.best_effort import answered, consecutive_scans, enough, stamp_key
from helpers.configs import PPF
from helpers.result_lines import results as probe_results
from helpers.ros_input_probe import good_input

from ppf_tma.core.montecarlo import simulate_runs
from ppf_tma.core.presets import load_scenario
from ppf_tma.core.sim_config import SimConfig
from ppf_tma.core.simulation import BearingEvent, OdometryEvent, sim_events
from ppf_tma.core.tracking import Tracker, TrackerConfig, TrackOutput
from ppf_tma.interface import conversions as conv
from ppf_tma.interface import messages
from ppf_tma.launch.launch_files import node_launch_command
from ppf_tma.launch.nodes import RunRecords, latest_by_contact, run_scenario
from ppf_tma.launch.procs import python_cmd, ros_env, start_node, stop_all

HELPERS = Path(__file__).parent / "helpers"
pytestmark = pytest.mark.ros

START_S = 1_700_000_000.0
SIM = {
    "time_scale": 200.0,
    "contacts": ["target", "b", "c"],
    "seed": 1,
    "publish_clock": True,
    "start_time_s": START_S,
    "queue_depth": 4000,  # more than the run's 1921 odometry and clock messages
}
SIM_CONFIG = SimConfig(contacts=("target", "b", "c"), seed=1, start_time_s=START_S)
# publish_queue_depth: the writers' history holds every estimate, so the probe hears them all
TRACKERS = {
    "tracker": {"filter": "ppf", "publish_queue_depth": 1000},
    "tracker_pf": {"filter": "pf", "publish_queue_depth": 1000},
    "tracker_mle": {"filter": "mle", "likelihood": "student-t", "publish_queue_depth": 1000},
}


def _ns(fields: Any) -> Any:
    """A message-like namespace from conversions' field dicts (duck-typed readers)."""
    if isinstance(fields, dict):
        return SimpleNamespace(**{k: _ns(v) for k, v in fields.items()})
    return fields


def offline_track(
    filter_name: str,
    contacts: tuple[str, ...],
    received: dict[str, set[int]] | None = None,
    **options: Any,
) -> dict[str, list[TrackOutput]]:
    """The same sim events through the same conversions into the core Tracker, per contact.

    Each contact gets a tracker of its own, so equality with the live (shared) tracker also
    shows that contacts are tracked independently.

    :param received: per contact, the stamps (ms) of the bearings to feed (default: all): the
        ones the live tracker answered.
    """
    out: dict[str, list[TrackOutput]] = {}
    for cid in contacts:
        tracker = Tracker(TrackerConfig(filter=filter_name, **options))
        outputs: list[TrackOutput] = []
        for ev in sim_events(SIM_CONFIG):
            if isinstance(ev, OdometryEvent):
                fields = messages.sim_odometry_fields(ev, "map", "base_link")
                tracker.add_odometry(conv.odometry_sample(_ns(fields)))
            elif (
                isinstance(ev, BearingEvent)
                and ev.contact_id == cid
                and (received is None or stamp_key(ev.time_s) in received[cid])
            ):
                msg = _ns(messages.bearing_fields(ev, "base_link"))
                for r in tracker.process_bearing(conv.bearing_input(msg)):
                    assert isinstance(r, TrackOutput), r
                    outputs.append(r)
        out[cid] = outputs
    return out


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory, ros_domain: int) -> RunRecords:
    tmp = tmp_path_factory.mktemp("ros_run")
    env = ros_env(ros_domain, log_dir=tmp / "ros_log")
    return run_scenario(env, SIM, TRACKERS, clock=True, timeout_s=90.0)


def _truth(records: RunRecords) -> dict[tuple[str, int], list[float]]:
    return {(t["contact_id"], round(t["time_s"] * 1e3)): t["state"] for t in records.truths}


def _final_error(records: RunRecords, filter_name: str, contact: str) -> float:
    est = latest_by_contact(records.estimates, filter_name)[contact]
    truth = _truth(records)[(contact, round(est["time_s"] * 1e3))]
    return math.hypot(est["state"][0] - truth[0], est["state"][2] - truth[2])


@pytest.mark.timeout(150)
def test_nodes_exit_cleanly(run: RunRecords) -> None:
    assert run.codes == {
        "tracker": 0,
        "tracker_pf": 0,
        "tracker_mle": 0,
        "probe": 0,
        "sim": 0,
    }, run.outputs
    assert "scenario finished" in run.outputs["sim"]
    assert "Traceback" not in "\n".join(run.outputs.values())


def test_estimate_for_nearly_every_bearing(run: RunRecords) -> None:
    assert len(run.bearings) == 3 * 49, len(run.bearings)  # reliable to the probe
    for filter_name in ("ppf", "pf", "mle"):
        for contact in SIM_CONFIG.contact_ids:
            mine = [
                e
                for e in run.estimates
                if e["filter"] == filter_name and e["contact_id"] == contact
            ]
            assert enough(len(mine), 49), (filter_name, contact, len(mine))
            assert consecutive_scans(mine), (filter_name, contact, [e["scans"] for e in mine])
            assert max(e["time_s"] for e in mine) >= START_S + 1840.0  # one of the last scans


@pytest.mark.parametrize("filter_name", ["ppf", "pf", "mle"])
def test_paper_contact_final_error_below_1km(run: RunRecords, filter_name: str) -> None:
    error = _final_error(run, filter_name, "target")
    assert error < 1000.0, f"{filter_name}: final error {error:.0f} m"


def test_three_contacts_tracked_independently(run: RunRecords) -> None:
    ppf = [e for e in run.estimates if e["filter"] == "ppf"]
    offline = offline_track("ppf", SIM_CONFIG.contact_ids, answered(ppf))
    for contact in SIM_CONFIG.contact_ids:
        live = sorted(
            (e for e in ppf if e["contact_id"] == contact),
            key=lambda e: e["time_s"],
        )
        assert {e["frame_id"] for e in live} == {"map"}
        want = {stamp_key(o.time_s): o for o in offline[contact]}
        assert len(want) == len(live)
        for est in live:
            ref = want[stamp_key(est["time_s"])]
            assert est["scans"] == ref.scans
            np.testing.assert_allclose(est["state"], ref.state, rtol=0, atol=1e-6)
        error = _final_error(run, "ppf", contact)
        assert error < 1500.0, f"contact {contact}: final error {error:.0f} m"


def test_mle_node_gives_the_core_trackers_numbers(run: RunRecords) -> None:
    """The batch estimator over DDS is the core Tracker on the same messages (to 1e-6 m)."""
    live = [e for e in run.estimates if e["filter"] == "mle" and e["contact_id"] == "target"]
    assert enough(len(live), 49), len(live)
    offline = offline_track("mle", ("target",), answered(live), likelihood="student-t")["target"]
    want = {stamp_key(o.time_s): o for o in offline}
    assert len(want) == len(live)
    for est in live:
        ref = want[stamp_key(est["time_s"])]
        assert est["scans"] == ref.scans
        np.testing.assert_allclose(est["state"], ref.state, rtol=0, atol=1e-6)
        # the solution quality in the live TrackEstimate (issue 22 item 1) is the core's
        assert est["quality"] == ref.quality
        for field, want_value in (
            ("range_sigma", ref.range_sigma_m),
            ("course_sigma", ref.course_sigma_rad),
            ("speed_sigma", ref.speed_sigma_mps),
            ("bearing_rate_residual", ref.bearing_rate_residual_rad_s),
        ):
            np.testing.assert_allclose(est[field], want_value, rtol=1e-6, atol=1e-12)
    assert live[-1]["quality"] != 0 and live[0]["quality"] == 0  # unobservable to observable


def test_sim_node_bearings_are_the_monte_carlo_runs(run: RunRecords) -> None:
    """The live sim's contact 0 (the preset's target) is Monte Carlo run 0 of its seed."""
    _, expected = simulate_runs(load_scenario("paper"), math.inf, SIM_CONFIG.seed, [0])
    heard = sorted(
        (b for b in run.bearings if b["contact_id"] == "target"), key=lambda b: b["time_s"]
    )
    assert [b["bearing"] for b in heard] == expected[0].tolist()  # float64 over DDS: exact


def test_clock_published(run: RunRecords) -> None:
    assert run.clock is not None
    assert run.clock["monotonic"] is True
    assert run.clock["count"] >= 1900  # 1921 odometry instants at 1 Hz
    assert run.clock["first"] == pytest.approx(START_S)


# -- bad inputs, run-time parameters, missing odometry ----------------------------------------


@pytest.fixture(scope="module")
def inputs(tmp_path_factory: pytest.TempPathFactory, ros_domain: int) -> dict[str, Any]:

    tmp = tmp_path_factory.mktemp("ros_inputs")
    env = ros_env(ros_domain, log_dir=tmp / "ros_log")
    cmd = node_launch_command(env, "tracker", {**PPF, "particles": 2000, "max_contacts": 20}, tmp)
    tracker = start_node(cmd, env, name="tracker")
    probe = None
    try:
        assert tracker.wait_for("tracking with", 30.0), tracker.output()
        probe = start_node(python_cmd(str(HELPERS / "ros_input_probe.py")), env, name="probe")
        done = probe.wait_for("^DONE$", 150.0)
        alive = tracker.returncode is None
    finally:
        codes = stop_all([n for n in (probe, tracker) if n is not None])
    results = {item["phase"]: item["data"] for item in probe_results(probe.lines())}
    return {
        "done": done,
        "alive": alive,
        "codes": codes,
        "results": results,
        "tracker_output": tracker.output(),
        "probe_output": probe.output(),
    }


def _offline_good(ks: list[int]) -> list[TrackOutput]:
    tracker = Tracker(TrackerConfig(**PPF, particles=2000, max_contacts=20))
    outputs = []
    for k in ks:
        odom, bearing = good_input(k)
        odom_msg = _ns(messages.sim_odometry_fields(odom, "map", "b"))
        tracker.add_odometry(conv.odometry_sample(odom_msg))
        bearing_msg = _ns(messages.bearing_fields(bearing, "b"))
        [out] = tracker.process_bearing(conv.bearing_input(bearing_msg))
        assert isinstance(out, TrackOutput)
        outputs.append(out)
    return outputs


@pytest.mark.timeout(200)
def test_input_probe_completed(inputs: dict[str, Any]) -> None:
    assert inputs["done"], inputs["probe_output"] + "\n--- tracker\n" + inputs["tracker_output"]
    assert inputs["alive"], inputs["tracker_output"]
    assert inputs["codes"]["tracker"] == 0, inputs["tracker_output"]


def test_missing_odometry_gives_no_estimate_and_a_warning(inputs: dict[str, Any]) -> None:
    assert inputs["results"]["no_odometry"] == {"estimates": 0}
    out = inputs["tracker_output"]
    assert "[WARN]" in out and "no odometry received yet" in out, out


def test_bad_inputs_leave_the_node_correct(inputs: dict[str, Any]) -> None:
    good = inputs["results"]["good"]
    bad = inputs["results"]["bad"]
    names = [b["name"] for b in bad]
    assert names == [
        "nan_bearing",
        "inf_bearing",
        "out_of_range_bearing",
        "negative_sigma",
        "nan_sigma",
        "unknown_reference",
        "zero_stamp",
        "empty_contact_id",
        "stale_duplicate",
        "storm",
    ]
    live = [g["estimate"] for g in good] + [b["next"] for b in bad]
    assert all(e is not None for e in live), live
    ks = [g["k"] for g in good] + [b["k"] for b in bad]
    offline = _offline_good(ks)
    for est, ref in zip(live, offline, strict=True):
        assert est["scans"] == ref.scans
        np.testing.assert_allclose(est["state"], ref.state, rtol=0, atol=1e-6)
    assert [b["leaked"] for b in bad] == [0] * len(bad)
    out = inputs["tracker_output"]
    for reason in (
        "bearing must be finite",
        "bearing must be in [-2 pi, 2 pi]",
        "sigma must be >= 0",
        "unknown 7",
        "zero stamp",
        "contact_id must be a non-empty string",
        "out of order or duplicate",
    ):
        assert reason in out, (reason, out)
    assert "similar suppressed" in out  # the storm's warnings are throttled


def test_run_time_parameter_changes(inputs: dict[str, Any]) -> None:
    res = {(r["name"], str(r["value"])): r for r in inputs["results"]["params"]}
    for key in [
        ("particles", "0"),
        ("particles", "many"),
        ("filter", "kalman"),
        ("bearing_sigma_deg", "-1.0"),
        ("estimate", "median"),
        ("odom_queue_depth", "5"),
    ]:
        assert res[key]["successful"] is False, res[key]
        assert res[key]["reason"], res[key]
    assert "filter must be one of" in res[("filter", "kalman")]["reason"]
    assert "estimate must be one of" in res[("estimate", "median")]["reason"]
    assert res[("max_published_particles", "100")]["successful"] is True
    assert res[("use_sim_time", "False")]["successful"] is True, res[("use_sim_time", "False")]
    assert inputs["results"]["after_params"]["estimate"] is not None


def test_reset_service(inputs: dict[str, Any]) -> None:
    reset = inputs["results"]["reset"]
    assert reset["answer"]["success"] is True
    assert "dropped" in reset["answer"]["message"]
    assert reset["next"]["scans"] == 1  # the contact restarted from its first bearing


# -- start-up rejection -----------------------------------------------------------------------


@pytest.mark.timeout(90)
def test_invalid_parameters_rejected_at_start_up(tmp_path: Path, ros_domain: int) -> None:
    env = ros_env(ros_domain, log_dir=tmp_path / "ros_log")
    cases = {
        "particles0": ("tracker", {"particles": 0}, "particles"),
        "kalman": ("tracker", {"filter": "kalman"}, "filter must be one of"),
        "type": ("tracker", {"particles": "many"}, "wrong type"),
        "cauchy": ("sim", {"noise": "cauchy"}, "noise must be one of"),
        "preset": ("sim", {"preset": "nowhere"}, "unknown 'nowhere'"),
    }
    nodes = {
        name: start_node(node_launch_command(env, exe, params, tmp_path / name), env, name=name)
        for name, (exe, params, _) in cases.items()
    }
    try:
        codes = {name: node.wait(30.0) for name, node in nodes.items()}
    finally:
        stop_all(nodes.values())
    for name, (_, _, reason) in cases.items():
        out = nodes[name].output()
        assert codes[name] == 2, (name, codes[name], out)
        assert "invalid parameters" in out and reason in out, (name, out)


@pytest.mark.timeout(120)
def test_sim_loops_with_shifted_stamps_and_fresh_noise(tmp_path: Path, ros_domain: int) -> None:
    """``loop``: the scenario repeats, stamps shifted by one period, with new noise."""
    from ppf_tma.core.simulation import Simulation
    from ppf_tma.interface.probe_lines import parse_line

    config = SimConfig(loop=True, loop_gap_s=200.0, seed=5, start_time_s=START_S)
    period = Simulation(config).period_s
    env = ros_env(ros_domain, log_dir=tmp_path / "ros_log")
    probe = start_node(python_cmd("-m", "ppf_tma.ros.probe"), env, name="probe")
    nodes = [probe]
    try:
        assert probe.wait_for(r"^READY$", 30.0) is not None, probe.output()
        params = {
            "loop": True,
            "loop_gap_s": 200.0,
            "seed": 5,
            "start_time_s": START_S,
            "time_scale": 2000.0,
            "wait_for_subscribers": 1,
        }
        sim = start_node(node_launch_command(env, "sim", params, tmp_path), env, name="sim")
        nodes.append(sim)

        def bearings() -> list[dict[str, Any]]:
            records = (parse_line(line) for line in probe.lines())
            return [r[1] for r in records if r is not None and r[0] == "BRG"]

        deadline = time.monotonic() + 60.0
        while len(bearings()) < 2 * 49 + 1 and time.monotonic() < deadline:
            time.sleep(0.1)
        assert sim.returncode is None, "a looping sim keeps running:\n" + sim.output()
        heard = bearings()
    finally:
        codes = stop_all(nodes)
    assert codes == {"probe": 0, "sim": 0}
    assert len(heard) > 2 * 49, len(heard)
    first, second = heard[:49], heard[49:98]
    for a, b in zip(first, second, strict=True):
        assert b["time_s"] - a["time_s"] == pytest.approx(period, abs=1e-6)
    assert [a["bearing"] for a in first] != [b["bearing"] for b in second]
    expected = [ev for ev in sim_events(config) if isinstance(ev, BearingEvent)]
    assert [a["bearing"] for a in first] == pytest.approx([ev.bearing_rad for ev in expected])


SET_TIME_SCALE = """
import sys
import rclpy
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters

rclpy.init()
node = rclpy.create_node("time_scale_setter")
client = node.create_client(SetParameters, "/sim/set_parameters")
if not client.wait_for_service(timeout_sec=20.0):
    sys.exit("no /sim/set_parameters service")
for text in sys.argv[1:]:
    value = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=float(text))
    request = SetParameters.Request(parameters=[Parameter(name="time_scale", value=value)])
    future = client.call_async(request)
    rclpy.spin_until_future_complete(node, future, timeout_sec=20.0)
    result = future.result().results[0]
    print(f"SET {text} {result.successful} {result.reason}", flush=True)
node.destroy_node()
rclpy.try_shutdown()
"""


@pytest.mark.timeout(120)
def test_sim_time_scale_changes_at_run_time(tmp_path: Path, ros_domain: int) -> None:
    """A run-time ``time_scale`` speeds the replay up; an invalid one is refused."""
    from ppf_tma.interface.probe_lines import parse_line

    env = ros_env(ros_domain, log_dir=tmp_path / "ros_log")
    probe = start_node(python_cmd("-m", "ppf_tma.ros.probe"), env, name="probe")
    nodes = [probe]

    def bearings() -> list[dict[str, Any]]:
        records = (parse_line(line) for line in probe.lines())
        return [r[1] for r in records if r is not None and r[0] == "BRG"]

    try:
        assert probe.wait_for(r"^READY$", 30.0) is not None, probe.output()
        params = {
            "seed": 2,
            "start_time_s": START_S,
            "time_scale": 40.0,
            "wait_for_subscribers": 1,
        }
        sim = start_node(node_launch_command(env, "sim", params, tmp_path), env, name="sim")
        nodes.append(sim)
        deadline = time.monotonic() + 30.0
        while len(bearings()) < 3 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert len(bearings()) >= 3, sim.output()
        setter = start_node(python_cmd("-c", SET_TIME_SCALE, "-1", "4000"), env, name="setter")
        nodes.append(setter)
        assert setter.wait(30.0) == 0, setter.output()
        changed = time.monotonic()
        assert sim.wait(15.0) == 0, sim.output()  # 40x would need another ~40 s
        finished_after = time.monotonic() - changed
        time.sleep(0.5)
        heard = bearings()
    finally:
        stop_all(nodes)
    out = setter.output()
    assert "SET -1 False" in out and "time_scale" in out, out
    assert "SET 4000 True" in out, out
    assert "time_scale is now 4000" in sim.output()
    assert finished_after < 15.0
    expected = [
        ev.time_s
        for ev in sim_events(SimConfig(seed=2, start_time_s=START_S))
        if isinstance(ev, BearingEvent)
    ]
    assert [b["time_s"] for b in heard] == pytest.approx(expected)

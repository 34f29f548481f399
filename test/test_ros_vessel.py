"""The tracker as a robot or vessel runs it: real node processes over (loopback) DDS.

Two trackers in namespaces ``/a`` and ``/b``, started through ``tracker.launch.xml`` with the
shipped parameters, and the sim publishing its odometry in ``odom`` (a robot's frame, REP
105); a helper process (``test/helpers/ros_vessel_probe.py``) listens:

* no parameter touched: the trackers adopt ``odom`` and every estimate and marker is in it;
* a sensor mount given in a params file (``sensor_mounts``) reaches the node;
* ``/diagnostics`` names each tracker's statuses by its namespace;
* ``track/markers`` starts with a ``DELETEALL``, and ``~/reset`` ends with one.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from ppf_tma.interface.markers import ADD, DELETE, DELETEALL
from ppf_tma.launch.launch_files import sim_plan, tracker_plan
from ppf_tma.launch.procs import python_cmd, ros_env, start_node, stop_all
from ppf_tma.launch.session import LaunchSession

HELPERS = Path(__file__).parent / "helpers"
pytestmark = pytest.mark.ros
SCANS = 49


def _result(probe: Any, outputs: str) -> dict[str, Any]:
    for line in probe.lines():
        if line.startswith("RESULT "):
            parsed: dict[str, Any] = json.loads(line[len("RESULT ") :])
            return parsed
    raise AssertionError(probe.output() + "\n" + outputs)


@pytest.fixture(scope="module")
def robot(tmp_path_factory: pytest.TempPathFactory, ros_domain: int) -> dict[str, Any]:
    work = tmp_path_factory.mktemp("ros_vessel")
    env = ros_env(ros_domain, log_dir=work / "ros_log")
    session = LaunchSession(env, log_dir=work)
    trackers = {"a": {}, "b": {"sensor_mounts": ["base_link:0.0:0.0:0.0"]}}
    probe = None
    try:
        for ns, params in trackers.items():
            session.start(tracker_plan(env, "tracker", params, work / ns, namespace=ns))
        for item in session.launched:
            assert item.process.wait_for("tracking with", 60.0), item.process.output()
        cmd = python_cmd(
            str(HELPERS / "ros_vessel_probe.py"), "--trackers", "a,b", "--expect", str(SCANS)
        )
        probe = start_node([*cmd, "--reset", "a"], env, name="probe")
        assert probe.wait_for("^READY$", 60.0), probe.output()
        sim = {"world_frame": "odom", "time_scale": 200.0, "wait_for_subscribers": 2}
        session.start(sim_plan(env, sim, work / "sim"))
        probe.wait(150.0)
    finally:
        processes = [i.process for i in session.launched]
        codes = stop_all([p for p in (probe, *processes) if p is not None])
        session.stop()
    outputs = "\n".join(f"--- {p.name}\n{p.output()[-3000:]}" for p in processes)
    assert probe is not None
    return {"codes": codes, "outputs": outputs, **_result(probe, outputs)}


@pytest.mark.timeout(300)
def test_processes_exit_cleanly(robot: dict[str, Any]) -> None:
    assert set(robot["codes"].values()) == {0}, (robot["codes"], robot["outputs"])
    assert "Traceback" not in robot["outputs"]


def test_a_robots_odom_frame_gives_tracks_with_no_parameter_touched(
    robot: dict[str, Any],
) -> None:
    for ns in ("a", "b"):
        estimates = robot["estimates"][ns]
        assert len(estimates) >= SCANS - 1, (ns, len(estimates))
        assert {e["frame_id"] for e in estimates} == {"odom"}
        markers = {frame for array in robot["arrays"][ns] for _, frame in array}
        assert markers == {"odom"}
    assert "world frame 'odom' adopted from the first odometry" in robot["outputs"]


def test_a_mount_from_a_params_file_reaches_the_node(robot: dict[str, Any]) -> None:
    """Tracker b's sensor (the sim's bearings' frame) has a mount at the reference point,
    looking ahead: its estimates are tracker a's, number for number."""
    a, b = robot["estimates"]["a"], robot["estimates"]["b"]
    common = {e["time_s"] for e in a} & {e["time_s"] for e in b}
    assert len(common) >= SCANS - 2
    by_time = {e["time_s"]: e for e in b}
    for e in a:
        if e["time_s"] in common:
            assert e["state"] == by_time[e["time_s"]]["state"]


def test_diagnostics_names_carry_the_namespace(robot: dict[str, Any]) -> None:
    statuses = robot["statuses"]
    print(sorted(statuses))
    for ns in ("a", "b"):
        assert statuses[f"{ns}/tracker: node"] == f"{ns}/tracker"
        assert statuses[f"{ns}/tracker: contact target"] == f"{ns}/tracker"
    assert "tracker: node" not in statuses


def test_markers_start_and_reset_with_a_deleteall(robot: dict[str, Any]) -> None:
    for ns in ("a", "b"):
        first, *rest = robot["arrays"][ns]
        assert first == [[DELETEALL, "odom"]], first  # JSON: lists
        assert all(action in (ADD, DELETE) for array in rest for action, _ in array)
    assert robot["reset"] is True
    deletes, cleared = robot["after_reset"]["a"]
    assert {action for action, _ in deletes} == {DELETE}
    assert cleared == [[DELETEALL, "odom"]]
    assert robot["after_reset"]["b"] == []  # only /a was reset

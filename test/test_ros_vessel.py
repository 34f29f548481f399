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

import math
from pathlib import Path
from typing import Any

import pytest
from helpers.result_lines import last_result

from ppf_tma.core.datum import GeoPoint
from ppf_tma.interface.geodesy import LocalFrame
from ppf_tma.interface.markers import ADD, DELETE, DELETEALL
from ppf_tma.launch.launch_files import sim_plan, tracker_plan
from ppf_tma.launch.procs import python_cmd, ros_env, start_node, stop_all
from ppf_tma.launch.session import LaunchSession

HELPERS = Path(__file__).parent / "helpers"
pytestmark = pytest.mark.ros
SCANS = 49
DATUM = "43.0, 5.9"


def _run(work: Path, env: dict[str, str], trackers: dict[str, Any], sim: dict[str, Any]) -> Any:
    session = LaunchSession(env, log_dir=work)
    probe = None
    try:
        for ns, params in trackers.items():
            session.start(tracker_plan(env, "tracker", params, work / ns, namespace=ns))
        for item in session.launched:
            assert item.process.wait_for("tracking with", 60.0), item.process.output()
        cmd = python_cmd(
            str(HELPERS / "ros_vessel_probe.py"),
            "--trackers",
            ",".join(trackers),
            "--expect",
            str(SCANS),
        )
        probe = start_node([*cmd, "--reset", next(iter(trackers))], env, name="probe")
        assert probe.wait_for("^READY$", 60.0), probe.output()
        session.start(sim_plan(env, {**sim, "wait_for_subscribers": len(trackers)}, work / "sim"))
        probe.wait(150.0)
    finally:
        processes = [i.process for i in session.launched]
        codes = stop_all([p for p in (probe, *processes) if p is not None])
        session.stop()
    outputs = "\n".join(f"--- {p.name}\n{p.output()[-3000:]}" for p in processes)
    assert probe is not None
    result = last_result(probe.lines(), probe.output() + "\n" + outputs)
    return {"codes": codes, "outputs": outputs, **result}


@pytest.fixture(scope="module")
def robot(tmp_path_factory: pytest.TempPathFactory, ros_domain: int) -> dict[str, Any]:
    """Odometry in ``odom``; tracker ``/b`` has a sensor mount from its params file."""
    work = tmp_path_factory.mktemp("ros_vessel")
    env = ros_env(ros_domain, log_dir=work / "ros_log")
    trackers = {"a": {}, "b": {"sensor_mounts": ["base_link:0.0:0.0:0.0"]}}
    sim = {"world_frame": "odom", "time_scale": 200.0}
    return _run(work, env, trackers, sim)  # type: ignore[no-any-return]


@pytest.fixture(scope="module")
def gps(tmp_path_factory: pytest.TempPathFactory, ros_domain: int) -> dict[str, Any]:
    """A vessel with a GPS and no odometry: the sim publishes fixes only."""
    work = tmp_path_factory.mktemp("ros_gps")
    env = ros_env(ros_domain, log_dir=work / "ros_log")
    sim = {"datum": DATUM, "publish_odometry": False, "time_scale": 200.0}
    return _run(work, env, {"g": {}}, sim)  # type: ignore[no-any-return]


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


@pytest.mark.timeout(300)
def test_a_gps_only_vessel_gets_tracks_in_latitude_and_longitude(
    gps: dict[str, Any], robot: dict[str, Any]
) -> None:
    assert set(gps["codes"].values()) == {0}, (gps["codes"], gps["outputs"])
    estimates, fixes = gps["estimates"]["g"], gps["fixes"]["g"]
    assert len(estimates) >= SCANS - 1
    assert {e["frame_id"] for e in estimates} == {"map"}  # the local ENU frame at the datum
    local = LocalFrame(GeoPoint.parse(DATUM))  # type: ignore[arg-type]
    for e in estimates:
        lat, lon, _ = local.geodetic(e["state"][0], e["state"][2])
        assert (e["latitude"], e["longitude"]) == pytest.approx((lat, lon), abs=1e-9)
    by_time = {f["time_s"]: f for f in fixes}
    assert len(fixes) == len(estimates)
    for e in estimates:
        fix = by_time[e["time_s"]]
        assert (fix["latitude"], fix["longitude"]) == (e["latitude"], e["longitude"])
        assert fix["frame_id"] == "target" and fix["covariance_type"] == 3
    assert "datum 43.000000000, 5.900000000" in gps["outputs"]

    # the same scenario's odometry run (tracker /a of the robot): the same track, if the two
    # live runs got the same bearings (drops would make them differ: then >= SCANS - 2)
    def by_offset(run: list[dict[str, Any]]) -> dict[float, dict[str, Any]]:
        """Estimates by their scenario time (the live sims' stamps start at the wall clock)."""
        return {round(e["time_s"] - run[0]["time_s"], 3): e for e in run}

    odometry, from_fixes = by_offset(robot["estimates"]["a"]), by_offset(estimates)
    common = sorted(set(odometry) & set(from_fixes))
    assert len(common) >= SCANS - 2
    a, g = odometry[common[-1]]["state"], from_fixes[common[-1]]["state"]
    distance = math.hypot(a[0] - g[0], a[2] - g[2])
    print(f"final estimate from fixes vs from odometry: {distance:.2e} m")
    same_bearings = set(odometry) == set(from_fixes)
    assert distance < (1e-3 if same_bearings else 500.0), (distance, same_bearings)

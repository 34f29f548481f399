"""The managed tracker (``tracker_managed``): real node processes, real lifecycle services.

A helper process (``test/helpers/ros_lifecycle_probe.py``) calls ``lifecycle_msgs/srv/
ChangeState`` and ``GetState`` over (loopback) DDS and feeds odometry and bearings between the
transitions: unconfigured at start (no subscription, no publisher), configure (publishers,
no input), activate (tracking), deactivate (nothing in or out, the tracks kept), activate
again (the same tracks go on), cleanup (the tracks dropped), configure and activate (a new
track), shutdown (the process exits 0).  A tracker whose parameters cannot work together
fails ``configure`` and stays unconfigured; one started with ``autostart`` (through
``launch/tracker_managed.launch.xml`` and ``ppf-tma launch``) tracks at once.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from helpers.result_lines import last_result

from ppf_tma.launch.launch_files import launch_file
from ppf_tma.launch.nodes import config_file, node_command
from ppf_tma.launch.procs import NodeProcess, python_cmd, ros_env, start_node, stop_all, venv_exe

HELPERS = Path(__file__).parent / "helpers"
pytestmark = pytest.mark.ros


def _steps(probe: NodeProcess, others: str) -> dict[str, dict[str, Any]]:
    steps = last_result(probe.lines(), probe.output() + "\n" + others)
    return {s["step"]: s for s in steps}


def _run(env: dict[str, str], tracker_cmd: list[str], mode: str, wait_s: float = 150.0) -> Any:
    tracker = start_node(tracker_cmd, env, name="tracker")
    probe = None
    try:
        assert tracker.wait_for("unconfigured: configure", 60.0), tracker.output()
        probe = start_node(
            python_cmd(str(HELPERS / "ros_lifecycle_probe.py"), mode), env, name="probe"
        )
        probe.wait(wait_s)
        if mode == "transitions":
            tracker.wait(20.0)  # the shutdown transition ends the process on its own
    finally:
        codes = stop_all([p for p in (probe, tracker) if p is not None])
    assert probe is not None
    return _steps(probe, tracker.output()), codes, tracker.output()


@pytest.fixture(scope="module")
def env(tmp_path_factory: pytest.TempPathFactory, ros_domain: int) -> dict[str, str]:
    return ros_env(ros_domain, log_dir=tmp_path_factory.mktemp("lifecycle") / "ros_log")


@pytest.fixture(scope="module")
def lifecycle(env: dict[str, str]) -> Any:
    params = {"filter": "ekf", "diagnostics_period_s": 0.5}
    return _run(
        env, node_command("tracker_managed", config_file("tracker.yaml"), params), "transitions"
    )


@pytest.mark.timeout(300)
def test_unconfigured_at_start_subscribes_and_publishes_nothing(lifecycle: Any) -> None:
    steps, _, _ = lifecycle
    start = steps["start"]
    print(start)
    assert start["state"] == "unconfigured"
    assert start["estimate_publishers"] == 0 and start["diagnostics_publishers"] == 0
    assert start["odometry_subscribers"] == 0 and start["bearing_subscribers"] == 0
    assert start["estimates"] == 0


def test_configure_builds_the_publishers_but_takes_no_input(lifecycle: Any) -> None:
    configured = lifecycle[0]["configure"]
    assert configured["ok"] is True and configured["state"] == "inactive"
    assert configured["estimate_publishers"] == 1
    assert configured["odometry_subscribers"] == 0 and configured["bearing_subscribers"] == 0
    assert configured["estimates"] == 0


def test_activate_tracks(lifecycle: Any) -> None:
    active = lifecycle[0]["activate"]
    assert active["ok"] is True and active["state"] == "active"
    assert active["odometry_subscribers"] == 1 and active["bearing_subscribers"] == 1
    assert active["estimates"] == 4 and active["last_scans"] == 4


def test_deactivate_stops_output_and_keeps_the_tracks(lifecycle: Any) -> None:
    steps = lifecycle[0]
    inactive = steps["deactivate"]
    assert inactive["ok"] is True and inactive["state"] == "inactive"
    assert inactive["odometry_subscribers"] == 0 and inactive["bearing_subscribers"] == 0
    assert inactive["estimates"] == 0
    again = steps["reactivate"]
    assert again["ok"] is True and again["state"] == "active"
    assert again["estimates"] == 2 and again["last_scans"] == 6  # the same track goes on


def test_cleanup_drops_the_tracks(lifecycle: Any) -> None:
    steps = lifecycle[0]
    cleaned = steps["cleanup"]
    assert cleaned["ok"] is True and cleaned["state"] == "unconfigured"
    assert cleaned["estimate_publishers"] == 0 and cleaned["estimates"] == 0
    fresh = steps["configure_again"]
    assert fresh["ok"] is True and fresh["state"] == "active"
    assert fresh["estimates"] == 2 and fresh["last_scans"] == 2  # a new track


def test_shutdown_ends_the_process_cleanly(lifecycle: Any) -> None:
    steps, codes, output = lifecycle
    assert steps["shutdown"]["ok"] is True
    assert codes == {"probe": 0, "tracker": 0}, output[-3000:]
    assert "finalized" in output and "Traceback" not in output


@pytest.mark.timeout(200)
def test_parameters_that_cannot_work_fail_configure(env: dict[str, str]) -> None:
    params = {"filter": "ppf", "particles": 10_000_000}  # each in range, together too big
    cmd = node_command("tracker_managed", config_file("tracker.yaml"), params)
    steps, codes, output = _run(env, cmd, "refused")
    print(output[-2000:])
    assert steps["configure"]["ok"] is False and steps["configure"]["state"] == "unconfigured"
    assert "configure failed: invalid parameters: memory_budget_mb" in output
    assert steps["particles_fixed"]["ok"] is True
    again = steps["configure_again"]
    assert again["ok"] is True and again["state"] == "inactive"
    assert codes == {"probe": 0, "tracker": 0}


@pytest.mark.timeout(200)
def test_the_launch_file_autostarts_it(env: dict[str, str], tmp_path: Path) -> None:
    path = launch_file("tracker_managed.launch.xml", env)
    cmd = [venv_exe("ppf-tma"), "launch", "--log-dir", str(tmp_path), str(path), "filter:=ekf"]
    launcher = start_node(cmd, env, name="launch")
    probe = None
    try:
        assert launcher.wait_for("active: tracking with ekf", 60.0), launcher.output()
        probe = start_node(
            python_cmd(str(HELPERS / "ros_lifecycle_probe.py"), "autostarted"), env, name="probe"
        )
        probe.wait(100.0)
    finally:
        codes = stop_all([p for p in (probe, launcher) if p is not None])
    assert probe is not None
    step = _steps(probe, launcher.output())["autostarted"]
    assert step["state"] == "active" and step["estimates"] == 3, step
    assert codes == {"probe": 0, "launch": 0}, launcher.output()[-3000:]

"""Launch arguments that work, on real nodes over DDS: integers for doubles everywhere (a
launch argument, a params file, a run-time set as ``ros2 param set`` sends it), and
``tracker.launch.xml``'s frames, log level and respawn (the tracker killed, and started again).

Before: ``ppf-tma launch ppf_tma sim.launch.xml time_scale:=100`` stopped the sim at start-up
(``Trying to set parameter 'time_scale' to '100' of type 'INTEGER', expecting type
'DOUBLE'``), and a set of an integer for a double was refused.
"""

from __future__ import annotations

import json
import os
import signal
from pathlib import Path
from typing import Any

import pytest
import yaml
from helpers.result_lines import result_line

from ppf_tma.launch.nodes import config_file
from ppf_tma.launch.procs import NodeProcess, python_cmd, ros_env, start_node, stop_all, venv_exe

HELPER = Path(__file__).parent / "helpers" / "ros_param_calls.py"

pytestmark = pytest.mark.ros


def _launch(tmp_path: Path, env: dict[str, str], domain: int, *args: str) -> NodeProcess:
    cmd = python_cmd(
        "-m", "ppf_tma.cli", "launch", "ppf_tma", *args,
        "--domain-id", str(domain), "--log-dir", str(tmp_path / "log"),
    )  # fmt: skip
    return start_node(cmd, env, name="launch")


def _calls(env: dict[str, str], node: str, ops: list[Any]) -> list[Any]:
    helper = start_node(python_cmd(str(HELPER), node, json.dumps(ops)), env, name="calls")
    try:
        line = helper.wait_for("^RESULT ", 90.0)
        assert line is not None, helper.output()
        result: list[Any] = result_line(line)
        assert result is not None, f"{node} answered no parameter service"
        return result
    finally:
        stop_all([helper])


def _pid(line: str | None) -> int:
    assert line is not None
    return int(line.rsplit("[", 1)[1].rstrip("]"))


@pytest.mark.timeout(240)
def test_integers_for_doubles_from_the_launcher_a_params_file_and_a_set(
    tmp_path: Path, ros_domain: int
) -> None:
    env = ros_env(ros_domain, log_dir=tmp_path / "ros_log")
    data = yaml.safe_load(config_file("sim.yaml").read_text())
    (section,) = data.values()
    section["ros__parameters"].update(
        {"sigma_deg": 2, "wait_timeout_s": 120, "target_turns": [600, 720, 1]}
    )
    sim_params = tmp_path / "sim.yaml"
    sim_params.write_text(yaml.safe_dump(data))
    launcher = _launch(
        tmp_path, env, ros_domain, "sim.launch.xml", "time_scale:=100", "nu:=5",
        f"sim_params_file:={sim_params}", "wait_for_subscribers:=1",
    )  # fmt: skip
    try:
        started = launcher.wait_for(r"\[sim\]: preset 'paper'", 60.0)
        assert started, launcher.output()
        assert "time_scale 100," in started and "target turns [600.0, 720.0, 1.0]" in started
        doubles = ["time_scale", "nu", "sigma_deg", "wait_timeout_s", "target_turns"]
        got, *sets, after = _calls(
            env,
            "/sim",
            [
                ["get", doubles],
                ["set", "time_scale", "integer", 50],  # ros2 param set /sim time_scale 50
                ["set", "time_scale", "string", "fast"],
                ["set", "time_scale", "integer", 100000],
                ["set", "nu", "integer", 4],
                ["get", ["time_scale"]],
            ],
        )
    finally:
        launcher.proc.send_signal(signal.SIGINT)
        code = launcher.wait(40.0)
        stop_all([launcher])
    assert got == {
        "time_scale": {"type": "double", "value": 100.0},
        "nu": {"type": "double", "value": 5.0},
        "sigma_deg": {"type": "double", "value": 2.0},
        "wait_timeout_s": {"type": "double", "value": 120.0},
        "target_turns": {"type": "double_array", "value": [600.0, 720.0, 1.0]},
    }, got
    int_set, string_set, out_of_range, read_only = sets
    assert int_set == {"successful": True, "reason": ""}, int_set
    assert after == {"time_scale": {"type": "double", "value": 50.0}}, after
    assert not string_set["successful"] and "type" in string_set["reason"], string_set
    assert not out_of_range["successful"] and "range" in out_of_range["reason"], out_of_range
    assert not read_only["successful"] and "read-only" in read_only["reason"], read_only
    assert code == 0, launcher.output()
    assert "expecting type" not in launcher.output()


@pytest.mark.timeout(240)
def test_the_tracker_launch_file_frames_log_level_and_respawn_after_a_kill(
    tmp_path: Path, ros_domain: int
) -> None:
    env = ros_env(ros_domain, log_dir=tmp_path / "ros_log")
    launcher = _launch(
        tmp_path, env, ros_domain, "tracker.launch.xml", "namespace:=/usv",
        "world_frame:=odom", "accept_any_odom_frame:=true", "log_level:=warn",
        "respawn:=true", "respawn_delay:=0.5",
    )  # fmt: skip
    node = "/usv/tracker"
    try:
        first = _pid(launcher.wait_for(r"\[tracker-1\]: process started with pid \[", 30.0))
        frames, int_set, sigma = _calls(
            env,
            node,
            [
                ["get", ["world_frame", "accept_any_odom_frame"]],
                ["set", "bearing_sigma_deg", "integer", 2],
                ["get", ["bearing_sigma_deg"]],
            ],
        )
        assert frames == {
            "world_frame": {"type": "string", "value": "odom"},
            "accept_any_odom_frame": {"type": "bool", "value": True},
        }, frames
        assert int_set["successful"], int_set
        assert sigma == {"bearing_sigma_deg": {"type": "double", "value": 2.0}}, sigma
        os.kill(first, signal.SIGKILL)  # the tracker dies
        died = launcher.wait_for(rf"process has died \[pid {first}, exit code -9", 30.0)
        assert died, launcher.output()
        again = launcher.wait_for(
            lambda line: (
                "[tracker-1]: process started with pid [" in line and f"[{first}]" not in line
            ),
            30.0,
        )
        second = _pid(again)
        (sigma,) = _calls(env, node, [["get", ["bearing_sigma_deg"]]])  # the new process
        assert sigma == {"bearing_sigma_deg": {"type": "double", "value": 1.0}}, sigma
        assert launcher.proc.poll() is None
    finally:
        launcher.proc.send_signal(signal.SIGINT)
        code = launcher.wait(40.0)
        stop_all([launcher])
    out = launcher.output()
    assert second != first and "respawning in 0.5 s (respawn 1)" in out, out
    assert f"[tracker-1]: process has finished cleanly [pid {second}]" in out, out
    assert code == 0, out
    node_lines = [line for line in out.splitlines() if line.startswith("[tracker-1] ")]
    assert not [line for line in node_lines if "[INFO]" in line], node_lines  # log_level warn


@pytest.mark.timeout(60)
def test_arguments_rcl_cannot_parse_are_one_line_and_exit_2(
    tmp_path: Path, ros_domain: int
) -> None:
    """A list mixing integers and doubles is refused by rcl's parser before any node exists
    (``Sequence should be of same type``): one line naming it, exit 2, no traceback."""
    env = ros_env(ros_domain, log_dir=tmp_path / "ros_log")
    for exe in ("sim", "tracker"):
        cmd = [venv_exe(exe), "--ros-args", "-p", "target_turns:=[600, 720.5, 1]"]
        node = start_node(cmd, env, name=exe)
        try:
            code = node.wait(30.0)
        finally:
            stop_all([node])
        out = node.output()
        assert code == 2, out
        assert f"{exe}: invalid arguments: " in out and "same type" in out, out
        assert "Traceback" not in out, out

"""A real tracker process with an innovation gate: the bearings it refuses are counted per
contact on ``/diagnostics`` (loopback DDS, its own domain)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest
from helpers.result_lines import last_result

from ppf_tma.core.quality import QUALITY_NAMES
from ppf_tma.launch.nodes import config_file, node_command
from ppf_tma.launch.procs import python_cmd, ros_env, start_node, stop_all

HELPERS = Path(__file__).parent / "helpers"
pytestmark = pytest.mark.ros


@pytest.mark.timeout(120)
@pytest.mark.parametrize("filter_name", ["ekf", "rpekf"])
def test_gated_bearings_are_counted_on_diagnostics(
    tmp_path: Path, ros_domain: int, filter_name: str
) -> None:
    env = ros_env(ros_domain, log_dir=tmp_path / "ros_log")
    params = {
        "filter": filter_name,
        "likelihood": "student-t",
        "gate_sigma": 4.0,
        "diagnostics_period_s": 0.5,
    }
    tracker = start_node(node_command("tracker", config_file("tracker.yaml"), params), env)
    probe = None
    try:
        assert tracker.wait_for("tracking with", 60.0), tracker.output()
        cmd = python_cmd(str(HELPERS / "ros_gate_probe.py"), "--spurious", "10,20,30")
        probe = start_node(cmd, env, name="gate_probe")
        probe.wait(90.0)
    finally:
        codes = stop_all([n for n in (tracker, probe) if n is not None])
    assert codes["tracker"] == 0, tracker.output()[-3000:]
    result = _probe_result(probe.lines() if probe else [])
    print(result)
    assert result["estimates"] == 49, result
    status = result["contact"]
    assert status["scans"] == "49" and status["gated scans"] == "3", status
    assert status["gated in a row"] == "0"
    # the solution quality on the live /diagnostics (issue 22 item 1): 49 clean bearings
    # with the ownship's turn pin the range down, and the message says so
    assert status["quality"] in QUALITY_NAMES[1:], status
    assert 0.0 < float(status["range sigma m"]) < 5000.0, status
    assert 0.0 <= float(status["course sigma deg"]) <= 180.0, status
    assert math.isfinite(float(status["bearing rate residual deg/min"])), status


def _probe_result(lines: list[str]) -> dict[str, Any]:
    result: dict[str, Any] = last_result(
        lines, "the probe gave no RESULT:\n" + "\n".join(lines[-30:])
    )
    return result

"""``~/advise_leg`` on a real tracker process: the same answer as the ROS-free advice on the
same messages, and a bad request answered with the reason (the node keeps serving)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from helpers import advice_inputs as inputs
from helpers.result_lines import last_result

from ppf_tma.interface.default_tracker import default_tracker_config
from ppf_tma.launch.nodes import config_file, node_command
from ppf_tma.launch.procs import python_cmd, ros_env, start_node, stop_all

HELPER = Path(__file__).parent / "helpers" / "ros_advice.py"
pytestmark = pytest.mark.ros


@pytest.mark.timeout(300)
def test_advise_leg_serves_the_core_advice(tmp_path: Path, ros_domain: int) -> None:
    env = ros_env(ros_domain, log_dir=tmp_path / "ros_log")
    tracker = start_node(
        node_command("tracker", config_file("tracker.yaml"), {}), env, name="tracker"
    )
    try:
        assert tracker.wait_for("tracking with", 60.0), tracker.output()
        helper = start_node(python_cmd(str(HELPER), "100"), env, name="advice")
        code = helper.wait(200.0)
        if code is None:
            stop_all([helper])
        assert code == 0, helper.output()[-3000:]
        result = last_result(helper.lines(), "no RESULT")
    finally:
        codes = stop_all([tracker])
    assert codes["tracker"] == 0, tracker.output()[-3000:]
    expected = inputs.reference(default_tracker_config())
    bearings = sum(1 for _, e in inputs.items() if hasattr(e, "bearing_rad"))
    assert result["estimates"] == bearings
    good, bad, unknown = result["answers"]
    assert good["success"] is True, good
    assert good["contact_ids"] == list(expected.contacts) == ["target", "b"]
    assert good["stamp_s"] == pytest.approx(expected.time_s, abs=1e-6)
    assert len(good["candidates"]) == len(expected.candidates) == 12
    for got, want in zip(good["candidates"], expected.candidates, strict=True):
        assert got["course_deg"] == pytest.approx(want.leg.course_deg, abs=1e-9)
        assert got["turn_rate_deg_s"] == pytest.approx(want.leg.turn_rate_deg_s)
        assert got["start_s"] == pytest.approx(want.leg.start_s, abs=1e-6)
        assert got["predicted_range_sigma_m"] == pytest.approx(want.range_sigma_m, rel=1e-6)
        assert got["contact_range_sigma_m"] == pytest.approx(
            list(want.contact_range_sigma_m), rel=1e-6
        )
    assert good["best"] == good["candidates"][0]
    sigmas = [c["predicted_range_sigma_m"] for c in good["candidates"]]
    assert sigmas == sorted(sigmas) and all(math.isfinite(s) for s in sigmas)
    assert bad["success"] is False and "criterion must be one of" in bad["message"]
    assert unknown["success"] is False and "nobody: no estimate yet" in unknown["message"]
    assert "advise_leg: best of 12 legs for 2 contact(s)" in tracker.output()


@pytest.mark.timeout(200)
def test_the_managed_tracker_serves_advise_leg_too(tmp_path: Path, ros_domain: int) -> None:
    env = ros_env(ros_domain, log_dir=tmp_path / "ros_log")
    cmd = node_command("tracker_managed", config_file("tracker.yaml"), {"filter": "ekf"})
    tracker = start_node(cmd, env, name="tracker")
    try:
        assert tracker.wait_for("unconfigured: configure", 60.0), tracker.output()
        probe = start_node(
            python_cmd(str(HELPER.parent / "ros_advice_managed.py")), env, name="probe"
        )
        code = probe.wait(120.0)
        if code is None:
            stop_all([probe])
        assert code == 0, probe.output()[-3000:]
        result = last_result(probe.lines(), "no RESULT")
    finally:
        stop_all([tracker])
    assert result["ok"] is True and result["estimates"] == 6, result
    assert result["services"] == ["/tracker/advise_leg"]
    assert result["advice"] == {
        "success": True,
        "message": "",
        "contacts": ["c"],
        "candidates": 8,
    }, result

"""The tracker's innovation gate settings reach every contact's Kalman filter, and the gated
bearings per contact reach ``/diagnostics`` (ROS-free; the node: test_ros_gate)."""

from __future__ import annotations

import math

import pytest

from ppf_tma.core.models import bearing_of
from ppf_tma.core.presets import load_scenario
from ppf_tma.core.tracking import BearingInput, OdometrySample, Tracker, TrackerConfig
from ppf_tma.core.tracking.inputs import TrackOutput
from ppf_tma.interface.diagnostics import DiagnosticLimits, DiagnosticsReport
from ppf_tma.interface.feed_stats import FeedStats

SCENARIO = load_scenario("paper")
T0 = 1_000.0


def _track(tracker: Tracker, spurious: set[int], contact: str = "a") -> list[TrackOutput]:
    """The paper contact's clean bearings, those of *spurious* scans turned by 180 degrees."""
    times = SCENARIO.scan_times
    own = SCENARIO.ownship.state(times)
    z = bearing_of(SCENARIO.relative_states(SCENARIO.target_states()))
    outputs = []
    for k, t in enumerate(times):
        tracker.add_odometry(OdometrySample(T0 + t, tuple(own[k]), 0.0))
        bearing = z[k] + (math.pi if k in spurious else 0.0)
        for out in tracker.process_bearing(BearingInput(T0 + t, contact, bearing, 0.0)):
            assert isinstance(out, TrackOutput), out
            outputs.append(out)
    return outputs


@pytest.mark.parametrize("filter_name", ["ekf", "mpekf", "rpekf", "ukf", "imm"])
def test_gated_bearings_are_counted_per_contact(filter_name: str) -> None:
    tracker = Tracker(TrackerConfig(filter=filter_name, gate_sigma=4.0, likelihood="student-t"))
    outputs = _track(tracker, {10, 20, 21})
    assert len(outputs) == 49 and all(o.valid for o in outputs)
    assert tracker.gated_scans_of("a") == (3, 0)
    assert tracker.gated_scans_of("unknown") == (0, 0)
    final = outputs[-1]
    assert math.hypot(*(final.state[[0, 2]] - SCENARIO.target_states()[-1][[0, 2]])) < 500.0


def test_the_gate_settings_reach_the_filter_and_default_to_off() -> None:
    config = TrackerConfig(
        filter="ekf",
        gate_sigma=3.5,
        gate_max_consecutive=5,
        gate_guard="inflate",
        vb_iterations=4,
        huber_c=2.0,
        likelihood="huber",
    ).filter_config()
    assert (config.gate_sigma, config.gate_max_consecutive, config.gate_guard) == (
        3.5,
        5,
        "inflate",
    )
    assert (config.vb_iterations, config.huber_c, config.likelihood) == (4, 2.0, "huber")
    default = TrackerConfig()
    assert default.gate_sigma == 4.0 and default.filter == "mle"  # the shipped tracker
    tracker = Tracker(TrackerConfig(filter="ekf", gate_sigma=0.0))  # 0: no gate
    _track(tracker, {10})
    assert tracker.gated_scans_of("a") == (0, 0)


def test_a_particle_filter_never_gates() -> None:
    tracker = Tracker(TrackerConfig(filter="pf", particles=200, gate_sigma=3.0))
    _track(tracker, {5})
    assert tracker.gated_scans_of("a") == (0, 0)


def test_diagnostics_report_the_gated_bearings_of_each_contact() -> None:
    report = DiagnosticsReport("tracker", DiagnosticLimits())
    stats = FeedStats()
    fields = report(stats, {"a": 20, "b": 3}, 0, 1.0, 1.0, gated={"a": (4, 2), "b": (0, 0)})
    values = {s["name"]: {kv["key"]: kv["value"] for kv in s["values"]} for s in fields["status"]}
    assert values["tracker: contact a"]["gated scans"] == "4"
    assert values["tracker: contact a"]["gated in a row"] == "2"
    assert values["tracker: contact b"]["gated scans"] == "0"
    plain = report(stats, {"a": 20}, 0, 2.0, 2.0)["status"][1]
    assert "gated scans" not in {kv["key"] for kv in plain["values"]}

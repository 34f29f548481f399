"""The contact's legs through the tracker (ROS-free): the shipped configuration detects a turn,
``TrackOutput.leg`` grows and the status says when; ``legs_of`` and ``/diagnostics``
report it; ``bag track``'s rows carry it (the node: test_ros_nodes)."""

from __future__ import annotations

import math
from dataclasses import replace

from ppf_tma.core.models import bearing_of
from ppf_tma.core.presets import load_scenario
from ppf_tma.core.scenario import Turn
from ppf_tma.core.tracking import BearingInput, OdometrySample, Tracker, TrackerConfig
from ppf_tma.core.tracking.inputs import TrackOutput
from ppf_tma.interface.diagnostics import DiagnosticLimits, DiagnosticsReport
from ppf_tma.interface.feed_stats import FeedStats

T0 = 1_000_000.0
TURN_S = 2400.0


def _turning_track(tracker: Tracker, turn_deg: float = 90.0) -> list[TrackOutput]:
    """Issue 19's encounter (preset ``manoeuvre_cv``; ``manoeuvre60`` with 60) at 40 s,
    noise-free bearings: the target turns ``turn_deg`` at 0.5 deg/s from 2400 s."""
    base = load_scenario("manoeuvre_cv")
    times = base.scan_times
    turns = (Turn(TURN_S, TURN_S + abs(turn_deg) / 0.5, math.copysign(0.5, turn_deg)),)
    target = replace(base.target, turns=turns if turn_deg else ())
    o, x = base.ownship.state(times), target.state(times)
    outputs = []
    for k, t in enumerate(times):
        tracker.add_odometry(OdometrySample(T0 + t, tuple(o[k]), 0.0))
        for out in tracker.process_bearing(
            BearingInput(T0 + t, "c1", float(bearing_of(x[k] - o[k])))
        ):
            assert isinstance(out, TrackOutput), out
            outputs.append(out)
    return outputs


def test_the_shipped_tracker_follows_a_turn_and_says_when() -> None:
    tracker = Tracker(TrackerConfig())
    outputs = _turning_track(tracker)
    legs = [o.leg for o in outputs]
    assert legs[0] == 0 and legs[-1] >= 1 and legs == sorted(legs)
    first = legs.index(1)
    assert outputs[first].time_s - T0 > TURN_S  # not before the turn
    assert outputs[first].status.startswith("leg change: leg 1 from ")
    start = float(outputs[first].status.split("from ")[1].split(" s")[0])
    assert abs(start - (T0 + TURN_S)) < 300.0
    assert outputs[first + 1].status.startswith("tracking: leg 1 from ")
    assert all(o.status in ("initialised", "tracking") for o in outputs[:first])
    leg, leg_start = tracker.legs_of("c1")
    assert leg == legs[-1] and math.isfinite(leg_start)
    assert tracker.legs_of("unknown") == (0, 0.0) or math.isnan(tracker.legs_of("unknown")[1])


def test_legs_off_keeps_leg_zero() -> None:
    outputs = _turning_track(Tracker(TrackerConfig(leg_threshold=0.0)))
    assert {o.leg for o in outputs} == {0}
    assert {o.status for o in outputs} == {"initialised", "tracking"}


def test_diagnostics_report_each_contacts_leg_and_a_leg_change_once() -> None:
    report = DiagnosticsReport("tracker", DiagnosticLimits())
    stats = FeedStats()
    first = report(stats, {"a": 20}, 0, 1.0, 1.0, legs={"a": (0, 10.0)})["status"][1]
    values = {kv["key"]: kv["value"] for kv in first["values"]}
    assert (values["leg"], values["leg start s"], first["message"]) == ("0", "10", "ok")
    changed = report(stats, {"a": 21}, 0, 2.0, 2.0, legs={"a": (1, 1234.5)})["status"][1]
    assert changed["message"] == "leg change: leg 1 from 1234.5 s"
    assert changed["level"] == bytes([0])  # news, not a fault
    again = report(stats, {"a": 22}, 0, 3.0, 3.0, legs={"a": (1, 1234.5)})["status"][1]
    assert again["message"] == "ok"
    # a withdrawn change (the leg index falls) is news too, once
    back = report(stats, {"a": 23}, 0, 4.0, 4.0, legs={"a": (0, 10.0)})["status"][1]
    assert back["message"] == "leg change withdrawn: back on leg 0 from 10.0 s"
    assert back["level"] == bytes([0])
    later = report(stats, {"a": 24}, 0, 5.0, 5.0, legs={"a": (0, 10.0)})["status"][1]
    assert later["message"] == "ok"


def test_bag_track_rows_carry_the_leg() -> None:
    """The CSV/JSON row of ``bag track`` has the estimate's leg (the tracker's output)."""
    from ppf_tma.bag.offline import Scan
    from ppf_tma.bag.report import CSV_COLUMNS, row

    outputs = _turning_track(Tracker(TrackerConfig()))
    rows = [row(Scan(o, None)) for o in outputs]
    assert "leg" in CSV_COLUMNS and set(rows[0]) == set(CSV_COLUMNS)
    assert [r["leg"] for r in rows] == [o.leg for o in outputs] and rows[-1]["leg"] >= 1

"""Towed arrays in the tracker (no ROS): a conical contact runs two mirror hypotheses, shows
its mirror until an ownship turn resolves it, then drops the loser; its outputs, memory,
markers and the Monte Carlo cells of conical bearings."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from ppf_tma.core.cells import CellSpec
from ppf_tma.core.conical import array_axes, cone_angle, side_of
from ppf_tma.core.crlb import conical_bound, noise_bound
from ppf_tma.core.crlb_manoeuvre import manoeuvre_bound
from ppf_tma.core.filters.mle_solver import WARM_STEP_SIGMAS
from ppf_tma.core.models import CONICAL, TRUE_NORTH, bearing_of
from ppf_tma.core.montecarlo import run_study
from ppf_tma.core.presets import load_presets
from ppf_tma.core.quality import QUALITY_UNOBSERVABLE
from ppf_tma.core.sim_config import SimConfig
from ppf_tma.core.simulation import BearingEvent, OdometryEvent, TruthEvent, sim_events
from ppf_tma.core.tracking import (
    BearingInput,
    OdometrySample,
    Rejection,
    Tracker,
    TrackerConfig,
    TrackOutput,
)
from ppf_tma.core.tracking.ambiguity import AMBIGUOUS_STATUS, MIXED_REFERENCE
from ppf_tma.core.tracking.memory import contact_bytes
from ppf_tma.core.tracking.mounts import SensorMount
from ppf_tma.interface import messages
from ppf_tma.interface.diagnostics import DiagnosticLimits, DiagnosticsReport
from ppf_tma.interface.feed_stats import FeedStats
from ppf_tma.interface.markers import MIRROR_NAMESPACES, TacticalPicture

PAPER_TURN_S = (720.0, 960.0)
"""The paper preset's ownship turn (120 deg to port)."""


Truth = dict[tuple[str, float], np.ndarray]


def track_sim(
    config: TrackerConfig, sim: SimConfig, mounts: dict[str, SensorMount] | None = None
) -> tuple[Tracker, list[TrackOutput], Truth, list[Rejection]]:
    """The tracker over the simulator's events (as bag track runs them, without the feed)."""
    tracker = Tracker(config)
    tracker.mounts = mounts or {}
    outputs: list[TrackOutput] = []
    rejections: list[Rejection] = []
    truth: Truth = {}
    for event in sim_events(sim):
        if isinstance(event, OdometryEvent):
            results = tracker.add_odometry(
                OdometrySample(event.time_s, event.ownship, event.heading_rad)
            )
        elif isinstance(event, TruthEvent):
            truth[(event.contact_id, event.time_s)] = np.array(event.state)
            continue
        else:
            assert isinstance(event, BearingEvent)
            results = tracker.process_bearing(
                BearingInput(
                    event.time_s,
                    event.contact_id,
                    event.bearing_rad,
                    event.sigma_rad,
                    event.reference,
                )
            )
        outputs += [r for r in results if isinstance(r, TrackOutput)]
        rejections += [r for r in results if isinstance(r, Rejection)]
    return tracker, outputs, truth, rejections


def bearing_sd(output: TrackOutput) -> float:
    """The standard deviation of the estimate's bearing from the ownship (radians), from its
    covariance (state order east, east rate, north, north rate)."""
    east, north = (output.state - output.ownship)[[0, 2]]
    r2 = east * east + north * north
    gradient = np.array([north / r2, 0.0, -east / r2, 0.0])  # d atan2(east, north)
    return float(np.sqrt(gradient @ output.covariance @ gradient))


def scenario_time(output: TrackOutput, sim: SimConfig) -> float:
    return output.time_s - sim.stamp_origin_s


def test_a_conical_contact_shows_its_mirror_until_the_turn_resolves_it() -> None:
    config = TrackerConfig()
    sim = SimConfig(bearing_reference="conical")
    tracker, outputs, truth, rejections = track_sim(config, sim)
    assert not rejections and len(outputs) == 49
    before = [o for o in outputs if scenario_time(o, sim) < PAPER_TURN_S[0]]
    assert before and all(not o.ambiguity_resolved for o in before)
    for o in before:
        assert o.mirror_state is not None and o.mirror_covariance is not None
        assert np.isfinite(o.mirror_state).all() and o.mirror_covariance.shape == (4, 4)
        assert o.quality == QUALITY_UNOBSERVABLE and AMBIGUOUS_STATUS in o.status
        # the two hypotheses are mirror images about the array's track (the ownship's leg)
        axis = float(array_axes(o.ownship))
        estimate, mirror = bearing_of(o.state - o.ownship), bearing_of(o.mirror_state - o.ownship)
        # the same cone angle, up to the scan's solve stopping each hypothesis within
        # WARM_STEP_SIGMAS of its minimum along every direction (the bearing's included)
        assert float(cone_angle(mirror, axis)) == pytest.approx(
            float(cone_angle(estimate, axis)), abs=1e-4 + 2.0 * WARM_STEP_SIGMAS * bearing_sd(o)
        )
        assert side_of(mirror, axis) == -side_of(estimate, axis)
        # at equal range, up to the scan's solve stopping each within WARM_STEP_SIGMAS of
        # its minimum along every direction (the range's included)
        assert np.hypot(*(o.mirror_state - o.ownship)[[0, 2]]) == pytest.approx(
            o.range_m, rel=1e-3, abs=2.0 * WARM_STEP_SIGMAS * o.range_sigma_m
        )
    resolved = [o for o in outputs if o.ambiguity_resolved]
    assert resolved, "the paper's 120 deg turn resolves the contact"
    first = resolved[0]
    assert PAPER_TURN_S[0] < scenario_time(first, sim) <= PAPER_TURN_S[1] + 10 * 40.0
    assert "ambiguity resolved" in first.status
    assert all(o.mirror_state is None and o.mirror_covariance is None for o in resolved)
    assert all(AMBIGUOUS_STATUS not in o.status for o in resolved)
    final = outputs[-1]
    error = math.hypot(*(final.state - truth_of(truth, final))[[0, 2]])
    assert error < 1000.0  # the right side, tracked (the paper contact's bound is ~170 m)
    # one filter left: its memory released
    assert tracker.memory_used == contact_bytes(config.filter, config.filter_config())
    # the messages carry the ambiguity
    fields = messages.track_estimate_fields(before[-1], "map")
    assert fields["ambiguity_resolved"] is False
    assert all(math.isfinite(v) for v in fields["mirror_state"])
    fields = messages.track_estimate_fields(final, "map")
    assert fields["ambiguity_resolved"] is True
    assert all(math.isnan(v) for v in fields["mirror_state"])


def test_the_published_side_is_the_true_one_after_resolution() -> None:
    sim = SimConfig(bearing_reference="conical", contacts=("a", "b", "c"), seed=4)
    _, outputs, truth, _ = track_sim(TrackerConfig(), sim)
    for cid in ("a", "b", "c"):
        mine = [o for o in outputs if o.contact_id == cid]
        final = mine[-1]
        assert final.ambiguity_resolved
        error = math.hypot(*(final.state - truth_of(truth, final))[[0, 2]])
        assert error < 1000.0
        # before the turn one of the two was the truth (the other its mirror, kilometres off)
        early = [o for o in mine if scenario_time(o, sim) < PAPER_TURN_S[0]][-1]
        assert early.mirror_state is not None
        near = min(
            math.hypot(*(s - truth_of(truth, early))[[0, 2]])
            for s in (early.state, early.mirror_state)
        )
        assert near < 2000.0


def truth_of(truth: Truth, output: TrackOutput) -> np.ndarray:
    return truth[(output.contact_id, output.time_s)]


def test_a_memory_budget_counts_both_hypotheses_until_one_is_dropped() -> None:
    config = TrackerConfig()
    size = contact_bytes(config.filter, config.filter_config())
    tracker, _, _, _ = track_sim(config, SimConfig(bearing_reference="conical"))
    assert tracker.memory_used == size
    tracker = Tracker(config)
    for event in sim_events(SimConfig(bearing_reference="conical")):
        if isinstance(event, OdometryEvent):
            tracker.add_odometry(OdometrySample(event.time_s, event.ownship, event.heading_rad))
        elif isinstance(event, BearingEvent):
            tracker.process_bearing(
                BearingInput(event.time_s, event.contact_id, event.bearing_rad, 0.0, CONICAL)
            )
            break
    assert tracker.memory_used == 2 * size


def test_a_contact_keeps_the_kind_of_its_first_bearing() -> None:
    tracker = Tracker(TrackerConfig(filter="ekf"))
    tracker.add_odometry(OdometrySample(1000.0, (0.0, 0.0, 0.0, 2.0), 0.0))
    [out] = tracker.process_bearing(BearingInput(1000.0, "a", 1.0, 0.0, CONICAL))
    assert isinstance(out, TrackOutput) and not out.ambiguity_resolved
    tracker.add_odometry(OdometrySample(1010.0, (0.0, 0.0, 20.0, 2.0), 0.0))
    [rejected] = tracker.process_bearing(BearingInput(1010.0, "a", 1.0, 0.0, TRUE_NORTH))
    assert isinstance(rejected, Rejection) and rejected.code == MIXED_REFERENCE
    assert "CONICAL" in rejected.reason and rejected.kind == "invalid"
    [true] = tracker.process_bearing(BearingInput(1010.0, "b", 1.0, 0.0, TRUE_NORTH))
    assert isinstance(true, TrackOutput) and true.ambiguity_resolved and true.mirror_state is None
    tracker.add_odometry(OdometrySample(1020.0, (0.0, 0.0, 40.0, 2.0), 0.0))
    [rejected] = tracker.process_bearing(BearingInput(1020.0, "b", 1.0, 0.0, CONICAL))
    assert isinstance(rejected, Rejection) and rejected.code == MIXED_REFERENCE


def test_initiation_over_several_conical_bearings() -> None:
    sim = SimConfig(bearing_reference="conical")
    _, outputs, _, rejections = track_sim(TrackerConfig(init_scans=4), sim)
    assert not rejections and len(outputs) == 49
    assert [o.scans for o in outputs[:4]] == [1, 2, 3, 4]
    assert all(o.mirror_state is not None for o in outputs[:4])
    assert outputs[-1].ambiguity_resolved


def test_a_mounted_arrays_axis_is_the_mounts_yaw() -> None:
    """Cone angles about an axis turned 30 deg from the bow are tracked with the mount and
    lost without it."""
    sim = SimConfig(bearing_reference="true_north")
    axis = math.radians(30.0)
    mount = SensorMount(axis_rad=axis)
    tracker_with, tracker_without = Tracker(TrackerConfig()), Tracker(TrackerConfig())
    tracker_with.mounts = {"array": mount}
    finals: list[TrackOutput] = []
    truth: dict[float, np.ndarray] = {}
    for tracker in (tracker_with, tracker_without):
        last: TrackOutput | None = None
        heading = 0.0
        for event in sim_events(sim):
            if isinstance(event, OdometryEvent):
                heading = event.heading_rad
                tracker.add_odometry(
                    OdometrySample(event.time_s, event.ownship, event.heading_rad)
                )
            elif isinstance(event, TruthEvent):
                truth[event.time_s] = np.array(event.state)
            elif isinstance(event, BearingEvent):
                cone = float(cone_angle(event.bearing_rad, heading + axis))
                for r in tracker.process_bearing(
                    BearingInput(event.time_s, event.contact_id, cone, 0.0, CONICAL, "array")
                ):
                    if isinstance(r, TrackOutput):
                        last = r
        assert last is not None
        finals.append(last)
    errors = [math.hypot(*(f.state - truth[f.time_s])[[0, 2]]) for f in finals]
    assert errors[0] < 1000.0 and errors[1] > 2.0 * errors[0]


def test_the_markers_draw_the_mirror_dashed_until_resolved() -> None:
    sim = SimConfig(bearing_reference="conical")
    _, outputs, _, _ = track_sim(TrackerConfig(), sim)
    picture = TacticalPicture("map")
    namespaces_seen = []
    for o in outputs:
        picture.record(o)
        markers = picture.markers(o)["markers"]
        namespaces_seen.append({(m["ns"], m["action"]) for m in markers})
        if o.mirror_state is not None:
            [dashed] = [m for m in markers if m["ns"] == "mirror_ellipse"]
            assert dashed["type"] == 5 and len(dashed["points"]) % 2 == 0
            [label] = [m for m in markers if m["ns"] == "label"]
            assert "L/R ambiguous" in label["text"]
    first = next(i for i, o in enumerate(outputs) if o.ambiguity_resolved)
    assert all((ns, 0) in namespaces_seen[0] for ns in MIRROR_NAMESPACES)
    assert all((ns, 2) in namespaces_seen[first] for ns in MIRROR_NAMESPACES)  # DELETE
    assert not any(ns in MIRROR_NAMESPACES for ns, _ in namespaces_seen[first + 1])
    gone = picture.deleted(["target"], outputs[-1].time_s)["markers"]
    assert {m["ns"] for m in gone}.isdisjoint(MIRROR_NAMESPACES)  # none left to delete
    # a true-bearing contact never gets mirror markers
    _, plain, _, _ = track_sim(TrackerConfig(), SimConfig())
    picture = TacticalPicture("map")
    for o in plain[:5]:
        picture.record(o)
        assert all(m["ns"] not in MIRROR_NAMESPACES for m in picture.markers(o)["markers"])


# -- the bound and the Monte Carlo cells -------------------------------------------------------


def test_the_conical_bound_is_the_bound_with_each_scans_information_sin_squared() -> None:
    scenario = load_presets()["paper"]
    noise = scenario.noise()
    conical, plain = conical_bound(scenario, noise), noise_bound(scenario, noise)
    assert np.all(conical >= plain - 1e-9) and conical[-1] > plain[-1]
    # the per-scan information reaches the turning-target bound too, and 1 gives the scalar
    turning = load_presets()["manoeuvre60"]
    own = turning.ownship.state(turning.scan_times)
    prior = np.linalg.inv(np.diag([1e8, 4.0, 1e8, 4.0]))
    args = (turning.target, turning.scan_times, own, prior)
    scalar = manoeuvre_bound(*args, 1.0 / noise.sigma_rad**2)
    per_scan = manoeuvre_bound(*args, np.full(turning.scans, 1.0 / noise.sigma_rad**2))
    assert np.allclose(scalar, per_scan)
    assert conical_bound(turning, noise)[-1] > noise_bound(turning, noise)[-1]
    rel = scenario.target.state(scenario.scan_times) - scenario.ownship.state(scenario.scan_times)
    sides = side_of(bearing_of(rel), array_axes(scenario.ownship.state(scenario.scan_times)))
    assert set(sides.tolist()) <= {-1, 1}


def test_conical_cells_run_beside_true_ones_with_the_conical_bound() -> None:
    scenario = load_presets()["paper"]
    filter_name = TrackerConfig().filter
    specs = [
        CellSpec(filter_name, 0, likelihood="student-t", bearings=kind)
        for kind in ("true", "conical", "conical-known")
    ]
    results = run_study(scenario, specs, 4, 0, workers=1, with_nees=True)
    true, conical, known = results
    assert conical.spec.noise_label == "gaussian conical"
    assert conical.crlb_m is not None and true.crlb_m is not None
    assert conical.crlb_m[-1] > true.crlb_m[-1]
    assert np.array_equal(conical.crlb_m, known.crlb_m)
    for result in results:
        assert np.isfinite(result.errors_m).all() and np.isfinite(result.nees).all()
    # the side known, a run's last estimates are the pair's true hypothesis's ones
    assert np.allclose(conical.errors_m[:, -1], known.errors_m[:, -1], rtol=0.5)
    with pytest.raises(ValueError, match="bearings must be one of"):
        CellSpec("ekf", 0, bearings="towed")
    assert CellSpec("ekf", 0, bearings="conical", ambiguity_threshold=5.0).label == "ekf lr=5"


def test_diagnostics_say_whether_the_ambiguity_is_open() -> None:
    _, outputs, _, _ = track_sim(TrackerConfig(), SimConfig(bearing_reference="conical"))
    first = next(i for i, o in enumerate(outputs) if o.ambiguity_resolved)
    report = DiagnosticsReport("tracker", DiagnosticLimits())
    for upto, state in ((first - 1, "open"), (len(outputs) - 1, "resolved")):
        stats = FeedStats()
        for out in outputs[: upto + 1]:
            stats.processed("target", 0.001, 10.0, out.covariance, out.valid, out)
        stats.last_odometry_s = 10.0
        _, contact = report(stats, {"target": upto + 1}, 0, 10.5, 1.0)["status"]
        values = {kv["key"]: kv["value"] for kv in contact["values"]}
        assert values["left/right ambiguity"] == state
        assert ("left/right ambiguous" in contact["message"]) == (state == "open")
    stats = FeedStats()
    _, plain, _, _ = track_sim(TrackerConfig(), SimConfig())
    stats.processed("target", 0.001, 10.0, plain[-1].covariance, True, plain[-1])
    _, contact = report(stats, {"target": 49}, 0, 10.5, 1.0)["status"]
    assert "left/right ambiguity" not in {kv["key"] for kv in contact["values"]}


def test_a_reconfigured_tracker_releases_what_the_pair_counted() -> None:
    """The loser's bytes released at the resolution are those counted when the pair was
    made, whatever the configuration became since."""
    config = TrackerConfig()
    tracker = Tracker(config)
    size = contact_bytes(config.filter, config.filter_config())
    first = True
    for event in sim_events(SimConfig(bearing_reference="conical")):
        if isinstance(event, OdometryEvent):
            tracker.add_odometry(OdometrySample(event.time_s, event.ownship, event.heading_rad))
        elif isinstance(event, BearingEvent):
            tracker.process_bearing(
                BearingInput(event.time_s, event.contact_id, event.bearing_rad, 0.0, CONICAL)
            )
            if first:
                assert tracker.memory_used == 2 * size
                tracker.reconfigure(replace(config, mle_window_scans=20))
                first = False
    assert tracker.latest_outputs()["target"].ambiguity_resolved
    assert tracker.memory_used == size

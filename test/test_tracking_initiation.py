"""Track initiation in the tracker core and ``bag track``: tentative contacts, one estimate per
bearing, and the same numbers as the Monte Carlo runner's initiation (no ROS)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from ppf_tma.bag.offline import run_tracker
from ppf_tma.bag.simbag import record_sim
from ppf_tma.core.cells import CellSpec
from ppf_tma.core.montecarlo import run_chunk
from ppf_tma.core.presets import load_scenario
from ppf_tma.core.runs import run_seed
from ppf_tma.core.sim_config import SimConfig
from ppf_tma.core.simulation import BearingEvent, OdometryEvent, TruthEvent, sim_events
from ppf_tma.core.tracking import (
    BearingInput,
    OdometrySample,
    Tracker,
    TrackerConfig,
    TrackOutput,
)

SCENARIO = load_scenario("paper")
OUTLIERS = 0.02


def _only_first_spurious_seed() -> int:
    """The first seed whose run 0 has a spurious first bearing and no other (the draw of
    :meth:`BearingNoise.outliers`)."""
    for seed in range(10_000):
        spurious = np.random.default_rng(run_seed(seed, 0).outliers).random(49) < OUTLIERS
        if spurious[0] and spurious.sum() == 1:
            return seed
    raise AssertionError("no seed found")


SEED = _only_first_spurious_seed()
SIM = SimConfig(contacts=("target",), noise="contaminated", outlier_fraction=OUTLIERS, seed=SEED)


def _feed(tracker: Tracker, config: SimConfig = SIM) -> tuple[list[list[TrackOutput]], dict]:
    """The tracker's answer to each bearing, and the truth by stamp."""
    answers: list[list[TrackOutput]] = []
    truth: dict[float, tuple[float, ...]] = {}
    for ev in sim_events(config):
        if isinstance(ev, OdometryEvent):
            tracker.add_odometry(OdometrySample(ev.time_s, ev.ownship, ev.heading_rad))
        elif isinstance(ev, TruthEvent):
            truth[ev.time_s] = ev.state
        elif isinstance(ev, BearingEvent):
            b = BearingInput(ev.time_s, ev.contact_id, ev.bearing_rad, ev.sigma_rad, ev.reference)
            out = tracker.process_bearing(b)
            assert all(isinstance(o, TrackOutput) for o in out), out
            answers.append(out)  # type: ignore[arg-type]
    return answers, truth


def _errors(outputs: list[TrackOutput], truth: dict) -> np.ndarray:
    return np.array(
        [
            math.hypot(o.state[0] - truth[o.time_s][0], o.state[2] - truth[o.time_s][2])
            for o in outputs
        ]
    )


def test_a_tentative_contact_answers_its_third_bearing_with_three_estimates() -> None:
    answers, _ = _feed(Tracker(TrackerConfig(filter="ekf", init_scans=3)))
    assert [len(a) for a in answers[:4]] == [0, 0, 3, 1]
    outputs = [o for a in answers for o in a]
    assert len(outputs) == 49 == len(answers)  # one estimate per bearing
    assert [o.scans for o in outputs] == list(range(1, 50))
    stamps = [o.time_s for o in outputs]
    assert stamps == sorted(stamps) and len(set(stamps)) == 49
    first = answers[2]
    # The spurious first bearing is rejected: its estimate is the prior, predicted across.
    assert first[0].status == "rejected at initiation"
    assert [o.status for o in first[1:]] == ["tracking", "tracking"]


def test_initiation_holds_the_track_the_first_bearing_loses_and_equals_the_monte_carlo() -> None:
    errors = {}
    for m in (1, 3):
        plain = {"likelihood": "gaussian", "gate_sigma": 0.0}  # the cell's textbook EKF
        tracker = Tracker(TrackerConfig(filter="ekf", init_scans=m, **plain))
        answers, truth = _feed(tracker)
        errors[m] = _errors([o for a in answers for o in a], truth)
        spec = CellSpec("ekf", 0, outlier_fraction=OUTLIERS, init_scans=m)
        monte_carlo = run_chunk(SCENARIO, spec, SEED, [0]).errors_m[0]
        np.testing.assert_allclose(errors[m], monte_carlo, rtol=1e-9, atol=1e-6)
    threshold = SCENARIO.divergence_threshold_m
    assert errors[1][-1] > threshold > errors[3][-1]


def test_a_tentative_contact_expires_unpublished_and_is_evictable() -> None:
    tracker = Tracker(
        TrackerConfig(filter="ekf", init_scans=3, contact_timeout=30.0, odom_buffer_s=1000.0)
    )
    t0 = 1000.0
    for k in range(200):
        tracker.add_odometry(OdometrySample(t0 + k, (0.0, 1.0, 0.0, 0.0), 0.0))
    assert tracker.process_bearing(BearingInput(t0 + 1, "a", 1.0)) == []
    assert tracker.process_bearing(BearingInput(t0 + 2, "a", 1.01)) == []
    assert tracker.tentative_bearings == 2 and tracker.scans_of("a") == 2
    assert tracker.filter_of("a") is None and tracker.contacts == ("a",)
    [stale] = tracker.process_bearing(BearingInput(t0 + 2, "a", 1.0))
    assert stale.kind == "stale"  # type: ignore[union-attr]
    assert tracker.expire(t0 + 100.0) == ["a"]
    assert tracker.tentative_bearings == 0 and tracker.dropped == [("a", "expired")]
    small = Tracker(TrackerConfig(filter="ekf", init_scans=3, max_contacts=1, confirm_scans=2))
    small.add_odometry(OdometrySample(t0, (0.0, 1.0, 0.0, 0.0), 0.0))
    small.add_odometry(OdometrySample(t0 + 10, (10.0, 1.0, 0.0, 0.0), 0.0))
    small.process_bearing(BearingInput(t0 + 1, "junk", 1.0))
    assert small.process_bearing(BearingInput(t0 + 2, "real", 1.0)) == []
    assert small.contacts == ("real",) and small.dropped == [("junk", "evicted")]


def test_reconfigured_init_scans_applies_to_new_contacts() -> None:
    tracker = Tracker(TrackerConfig(filter="ekf", init_scans=2))
    t0 = 1000.0
    for k in range(10):
        tracker.add_odometry(OdometrySample(t0 + k, (0.0, 1.0, 0.0, 0.0), 0.0))
    assert tracker.process_bearing(BearingInput(t0 + 1, "a", 1.0)) == []
    tracker.reconfigure(TrackerConfig(filter="ekf", init_scans=1))
    assert len(tracker.process_bearing(BearingInput(t0 + 2, "b", 1.0))) == 1
    assert len(tracker.process_bearing(BearingInput(t0 + 3, "a", 1.0))) == 2


@pytest.mark.parametrize("filter_name", ["ekf", "ppf"])
def test_bag_track_gives_the_tracker_cores_estimates(tmp_path: Path, filter_name: str) -> None:
    config = TrackerConfig(filter=filter_name, particles=300, init_scans=3)
    answers, _ = _feed(Tracker(config))
    want = [o for a in answers for o in a]
    bag = tmp_path / "sim"
    record_sim(SIM, bag)
    result = run_tracker(bag, config, log=lambda _: None)
    got = [s.output for s in result.scans]
    assert len(got) == len(want) == 49 and result.tentative_bearings == 0
    for g, w in zip(got, want, strict=True):
        assert g.time_s == w.time_s and g.status == w.status and g.scans == w.scans
        # The bag's odometry went through its messages: the same numbers to rounding.
        np.testing.assert_allclose(g.state, w.state, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(g.covariance, w.covariance, rtol=1e-9, atol=1e-9)

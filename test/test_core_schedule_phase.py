"""A filter's schedule phase (:attr:`~ppf_tma.core.filters.base.BearingFilter.schedule_phase`):
the contacts a tracker initiates in the same second run their leg tests and ``mle``'s
restarts spread over the period, and a phase of 0 keeps every schedule as it was (from the
first scan)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers.mle_encounter import SIGMA, TURN_S, encounter

from ppf_tma.core.filters import MaximumLikelihoodFilter, make_filter
from ppf_tma.core.models import bearing_of
from ppf_tma.core.tracking import (
    BearingInput,
    OdometrySample,
    Tracker,
    TrackerConfig,
    contact_phase,
)

SHIPPED = TrackerConfig().filter_config()
PERIOD_S = SHIPPED.legs.test_s


def _shipped_mle(phase: float | None = None) -> MaximumLikelihoodFilter:
    flt = make_filter("mle", SHIPPED, np.random.default_rng(0))
    assert isinstance(flt, MaximumLikelihoodFilter)
    if phase is not None:
        flt.schedule_phase = phase
    return flt


def _schedule(
    flt: MaximumLikelihoodFilter, times: np.ndarray, own: np.ndarray, z: np.ndarray
) -> tuple[list[float], list[float], list[np.ndarray]]:
    """Run *flt* at 1 Hz; the scan times of its leg tests and restarts, and its states."""
    tests: list[float] = []
    restarts: list[float] = []
    states = [flt.initialise(z[0], own[0], float(times[0])).state.copy()]
    for k in range(1, times.size):
        t = float(times[k])
        states.append(flt.step(z[k], own[k], t, sigma_rad=SIGMA).state.copy())
        if flt.leg_record.last_test_s == t:
            tests.append(t - float(times[0]))
        if flt._last_restart_s[0] == t:
            restarts.append(t - float(times[0]))
    return tests, restarts, states


def _track(duration_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    times, own, target = encounter(0.0, interval_s=1.0, duration_s=duration_s)
    noise = SIGMA * np.random.default_rng(3).standard_normal(times.size)
    return times, own, bearing_of(target - own) + noise


def test_phase_zero_runs_every_schedule_from_the_first_scan() -> None:
    """Unset or 0: the first test and the first restarts ``test_s`` and ``restart_s`` after
    the first scan, then every period; the numbers the same bit for bit either way."""
    times, own, z = _track(100.0)
    unset = _schedule(_shipped_mle(), times, own, z)
    zero = _schedule(_shipped_mle(0.0), times, own, z)
    assert unset[0] == zero[0] == [30.0, 60.0, 90.0]
    assert unset[1] == zero[1] == [30.0, 60.0, 90.0]
    for a, b in zip(unset[2], zero[2], strict=True):
        assert np.array_equal(a, b)


def test_contacts_started_together_spread_their_tests_over_the_period() -> None:
    """Forty contacts' phases from their ids (the tracker's): each contact's first test and
    restarts come ``phase * period`` sooner, then every period; over the 30 s they fall in
    at least 15 different seconds, at most 5 in one (all 40 in one second without; the ids'
    hashes are uniform, not evenly spaced: these 40 fall in 19 seconds, at most 4 in one)."""
    times, own, z = _track(70.0)
    ids = [f"c{i}" for i in range(40)]
    seconds = []
    for cid in ids:
        phase = contact_phase(cid)
        tests, restarts, _ = _schedule(_shipped_mle(phase), times, own, z)
        first = math.ceil(PERIOD_S * (1.0 - phase))
        assert tests[:2] == [first, first + PERIOD_S], cid
        assert restarts[:2] == tests[:2], cid
        seconds.append(first % int(PERIOD_S))
    counts = np.bincount(seconds, minlength=int(PERIOD_S))
    assert np.count_nonzero(counts) >= 15
    assert counts.max() <= 5


def test_a_phase_moves_only_the_schedule_on_a_turning_contact() -> None:
    """A +60 degree turn at 1 Hz (from 2400 s to 2520 s): the contacts with phases 0 and 0.5
    both find the leg change, accept it within a test period of each other, and put its
    start within a test period of the turn.  (Their final positions differ by more than
    that: the change time each test finds moves the second leg's fit; 216 and 2107 m off at
    480 s after the turn, 51 and 75 m at 1680 s, measured: the schedule's effect on the
    statistics is the studies', not a unit test's.)"""
    times, own, target = encounter(60.0, interval_s=1.0, duration_s=3000.0)
    keep = times >= 1800.0
    times, own, target = times[keep], own[keep], target[keep]
    z = bearing_of(target - own) + SIGMA * np.random.default_rng(5).standard_normal(times.size)
    accepted = []
    for phase in (0.0, 0.5):
        flt = _shipped_mle(phase)
        _schedule(flt, times, own, z)
        assert int(flt.legs[0]) == 1, phase
        accepted.append(float(flt.leg_record.accepted_s[0]))
        start = float(flt.leg_record.leg_start_s[0])
        assert TURN_S - PERIOD_S <= start <= TURN_S + 120.0 + PERIOD_S, (phase, start)
    assert abs(accepted[0] - accepted[1]) <= PERIOD_S


@pytest.mark.parametrize("value", [-0.1, 1.0, math.nan])
def test_a_phase_outside_the_period_is_refused(value: float) -> None:
    with pytest.raises(ValueError, match=r"schedule_phase must be in \[0, 1\)"):
        _shipped_mle(value)


def test_the_phase_is_set_before_the_first_scan() -> None:
    flt = _shipped_mle()
    flt.initialise(0.0, np.zeros(4), 0.0)
    with pytest.raises(ValueError, match="schedule_phase must be set before initialise"):
        flt.schedule_phase = 0.5


def test_the_tracker_gives_each_contact_the_phase_of_its_id() -> None:
    """The phase is the id's alone: the same in two trackers, whatever else they track."""
    phases = {}
    for ids in (["a", "b"], ["b"]):
        tracker = Tracker(TrackerConfig())
        for k in range(3):
            tracker.add_odometry(OdometrySample(float(k), (0.0, 0.0, 0.0, 0.0), 0.0))
            for cid in ids:
                tracker.process_bearing(BearingInput(float(k), cid, 0.1 * k + len(cid)))
        for cid in ids:
            flt = tracker.filter_of(cid)
            assert flt is not None
            phases.setdefault(cid, set()).add(flt.schedule_phase)
    assert phases == {"a": {contact_phase("a")}, "b": {contact_phase("b")}}
    assert 0.0 <= contact_phase("a") < 1.0 and contact_phase("a") != contact_phase("b")

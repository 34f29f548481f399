"""A refit puts the leg change at its posterior mean change time, between scans
(``best_two_leg``'s ``mean_change``, :func:`~ppf_tma.core.filters.mle_leg_search._at_mean_change`):
the change of a noise-free turn at the turn's middle, the new leg's bearings those from the
scan after it, and the fits' weights."""

from __future__ import annotations

import numpy as np
from helpers.mle_encounter import SIGMA, TURN_S, bearings, encounter, mle, run

from ppf_tma.core.filters.mle_leg_search import MEAN_CHANGE_EDGE
from ppf_tma.core.models import BearingNoise


def test_a_noise_free_turns_change_is_put_at_its_middle_between_scans() -> None:
    """Issue 19's encounter, a 90-degree turn at 0.5 deg/s from 2400 s (its middle 2490 s,
    between the scans at 2480 and 2520 s), noise-free bearings, the shipped loss: the refits
    put the change within 5 s of the middle and the final position within 10 m (on the scan
    grid the change was at 2480 s and the final position 25 m off)."""
    times, own, target = encounter(90.0)
    z = np.arctan2(target[:, 0] - own[:, 0], target[:, 2] - own[:, 2])[None]
    flt = mle(1)
    run(flt, z, times, own)
    assert flt.legs[0] == 1
    assert abs(flt.leg_start_s[0] - (TURN_S + 90.0)) < 5.0
    assert not np.isin(flt.leg_start_s, times).any()
    assert np.hypot(*(flt.target_state[0, [0, 2]] - target[-1, [0, 2]])) < 10.0


def test_a_change_between_scans_partitions_the_bearings_as_its_fit() -> None:
    """20 runs of the +90 degree turn, Gaussian bearings: every run's leg starts strictly
    between two scans, at least ``MEAN_CHANGE_EDGE`` of the interval after the earlier, and
    the current leg holds exactly the bearings from the later one on (the window's bearings
    before the start are masked out of the new leg)."""
    times, own, target = encounter(90.0)
    z = bearings(target - own, 20, 11, BearingNoise(SIGMA))
    flt = mle(20)
    run(flt, z, times, own)
    assert (flt.legs == 1).all()
    start = flt.leg_start_s
    later = np.searchsorted(times, start)
    interval = times[later] - times[later - 1]
    assert (start > times[later - 1] + 0.5 * MEAN_CHANGE_EDGE * interval).all()
    assert (start <= times[later]).all()
    history = flt._history
    assert history is not None
    held = flt._legs.current_bearings(history.present, history.times_s)
    assert np.array_equal(held, np.count_nonzero(history.times_s[None, :] >= start[:, None], 1))

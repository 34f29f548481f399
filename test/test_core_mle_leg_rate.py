"""The leg test at a fast bearing rate: the score statistic keeps its digits on a short new leg
beside a long folded window (checked against an orthogonal-triangular computation of the same
statistic), its false-alarm rate per hour of a constant-velocity track does not grow from 40-s
to 1-Hz bearings, and the shipped default still detects a 60 degree turn at 1 Hz."""

from __future__ import annotations

import numpy as np
from helpers.mle_encounter import SIGMA, TURN_S, bearings, encounter, mle, run

from ppf_tma.core.filters import MaximumLikelihoodFilter
from ppf_tma.core.filters.mle_cost import Window, relative_positions
from ppf_tma.core.filters.mle_leg_steps import folded_prior_weight
from ppf_tma.core.filters.mle_legs import FOLDED_PRIOR_TEST_WEIGHT, leg_candidates, leg_scores
from ppf_tma.core.manoeuvre import LEG_MIN_SCANS, LEG_SEARCH_S, LEG_TEST_S
from ppf_tma.core.models import BearingNoise
from ppf_tma.core.noise import LikelihoodModel


def _window(flt: MaximumLikelihoodFilter) -> Window:
    assert flt._history is not None
    return flt._window(flt._history, flt.time_s, flt._prior, None)


def _candidates(flt: MaximumLikelihoodFilter) -> tuple[np.ndarray, np.ndarray]:
    history = flt._history
    assert history is not None
    return leg_candidates(
        history.present,
        history.times_s,
        flt._legs.start_s,
        np.ones(flt.runs, bool),
        LEG_MIN_SCANS,
        flt.time_s - LEG_SEARCH_S,
    )


def _qr_statistic(
    window: Window, loss: LikelihoodModel, state: np.ndarray, row: int, candidate: int
) -> float:
    """The score statistic of a velocity change at ``candidate`` (leg_scores' definition), from
    the QR factors of the whitened Jacobian of the bearings and the folded prior in ``[s, d]``:
    the squared norm of the residual's components along ``d``'s columns orthogonalised against
    ``s``'s (no normal equations, so no difference of the window's large sums)."""
    x, y = relative_positions(window.take(np.array([row])), state[None])
    x, y = x[0], y[0]
    sin_z, cos_z = window.sin_z[row], window.cos_z[row]
    u = np.arctan2(y * sin_z - x * cos_z, x * sin_z + y * cos_z) * window.inv_sigma
    _, w = loss.rho_and_weight(u[None])
    info = loss.information() * window.present_information[row]
    psi = window.present[row] * w[0] * u * window.inv_sigma
    r2 = x * x + y * y
    tau = window.tau_s
    h = np.stack([y / r2, y / r2 * tau, -x / r2, -x / r2 * tau], axis=1) * np.sqrt(info)[:, None]
    residual = np.where(info > 0.0, psi / np.sqrt(np.where(info > 0.0, info, 1.0)), 0.0)
    assert window.prior is not None and window.range_prior is None
    upper = np.linalg.cholesky(window.prior.information[row]).T
    prior_residual = -upper @ (state - window.prior.mean[row])
    t_c = tau[candidate]
    b = np.array([[-t_c, 0.0], [1.0, 0.0], [0.0, -t_c], [0.0, 1.0]])
    old = (np.arange(tau.size) < candidate)[:, None]
    jacobian = np.vstack(
        [np.hstack([h, np.where(old, h @ b, 0.0)]), np.hstack([upper, upper @ b])]
    )
    q, _ = np.linalg.qr(jacobian / np.linalg.norm(jacobian, axis=0))
    z = q.T @ np.concatenate([residual, prior_residual])
    return float(z[4] ** 2 + z[5] ** 2)


def test_the_score_statistic_keeps_its_digits_on_a_short_new_leg() -> None:
    """1 Hz bearings, 900 s of a constant-velocity track, the window capped at 600 scans (the
    older ones folded into its prior): the statistic at every candidate, from 3 s to 590 s
    before the newest bearing, equals the QR computation of it.  The old leg's form of the
    efficient information, ``B^T (N_old - N_old N^-1 N_old) B``, lost every digit for a change
    a few seconds old (``N_old`` nearly ``N``, the folded prior's hours in it): 124.9 where the
    statistic was 0.42, the cause of 1 Hz false leg changes (docs/filters.md)."""
    runs = 3
    times, own, target = encounter(0.0, interval_s=1.0, duration_s=900.0)
    z = bearings(target - own, runs, 11, BearingNoise(SIGMA))
    flt = mle(runs, threshold=0.0, window_scans=600)
    run(flt, z, times, own)
    window = _window(flt)
    candidates, valid = _candidates(flt)
    assert candidates.size > 500 and valid.all()
    statistic = leg_scores(window, flt.loss, flt._state, candidates, valid).statistic
    ages = -window.tau_s[candidates]
    picks = np.flatnonzero(np.isin(np.round(ages), [3, 4, 5, 8, 12, 20, 40, 100, 300, 590]))
    for row in range(runs):
        exact = [
            _qr_statistic(window, flt.loss, flt._state[row], row, candidates[j]) for j in picks
        ]
        np.testing.assert_allclose(statistic[row, picks], exact, rtol=1e-6, atol=1e-6)


def _exceedances_per_hour(interval_s: float, runs: int, threshold: float) -> float:
    """Tests a one-leg ``mle+student-t`` (no detection) on a constant-velocity track under
    Student-t nu = 3 bearings every ``leg_test_s`` (every scan at 40 s), 2400 s, as the filter
    does (the folded prior weighed by :func:`folded_prior_weight`): the number of tests whose
    largest statistic over the change time exceeds ``threshold``, per hour of track and run,
    from the first test after the first 600 s (the 1 Hz window full)."""
    times, own, target = encounter(0.0, interval_s=interval_s, duration_s=2400.0)
    z = bearings(target - own, runs, 5, BearingNoise(SIGMA, nu=3.0))
    flt = mle(runs, threshold=0.0, window_scans=600)
    flt.initialise(z[:, 0], own[0], float(times[0]))
    count, last = 0, -np.inf
    for k in range(1, times.size):
        flt.step(z[:, k], own[k], float(times[k]))
        if times[k] < 600.0 or times[k] - last < LEG_TEST_S:
            continue
        last = times[k]
        candidates, valid = _candidates(flt)
        assert flt._history is not None
        weight = folded_prior_weight(flt._legs.start_s, flt._history.times_s)
        scores = leg_scores(_window(flt), flt.loss, flt._state, candidates, valid, weight)
        count += int(np.sum(scores.best()[0] > threshold))
    return count / (runs * (times[-1] - 600.0) / 3600.0)


def test_the_leg_tests_false_alarm_rate_does_not_grow_with_the_bearing_rate() -> None:
    """Constant velocity, Student-t nu = 3 bearings: tests whose statistic exceeds 12 (below
    the tracker's 16, so that they are counted) per hour of track at 1 Hz no more than at 40 s
    and 2 an hour (a Poisson tolerance: 4 counts in the 1 Hz runs' 2 hours).  Measured: 40 s
    1.84 an hour (30 run-hours), 1 Hz 0.50; before the stable form of the statistic
    (:func:`test_the_score_statistic_keeps_its_digits_on_a_short_new_leg`) 1 Hz 5.0 (and 6-7 %
    of its tests above 16 against 40-s bearings' 0.2 %)."""
    slow = _exceedances_per_hour(40.0, 60, 12.0)
    fast = _exceedances_per_hour(1.0, 4, 12.0)
    assert fast <= slow + 2.0, (fast, slow)


def test_the_default_detects_a_60_degree_turn_at_1_hz() -> None:
    """The shipped threshold and test spacing at 1 Hz, Gaussian bearings, 4 runs of the +60
    degree turn (2400-2520 s): every run changes leg within 300 s of the turn's start (at 40 s
    the median is 12 scans, 480 s) and none before it."""
    runs = 4
    times, own, target = encounter(60.0, interval_s=1.0, duration_s=2900.0)
    z = bearings(target - own, runs, 7, BearingNoise(SIGMA))
    flt = mle(runs, window_scans=600)
    legs = np.stack([leg for _, leg in run(flt, z, times, own)])
    before = times < TURN_S
    assert not legs[before].any()
    first = times[np.argmax(legs > 0, axis=0)]
    assert (legs[-1] > 0).all() and (first - TURN_S <= 300.0).all(), first - TURN_S


def test_the_folded_prior_is_weighed_down_only_where_the_legs_own_bearings_were_folded() -> None:
    """The window starts at 100 s: a leg from 0 s (leg 0 after a fold) gets
    :data:`FOLDED_PRIOR_TEST_WEIGHT`, a leg from 100 s or later (its start in the window, the
    prior the previous legs' fold) 1; no fold anywhere: None (every 40-s track shorter than
    the window, bit for bit as before)."""
    times = np.arange(100.0, 200.0)
    weight = folded_prior_weight(np.array([0.0, 99.5, 100.0, 150.0]), times)
    assert weight is not None
    np.testing.assert_array_equal(weight, [FOLDED_PRIOR_TEST_WEIGHT] * 2 + [1.0, 1.0])
    assert folded_prior_weight(np.array([100.0, 120.0]), times) is None

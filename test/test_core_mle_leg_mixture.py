"""The young leg's covariance as the posterior mixture over its change time
(:mod:`~ppf_tma.core.filters.mle_leg_mixture`): consistent over a young leg after a turn whose
change time the bearings do not tell, the estimates unchanged, the spread the weighted
spread of its fits, and a warm fit one evaluation of the window (the cost, counted)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers.mle_encounter import SIGMA, bearings, encounter, mle, run
from scipy import stats

from ppf_tma.core.filters import mle_leg_mixture, mle_leg_steps
from ppf_tma.core.geometries import draw_geometries
from ppf_tma.core.models import BearingNoise
from ppf_tma.core.statistics import nees


def test_the_covariance_over_a_young_leg_after_a_turn_is_consistent() -> None:
    """Issue 19's study, geometry-5 (the target turns -85 deg from 2124 s, scan 53; the
    ownship turns at 2550-2750 s), Gaussian bearings, 200 runs: every run has changed leg by
    scan 95 and its change is still refitted; the mean NEES over the runs, averaged over scans
    104-110 (the young leg, 26-33 scans after the ownship's turn began), is inside the 99.9 %
    interval of the mean of 200 chi-square 4 draws (an average over scans is no wider).  With
    the covariance conditioned on the fitted change time (the mixture off) it was 4.93, above
    the interval's 4.69; with it 4.50 (per scan 5.28 -> 4.85 at scan 104, 7.07 -> 5.57 at
    scan 92: earlier in the leg the mixture over three change scans narrows the excess but
    does not remove it; fitted at every scan to convergence 4.54, 4.83, 5.88)."""
    runs = 200
    scenario = draw_geometries(12, None)[4]
    assert scenario.name == "geometry-5" and scenario.target_motion == "turn"
    times = scenario.scan_times
    own = scenario.ownship.state(times)
    rel = scenario.target.state(times) - own
    z = bearings(rel, runs, 12, BearingNoise(SIGMA))
    out = run(mle(runs), z, times, own)
    assert (out[95][1] >= 1).all()
    value = np.mean(
        [nees(out[k][0].state, out[k][0].covariance, rel[k]).mean() for k in range(104, 111)]
    )
    low, high = stats.chi2.ppf([0.0005, 0.9995], 4 * runs) / runs
    assert low < value < high


def _without_mixture(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(
        mle_leg_steps.LegSteps, "mixture_covariance", lambda self, history, fit, t, cov: cov
    )


def test_the_mixture_widens_the_covariance_and_keeps_the_estimates(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """+60 degrees (``manoeuvre60``), 10 runs, Gaussian bearings: at every scan the
    covariance with the mixture is no smaller than without it (Loewner order), larger in
    some run after the change, the estimates bit for bit the same."""
    times, own, target = encounter(60.0)
    z = bearings(target - own, 10, 12, BearingNoise(SIGMA, math.inf))
    mixed = run(mle(10), z, times, own)
    assert (mixed[-1][1] >= 1).all()
    _without_mixture(monkeypatch)
    conditioned = run(mle(10), z, times, own)
    widened = False
    for (a, _), (b, _) in zip(mixed, conditioned, strict=True):
        np.testing.assert_array_equal(a.state, b.state)
        gap = np.linalg.eigvalsh(a.covariance - b.covariance)
        assert (gap > -1e-6 * np.abs(b.covariance).max()).all()
        widened |= bool((gap.max(axis=1) > 0.0).any())
    assert widened


def test_the_spread_is_the_weighted_spread_of_the_fits() -> None:
    """Two rows of three fits with known costs: the spread is ``sum_k w_k (x_k - x_bar)
    (x_k - x_bar)^T`` with ``w_k`` proportional to ``exp(-C_k)``; a fit without a finite
    cost weighs nothing, and a row without any has no spread."""
    rng = np.random.default_rng(3)
    states = rng.normal(size=(2, 3, 4)) * 100.0
    cost = np.array([[1.0, 2.0, 0.5], [np.inf, np.inf, np.inf]])
    spread = mle_leg_mixture.weighted_spread(cost, states)
    w = np.exp(-(cost[0] - cost[0].min()))
    w /= w.sum()
    mean = w @ states[0]
    expected = sum(w[k] * np.outer(states[0, k] - mean, states[0, k] - mean) for k in range(3))
    np.testing.assert_allclose(spread[0], expected, rtol=1e-12)
    np.testing.assert_array_equal(spread[1], np.zeros((4, 4)))
    states[1, 1] = np.nan  # a fit that failed
    cost[1] = [0.0, np.inf, 1.0]
    assert np.isfinite(mle_leg_mixture.weighted_spread(cost, states)).all()


def _counted(monkeypatch: pytest.MonkeyPatch) -> dict[str, int]:
    """Count the mixture's fits and its evaluations of the window."""
    counts = {"stepped": 0, "solved": 0, "evaluations": 0, "calls": 0}
    evaluate, solve = mle_leg_mixture.two_leg_evaluate, mle_leg_mixture.levenberg_marquardt
    spread = mle_leg_steps.mixture_spread

    def counted_evaluate(window, loss, states):  # type: ignore[no-untyped-def]
        counts["stepped"] += states.shape[0]
        counts["evaluations"] += states.shape[0]
        return evaluate(window, loss, states)

    def counted_solve(window, loss, starts, iterations, **options):  # type: ignore[no-untyped-def]
        fit = solve(window, loss, starts, iterations, **{**options, "objective": evaluate})
        counts["solved"] += starts.shape[0]
        counts["evaluations"] += starts.shape[0] + int(fit.row_iterations.sum())
        return fit

    def counted_spread(*args):  # type: ignore[no-untyped-def]
        counts["calls"] += 1
        return spread(*args)

    monkeypatch.setattr(mle_leg_mixture, "two_leg_evaluate", counted_evaluate)
    monkeypatch.setattr(mle_leg_mixture, "levenberg_marquardt", counted_solve)
    monkeypatch.setattr(mle_leg_steps, "mixture_spread", counted_spread)
    return counts


def test_a_warm_fit_is_one_evaluation_of_the_window(monkeypatch: pytest.MonkeyPatch) -> None:
    """The mixture's fits, counted rather than timed, refreshed at every scan
    (:data:`~ppf_tma.core.filters.mle_leg_mixture.MIXTURE_REFRESH_S` 0): +60 degrees, 10
    runs, Gaussian bearings; at least 90 % of its fits over the young legs are warm (the last
    scan's fit at the same change time: one Gauss-Newton step, one evaluation of the window;
    a new leg's fits, those the refit moved and a step too long run Levenberg-Marquardt), and
    the mixture evaluates the window at most 1.5 times a fit on average."""
    monkeypatch.setattr(mle_leg_mixture, "MIXTURE_REFRESH_S", 0.0)
    counts = _counted(monkeypatch)
    times, own, target = encounter(60.0)
    z = bearings(target - own, 10, 12, BearingNoise(SIGMA, math.inf))
    assert (run(mle(10), z, times, own)[-1][1] >= 1).all()
    stepped, solved = counts["stepped"], counts["solved"]
    assert stepped > 10 * 20 * 2  # ten runs' young legs, some of their three fits usable
    assert solved <= 0.1 * (stepped + solved)
    assert counts["evaluations"] <= 1.5 * stepped


def test_the_spread_is_refreshed_once_a_period(monkeypatch: pytest.MonkeyPatch) -> None:
    """The shipped refresh, counted: +60 degrees, 10 runs, Gaussian bearings; the mixture
    fits at no more scans than one per :data:`MIXTURE_REFRESH_S` of the track plus one per
    run's leg change (a new model has no spread kept), at most a third as many as a refresh
    at every scan (the cost is the calls', numpy's overhead on a few rows: measured 12 and
    53), and evaluates the window at most half as often (845 and 1830)."""
    times, own, target = encounter(60.0)
    z = bearings(target - own, 10, 12, BearingNoise(SIGMA, math.inf))
    every = _counted(monkeypatch)
    monkeypatch.setattr(mle_leg_mixture, "MIXTURE_REFRESH_S", 0.0)
    run(mle(10), z, times, own)
    monkeypatch.undo()
    counts = _counted(monkeypatch)
    out = run(mle(10), z, times, own)
    changes = int(out[-1][1].sum())
    periods = math.ceil((times[-1] - times[0]) / mle_leg_mixture.MIXTURE_REFRESH_S) + 1
    assert 0 < counts["calls"] <= periods + changes < every["calls"]
    assert counts["calls"] <= every["calls"] / 3
    assert 0 < counts["evaluations"] <= every["evaluations"] / 2


def test_a_kept_spread_moves_with_its_fits() -> None:
    """Between refreshes a run keeps its spread moved with its fits' states: ``F S F^T``
    (eq. 3) is the spread of the fits moved by their velocities (up to rounding); a spread of
    another model (the previous leg's start), from an earlier period or never made is not
    kept."""
    rng = np.random.default_rng(5)
    runs, m = 3, mle_leg_mixture.MIXTURE_OFFSETS_S.size
    cost = rng.uniform(0.0, 3.0, size=(runs, m))
    states = rng.normal(size=(runs, m, 4)) * np.array([500.0, 2.0, 500.0, 2.0])
    period = mle_leg_mixture.MIXTURE_REFRESH_S
    t0, dt = 10.0 * period, 0.75 * period
    fits = mle_leg_mixture.MixtureSpread(  # the first two runs' (the third has none)
        mle_leg_mixture.weighted_spread(cost[:2], states[:2]),
        np.concatenate([states[:2], np.zeros((2, m, 2))], axis=2),
        np.ones((2, m), dtype=bool),
    )
    every = np.arange(runs)
    previous = np.array([0.0, 100.0, 200.0])
    cache = mle_leg_mixture.MixtureCache.empty(runs).updated(
        every[:0], every[:2], t0, previous[:2], np.zeros((2, m)), fits
    )
    moved = states.copy()
    moved[..., 0] += dt * states[..., 1]
    moved[..., 2] += dt * states[..., 3]
    np.testing.assert_allclose(
        cache.moved_spread(every[:2], t0 + dt),
        mle_leg_mixture.weighted_spread(cost, moved)[:2],
        rtol=1e-9,
        atol=1e-9 * float(np.abs(fits.spread).max()),
    )
    kept = cache.kept(every, previous, t0 + dt)
    np.testing.assert_array_equal(kept, [True, True, False])
    assert not cache.kept(every, previous + 1.0, t0 + dt).any()
    assert not cache.kept(every, previous, t0 + period).any()


def test_the_refresh_periods_follow_the_schedule_phase(monkeypatch: pytest.MonkeyPatch) -> None:
    """A filter's schedule phase shifts its mixture's refresh periods as it does its leg
    tests and restarts (a tracker's contacts then refresh in different seconds): the unit, a
    spread 0.75 of a period old is kept at phase 0 and 0.2 (the same shifted period) and
    fitted again at 0.5 (the period turned); the filter, the +60 degree turn of one run at
    phases 0 and 0.5 refits its mixture at other scans, and phase 0 is the studies' periods
    of the absolute time (the scans where ``t / MIXTURE_REFRESH_S`` enters a new integer)."""
    period = mle_leg_mixture.MIXTURE_REFRESH_S
    m = mle_leg_mixture.MIXTURE_OFFSETS_S.size
    fits = mle_leg_mixture.MixtureSpread(
        np.zeros((1, 4, 4)), np.zeros((1, m, 6)), np.ones((1, m), dtype=bool)
    )
    one = np.arange(1)
    cache = mle_leg_mixture.MixtureCache.empty(1).updated(
        one[:0], one, 10.0 * period, np.zeros(1), np.zeros((1, m)), fits
    )
    later = 10.75 * period
    assert cache.kept(one, np.zeros(1), later).all()
    assert cache.kept(one, np.zeros(1), later, 0.2).all()
    assert not cache.kept(one, np.zeros(1), later, 0.5).any()

    times, own, target = encounter(60.0)
    z = bearings(target - own, 1, 12, BearingNoise(SIGMA, math.inf))
    refreshed: dict[float, list[float]] = {}
    spread = mle_leg_steps.mixture_spread
    for phase in (0.0, 0.5):
        scans: list[float] = []
        step_time = {"t": 0.0}

        def at_scan(*args, scans=scans, step_time=step_time):  # type: ignore[no-untyped-def]
            scans.append(step_time["t"])
            return spread(*args)

        monkeypatch.setattr(mle_leg_steps, "mixture_spread", at_scan)
        flt = mle(1)
        flt.schedule_phase = phase
        flt.initialise(z[:, 0], own[0], float(times[0]))
        for k in range(1, times.size):
            step_time["t"] = float(times[k])
            flt.step(z[:, k], own[k], float(times[k]))
        assert int(flt.legs[0]) >= 1
        refreshed[phase] = scans
    assert len(refreshed[0.0]) >= 2 and len(refreshed[0.5]) >= 2
    assert refreshed[0.0] != refreshed[0.5]
    starts = np.floor(np.asarray(refreshed[0.0][1:]) / period)
    previous = np.floor(np.asarray(refreshed[0.0][:-1]) / period)
    assert (starts > previous).all()  # phase 0: one refresh a period of the absolute time

"""The covariance of a young leg as the posterior mixture over its change time (the batch
estimator's legs, :mod:`~ppf_tma.core.filters.mle_leg_steps`).

After a leg change the estimate and its covariance condition on the fitted change time (the
covariance takes it as a nuisance parameter linearised there:
:func:`~ppf_tma.core.filters.mle_two_leg.junction_information`).  On a young leg the bearings
may not tell the change time to within several scans, and the states the two-leg model gives
at neighbouring change times then lie hundreds of metres apart, more than that covariance
holds (issue 19's study, geometry-5 with 10 % spurious bearings: changes put 6-14 scans
before the turn, median NEES 8.13).  The posterior over the change time is a mixture; by the
law of total covariance its covariance is ``sum_k w_k P_k + sum_k w_k (x_k - x_bar)
(x_k - x_bar)^T`` with ``w_k`` proportional to ``exp(-C_k)`` (the costs are negative log
posteriors; a flat prior over the change times).  This module adds the second term, the
spread of the two-leg fits' states, to the covariance the filter computed (its ``sum_k w_k
P_k`` taken as the fitted change's), with the fits at a few change scans around the current
change (:data:`MIXTURE_OFFSETS_S`) rather than every one: the full mixture over every
candidate change scan cost 30-60 fits a run a scan.

Each run's fits are kept from scan to scan (:class:`MixtureCache`) and start the next
scan's fits at the same change times, moved to the new scan's time (the new leg's state by
its constant velocity, the velocity change as it was): one bearing moves a fit's minimum by a
fraction of its standard deviation, so a fit is one Gauss-Newton step, one evaluation of the
window (:func:`mixture_spread`).  A change time with no fit kept (the refit moved the change)
starts from the nearest one's, a new leg change from the run's state, and those run
Levenberg-Marquardt.  The mixture is the young leg's: while its change may still be fitted
again (the change in the window, refits left:
:attr:`~ppf_tma.core.filters.mle_segments.Legs.refitting`, three refits at each doubling of
the new leg's bearings).

The fits are not made at every scan: a run keeps its spread, moved with its fits' states
(``F S F^T``, eq. 3; :meth:`MixtureCache.moved_spread`), until the scan's time enters the next
period of :data:`MIXTURE_REFRESH_S` (periods of the absolute time, the same for every run of
a batch, so that the runs refresh at the same scans: the cost is numpy's overhead per call on
a few rows, not the rows; shifted by the filter's
:attr:`~ppf_tma.core.filters.base.BearingFilter.schedule_phase`, as its leg tests and
restarts are, so that a tracker's contacts, one filter each, do not all refresh in the same
second: 0, the studies', keeps the periods of the absolute time), and a new leg change
(another model, no spread kept) fits at once.  A fit that is not warm runs at most
:data:`MIXTURE_ITERATIONS` Levenberg-Marquardt iterations (to convergence it took 8 on
average, 13 for the slowest of a call, which sets the call's cost).  The change time's
posterior narrows over tens of scans, so a spread up to a period old is a little wider than a
fresh one (the NEES a little lower).
Measured (issue 19's cost task, 2026-12-25) against fits at every scan to convergence:
``ppf-tma study --runs 50 --geometries 12 --seed 2026 --filters default --target-motions turn
--noise gaussian,t3,contaminated10 --workers 1``, every turning cell's median NEES in [2, 8]
(geometry-5: 5.35, 5.02, 5.70 -> 4.98, 4.54, 5.77; geometry-2, -8, -11 within 0.25), lost
and final RMS the same; ``benchmarks/mle_legs.py --runs 100 --motions turn60,turn-60,turn30
--noises gaussian,t3,c5 --filters default``: NEES medians 2.93-3.85 (2.95-3.88 before), lost
the same, RMS the same but c5 turn-60's 702 -> 701 m (interval [588, 800]);
the mixture's CPU on ``benchmarks/mle_exact.py cell turn-60 c5 --runs 50`` 0.80 -> 0.15 s;
the default's CPU per run-step on the study's four turning geometries under those three
noises, ``benchmarks/mle_exact.py mixture-ab --runs 50 --reps 3`` (interleaved in one
process), 0.483-0.512 -> 0.426-0.455 ms, B/A 0.882, 0.887, 0.898 (three more repeats: 0.896,
0.864, 0.901; mean of the six 0.888, 95 % [0.874, 0.902]).  The estimate is the mixture's only
through the restarts' schedule, which reads the covariance
(:class:`~ppf_tma.core.filters.mle.MaximumLikelihoodFilter`: a run whose range is resolved
restarts less often, one that left its basin settles): ``benchmarks/mle_exact.py compare
--estimates`` finds the estimates of 19 of its 20 parts the same bit for bit, ``turn60/t3``
from its 92nd output on.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ppf_tma.core.arrays import BoolArray, FloatArray, IndexArray
from ppf_tma.core.filters.mle_cost import Window
from ppf_tma.core.filters.mle_leg_search import FitSettings
from ppf_tma.core.filters.mle_solver import WARM_STEP_SIGMAS, levenberg_marquardt, spd_solve
from ppf_tma.core.filters.mle_two_leg import TwoLegWindow, split_window, two_leg_evaluate

MIXTURE_OFFSETS_S = np.array([-320.0, 0.0, 320.0])
"""Where the mixture's fits are made: the candidate change scans nearest the current change's
scan plus these seconds (8 scans of the study's 40-s sonar; the change time's uncertainty
is a matter of the geometry's seconds, not of the sonar's rate).  Measured on issue 19's
study, geometry-5 with 10 % spurious bearings (50 runs, median NEES over the last third; 8.13
without), in 40-s scans: every third scan over -12..12 5.45, -8..8 by 4 5.67, -8, 0, 8 5.71
(fits to convergence at every scan); on 100 runs of its Gaussian bearings -12..12 by 6
lowered the mean NEES 30 scans into the leg from 6.9 to 6.4 at 5/3 of the fits."""
MIXTURE_REFRESH_S = 320.0
"""The period of the absolute time in which a run's mixture spread is kept rather than fitted
again (:meth:`MixtureCache.kept`; module doc): 8 scans of a 40-s sonar, as
:data:`MIXTURE_OFFSETS_S`; 0: fits at every scan."""
MIXTURE_ITERATIONS = 6
"""Most Levenberg-Marquardt iterations of a mixture fit that is not warm (module doc)."""
WARM_STEP_LIMIT = 3.0
"""A warm fit's Gauss-Newton step longer than this many standard deviations (a spurious
bearing, a change time the refit moved) is not taken: the fit runs Levenberg-Marquardt."""


@dataclass(frozen=True)
class MixtureCache:
    """Each run's mixture fits at the last scan that made them.

    :param time_s: ``(R,)`` the time their states are at (NaN: none).
    :param previous_start_s: ``(R,)`` the previous leg's start they were fitted with (a new
        leg change makes another model).
    :param change_s: ``(R, M)`` their change scans' times (NaN: none).
    :param solutions: ``(R, M, 6)`` ``[s, d]`` at ``time_s``.
    :param spread: ``(R, 4, 4)`` their spread (:func:`weighted_spread`) at ``time_s``.
    """

    time_s: FloatArray
    previous_start_s: FloatArray
    change_s: FloatArray
    solutions: FloatArray
    spread: FloatArray

    @classmethod
    def empty(cls, runs: int) -> MixtureCache:
        """No fits kept."""
        m = MIXTURE_OFFSETS_S.size
        return cls(
            np.full(runs, np.nan),
            np.full(runs, np.nan),
            np.full((runs, m), np.nan),
            np.zeros((runs, m, 6)),
            np.zeros((runs, 4, 4)),
        )

    def starts(
        self,
        runs: npt.NDArray[np.intp],
        change_s: FloatArray,
        previous_start_s: FloatArray,
        states: FloatArray,
        t_ref: float,
    ) -> tuple[FloatArray, BoolArray]:
        """Where the fits of ``runs`` at ``change_s`` ``(n, M)`` start ``(n, M, 6)``: the
        kept fit of the same model at the nearest change time, moved to ``t_ref`` (its new
        leg's state by its velocity, the velocity change as it was), or the run's state with
        no velocity change where none is kept; and which start at the kept fit of the same
        change time ``(n, M)`` (a warm fit, :func:`mixture_spread`)."""
        kept = self.change_s[runs]
        same_model = (self.previous_start_s[runs] == previous_start_s) & np.isfinite(
            self.time_s[runs]
        )
        gap = np.abs(change_s[:, :, None] - kept[:, None, :])
        gap = np.where(np.isfinite(gap), gap, np.inf)
        nearest = np.argmin(gap, axis=2)
        closest = np.min(gap, axis=2)
        found = same_model[:, None] & np.isfinite(closest)
        start = self.solutions[runs][np.arange(runs.size)[:, None], nearest]
        dt = t_ref - np.where(same_model, self.time_s[runs], t_ref)
        start[..., 0] += start[..., 1] * dt[:, None]
        start[..., 2] += start[..., 3] * dt[:, None]
        cold = np.zeros_like(start)
        cold[..., :4] = states[:, None, :]
        return np.where(found[..., None], start, cold), found & (closest == 0.0)

    def kept(
        self, runs: IndexArray, previous_start_s: FloatArray, t_ref: float, phase: float = 0.0
    ) -> BoolArray:
        """``(n,)`` which of ``runs`` keep their spread at ``t_ref`` rather than fit again: a
        spread of the same model (the previous leg's start ``previous_start_s``) made in the
        same period of :data:`MIXTURE_REFRESH_S`, the periods shifted by ``phase`` of one
        (``[0, 1)``: the filter's schedule phase; 0: periods of the absolute time)."""
        same = self.previous_start_s[runs] == previous_start_s
        if MIXTURE_REFRESH_S <= 0.0:
            return np.zeros(runs.size, dtype=bool)
        times = np.array([t_ref, *self.time_s[runs]])
        period = np.floor(times / MIXTURE_REFRESH_S + phase)
        return np.asarray(same & (period[1:] == period[0]), dtype=bool)

    def moved_spread(self, runs: IndexArray, t_ref: float) -> FloatArray:
        """``(n, 4, 4)`` the kept spread of ``runs`` moved to ``t_ref`` with its fits' states:
        ``F S F^T``, ``F = F(t_ref - time_s)`` of eq. (3) (each fit's new leg at its constant
        velocity, as :meth:`starts` moves them)."""
        f = np.zeros((runs.size, 4, 4))
        f[:, [0, 1, 2, 3], [0, 1, 2, 3]] = 1.0
        f[:, 0, 1] = f[:, 2, 3] = t_ref - self.time_s[runs]
        return np.asarray(f @ self.spread[runs] @ np.swapaxes(f, 1, 2), dtype=np.float64)

    def keeping(self, kept: IndexArray) -> MixtureCache:
        """The ``kept`` runs' fits as they were, every other run's forgotten."""
        out = MixtureCache.empty(self.time_s.size)
        for mine, theirs in zip(
            (out.time_s, out.previous_start_s, out.change_s, out.solutions, out.spread),
            (self.time_s, self.previous_start_s, self.change_s, self.solutions, self.spread),
            strict=True,
        ):
            mine[kept] = theirs[kept]
        return out

    def updated(
        self,
        kept: IndexArray,
        runs: IndexArray,
        t_ref: float,
        previous_start_s: FloatArray,
        change_s: FloatArray,
        fits: MixtureSpread,
    ) -> MixtureCache:
        """The ``kept`` runs' fits as they were, the fits ``fits`` of ``runs`` at ``t_ref``
        (with the previous legs' starts ``previous_start_s`` and the change scans' times
        ``change_s`` ``(n, M)``), every other run's forgotten."""
        out = self.keeping(kept)
        out.time_s[runs] = t_ref
        out.previous_start_s[runs] = previous_start_s
        out.change_s[runs] = np.where(fits.fitted, change_s, np.nan)
        out.solutions[runs] = fits.solutions
        out.spread[runs] = fits.spread
        return out


@dataclass(frozen=True)
class MixtureSpread:
    """The change time's mixture spread of some runs.

    :param spread: ``(n, 4, 4)`` ``sum_k w_k (x_k - x_bar)(x_k - x_bar)^T``.
    :param solutions: ``(n, M, 6)`` the fits (for the cache).
    :param fitted: ``(n, M)`` which fits have a finite cost.
    """

    spread: FloatArray
    solutions: FloatArray
    fitted: BoolArray


def mixture_scans(
    candidates: IndexArray, valid: BoolArray, current: IndexArray, times_s: FloatArray
) -> tuple[IndexArray, BoolArray]:
    """The window scans ``(n, M)`` of each row's mixture fits, the candidates nearest its
    current change's time plus :data:`MIXTURE_OFFSETS_S`, and which are usable ``(n, M)``:
    valid for the row, and not a repeat of the one before (at the candidates' ends).

    :param candidates: ``(C,)`` candidate change scans.
    :param valid: ``(n, C)`` each row's.
    :param current: ``(n,)`` the index into ``candidates`` of each row's current change.
    :param times_s: ``(K,)`` the window's scan times.
    """
    at = times_s[candidates]
    wanted = at[current][:, None] + MIXTURE_OFFSETS_S
    after = np.clip(np.searchsorted(at, wanted), 0, at.size - 1)
    before = np.maximum(after - 1, 0)
    near = np.where(np.abs(at[before] - wanted) <= np.abs(at[after] - wanted), before, after)
    usable = valid[np.arange(current.size)[:, None], near]
    usable[:, 1:] &= near[:, 1:] != near[:, :-1]
    return candidates[near], usable


def weighted_spread(cost: FloatArray, states: FloatArray) -> FloatArray:
    """``(n, 4, 4)`` the spread ``sum_k w_k (x_k - x_bar)(x_k - x_bar)^T`` of each row's
    states ``(n, M, 4)`` under ``w_k`` proportional to ``exp(-C_k)`` (costs ``(n, M)``; a fit
    without a finite cost weighs nothing, a row without any has no spread), ``x_bar`` their
    weighted mean."""
    finite = np.isfinite(cost)
    low = np.where(finite, cost, np.inf).min(axis=1, keepdims=True)
    weight = np.where(finite, np.exp(-(cost - np.where(np.isfinite(low), low, 0.0))), 0.0)
    total = weight.sum(axis=1, keepdims=True)
    weight = np.where(total > 0.0, weight / np.where(total > 0.0, total, 1.0), 0.0)
    x = np.where(finite[..., None], states, 0.0)
    gap = x - np.einsum("rs,rsk->rk", weight, x)[:, None]
    return np.asarray(np.einsum("rs,rsi,rsj->rij", weight, gap, gap), dtype=np.float64)


def mixture_spread(
    window: Window,
    change: IndexArray,
    usable: BoolArray,
    starts: FloatArray,
    warm: BoolArray,
    settings: FitSettings,
) -> MixtureSpread:
    """The two-leg model fitted at each row's change scans ``change`` (the usable ones) from
    ``starts``, and the spread of their states under the weights ``exp(-C_k)``.  A ``warm``
    fit (its start the last scan's fit at the same change time, moved) takes one
    Gauss-Newton step, its cost the quadratic model's minimum (the last scan's fit is at its
    minimum; one bearing moves it by a fraction of a standard deviation); a step longer than
    :data:`WARM_STEP_LIMIT` standard deviations, and every other fit, runs
    Levenberg-Marquardt to convergence.

    :param window: the window of the previous and the current leg (``n`` rows).
    :param change: ``(n, M)`` window scans (:func:`mixture_scans`).
    :param usable: ``(n, M)`` which are fitted.
    :param starts: ``(n, M, 6)`` where each fit starts (:meth:`MixtureCache.starts`).
    :param warm: ``(n, M)`` which starts are the last scan's fits.
    :param settings: the fits' (loss, velocity prior, turn rate, iterations, rows per call).
    """
    n, m = change.shape
    flat = np.repeat(np.arange(n), m)
    changes = change.reshape(-1)
    cost = np.full(n * m, np.inf)
    solutions = starts.reshape(n * m, 6).copy()
    fit_rows = usable.reshape(-1)
    stepped = np.flatnonzero(fit_rows & warm.reshape(-1))
    full = fit_rows & ~warm.reshape(-1)
    step = max(settings.max_rows, 1)

    def rows(part: IndexArray) -> TwoLegWindow:
        """The two-leg windows of the fits ``part``."""
        return split_window(
            window.take(flat[part]),
            changes[part],
            settings.velocity_sigma_mps,
            settings.turn_rate_rad_s,
        )

    for lo in range(0, stepped.size, step):
        part = stepped[lo : lo + step]
        two = rows(part)
        ev = two_leg_evaluate(two, settings.loss, solutions[part])
        delta, solved = spd_solve(ev.normal, -ev.gradient)
        moved = np.einsum("bi,bij,bj->b", delta, ev.normal, delta)
        good = solved & np.isfinite(ev.cost) & (moved <= WARM_STEP_LIMIT**2)
        ok = part[good]
        cost[ok] = ev.cost[good] + 0.5 * np.einsum("bi,bi->b", ev.gradient[good], delta[good])
        solutions[ok] += delta[good]
        full[part[~good]] = True
    todo = np.flatnonzero(full)
    for lo in range(0, todo.size, step):
        part = todo[lo : lo + step]
        two = rows(part)
        fit = levenberg_marquardt(
            two,
            settings.loss,
            solutions[part],
            min(settings.iterations, MIXTURE_ITERATIONS),
            objective=two_leg_evaluate,
            step_sigmas=WARM_STEP_SIGMAS,
        )
        cost[part], solutions[part] = fit.cost, fit.states
    costs, fits = cost.reshape(n, m), solutions.reshape(n, m, 6)
    return MixtureSpread(weighted_spread(costs, fits[..., :4]), fits, np.isfinite(costs))


__all__ = [
    "MIXTURE_OFFSETS_S",
    "MIXTURE_REFRESH_S",
    "WARM_STEP_LIMIT",
    "MixtureCache",
    "MixtureSpread",
    "mixture_scans",
    "mixture_spread",
    "weighted_spread",
]

"""The leg steps of the batch estimator's scan (:mod:`~ppf_tma.core.filters.mle`, its module
doc, *Legs*): after the solve, when a test is due, the last leg change of the runs due fitted
again (:mod:`~ppf_tma.core.filters.mle_segments`), then the leg changes the test finds
(:func:`~ppf_tma.core.filters.mle_legs.detect_leg_changes`) accepted as new legs, or, where
the last change may still be fitted again, that change moved instead (:meth:`LegSteps._moves`).
A refit whose two legs no longer beat one leg over both withdraws the change
(:meth:`LegSteps.refit`, :func:`~ppf_tma.core.filters.mle_legs.revisit_ratio`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt

from ppf_tma.core.arrays import BoolArray, FloatArray
from ppf_tma.core.filters.config import FilterConfig
from ppf_tma.core.filters.kalman_common import require
from ppf_tma.core.filters.mle_cost import GaussianPrior, Window
from ppf_tma.core.filters.mle_history import History
from ppf_tma.core.filters.mle_leg_mixture import MixtureCache, mixture_scans, mixture_spread
from ppf_tma.core.filters.mle_leg_search import FitSettings, best_two_leg
from ppf_tma.core.filters.mle_leg_search import LegFit as TwoLegFit
from ppf_tma.core.filters.mle_legs import (
    FOLDED_PRIOR_TEST_WEIGHT,
    detect_leg_changes,
    leg_candidates,
    revisit_ratio,
)
from ppf_tma.core.filters.mle_segments import Legs, leg_bearings, with_rows, zero_prior
from ppf_tma.core.filters.mle_two_leg import NewLeg, old_states
from ppf_tma.core.filters.mle_window import restart_starts, solver_window


def spread_fold(fisher: GaussianPrior, spread: FloatArray) -> GaussianPrior:
    """The Fisher side of a new leg's prior, its covariance widened by the change time's
    posterior spread ``S`` over the change scans a refit fitted
    (:attr:`~ppf_tma.core.filters.mle_leg_search.LegFit.spread`): ``(L^-1 + S)^-1``, computed as
    ``(I + L S)^-1 L`` (``L`` is singular after a change, ``S`` may be).

    The fold conditions on the fitted change time; the covariance of the posterior mixture over
    the change scans is ``sum_k w_k (P_k + (x_k - x_bar)(x_k - x_bar)^T)``.  Its spread term put
    into the old leg's fold (rather than added once to the covariance) is shrunk by the new
    leg's bearings as they come, as the posterior over the change sharpens.  Measured
    (docs/studies.md, *geometry-5's NEES: the change time's posterior spread as covariance*):
    the study's +111 deg geometry's median NEES 5.45 -> 4.64 (Gaussian), 6.17 -> 5.79 (t3),
    4.45 -> 3.80 (10 % spurious), every estimate the same.

    :param fisher: the fold's Fisher side (``n`` rows).
    :param spread: ``(n, 4, 4)`` ``S``.
    """
    info = fisher.information
    eye = np.broadcast_to(np.eye(info.shape[-1]), info.shape)
    widened = np.asarray(np.linalg.solve(eye + info @ spread, info), dtype=np.float64)
    return GaussianPrior(fisher.mean, 0.5 * (widened + np.swapaxes(widened, -1, -2)))


def folded_prior_weight(leg_start_s: FloatArray, times_s: FloatArray) -> FloatArray | None:
    """``(R,)`` the weight of the window's folded prior in each run's score statistic:
    :data:`~ppf_tma.core.filters.mle_legs.FOLDED_PRIOR_TEST_WEIGHT` where the run's current leg
    began before the window's first scan (its own bearings folded), 1 elsewhere (None: 1 for
    every run).

    :param leg_start_s: ``(R,)`` each run's current leg start.
    :param times_s: ``(K,)`` the window's scan times.
    """
    folded = times_s.size > 0 and leg_start_s < times_s[0]
    if not np.any(folded):
        return None
    return np.where(folded, FOLDED_PRIOR_TEST_WEIGHT, 1.0)


@dataclass(frozen=True)
class LegFit:
    """The solution a leg step of
    :class:`~ppf_tma.core.filters.mle.MaximumLikelihoodFilter` revises.

    :param states: ``(R, 4)`` the absolute states.
    :param prior: the window's prior (None: none).
    :param fisher: the Fisher side of the prior (None: none).
    :param legs: each run's legs.
    """

    states: FloatArray
    prior: GaussianPrior | None
    fisher: GaussianPrior | None
    legs: Legs


LegStep = tuple[LegFit, npt.NDArray[np.intp] | None]
"""The revised solution and the runs changed (None: none), of a leg step."""
RefitStep = tuple[LegFit, npt.NDArray[np.intp] | None, npt.NDArray[np.intp] | None]
"""The solution after the refits, the runs refitted and the runs whose change was withdrawn
(None: none), of :meth:`LegSteps.refit`."""


@dataclass(frozen=True)
class PreviousSpan:
    """Some runs' previous and current legs, over which their last change is fitted again.

    :param runs: ``(n,)`` the runs.
    :param window: the window of both legs (``n`` rows, the previous leg's prior).
    :param candidates: ``(C,)`` candidate change scans.
    :param valid: ``(n, C)`` each run's.
    :param current: ``(n,)`` the index into ``candidates`` of each run's current change.
    """

    runs: npt.NDArray[np.intp]
    window: Window
    candidates: npt.NDArray[np.intp]
    valid: BoolArray
    current: npt.NDArray[np.intp]


class LegSteps:
    """The leg steps of :class:`~ppf_tma.core.filters.mle.MaximumLikelihoodFilter`, for all
    its runs (module doc).

    :param config: the filter's configuration (``legs``, ``prior``).
    :param runs: runs ``R``.
    :param name: the filter's name, in its errors.
    :param fit_settings: how the two-leg model is fitted (its ``loss``: the filter's).
    :param restart_ranges: ``(M,)`` the ranges along the newest bearing the one-leg fit of a
        withdrawal test also starts from (:meth:`refit`; the filter's restarts').
    """

    def __init__(
        self,
        config: FilterConfig,
        runs: int,
        name: str,
        fit_settings: FitSettings,
        restart_ranges: FloatArray,
    ) -> None:
        self.config = config
        self.runs = runs
        self.name = name
        self.loss = fit_settings.loss
        self._fit_settings = fit_settings
        self._restart_ranges = restart_ranges
        self._unconfirmed_s: FloatArray = np.full(runs, np.nan)
        self._pending_s: FloatArray = self._unconfirmed_s
        self._mixture = self._mixture_pending = MixtureCache.empty(runs)
        self._schedule_phase = 0.0

    def reset(self, schedule_phase: float = 0.0) -> None:
        """No unconfirmed alarm and no mixture fits (a new track).

        :param schedule_phase: the filter's schedule phase, which shifts the mixture's refresh
            periods (:meth:`~ppf_tma.core.filters.mle_leg_mixture.MixtureCache.kept`).
        """
        self._unconfirmed_s = self._pending_s = np.full(self.runs, np.nan)
        self._mixture = self._mixture_pending = MixtureCache.empty(self.runs)
        self._schedule_phase = schedule_phase

    def commit_mixture(self) -> None:
        """Keep the step's mixture fits (:meth:`mixture_covariance`) for the next scan's:
        called once the step has succeeded."""
        self._mixture = self._mixture_pending

    def mixture_covariance(
        self, history: History, fit: LegFit, t_ref: float, cov: FloatArray
    ) -> FloatArray:
        """``cov`` ``(R, 4, 4)`` with the change time's mixture spread added for the runs on
        a young leg whose last change may still be fitted again
        (:mod:`~ppf_tma.core.filters.mle_leg_mixture`); the fits kept for the next scan
        (:meth:`commit_mixture`)."""
        legs = fit.legs
        refitting = np.flatnonzero(legs.refitting)
        same_period = self._mixture.kept(
            refitting, legs.previous_start_s[refitting], t_ref, self._schedule_phase
        )
        kept = refitting[same_period]
        span = self._previous_span(history, legs, t_ref, np.setdiff1d(refitting, kept))
        out = cov.copy()
        out[kept] += self._mixture.moved_spread(kept, t_ref)
        if span is None:
            self._mixture_pending = self._mixture.keeping(kept)
            return out
        runs = span.runs
        change, usable = mixture_scans(span.candidates, span.valid, span.current, history.times_s)
        change_s = history.times_s[change]
        previous_s = legs.previous_start_s[runs]
        starts, warm = self._mixture.starts(runs, change_s, previous_s, fit.states[runs], t_ref)
        mix = mixture_spread(span.window, change, usable, starts, warm, self._fit_settings)
        self._mixture_pending = self._mixture.updated(kept, runs, t_ref, previous_s, change_s, mix)
        out[runs] += mix.spread
        return out

    def commit(self) -> None:
        """Keep what the step's test found (:meth:`changes`) for the next test: called once
        the step has succeeded."""
        self._unconfirmed_s = self._pending_s

    def _hints(
        self, times_s: FloatArray, candidates: npt.NDArray[np.intp], valid: BoolArray
    ) -> npt.NDArray[np.intp]:
        """``(R,)`` where each run's two-leg search starts: the index into ``candidates`` of
        the best change of its last test's unconfirmed alarm (an alarm the ratio did not
        confirm repeats at the next test with one bearing more), -1 where it had none or that
        change is no candidate of the run now (the grid)."""
        if candidates.size == 0:
            return np.full(self.runs, -1, dtype=np.intp)
        at = np.searchsorted(times_s[candidates], self._unconfirmed_s)
        inside = at < candidates.size
        at = np.minimum(at, candidates.size - 1)
        rows = np.arange(self.runs)
        same = inside & (times_s[candidates][at] == self._unconfirmed_s) & valid[rows, at]
        return np.where(same, at, -1).astype(np.intp)

    def changes(
        self,
        history: History,
        fit: LegFit,
        t_ref: float,
        detected: BoolArray,
        previous: FloatArray | None = None,
    ) -> tuple[LegFit, npt.NDArray[np.intp] | None, npt.NDArray[np.intp] | None]:
        """The leg changes the detected runs' current legs show
        (:func:`~ppf_tma.core.filters.mle_legs.detect_leg_changes`; with ``previous``, the
        previous scan's solutions moved to this scan, a change must be found from them too:
        :func:`~ppf_tma.core.filters.mle_legs.confirmed_from_previous`); the changed runs on
        their new legs (the two-leg fits' states, the new legs' priors, no range prior),
        except those whose last change is moved instead (:meth:`_moves`).

        :returns: the solution, the runs that changed and the runs whose last change moved
            (None: none).
        """
        states, prior, fisher, legs = fit.states, fit.prior, fit.fisher, fit.legs
        options = self.config.legs
        candidates, valid = leg_candidates(
            history.present,
            history.times_s,
            legs.start_s,
            detected,
            options.min_scans,
            t_ref - options.search_s,
        )
        alarms = detect_leg_changes(
            solver_window(history, t_ref, prior, None, legs, self.config.prior),
            states,
            candidates,
            valid,
            self.config.legs.threshold,
            fisher,
            self._fit_settings,
            previous,
            self._hints(history.times_s, candidates, valid),
            folded_prior_weight(legs.start_s, history.times_s),
        )
        self._pending_s = np.where(
            alarms.unconfirmed >= 0, history.times_s[alarms.unconfirmed], np.nan
        )
        change = alarms.change
        if change is None:
            return fit, None, None
        fit, moved = self._moves(history, fit, t_ref, change.runs)
        if moved is not None:
            change = change.take(np.flatnonzero(~np.isin(change.runs, moved)))
            if change.runs.size == 0:
                return fit, None, moved
            legs = fit.legs
        runs = change.runs
        require(change.new_leg.ok, self.name, "folding the old leg failed", runs)
        change_s = history.times_s[change.change]
        bearings = leg_bearings(history.present[runs], history.times_s, change_s)
        legs = legs.changed(runs, change_s, fit.prior, fit.fisher, bearings, change.old_states)
        changed, accepted = self._new_legs(
            runs, change.states, change.new_leg, replace(fit, legs=legs)
        )
        return changed, accepted, moved

    def refit(self, history: History, fit: LegFit, t_ref: float, detected: BoolArray) -> RefitStep:
        """Fit the last leg change of the runs due again
        (:mod:`~ppf_tma.core.filters.mle_segments`): the two-leg model over the previous
        leg and the current one, the change put at its posterior mean time over the candidates
        fitted (between two scans: ``best_two_leg``'s ``mean_change``), the previous leg folded
        again at the new fit; or the change withdrawn where the two legs no longer beat one
        leg over both by the test's threshold (:func:`~ppf_tma.core.filters.mle_legs.\
revisit_ratio`, :meth:`_withdrawn`).

        :returns: the solution, the runs refitted and the runs whose change was withdrawn
            (None: none).
        """
        runs = fit.legs.refits_due(history.present, history.times_s, detected)
        span = self._previous_span(history, fit.legs, t_ref, runs)
        if span is None:
            return fit, None, None
        two_leg = best_two_leg(
            span.window,
            fit.states[span.runs],
            span.candidates,
            span.valid,
            self._fit_settings,
            span.current,
            mean_change=True,
        )
        ratio, one_leg = revisit_ratio(
            span.window,
            fit.states[span.runs],
            self._restart_starts(history, span.runs),
            span.candidates,
            span.valid,
            two_leg.cost,
            self._fit_settings,
        )
        weak = np.isfinite(ratio) & ~(ratio > self.config.legs.threshold)
        keep = np.flatnonzero(~weak)
        refitted = withdrawn = None
        if keep.size:
            refitted = span.runs[keep]
            fit = self._apply_refit(history, fit, t_ref, refitted, two_leg.take(keep))
        if weak.any():
            withdrawn = span.runs[weak]
            fit = self._withdrawn(fit, withdrawn, one_leg[weak])
        return fit, refitted, withdrawn

    def _restart_starts(self, history: History, runs: npt.NDArray[np.intp]) -> FloatArray:
        """``(n, M, 4)`` a target at rest at each restart range along the runs' newest bearing
        (the filter's restarts, :meth:`~ppf_tma.core.filters.mle.MaximumLikelihoodFilter.\
_solve`)."""
        return restart_starts(
            history.own_x[runs, -1],
            history.own_y[runs, -1],
            history.sin_z[runs, -1],
            history.cos_z[runs, -1],
            self._restart_ranges,
        )

    def _withdrawn(self, fit: LegFit, runs: npt.NDArray[np.intp], one_leg: FloatArray) -> LegFit:
        """The runs back on their previous legs, their last change withdrawn: the one-leg
        fits' states ``one_leg`` ``(n, 4)`` over both legs, the previous leg's start, range
        prior and priors (:attr:`~ppf_tma.core.filters.mle_segments.Legs.previous_prior`),
        no refit left."""
        legs = fit.legs
        start, weight = legs.start_s.copy(), legs.range_prior_weight.copy()
        previous_start, left = legs.previous_start_s.copy(), legs.refits_left.copy()
        start[runs], weight[runs] = previous_start[runs], legs.previous_range_prior[runs]
        previous_start[runs], left[runs] = np.nan, 0
        restored = replace(
            legs,
            start_s=start,
            range_prior_weight=weight,
            previous_start_s=previous_start,
            refits_left=left,
        )
        none = zero_prior(self.runs)
        before_prior = none if legs.previous_prior is None else legs.previous_prior
        before_fisher = none if legs.previous_fisher is None else legs.previous_fisher
        states = fit.states.copy()
        states[runs] = one_leg
        return LegFit(
            states,
            with_rows(fit.prior, runs, before_prior.take(runs), self.runs),
            with_rows(fit.fisher, runs, before_fisher.take(runs), self.runs),
            restored,
        )

    def _previous_span(
        self, history: History, legs: Legs, t_ref: float, runs: npt.NDArray[np.intp]
    ) -> PreviousSpan | None:
        """The window of the runs' previous and current legs, where their last change may be
        fitted again (None: no run has candidates there)."""
        if runs.size == 0:
            return None
        before = legs.previous()
        mask = np.zeros(self.runs, dtype=bool)
        mask[runs] = True
        candidates, valid = leg_candidates(
            history.present, history.times_s, before.start_s, mask, self.config.legs.min_scans
        )
        usable = valid[runs].any(axis=1)
        runs = runs[usable]
        if runs.size == 0:
            return None
        window = solver_window(
            history, t_ref, before.previous_prior, runs, before, self.config.prior
        )
        current = np.searchsorted(history.times_s[candidates], legs.start_s[runs])
        return PreviousSpan(
            runs, window, candidates, valid[runs], np.minimum(current, candidates.size - 1)
        )

    def _apply_refit(
        self,
        history: History,
        fit: LegFit,
        t_ref: float,
        runs: npt.NDArray[np.intp],
        two_leg: TwoLegFit,
    ) -> LegFit:
        """The runs' last changes moved to *two_leg*'s, the previous leg folded again there."""
        legs = fit.legs
        before = legs.previous()
        assert before.previous_fisher is not None
        new_leg = two_leg.fold(
            self.loss, before.previous_fisher.take(runs), self.config.prior.velocity_sigma_mps
        )
        require(new_leg.ok, self.name, "folding the old leg again failed", runs)
        if two_leg.spread is not None:
            new_leg = replace(new_leg, fisher=spread_fold(new_leg.fisher, two_leg.spread))
        at_scan = history.times_s[two_leg.change]
        # a change between two scans (a refit's mean change time) is a time of its own
        change_s = np.where(two_leg.tau_c == at_scan - t_ref, at_scan, t_ref + two_leg.tau_c)
        bearings = leg_bearings(history.present[runs], history.times_s, change_s)
        legs = legs.refitted(
            runs, change_s, bearings, old_states(two_leg.window, two_leg.solution)
        )
        return self._new_legs(runs, two_leg.solution[:, :4], new_leg, replace(fit, legs=legs))[0]

    def _moves(
        self,
        history: History,
        fit: LegFit,
        t_ref: float,
        runs: npt.NDArray[np.intp],
    ) -> LegStep:
        """Of the runs whose current leg shows a change, those whose last change may still be
        fitted again: that change fitted again over both legs at every candidate (the coarse
        grid and its refinement, and the change as it is), the lowest cost moving it and its
        old leg folded again there; no new leg for them at this scan (module doc, *Legs*).
        A change accepted a few scans after a turn can be put far before it (the scans then do
        not tell) and its fold linearised there; the test then fires again on the wrongly
        started leg, and a second leg change would keep the wrong one.

        :returns: the solution and the runs moved (None: none).
        """
        pending = fit.legs.refitting[runs]
        span = self._previous_span(history, fit.legs, t_ref, runs[pending])
        if span is None:
            return fit, None
        states = fit.states[span.runs]
        args = (span.window, states, span.candidates, span.valid, self._fit_settings)
        here = best_two_leg(*args, span.current, np.zeros(1, dtype=np.intp))
        wide = best_two_leg(*args)
        finite = np.isfinite(here.cost) | np.isfinite(wide.cost)
        to_wide = finite & ~(here.cost < wide.cost)
        to_here = finite & ~to_wide
        for best, rows in ((wide, np.flatnonzero(to_wide)), (here, np.flatnonzero(to_here))):
            if rows.size:
                fit = self._apply_refit(history, fit, t_ref, span.runs[rows], best.take(rows))
        moved = span.runs[finite]
        return fit, (moved if moved.size else None)

    def _new_legs(
        self, runs: npt.NDArray[np.intp], new_states: FloatArray, new_leg: NewLeg, fit: LegFit
    ) -> LegStep:
        """The runs on their new legs: their states and priors replaced in *fit* (whose legs
        are the new ones)."""
        states = fit.states.copy()
        states[runs] = new_states
        prior = with_rows(fit.prior, runs, new_leg.prior, self.runs)
        fisher = with_rows(fit.fisher, runs, new_leg.fisher, self.runs)
        return LegFit(states, prior, fisher, fit.legs), runs


__all__ = ["LegFit", "LegStep", "LegSteps", "PreviousSpan", "RefitStep"]

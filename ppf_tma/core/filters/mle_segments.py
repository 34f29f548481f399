"""The legs of the batch estimator's runs (:mod:`~ppf_tma.core.filters.mle`): where each
run's current leg starts in the window, and what re-fitting its last leg change needs.

A run's window holds the bearings of its current leg; those before the leg's start are
folded into its prior (:func:`~ppf_tma.core.filters.mle_two_leg.fold_old_leg`).  The fold is
linearised at the two-leg fit made when the change was accepted, a few scans into the new
leg, and its change time is the one those scans showed.  So the change is fitted again
(:func:`~ppf_tma.core.filters.mle_leg_search.best_two_leg` over the previous leg and the current
one, the previous leg's own prior kept for it here) when the new leg holds
:data:`REFRESH_GROWTH` times the bearings it held at the last fit, :data:`REFRESHES` times,
while the change is in the window: the old leg is folded again at the new fit (its
linearisation refreshed) and the change time re-estimated.  A window fold meanwhile folds
the dropped scans of the previous leg into its own priors, linearised at its own state (the
last two-leg fit's old-leg state, :attr:`Legs.previous_state`;
:meth:`~ppf_tma.core.filters.mle.MaximumLikelihoodFilter._fold_previous`), so the refit's
two-leg model keeps all of the old leg's information; the refits end when the window's start
passes the change (:meth:`Legs.folded_from`: the refit's candidates lie in the window).  At
1 Hz the 600-scan window folds every 37 scans: ending the refits at the first fold whose start
passed the previous leg's start left a change 0.1 refits a run (issue 19's +60 deg turn at
1 Hz, 50 runs; 2.2 now), its young leg's covariance without the change time's mixture.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt

from ppf_tma.core.arrays import BoolArray, FloatArray, IntArray
from ppf_tma.core.filters.mle_cost import GaussianPrior
from ppf_tma.core.filters.mle_history import move_prior
from ppf_tma.core.models import STATE_DIM, propagate_cv

Runs = npt.NDArray[np.intp]

REFRESHES = 3
"""Times a leg change is fitted again after its acceptance."""
REFRESH_GROWTH = 2
"""A change is fitted again when its new leg holds this many times the bearings it held at
the last fit."""


def zero_prior(runs: int) -> GaussianPrior:
    """A Gaussian without information ``(runs,)`` (adds nothing to a cost)."""
    return GaussianPrior(np.zeros((runs, STATE_DIM)), np.zeros((runs, STATE_DIM, STATE_DIM)))


def with_rows(
    prior: GaussianPrior | None, runs: Runs, rows: GaussianPrior, total: int
) -> GaussianPrior:
    """``prior`` (no information where None) with the given runs' rows replaced.

    :param prior: ``(total,)`` rows or None.
    :param runs: the rows to replace.
    :param rows: their new values.
    :param total: ``R``.
    """
    base = zero_prior(total) if prior is None else prior
    mean, info = base.mean.copy(), base.information.copy()
    mean[runs], info[runs] = rows.mean, rows.information
    return GaussianPrior(mean, info)


def leg_bearings(present: FloatArray, times_s: FloatArray, start_s: FloatArray) -> FloatArray:
    """``(n,)`` bearings of the window at or after each row's ``start_s``.

    :param present: ``(n, K)``.
    :param times_s: ``(K,)``.
    :param start_s: ``(n,)``.
    """
    return np.asarray(np.add.reduce(present * (times_s[None, :] >= start_s[:, None]), axis=1))


@dataclass(frozen=True)
class Legs:
    """Each run's current leg, and its previous one while the change may be fitted again.

    :param start_s: ``(R,)`` when the current leg began.
    :param range_prior_weight: ``(R,)`` 1 while the run is on its first leg (the range prior
        applies), 0 after.
    :param previous_start_s: ``(R,)`` when the previous leg began (NaN: no refit pending).
    :param previous_range_prior: ``(R,)`` the range prior's weight on the previous leg.
    :param previous_prior: the previous leg's prior, cost side (no information where none).
    :param previous_fisher: its Fisher side.
    :param previous_state: ``(R, 4)`` the previous leg's state at the last two-leg fit (its
        old-leg state ``s_old``, :func:`~ppf_tma.core.filters.mle_two_leg.old_states`), moved
        to the scan; a fold linearises the previous leg's dropped scans there (NaN: none).
    :param refit_at: ``(R,)`` bearings of the current leg at which it is fitted again.
    :param refits_left: ``(R,)`` refits left.
    """

    start_s: FloatArray
    range_prior_weight: FloatArray
    previous_start_s: FloatArray
    previous_range_prior: FloatArray
    previous_prior: GaussianPrior | None
    previous_fisher: GaussianPrior | None
    previous_state: FloatArray
    refit_at: IntArray
    refits_left: IntArray

    @classmethod
    def first(cls, runs: int, time_s: float) -> Legs:
        """Every run on its first leg from ``time_s``."""
        return cls(
            np.full(runs, time_s),
            np.ones(runs),
            np.full(runs, math.nan),
            np.ones(runs),
            None,
            None,
            np.full((runs, STATE_DIM), math.nan),
            np.zeros(runs, dtype=np.int64),
            np.zeros(runs, dtype=np.int64),
        )

    @property
    def refitting(self) -> BoolArray:
        """``(R,)`` runs whose last change may be fitted again."""
        return np.asarray(self.refits_left > 0)

    def moved(self, dt_s: float) -> Legs:
        """The previous legs' priors (:func:`move_prior`) and states (constant velocity)
        moved to the next scan."""
        if self.previous_prior is None or self.previous_fisher is None:
            return self
        return replace(
            self,
            previous_prior=move_prior(self.previous_prior, dt_s),
            previous_fisher=move_prior(self.previous_fisher, dt_s),
            previous_state=propagate_cv(self.previous_state, dt_s),
        )

    def to_fold(self, time_s: float) -> Runs:
        """The runs whose previous leg's priors take scans of a fold that keeps the bearings
        from ``time_s`` on: refits pending, the previous leg begun before ``time_s`` and the
        change at or after it (the refit's candidates lie in the window)."""
        keep = self.refitting & (self.previous_start_s < time_s) & (self.start_s >= time_s)
        return np.flatnonzero(keep)

    def folded_from(
        self, time_s: float, priors: tuple[Runs, GaussianPrior, GaussianPrior] | None = None
    ) -> Legs:
        """After the window's fold, which keeps the bearings from ``time_s`` on: the
        previous legs' priors of the runs folded (``(runs, prior, fisher)``, the previous leg's
        dropped scans in them:
        :meth:`~ppf_tma.core.filters.mle.MaximumLikelihoodFilter._fold_previous`); every
        other run's change whose previous leg began before ``time_s`` cannot be fitted again
        (its previous leg's dropped scans are in no prior of it, or its change left the
        window).

        :param time_s: the window's new first scan time.
        :param priors: the runs whose previous legs' priors were folded, and those priors.
        """
        out = self
        lost = self.refitting & (self.previous_start_s < time_s)
        if priors is not None:
            runs, prior, fisher = priors
            total = self.start_s.shape[0]
            out = replace(
                out,
                previous_prior=with_rows(self.previous_prior, runs, prior, total),
                previous_fisher=with_rows(self.previous_fisher, runs, fisher, total),
            )
            lost[runs] = False
        if not lost.any():
            return out
        left = self.refits_left.copy()
        left[lost] = 0
        return replace(out, refits_left=left)

    def current_bearings(self, present: FloatArray, times_s: FloatArray) -> FloatArray:
        """``(R,)`` bearings of each run's current leg in the window."""
        return leg_bearings(present, times_s, self.start_s)

    def refits_due(self, present: FloatArray, times_s: FloatArray, detected: BoolArray) -> Runs:
        """The detected runs whose last change is due to be fitted again."""
        if not self.refitting.any():
            return np.zeros(0, dtype=np.intp)
        due = (
            self.refitting & detected & (self.current_bearings(present, times_s) >= self.refit_at)
        )
        return np.flatnonzero(due)

    def previous(self) -> Legs:
        """The legs as they were before each run's last change (what a refit fits over)."""
        return replace(
            self, start_s=self.previous_start_s, range_prior_weight=self.previous_range_prior
        )

    def changed(
        self,
        runs: Runs,
        change_s: FloatArray,
        prior: GaussianPrior | None,
        fisher: GaussianPrior | None,
        bearings: FloatArray,
        old_states: FloatArray,
    ) -> Legs:
        """After accepted changes: the runs start a leg at ``change_s``, their previous leg
        (its start, range prior weight, priors ``prior``, ``fisher`` before the change, every
        run's, and state ``old_states``) kept for :data:`REFRESHES` refits, the first when the
        new leg holds :data:`REFRESH_GROWTH` times its ``bearings`` now.

        :param runs: the runs.
        :param change_s: their change times.
        :param prior: the window's prior before the change (every run's) or None.
        :param fisher: its Fisher side.
        :param bearings: ``(n,)`` the new legs' bearings now.
        :param old_states: ``(n, 4)`` the two-leg fits' old-leg states.
        """
        total = self.start_s.shape[0]
        start, weight = self.start_s.copy(), self.range_prior_weight.copy()
        prev_start, prev_range_prior = (
            self.previous_start_s.copy(),
            self.previous_range_prior.copy(),
        )
        prev_start[runs], prev_range_prior[runs] = start[runs], weight[runs]
        start[runs], weight[runs] = change_s, 0.0
        at, left = self.refit_at.copy(), self.refits_left.copy()
        at[runs] = np.ceil(REFRESH_GROWTH * bearings).astype(np.int64)
        left[runs] = REFRESHES
        state = self.previous_state.copy()
        state[runs] = old_states
        old = zero_prior(runs.size) if prior is None else prior.take(runs)
        old_f = zero_prior(runs.size) if fisher is None else fisher.take(runs)
        return Legs(
            start,
            weight,
            prev_start,
            prev_range_prior,
            with_rows(self.previous_prior, runs, old, total),
            with_rows(self.previous_fisher, runs, old_f, total),
            state,
            at,
            left,
        )

    def refitted(
        self, runs: Runs, change_s: FloatArray, bearings: FloatArray, old_states: FloatArray
    ) -> Legs:
        """After refits: the runs' current legs start at ``change_s``, their previous legs'
        states are ``old_states``; the next refit when they hold :data:`REFRESH_GROWTH` times
        their ``bearings`` now.

        :param runs: the runs.
        :param change_s: their re-estimated change times.
        :param bearings: ``(n,)`` their new legs' bearings now.
        :param old_states: ``(n, 4)`` the refits' old-leg states.
        """
        start, at, left = self.start_s.copy(), self.refit_at.copy(), self.refits_left.copy()
        state = self.previous_state.copy()
        start[runs], state[runs] = change_s, old_states
        at[runs] = np.ceil(REFRESH_GROWTH * bearings).astype(np.int64)
        left[runs] -= 1
        return replace(self, start_s=start, refit_at=at, refits_left=left, previous_state=state)

"""The two-leg model's search for a leg change's time (:mod:`~ppf_tma.core.filters.mle`'s leg
changes; the test and the decision: :mod:`~ppf_tma.core.filters.mle_legs`): the two-leg fits
at given change scans (:func:`two_leg_fits`), their result and its fold of the old leg
(:class:`LegFit`), and the search over the candidate scans (:func:`best_two_leg`: a coarse
grid halved down to a neighbourhood, or a climb from a hint, and the posterior mean change
time between scans), each pair of row and scan fitted once (:class:`_FitCache`).
"""

from __future__ import annotations

from collections.abc import Generator
from dataclasses import dataclass, replace

import numpy as np

from ppf_tma.core.arrays import BoolArray, FloatArray, IndexArray
from ppf_tma.core.filters.mle_cost import GaussianPrior, Window
from ppf_tma.core.filters.mle_solver import levenberg_marquardt
from ppf_tma.core.filters.mle_two_leg import (
    NewLeg,
    TwoLegWindow,
    fold_old_leg,
    split_window,
    two_leg_evaluate,
)
from ppf_tma.core.noise import LikelihoodModel

LEG_GRID = 16
"""Change times of the coarse grid the two-leg model is first fitted at (at most)."""
LEG_SEARCH = np.arange(-2, 3)
"""Offsets into the candidates around the coarse grid's best where the fit is refined."""
REFIT_SEARCH = np.arange(-4, 5)
"""Offsets into the candidates around the current change where a refit looks (a refit
re-estimates the change time near the one accepted: a refit free to move it anywhere
moved correct changes onto wrong ones, measured)."""


def two_leg_fits(
    window: Window,
    loss: LikelihoodModel,
    states: FloatArray,
    change: IndexArray,
    velocity_sigma_mps: float,
    iterations: int,
    turn_rate_rad_s: float = 0.0,
    tau_c: FloatArray | None = None,
    from_solutions: bool = False,
) -> tuple[FloatArray, FloatArray, TwoLegWindow]:
    """The two-leg model fitted for rows ``b`` with their changes at scans ``change[b]``
    (Levenberg-Marquardt from the one-leg solution, no change; a start that continues the
    solution stored at the change scan was measured to end in the same minima).

    :param window: the one-leg window (``n`` rows).
    :param loss: the bearing likelihood.
    :param states: ``(n, 4)`` the one-leg solutions.
    :param change: ``(n,)`` scan indices.
    :param velocity_sigma_mps: the new leg's velocity prior.
    :param iterations: most iterations of a fit.
    :param tau_c: ``(n,)`` change times minus the reference time, between the scan before
        ``change`` and it (None: the change scans' times).
    :param from_solutions: ``states`` are ``(n, 6)`` two-leg solutions to start from.
    :returns: the costs ``(n,)``, the solutions ``(n, 6)`` and the two-leg window.
    """
    two = split_window(window, change, velocity_sigma_mps, turn_rate_rad_s)
    if tau_c is not None:
        two = replace(two, tau_c=np.asarray(tau_c, dtype=np.float64))
    if from_solutions:
        starts = np.array(states, dtype=np.float64)
    else:
        starts = np.concatenate([states, np.zeros((states.shape[0], 2))], axis=1)
    fit = levenberg_marquardt(two, loss, starts, iterations, objective=two_leg_evaluate)
    return fit.cost, fit.states, two


@dataclass(frozen=True)
class LegFit:
    """The best two-leg fit of some rows.

    :param cost: ``(n,)`` its cost.
    :param change: ``(n,)`` the window scan of its change.
    :param solution: ``(n, 6)`` ``[s, d]``.
    :param window: its two-leg window (``n`` rows).
    :param spread: ``(n, 4, 4)`` the spread of the fits' states over the change scans a refit
        fitted, under their posterior: ``sum_k w_k (x_k - x_bar)(x_k - x_bar)^T``
        (:func:`_at_mean_change`), or None (a fit at one change scan).
    """

    cost: FloatArray
    change: IndexArray
    solution: FloatArray
    window: TwoLegWindow
    spread: FloatArray | None = None

    @property
    def tau_c(self) -> FloatArray:
        """``(n,)`` each fit's change time minus the window's reference time: the change scan's,
        or between the scan before :attr:`change` and it (``best_two_leg``'s
        ``mean_change``)."""
        return self.window.tau_c

    def take(self, rows: IndexArray) -> LegFit:
        """The given rows."""
        return LegFit(
            self.cost[rows],
            self.change[rows],
            self.solution[rows],
            self.window.take(rows),
            None if self.spread is None else self.spread[rows],
        )

    def fold(
        self, loss: LikelihoodModel, fisher_prior: GaussianPrior | None, velocity_sigma_mps: float
    ) -> NewLeg:
        """The new legs' priors at the fit
        (:func:`~ppf_tma.core.filters.mle_two_leg.fold_old_leg`).

        :param loss: the bearing likelihood.
        :param fisher_prior: the Fisher side of the old legs' folded prior (these rows).
        :param velocity_sigma_mps: the prior's velocity sigma per component.
        """
        return fold_old_leg(
            self.window,
            loss,
            loss.information(),
            self.solution,
            fisher_prior,
            velocity_sigma_mps,
        )


@dataclass(frozen=True)
class FitSettings:
    """How the two-leg model is fitted, and the loss the leg-change test is computed with.

    :param loss: the bearing likelihood.
    :param velocity_sigma_mps: the new leg's velocity prior per component.
    :param iterations: most Levenberg-Marquardt iterations of a fit.
    :param max_rows: most fits in one solver call (the memory of a search is that of this
        many rows, not of every candidate's).
    :param turn_rate_rad_s: the turn rate of the manoeuvre between two legs (0: the corner;
        :func:`~ppf_tma.core.filters.mle_two_leg.turn_offset`).
    :param test_loss: the loss of the test's score statistic and its confirming ratio
        (:func:`detect_leg_changes`; None: ``loss``).
    """

    loss: LikelihoodModel
    velocity_sigma_mps: float
    iterations: int
    max_rows: int = 1
    turn_rate_rad_s: float = 0.0
    test_loss: LikelihoodModel | None = None


def best_two_leg(
    window: Window,
    states: FloatArray,
    candidates: IndexArray,
    usable: BoolArray,
    settings: FitSettings,
    around: IndexArray | None = None,
    search: IndexArray = REFIT_SEARCH,
    mean_change: bool = False,
    hint: IndexArray | None = None,
) -> LegFit:
    """The two-leg model fitted over each row's candidate change scans: a coarse grid of
    :data:`LEG_GRID` of them, then around its best, halving the spacing down to
    :data:`LEG_SEARCH` (the one-leg solution has taken in the new leg's bearings, so the
    score's best can be far from the change); a row with a ``hint`` (the best of the search
    its last test made) climbs from it instead of the grid (:func:`_climb`); or, given
    ``around``, only the :data:`REFIT_SEARCH` candidates around those; the lowest cost wins.

    :param window: the window (``n`` rows).
    :param states: ``(n, 4)`` the current solutions.
    :param candidates: ``(C,)`` candidate scans.
    :param usable: ``(n, C)`` each row's.
    :param settings: the fits'.
    :param around: ``(n,)`` indices into ``candidates`` of the changes to refit around, or
        None.
    :param search: the offsets around ``around`` (default :data:`REFIT_SEARCH`).
    :param mean_change: put the change at the posterior mean change time over the last
        candidates fitted, not the lowest cost's (:func:`_at_mean_change`; the refits').
    :param hint: ``(n,)`` indices into ``candidates`` a row's search starts from (-1: the
        coarse grid), or None (the grid for every row); ignored with ``around``.
    """
    n, last = states.shape[0], candidates.size - 1
    rows = np.arange(n)
    fits = _FitCache(window, states, candidates, usable, settings)
    if around is None:
        centre = _search_centres(fits, n, last, hint)
        near = np.clip(centre[:, None] + LEG_SEARCH, 0, last)
    else:
        near = np.clip(around[:, None] + np.asarray(search, dtype=np.intp), 0, last)
    cost = fits.costs(near)
    pick = np.argmin(cost, axis=1)
    at = near[rows, pick]
    change = candidates[at]
    two = split_window(window, change, settings.velocity_sigma_mps, settings.turn_rate_rad_s)
    best = LegFit(cost[rows, pick], change, fits.solutions[rows, at], two)
    if not mean_change:
        return best
    return _at_mean_change(window, best, cost, near, candidates, usable, fits.solutions, settings)


MEAN_CHANGE_EDGE = 1e-3
"""A mean change time nearer a scan than this fraction of the interval is put on the scan
(or this far from the scan before): :func:`_at_mean_change`."""


def _at_mean_change(
    window: Window,
    best: LegFit,
    cost: FloatArray,
    near: IndexArray,
    candidates: IndexArray,
    usable: BoolArray,
    solutions: FloatArray,
    settings: FitSettings,
) -> LegFit:
    """The two-leg model fitted at each row's posterior mean change time over the candidates
    ``candidates[near]`` it was fitted at (weights ``exp(-cost)``: the costs are negative log
    posteriors, the prior over the candidates flat), between two scans (the partition at the
    scan that follows it), from the same weighted mean of their solutions; the rows whose
    mean falls where the row may not change keep ``best``.

    The change time of a long or a slow turn is poorly told by the bearings: the costs of
    neighbouring change scans differ by less than 1 and their states by hundreds of metres
    (issue 19's study, the +111 deg geometry: in 34 of 200 runs the lowest cost at the last
    scan was not the refits' choice, by 0.01-4.5).  Choosing the lowest cost makes the
    estimate jump between them; the posterior mean over them is the estimate of least mean
    square error (at the last scan the fits' posterior mean was 1.35 times the bound where
    the lowest cost was 1.55, the shipped refits 1.67: docs/studies.md, *the +111 deg
    geometry's RMS*), and one fit at the mean change time gave the same (1.35).  The fit
    carries the fits' spread under the same weights (:attr:`LegFit.spread`): the refit widens
    the old leg's fold by it (:func:`~ppf_tma.core.filters.mle_leg_steps.spread_fold`)."""
    n = near.shape[0]
    rows = np.arange(n)
    finite = np.isfinite(cost)
    low = np.where(finite, cost, np.inf).min(axis=1, keepdims=True)
    weight = np.where(finite, np.exp(-(cost - low)), 0.0)
    weight /= weight.sum(axis=1, keepdims=True)
    tau = window.tau_s
    tau_mean = np.add.reduce(weight * tau[candidates[near]], axis=1)
    start = np.einsum("rs,rsk->rk", weight, solutions[rows[:, None], near])
    scan = np.minimum(np.searchsorted(tau, tau_mean), tau.size - 1)
    index = np.minimum(np.searchsorted(candidates, scan), candidates.size - 1)
    ok = (candidates[index] == scan) & usable[rows, index] & (scan >= 1)
    # kept off the scan before (and snapped onto the scan when that near): the leg's start
    # ``t_ref + tau`` then partitions the bearings as the fit did, whatever the rounding
    before = tau[np.maximum(scan - 1, 0)]
    span = tau[scan] - before
    left = (tau[scan] - tau_mean) / np.where(span > 0.0, span, 1.0)
    tau_mean = np.where(
        left < MEAN_CHANGE_EDGE,
        tau[scan],
        tau[scan] - np.minimum(left, 1.0 - MEAN_CHANGE_EDGE) * span,
    )
    ok &= span > 0.0
    out_cost, out_change = best.cost.copy(), best.change.copy()
    out_tau, out_sol = best.tau_c.copy(), best.solution.copy()
    r = np.flatnonzero(ok)
    if r.size:
        fit_cost, fit_sol = _fit_pairs(
            window, start, scan[r], r, settings, tau_c=tau_mean[r], from_solutions=True
        )
        good = np.isfinite(fit_cost)
        r, fit_cost, fit_sol = r[good], fit_cost[good], fit_sol[good]
        out_cost[r], out_change[r], out_tau[r], out_sol[r] = (
            fit_cost,
            scan[r],
            tau_mean[r],
            fit_sol,
        )
    two = split_window(window, out_change, settings.velocity_sigma_mps, settings.turn_rate_rad_s)
    # the change time's posterior spread of the states at t_ref (the mixture's second term)
    fitted = solutions[rows[:, None], near][..., :4]
    gap = fitted - np.einsum("rs,rsk->rk", weight, fitted)[:, None]
    spread = np.einsum("rs,rsi,rsj->rij", weight, gap, gap)
    return LegFit(out_cost, out_change, out_sol, replace(two, tau_c=out_tau), spread)


Search = Generator[tuple[IndexArray, IndexArray], FloatArray, IndexArray]
"""A search of some rows (:func:`_grid`, :func:`_climb`): it yields the candidates it asks
for, ``(rows, index)`` (local to its rows), is sent their costs, and returns each row's
centre (an index into the candidates)."""


def _search_centres(fits: _FitCache, n: int, last: int, hint: IndexArray | None) -> IndexArray:
    """Every row's centre: the coarse grid's (:func:`_grid`) for the rows without a hint,
    the climb's from it (:func:`_climb`) for the others; the two searches run side by side,
    each of their steps' fits in one solver call (:meth:`_FitCache.fit`: in a batch of runs
    a call's cost is mostly its iterations, not its rows)."""
    centre = np.zeros(n, dtype=np.intp)
    hinted = np.zeros(n, dtype=bool) if hint is None else hint >= 0
    searches: list[tuple[IndexArray, Search]] = []
    if (~hinted).any():
        grid = np.flatnonzero(~hinted)
        searches.append((grid, _grid(grid.size, last)))
    if hinted.any():
        assert hint is not None
        searches.append((np.flatnonzero(hinted), _climb(hint[hinted], last)))
    asks = [next(search) for _, search in searches]
    while searches:
        asked = zip(searches, asks, strict=True)
        fits.fit([(rows[local], index) for (rows, _), (local, index) in asked])
        still, pending = [], []
        for (rows, search), (local, index) in zip(searches, asks, strict=True):
            try:
                pending.append(search.send(fits.costs(index, rows[local])))
                still.append((rows, search))
            except StopIteration as done:
                centre[rows] = done.value
        searches, asks = still, pending
    return centre


def _grid(n: int, last: int) -> Search:
    """The coarse grid's best of ``n`` rows and its refinements, halving the spacing down to
    :data:`LEG_SEARCH`'s."""
    points = np.unique(np.linspace(0, last, min(LEG_GRID, last + 1)).round())
    near = np.broadcast_to(points.astype(np.intp), (n, points.size))
    step = int(np.ceil(last / max(points.size - 1, 1)))
    every = np.arange(n)
    while True:
        cost = yield every, near
        centre = near[every, np.argmin(cost, axis=1)]
        if step <= LEG_SEARCH[-1]:
            return centre
        offsets = np.unique(np.linspace(-step, step, LEG_SEARCH.size).round())
        near = np.clip(centre[:, None] + offsets.astype(np.intp), 0, last)
        step = (step + 1) // 2  # halve the spacing around the best (a fast sonar)


def _climb(start: IndexArray, last: int) -> Search:
    """From each row's ``start``, the :data:`LEG_SEARCH` neighbourhood fitted and moved to its
    best until the best is inside it (or at the candidates' end).  A repeated alarm's search
    (the last scan's best, one bearing more) instead of the coarse grid."""
    centre = np.clip(start, 0, last)
    active = np.arange(start.size)
    for _ in range(last + 1):  # each move goes one way along a finite line of candidates
        near = np.clip(centre[active, None] + LEG_SEARCH, 0, last)
        cost = yield active, near
        best = near[np.arange(active.size), np.argmin(cost, axis=1)]
        moved = best != centre[active]
        centre[active] = best
        active = active[moved]
        if active.size == 0:
            break
    return centre


class _FitCache:
    """The two-leg fits of a search, each row's at each candidate made once (a search's
    refinements come back to candidates it fitted: the centre and the coarse grid's
    neighbours); a row's fit does not depend on the rows fitted with it, so the numbers are
    those of fitting every request afresh.

    :param window: the window (``n`` rows).
    :param states: ``(n, 4)`` the one-leg solutions the fits start from.
    :param candidates: ``(C,)`` candidate scans.
    :param usable: ``(n, C)`` each row's.
    :param settings: the fits'.
    """

    def __init__(
        self,
        window: Window,
        states: FloatArray,
        candidates: IndexArray,
        usable: BoolArray,
        settings: FitSettings,
    ) -> None:
        self.window, self.states, self.candidates = window, states, candidates
        self.usable, self.settings = usable, settings
        n = states.shape[0]
        self.done = np.zeros((n, candidates.size), dtype=bool)
        self.cost = np.full((n, candidates.size), np.inf)
        self.solutions = np.zeros((n, candidates.size, 6))

    def costs(self, index: IndexArray, of: IndexArray | None = None) -> FloatArray:
        """The costs ``(m, S)`` of rows ``of`` (``(m,)``; None: every row, in order) at the
        candidates ``candidates[index]`` (``index`` ``(m, S)``; ``inf`` where not usable),
        fitting those not fitted yet (:meth:`fit`)."""
        which = np.arange(index.shape[0]) if of is None else of
        self.fit([(which, index)])
        rows = np.repeat(which, index.shape[1])
        flat = index.reshape(-1)
        ok = np.take_along_axis(self.usable[which], index, axis=1)
        return np.where(ok, self.cost[rows, flat].reshape(index.shape), np.inf)

    def fit(self, requests: list[tuple[IndexArray, IndexArray]]) -> None:
        """Fit every pair of the requests ``(rows (m,), index (m, S))`` not fitted yet, all in
        one :func:`_fit_pairs` (``settings.max_rows`` fits per solver call): searches that
        run side by side (:func:`_search_centres`) share their solver calls."""
        rows = np.concatenate([np.repeat(r, i.shape[1]) for r, i in requests])
        flat = np.concatenate([i.reshape(-1) for _, i in requests])
        todo = ~self.done[rows, flat]
        if not todo.any():
            return
        pairs = np.unique(np.stack([rows[todo], flat[todo]], axis=1), axis=0)
        cost, fits = _fit_pairs(
            self.window, self.states, self.candidates[pairs[:, 1]], pairs[:, 0], self.settings
        )
        self.cost[pairs[:, 0], pairs[:, 1]] = cost
        self.solutions[pairs[:, 0], pairs[:, 1]] = fits
        self.done[pairs[:, 0], pairs[:, 1]] = True


def _fit_pairs(
    window: Window,
    states: FloatArray,
    change: IndexArray,
    rows: IndexArray,
    settings: FitSettings,
    tau_c: FloatArray | None = None,
    from_solutions: bool = False,
) -> tuple[FloatArray, FloatArray]:
    """:func:`two_leg_fits` of rows ``rows`` at change scans ``change`` (both ``(m,)``),
    ``settings.max_rows`` fits per call: the costs ``(m,)`` and the solutions ``(m, 6)``;
    with ``tau_c`` ``(m,)`` the change times between the scan before ``change`` and it, and
    with ``from_solutions`` ``states`` are ``(n, 6)`` two-leg solutions to start from."""
    cost, fits = np.empty(rows.size), np.empty((rows.size, 6))
    for lo in range(0, rows.size, max(settings.max_rows, 1)):
        part = slice(lo, lo + max(settings.max_rows, 1))
        cost[part], fits[part], _ = two_leg_fits(
            window.take(rows[part]),
            settings.loss,
            states[rows[part]],
            change[part],
            settings.velocity_sigma_mps,
            settings.iterations,
            settings.turn_rate_rad_s,
            None if tau_c is None else tau_c[part],
            from_solutions,
        )
    return cost, fits

"""The Levenberg-Marquardt solver of the batch maximum-likelihood TMA estimator
(:mod:`~ppf_tma.core.filters.mle`) over the cost of :mod:`~ppf_tma.core.filters.mle_cost`,
vectorised over rows (runs times starting points).

A step solves ``(N + lambda diag N) delta = -grad`` (Marquardt 1963) and is kept only if it
lowers the cost; ``lambda`` follows Nielsen's rule (Madsen, Nielsen and Tingleff, *Methods for
non-linear least squares problems*, 2004, eq. 2.21).  For a robust loss this is IRLS with a
line search by damping: the cost that decides is the robust one, not its quadratic model.
Every 4x4 system is its own LAPACK call, so a row's numbers do not depend on its batch.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from ppf_tma.core.arrays import BoolArray, FloatArray, IndexArray
from ppf_tma.core.filters.kalman_common import cholesky
from ppf_tma.core.filters.mle_cost import (
    Evaluation,
    dot,
    evaluate,
    matvec,
)
from ppf_tma.core.noise import LikelihoodModel


class Rows(Protocol):
    """What the solver needs of a window: its rows, its scans (the work of an evaluation)
    and a copy of some rows (:class:`~ppf_tma.core.filters.mle_cost.Window`, the two-leg
    window of :mod:`~ppf_tma.core.filters.mle_legs`)."""

    @property
    def rows(self) -> int:
        """``B``."""

    @property
    def scans(self) -> int:
        """Scans of an evaluation."""

    def take(self, rows: IndexArray) -> Any:
        """The given rows."""


Objective = Callable[[Any, LikelihoodModel, FloatArray], Evaluation]
"""``evaluate(window, loss, states)`` of a cost: :func:`~ppf_tma.core.filters.mle_cost.evaluate`
(the constant-velocity track) or the two-leg model of
:mod:`~ppf_tma.core.filters.mle_legs`; its window has ``rows``, ``scans`` and ``take(rows)``."""

CONVERGED_DECREASE = 1e-6
"""A row has converged when the Gauss-Newton model promises less than this decrease of the
cost (``grad^T N^-1 grad / 2``, in units of log-likelihood): the state is then within about
``1.4e-3`` standard deviations of the minimum."""
INITIAL_DAMPING = 1e-3
"""Marquardt's ``lambda`` at the start of every solve (relative to ``diag N``)."""
MAX_DAMPING = 1e12
"""A row whose damping exceeds this cannot lower its cost any more: it stops."""
WARM_STEP_SIGMAS = 0.05
"""The scan's solve (:meth:`~ppf_tma.core.filters.mle.MaximumLikelihoodFilter._solve`) stops a
row once its distance to the minimum, estimated from its last two steps, is below this many of
its standard deviations (:func:`remaining_distance`).  IRLS converges linearly (the
Student-t loss's weight is not its curvature; a weakly observable range is far from
quadratic): each step is ``c`` times the last, ``c`` 0.3-0.6 on a full 1 Hz window and up to
0.93 along an unobservable range, so the minimum is ``c / (1 - c)`` last steps away.  A 1 Hz
bearing moves the solution of a full 600-bearing window by 0.02-0.1 standard deviations:
without this rule its warm start took 4-5 evaluations of the window to reach
:data:`CONVERGED_DECREASE` (a Gauss-Newton step of 1.4e-3 standard deviations), with it
about 3.  A state 0.05 standard deviations from the minimum adds 0.25 % to its squared error,
and the next scan's warm start goes on from there, so the shortfall does not add up
(docs/benchmarks.md, "The scan's solve stops near the minimum": accuracy, NEES and leg
changes the same within their intervals)."""
MERGE_DISTANCE = 3.0
"""A row that comes within this many standard deviations of its leader (Mahalanobis, with
the leader's Gauss-Newton information) is in the leader's basin: it stops (a restart that
would only find the warm start's minimum again)."""


def spd_solve(matrix: FloatArray, rhs: FloatArray) -> tuple[FloatArray, BoolArray]:
    """Solve ``matrix x = rhs`` for stacked symmetric positive definite matrices.

    One LAPACK call per matrix (``numpy.linalg.solve`` loops over the stack, so a row's
    numbers do not depend on the others); if any matrix of the stack is singular, each is
    solved by the explicit Cholesky formulas instead, and the rows that are not positive
    definite are flagged.

    :param matrix: ``(B, n, n)``.
    :param rhs: ``(B, n)``.
    :returns: ``x`` ``(B, n)`` and the mask of the rows solved (``x`` is meaningless
        elsewhere).
    """
    try:
        with np.errstate(invalid="ignore", over="ignore"):
            out = np.asarray(np.linalg.solve(matrix, rhs[..., None])[..., 0], dtype=np.float64)
        return out, np.asarray(np.isfinite(out).all(axis=-1))
    except np.linalg.LinAlgError:
        return cholesky_solve(matrix, rhs)


def cholesky_solve(matrix: FloatArray, rhs: FloatArray) -> tuple[FloatArray, BoolArray]:
    """:func:`spd_solve` by the explicit Cholesky formulas of
    :func:`~ppf_tma.core.filters.kalman_common.cholesky` (row by row safe).

    :param matrix: ``(B, n, n)``.
    :param rhs: ``(B, n)``.
    """
    chol, ok = cholesky(matrix)
    n = matrix.shape[-1]
    with np.errstate(invalid="ignore", divide="ignore"):
        fwd = np.empty(rhs.shape)
        for i in range(n):
            acc = rhs[:, i].copy()
            for k in range(i):
                acc -= chol[:, i, k] * fwd[:, k]
            fwd[:, i] = acc / chol[:, i, i]
        out = np.empty(rhs.shape)
        for i in reversed(range(n)):
            acc = fwd[:, i].copy()
            for k in range(i + 1, n):
                acc -= chol[:, k, i] * out[:, k]
            out[:, i] = acc / chol[:, i, i]
    return out, ok & np.isfinite(out).all(axis=-1)


def spd_inverse(matrix: FloatArray) -> tuple[FloatArray, BoolArray]:
    """Inverse of stacked symmetric positive definite matrices, symmetrised, and the mask of
    the rows that are positive definite with a finite inverse.

    LAPACK's Cholesky of the whole stack checks positive definiteness at once; only when a
    matrix fails are the rows checked one by one (the explicit formulas of
    :func:`~ppf_tma.core.filters.kalman_common.cholesky`).

    :param matrix: ``(B, n, n)``.
    """
    try:
        np.linalg.cholesky(matrix)
        positive = np.asarray(np.isfinite(matrix).all(axis=(-2, -1)))
    except np.linalg.LinAlgError:
        positive = cholesky(matrix)[1]
    safe = np.where(positive[:, None, None], matrix, np.eye(matrix.shape[-1]))
    inv = np.linalg.inv(safe)
    inv = 0.5 * (inv + np.swapaxes(inv, -1, -2))
    return inv, positive & np.isfinite(inv).all(axis=(-2, -1))


def remaining_distance(step: FloatArray, previous: FloatArray) -> FloatArray:
    """The distance to the minimum after a step of length *step* that followed one of length
    *previous* (standard deviations, ``sqrt(delta^T N delta)``), if the iteration converges
    linearly: ``step c / (1 - c)`` with the ratio ``c = step / previous``; ``inf`` after a
    first step (``previous`` infinite) or a step no shorter than the last.

    :param step: ``(n,)``.
    :param previous: ``(n,)``.
    """
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = step / previous
        linear = np.isfinite(previous) & (ratio < 1.0)
        return np.where(linear, step * ratio / (1.0 - ratio), np.inf)


# -- the solver -----------------------------------------------------------------------------


@dataclass(frozen=True)
class Solution:
    """What :func:`levenberg_marquardt` found.

    :param states: ``(B, 4)``.
    :param cost: ``(B,)`` (``inf`` for a start whose cost was not finite).
    :param iterations: iterations of the longest row.
    :param row_iterations: iterations of each row ``(B,)``.
    :param residuals: bearing residuals evaluated (rows times scans, summed over the
        evaluations): the solve's work.
    """

    states: FloatArray
    cost: FloatArray
    iterations: int
    row_iterations: npt.NDArray[np.int64]
    residuals: int


def levenberg_marquardt(
    window: Rows,
    loss: LikelihoodModel,
    starts: FloatArray,
    iterations: int | npt.NDArray[np.int64],
    leaders: IndexArray | None = None,
    objective: Objective = evaluate,
    step_sigmas: float = 0.0,
) -> Solution:
    """Minimise the cost of every row from its start; each row has its own damping and stops
    on its own (converged, stalled, out of iterations, or merged into its leader), so its
    numbers depend only on its own rows'.

    :param window: the window (``B`` rows).
    :param loss: the bearing likelihood.
    :param starts: starting states ``(B, 4)``.
    :param iterations: most cost evaluations after the first: one for every row, or per row
        ``(B,)``.
    :param leaders: for each row, the row it is compared with (itself for a leader): a row
        within :data:`MERGE_DISTANCE` of its leader stops (None: no merging).
    :param objective: the cost (default: the constant-velocity track's); its unknowns have
        the dimension of ``starts``.
    :param step_sigmas: a row also stops once its last two steps put it within this many of
        its standard deviations of the minimum (:func:`remaining_distance`; 0: only
        :data:`CONVERGED_DECREASE` stops it; the scan's solve: :data:`WARM_STEP_SIGMAS`).
    """
    states = np.array(starts, dtype=np.float64)
    ev = objective(window, loss, states)
    cost, gradient, normal = ev.cost, ev.gradient, ev.normal
    total = window.rows
    residuals = total * window.scans
    damping = np.full(total, INITIAL_DAMPING)
    growth = np.full(total, 2.0)
    limits = np.broadcast_to(np.asarray(iterations, dtype=np.int64), (total,))
    active = np.isfinite(cost) & (limits > 0)
    row_iterations = np.zeros(total, dtype=np.int64)
    identity = np.eye(states.shape[1])
    # a row compared with another (merging): none when every row leads itself
    merging = leaders is not None and bool((leaders != np.arange(total)).any())
    last_step = np.full(total, np.inf)  # each row's last accepted step, standard deviations
    done = 0
    # the selections below are skipped where they would keep every row (the same numbers)
    while active.any():
        rows = np.flatnonzero(active)
        n_r, g_r = (normal, gradient) if rows.size == total else (normal[rows], gradient[rows])
        # one LAPACK call: the undamped system (the Newton decrement: has the row converged?)
        # and the damped one (the step); the diagonal times 1 + lambda, the rest times 1 (a
        # finite lambda: the same numbers as np.where, without its cost)
        damped = n_r * (1.0 + damping[rows, None, None] * identity)
        both, solved = spd_solve(np.concatenate([n_r, damped]), np.concatenate([g_r, -g_r]))
        newton, step = both[: rows.size], both[rows.size :]
        decrement = 0.5 * dot(g_r, newton)
        moving = solved[rows.size :] & ~(
            solved[: rows.size] & (decrement >= 0.0) & (decrement <= CONVERGED_DECREASE)
        )
        if not moving.all():
            active[rows[~moving]] = False
            rows, n_r, g_r, step = rows[moving], n_r[moving], g_r[moving], step[moving]
            if rows.size == 0:
                break
        row_iterations[rows] += 1
        step_squared = dot(step, matvec(n_r, step))  # the step in standard deviations, squared
        promised = -dot(g_r, step) - 0.5 * step_squared
        trial = states[rows] + step
        ev = objective(window if rows.size == total else window.take(rows), loss, trial)
        residuals += rows.size * window.scans
        with np.errstate(invalid="ignore"):
            decrease = cost[rows] - ev.cost
            better = np.isfinite(ev.cost) & (decrease > 0.0)
            positive = promised > 0.0
            # the gain ratio, used only where better (np.where only where it changes a number)
            ratio = decrease / (promised if positive.all() else np.where(positive, promised, 1.0))
        if better.all():
            kept = rows
            states[kept], cost[kept] = trial, ev.cost
            gradient[kept], normal[kept] = ev.gradient, ev.normal
            # Nielsen's rule: shrink lambda by up to 3 after a good step
            damping[kept] *= np.maximum(1.0 / 3.0, 1.0 - (2.0 * ratio - 1.0) ** 3)
            growth[kept] = 2.0
            if step_sigmas > 0.0:
                length = np.sqrt(step_squared)
                near = remaining_distance(length, last_step[kept]) <= step_sigmas
                active[kept[near]] = False
                last_step[kept] = length
        else:
            kept, lost = rows[better], rows[~better]
            states[kept], cost[kept] = trial[better], ev.cost[better]
            gradient[kept], normal[kept] = ev.gradient[better], ev.normal[better]
            # Nielsen's rule: shrink lambda by up to 3 after a good step, double its growth
            # after each bad one.
            damping[kept] *= np.maximum(1.0 / 3.0, 1.0 - (2.0 * ratio[better] - 1.0) ** 3)
            growth[kept] = 2.0
            if step_sigmas > 0.0:
                length = np.sqrt(step_squared[better])
                near = remaining_distance(length, last_step[kept]) <= step_sigmas
                active[kept[near]] = False
                last_step[kept] = length
            damping[lost] *= growth[lost]
            growth[lost] *= 2.0
            active[lost] = damping[lost] <= MAX_DAMPING
        active &= row_iterations < limits
        if merging:
            assert leaders is not None
            followers = kept[leaders[kept] != kept]
            if followers.size:
                lead = leaders[followers]
                gap = states[followers] - states[lead]
                merged = dot(gap, matvec(normal[lead], gap)) < MERGE_DISTANCE**2
                active[followers[merged]] = False
        done += 1
    return Solution(states, cost, done, row_iterations, residuals)

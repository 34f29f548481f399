"""Leg changes of the batch estimator (:mod:`~ppf_tma.core.filters.mle`): the test of a change
of velocity (its score statistic over the change time and the confirming two-leg ratio) and
the decision that re-segments a window; the search for the change time is
:mod:`~ppf_tma.core.filters.mle_leg_search`, the two-leg model, its turn and the fold of the
old leg :mod:`~ppf_tma.core.filters.mle_two_leg`.

**The score statistic.**  At the one-leg solution (``d = 0``) Rao's efficient score for
``d`` at candidate ``t_c`` is ``g = B^T (grad_old - N_old N^-1 grad)`` with information
``F = B^T (N_old - N_old N^-1 N_old) B`` (``N`` the expected Fisher information of every
term, ``N_old`` of the old ones; ``grad`` the cost's gradient, ~0 at the solution);
``T(t_c) = g^T F^-1 g`` is chi-square with 2 degrees of freedom when the target did not
change its velocity at ``t_c`` (Rao 1948; the locally most powerful test, asymptotically the
generalised likelihood ratio ``2 (C_one - C_two)``).  With the robust losses the score uses
``psi = rho'`` (bounded: a spurious bearing moves it by at most ``psi``'s maximum) and the
information the loss's expected information (:meth:`~ppf_tma.core.noise.NoiseModel.\
information`).  Every candidate of a window comes from one pass: prefix sums over the scans
(:func:`leg_scores`).  Maximised over the change time this is the GLR test of a manoeuvre
with unknown onset (Willsky and Jones, IEEE Trans. AC 21(1), 1976; compared with CUSUM and
others for target manoeuvres by Ru, Jilkov, Li and Bashi, IEEE Trans. AES 45(2), 2009).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ppf_tma.core.arrays import BoolArray, FloatArray, IndexArray
from ppf_tma.core.filters.mle_cost import (
    MIN_RANGE_M,
    GaussianPrior,
    Window,
    evaluate,
    matvec,
    range_prior_information,
    range_prior_terms,
    relative_positions,
    score_moments,
)
from ppf_tma.core.filters.mle_leg_search import FitSettings, LegFit, best_two_leg
from ppf_tma.core.filters.mle_solver import MERGE_DISTANCE, levenberg_marquardt, spd_inverse
from ppf_tma.core.filters.mle_two_leg import NewLeg, old_states
from ppf_tma.core.noise import LikelihoodModel

FOLDED_PRIOR_TEST_WEIGHT = 0.1
"""The weight of the window's folded prior in the score statistic (:func:`leg_scores`) of a
run whose current leg's own oldest bearings were folded into it (the window overflowed:
``mle_window_scans`` 600 is 10 minutes at 1 Hz).  The fold was linearised at the estimate of
its time; after the ownship's manoeuvre the estimate moves, the fold no longer agrees with the
newest bearings, and the statistic took that for a change of velocity at the oldest
candidates (issue 19's encounter at 1 Hz, Student-t nu = 3 bearings, 30 runs: 6 false leg
changes, 1 with the whole track in the window, 1 at 0.1 and at 0.01; 40-s tracks shorter than
the window's 7200 s never fold, so this never applies to them; docs/filters.md, *at 1 Hz*).
The two-leg ratio that confirms an alarm keeps the prior whole."""


def _prior_parts(
    window: Window, states: FloatArray, prior_weight: FloatArray | None = None
) -> tuple[FloatArray, FloatArray]:
    """Gradient ``(B, 4)`` and information ``(B, 4, 4)`` of the range prior and the folded prior
    (the terms that belong to the oldest leg of the window), the latter's times
    ``prior_weight`` ``(B,)`` (None: 1)."""
    rows = states.shape[0]
    grad = np.zeros((rows, 4))
    info = np.zeros((rows, 4, 4))
    if window.range_prior is not None:
        _, g0, _ = range_prior_terms(window.range_prior, states)
        grad, info = grad + g0, info + range_prior_information(window.range_prior, states)
    if window.prior is not None:
        prior_info = window.prior.information
        if prior_weight is not None:
            prior_info = prior_info * prior_weight[:, None, None]
        grad = grad + matvec(prior_info, states - window.prior.mean)
        info = info + prior_info
    return grad, info


@dataclass(frozen=True)
class LegScores:
    """The score statistic of a change of velocity at every candidate time.

    :param statistic: ``(B, C)`` (0 where a candidate is not valid for a row).
    :param candidates: ``(C,)`` scan indices ``m``: the change at scan ``m``'s time.
    """

    statistic: FloatArray
    candidates: IndexArray

    def best(self) -> tuple[FloatArray, IndexArray]:
        """Every row's largest statistic ``(B,)`` and the index into :attr:`candidates` of
        where it is ``(B,)``."""
        where = np.argmax(self.statistic, axis=1)
        return self.statistic[np.arange(self.statistic.shape[0]), where], where


def leg_scores(
    window: Window,
    loss: LikelihoodModel,
    states: FloatArray,
    candidates: IndexArray,
    valid: BoolArray,
    prior_weight: FloatArray | None = None,
) -> LegScores:
    """Rao's score statistic for a change of velocity at the time of each candidate scan
    (module doc), for every row of the window.

    Every sum over the old terms comes from one prefix sum over the scans of 13 per-bearing
    products (``{hx^2, hx hy, hy^2} x {1, tau, tau^2}`` of the information and
    ``{psi hx, psi hy} x {1, tau}`` of the score, along the contiguous last axis: a row's
    numbers do not depend on its batch); ``B``'s structure is written out, so no 4 x 4
    product is formed per candidate.

    :param window: the window (``B`` rows, the current leg's terms).
    :param loss: the bearing likelihood.
    :param states: the one-leg solutions ``(B, 4)``.
    :param candidates: scan indices ``(C,)``, increasing.
    :param valid: ``(B, C)`` the candidates each row may change at.
    :param prior_weight: ``(B,)`` the weight of the window's folded prior in the statistic
        (:data:`FOLDED_PRIOR_TEST_WEIGHT`; None: 1).
    """
    x, y = relative_positions(window, states)
    r = np.arctan2(y * window.sin_z - x * window.cos_z, x * window.sin_z + y * window.cos_z)
    u = r * window.inv_sigma
    _, w = loss.rho_and_weight(u)
    r2 = np.maximum(x * x + y * y, MIN_RANGE_M**2)
    hx = np.divide(y, r2)
    hy = -np.divide(x, r2)
    info = loss.information() * window.present_information
    psi = window.present * w * u * window.inv_sigma  # the cost's derivative is -psi H
    tau = window.tau_s
    rows, scans = x.shape
    terms = np.empty((rows, 13, scans + 1))
    terms[:, :, 0] = 0.0
    ix, iy = info * hx, info * hy
    for i, base in enumerate((ix * hx, ix * hy, iy * hy)):
        terms[:, 3 * i, 1:] = base
        terms[:, 3 * i + 1, 1:] = base * tau
        terms[:, 3 * i + 2, 1:] = base * (tau * tau)
    gx, gy = -psi * hx, -psi * hy
    terms[:, 9, 1:], terms[:, 10, 1:] = gx, gx * tau
    terms[:, 11, 1:], terms[:, 12, 1:] = gy, gy * tau
    sums = np.cumsum(terms, axis=-1)  # (B, 13, K + 1): column m sums the scans before m
    g_prior, n_prior = _prior_parts(window, states, prior_weight)
    n_all = _normal(sums[:, :9, -1]) + n_prior
    g_all = sums[:, 9:, -1][:, [0, 1, 2, 3]] + g_prior
    n_inv, ok = spd_inverse(n_all)
    t_c = tau[candidates][None, :]
    w_all = matvec(n_inv, g_all)[:, None]  # N^-1 grad
    # the old side's sums (prefix, with the priors) and the new side's (suffix, summed from
    # the newest scan back so a short new leg is not a difference of two long sums)
    at_old = sums[:, :, candidates]  # (B, 13, C)
    at_new = np.cumsum(terms[:, :, :0:-1], axis=-1)[:, :, ::-1][:, :, candidates]
    old = _efficient(
        _normal(np.moveaxis(at_old[:, :9], 1, -1)) + n_prior[:, None],
        np.moveaxis(at_old[:, 9:], 1, -1) + g_prior[:, None],
        t_c,
        n_inv,
        w_all,
    )
    new = _efficient(
        _normal(np.moveaxis(at_new[:, :9], 1, -1)),
        np.moveaxis(at_new[:, 9:], 1, -1),
        t_c,
        n_inv,
        w_all,
    )
    # F = B^T (N_old - N_old N^-1 N_old) B = B^T (N_new - N_new N^-1 N_new) B and
    # g = B^T (grad_old - N_old N^-1 grad) = -B^T (grad_new - N_new N^-1 grad): the same in
    # exact arithmetic; each side's form loses the digits of its first term against F, so
    # each candidate takes the side whose B^T N B is smaller (a leg of a few seconds at 1 Hz
    # beside a window and a folded prior of hours: the old side's form lost every digit,
    # statistics of 100 where the exact value was 0.4)
    use_new = new[5] < old[5]
    f00, f01, f11, g0, g1 = (
        np.where(use_new, n, o) for n, o in zip(new[:5], old[:5], strict=True)
    )
    det = f00 * f11 - f01 * f01
    keep = valid & ok[:, None] & (det > 0.0) & (f00 > 0.0)
    safe = np.where(keep, det, 1.0)
    with np.errstate(invalid="ignore", over="ignore"):
        quad = (f11 * g0 * g0 - 2.0 * f01 * g0 * g1 + f00 * g1 * g1) / safe
    statistic = np.where(keep & np.isfinite(quad), quad, 0.0)
    return LegScores(statistic, np.asarray(candidates, dtype=np.intp))


def _efficient(
    n_side: FloatArray, g_side: FloatArray, t_c: FloatArray, n_inv: FloatArray, w_all: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """The efficient information ``F = B^T (N_s - N_s N^-1 N_s) B`` (``f00, f01, f11``) and
    score ``B^T (g_s - N_s N^-1 grad)`` (``g0, g1``) of a velocity change from one side's sums
    (:func:`leg_scores`), each ``(B, C)``, and the trace of ``B^T N_s B``, the size whose
    digits the difference loses.

    :param n_side: ``(B, C, 4, 4)`` the side's information at each candidate.
    :param g_side: ``(B, C, 4)`` its gradient.
    :param t_c: ``(1, C)`` the candidates' times.
    :param n_inv: ``(B, 4, 4)`` ``N^-1`` of every term.
    :param w_all: ``(B, 1, 4)`` ``N^-1 grad``.
    """
    # M = N_s B (B, C, 4, 2): B's columns are -tau e0 + e1 and -tau e2 + e3
    m0 = n_side[..., :, 1] - t_c[..., None] * n_side[..., :, 0]
    m1 = n_side[..., :, 3] - t_c[..., None] * n_side[..., :, 2]
    q0 = matvec(n_inv[:, None], m0)  # N^-1 M
    q1 = matvec(n_inv[:, None], m1)
    b00, b11 = m0[..., 1] - t_c * m0[..., 0], m1[..., 3] - t_c * m1[..., 2]
    f00 = b00 - np.add.reduce(m0 * q0, axis=-1)
    f01 = m1[..., 1] - t_c * m1[..., 0] - np.add.reduce(m0 * q1, axis=-1)
    f11 = b11 - np.add.reduce(m1 * q1, axis=-1)
    g0 = g_side[..., 1] - t_c * g_side[..., 0] - np.add.reduce(m0 * w_all, axis=-1)
    g1 = g_side[..., 3] - t_c * g_side[..., 2] - np.add.reduce(m1 * w_all, axis=-1)
    return f00, f01, f11, g0, g1, np.abs(b00) + np.abs(b11)


def _normal(sums: FloatArray) -> FloatArray:
    """The 4 x 4 information ``(..., 4, 4)`` from the 9 sums ``(..., 9)`` of
    ``{hx^2, hx hy, hy^2} x {1, tau, tau^2}`` (``H = [hx, hx tau, hy, hy tau]``)."""
    out = np.empty((*sums.shape[:-1], 4, 4))
    xx, xxt, xxtt = sums[..., 0], sums[..., 1], sums[..., 2]
    xy, xyt, xytt = sums[..., 3], sums[..., 4], sums[..., 5]
    yy, yyt, yytt = sums[..., 6], sums[..., 7], sums[..., 8]
    out[..., 0, 0], out[..., 0, 1], out[..., 1, 1] = xx, xxt, xxtt
    out[..., 0, 2], out[..., 0, 3], out[..., 1, 2], out[..., 1, 3] = xy, xyt, xyt, xytt
    out[..., 2, 2], out[..., 2, 3], out[..., 3, 3] = yy, yyt, yytt
    for i, j in ((1, 0), (2, 0), (3, 0), (2, 1), (3, 1), (3, 2)):
        out[..., i, j] = out[..., j, i]
    return out


# -- the decision and the re-segmentation ---------------------------------------------------


def leg_candidates(
    present: FloatArray,
    times_s: FloatArray,
    leg_start_s: FloatArray,
    detected: BoolArray,
    min_scans: int,
    since_s: float = -math.inf,
) -> tuple[IndexArray, BoolArray]:
    """The scans a leg change may be tested at: every scan of a run's current leg from
    ``since_s`` on with at least ``min_scans`` bearings of the leg before it and from it on,
    in the detected runs.

    :param present: ``(R, K)`` the window's bearings (1 present, 0 missed).
    :param times_s: ``(K,)`` their times.
    :param leg_start_s: ``(R,)`` each run's current leg start.
    :param detected: ``(R,)`` the runs with a bearing this scan.
    :param min_scans: bearings each side at least.
    :param since_s: the earliest change time (the test's horizon).
    :returns: the candidate scans ``(C,)`` (any run's) and ``(R, C)`` which are each run's.
    """
    in_leg = times_s[None, :] >= leg_start_s[:, None]
    mine = present * in_leg
    before = np.cumsum(mine, axis=1) - mine
    after = np.cumsum(mine[:, ::-1], axis=1)[:, ::-1]
    valid = (before >= min_scans) & (after >= min_scans) & in_leg & detected[:, None]
    valid &= (times_s >= since_s)[None, :]
    candidates = np.flatnonzero(valid.any(axis=0))
    return candidates, valid[:, candidates]


@dataclass(frozen=True)
class LegChange:
    """Accepted leg changes.

    :param runs: ``(n,)`` the rows (runs) that changed.
    :param change: ``(n,)`` the window scan each change is at.
    :param states: ``(n, 4)`` their new-leg states (the two-leg fits').
    :param new_leg: the priors their new legs start from.
    :param statistic: ``(n,)`` the score statistic that raised the alarm.
    :param ratio: ``(n,)`` the two-leg likelihood ratio ``2 (C_one - C_two)``.
    :param old_states: ``(n, 4)`` the two-leg fits' old-leg states
        (:func:`~ppf_tma.core.filters.mle_two_leg.old_states`).
    """

    runs: IndexArray
    change: IndexArray
    states: FloatArray
    new_leg: NewLeg
    statistic: FloatArray
    ratio: FloatArray
    old_states: FloatArray

    def take(self, keep: IndexArray) -> LegChange:
        """The changes ``keep`` (indices into these) only."""
        leg = self.new_leg
        return LegChange(
            self.runs[keep],
            self.change[keep],
            self.states[keep],
            NewLeg(leg.prior.take(keep), leg.fisher.take(keep), leg.ok[keep]),
            self.statistic[keep],
            self.ratio[keep],
            self.old_states[keep],
        )


@dataclass(frozen=True)
class LegTest:
    """The leg-change test of some rows under the test loss (:func:`leg_test`).

    :param statistic: ``(B,)`` each row's largest score statistic over the change time.
    :param ratio_scale: ``(B,)`` what a two-leg cost drop ``2 (C_one - C_two)`` under the test
        loss is multiplied by to be the test's ratio (1 under the filter's own loss).
    """

    statistic: FloatArray
    ratio_scale: FloatArray

    def take(self, rows: IndexArray) -> LegTest:
        """The given rows."""
        return LegTest(self.statistic[rows], self.ratio_scale[rows])


def leg_test(
    window: Window,
    states: FloatArray,
    candidates: IndexArray,
    valid: BoolArray,
    settings: FitSettings,
    prior_weight: FloatArray | None = None,
) -> LegTest:
    """The score statistic of a leg change, each row's largest over the candidates, under the
    test loss :attr:`FitSettings.test_loss` (:func:`leg_scores`), at the one-leg solutions of
    the filter's loss.

    Under the filter's own loss it is :func:`leg_scores`'s.  Under another loss the score is
    Neyman's C(alpha) statistic (the efficient score at a consistent estimate that is not the
    test loss's root: :func:`leg_scores` projects the full gradient out) normalised by the
    variance the noise gives the score, the window's ``E[psi^2]`` at the solutions
    (:func:`~ppf_tma.core.filters.mle_cost.score_moments`) instead of the loss's model
    information: chi-square with 2 degrees of freedom at each candidate whatever the noise
    (Huber's score of Student-t bearings has 1.7 times the model's variance at ``c = 3``).
    The ratio of an M-estimator's fits is scaled by ``E[psi'] / E[psi^2]`` (the drop in
    dispersion test, Ronchetti 1982; Heritier and Ronchetti, JASA 89, 1994).

    :param window: the window (``B`` rows).
    :param states: ``(B, 4)`` the one-leg solutions.
    :param candidates: ``(C,)`` candidate scans.
    :param valid: ``(B, C)`` each row's.
    :param settings: the test loss and the fits'.
    :param prior_weight: ``(B,)`` the folded prior's weight in the statistic (:func:`leg_scores`).
    """
    test = settings.test_loss
    if test is None:
        scores = leg_scores(window, settings.loss, states, candidates, valid, prior_weight)
        return LegTest(scores.best()[0], np.ones(states.shape[0]))
    best, _ = leg_scores(window, test, states, candidates, valid, prior_weight).best()
    slope, psi2 = score_moments(window, test, states)
    return LegTest(best * (test.information() / psi2), slope / psi2)


def test_ratio(
    window: Window,
    states: FloatArray,
    candidates: IndexArray,
    usable: BoolArray,
    test: LegTest,
    settings: FitSettings,
    hint: IndexArray | None = None,
) -> tuple[FloatArray, IndexArray]:
    """The test's two-leg ratio ``2 (C_one - C_two)`` of each row under the test loss, scaled
    (:class:`LegTest`): the one-leg fit refitted under the test loss from ``states``, the
    two-leg model fitted under it over the candidates (:func:`best_two_leg`).  The two-leg cost
    includes the new leg's velocity prior (the posterior ratio: without it, measured, more
    runs were lost after a turn).

    :param window: the window (``n`` rows).
    :param states: ``(n, 4)`` the one-leg solutions of the filter's loss.
    :param candidates: ``(C,)`` candidate scans.
    :param usable: ``(n, C)`` each row's.
    :param test: the rows' :func:`leg_test`.
    :param settings: the test loss and the fits'.
    :param hint: ``(n,)`` where each row's search starts (:func:`best_two_leg`), or None.
    :returns: the ratios ``(n,)`` and the window scans of the best changes ``(n,)``.
    """
    loss = settings.test_loss
    assert loss is not None, "the filter's own loss: detect_leg_changes reuses its fit"
    one = levenberg_marquardt(window, loss, states, settings.iterations)
    fit = best_two_leg(
        window, one.states, candidates, usable, replace(settings, loss=loss), hint=hint
    )
    return np.asarray(2.0 * (one.cost - fit.cost) * test.ratio_scale), fit.change


@dataclass(frozen=True)
class LegAlarms:
    """What a leg-change test found (:func:`detect_leg_changes`).

    :param change: the accepted changes, or None.
    :param unconfirmed: ``(R,)`` the window scan of the two-leg search's best for each run
        whose alarm the ratio did not confirm (-1: no such alarm): the next test's search of
        the run starts there (``hint`` of :func:`best_two_leg`).
    """

    change: LegChange | None
    unconfirmed: IndexArray


def _two_leg_ratio(
    window: Window,
    states: FloatArray,
    candidates: IndexArray,
    usable: BoolArray,
    test: LegTest,
    settings: FitSettings,
    hint: IndexArray | None = None,
) -> tuple[FloatArray, LegFit | None, IndexArray]:
    """The test's two-leg ratio ``2 (C_one - C_two)`` of each row at the one-leg solutions
    ``states`` (:func:`test_ratio` under a test loss of its own), under the filter's own loss
    the best two-leg fit it was taken with (None under a test loss), and the window scans of
    the searches' best changes; the searches start from ``hint`` (:func:`best_two_leg`)."""
    if settings.test_loss is not None:
        ratio, best = test_ratio(window, states, candidates, usable, test, settings, hint)
        return ratio, None, best
    fit = best_two_leg(window, states, candidates, usable, settings, hint=hint)
    # the posterior ratio: the two-leg cost includes the new leg's velocity prior, which
    # costs a change |v|^2 / sigma_v^2 (without it, measured: more runs lost after a turn)
    return 2.0 * (evaluate(window, settings.loss, states).cost - fit.cost), fit, fit.change


def confirmed_from_previous(
    window: Window,
    states: FloatArray,
    previous: FloatArray,
    candidates: IndexArray,
    usable: BoolArray,
    threshold: float,
    test: LegTest,
    settings: FitSettings,
) -> BoolArray:
    """Whether each row's leg change, found at the one-leg solution ``states``, is found from
    the previous scan's solution ``previous`` too: the one-leg model fitted from it (the
    filter's loss); where that ends in the basin of ``states`` (within
    :data:`~ppf_tma.core.filters.mle_solver.MERGE_DISTANCE` standard deviations, the same
    rule as the solver's merging) the change is confirmed as it is; where it ends in another
    basin, the two-leg ratio taken from it must exceed ``threshold`` too.

    A spurious newest bearing can move the one-leg solution to another basin (on a young track
    range is still barely observed: a solution near the ownship explains the bearing); at that
    solution the old bearings fit badly, the score test fires, and a two-leg fit that explains
    the spurious bearing by a new leg (a change inside the ownship's only manoeuvre, where
    neither leg's range is observed) beats it (the paper scenario, 5 % spurious bearings,
    seed 1 run 334: accepted at scan 25, the track never observable again, diverged).  From the
    previous basin the same data show no change.  A real turn does (docs/filters.md,
    *a change the previous solution does not show*).

    :param window: the window (``n`` rows).
    :param states: ``(n, 4)`` the one-leg solutions the change was found at.
    :param previous: ``(n, 4)`` the previous scan's solutions moved to this scan.
    :param candidates: ``(C,)`` candidate scans.
    :param usable: ``(n, C)`` each row's.
    :param threshold: the test's threshold.
    :param test: the rows' :func:`leg_test`.
    :param settings: the fits' and the test loss.
    """
    one = levenberg_marquardt(window, settings.loss, previous, settings.iterations)
    normal = evaluate(window, settings.loss, states).normal
    gap = one.states - states
    same = np.add.reduce(gap * matvec(normal, gap), axis=-1) < MERGE_DISTANCE**2
    confirmed = same.copy()
    other = np.flatnonzero(~same & np.isfinite(one.cost))
    if other.size:
        ratio, _, _ = _two_leg_ratio(
            window.take(other),
            one.states[other],
            candidates,
            usable[other],
            test.take(other),
            settings,
        )
        confirmed[other] = np.isfinite(ratio) & (ratio > threshold)
    return confirmed


def revisit_ratio(
    window: Window,
    states: FloatArray,
    restarts: FloatArray,
    candidates: IndexArray,
    usable: BoolArray,
    two_leg_cost: FloatArray,
    settings: FitSettings,
) -> tuple[FloatArray, FloatArray]:
    """The two-leg ratio ``2 (C_one - C_two)`` of an accepted change at its refit, over the
    previous leg and the current one (the refit's window), and the one-leg solutions it is
    taken against: the one-leg model fitted over both legs from the current solutions and from
    ``restarts`` (the lowest cost wins; :func:`~ppf_tma.core.filters.mle_solver.\
levenberg_marquardt` merges a start into the current solution's basin), the refit's cost
    ``two_leg_cost`` the two-leg side under the filter's loss; under a test loss of its own
    the ratio is :func:`test_ratio`'s from the one-leg solutions.

    A change accepted on a young track before its range was observed (the ownship's
    manoeuvre not yet over) can be a false alarm that the bearings after it no longer
    support: the one-leg solution then wandered, its old bearings fitted badly and a two-leg
    fit beat it (the paper scenario, nu = 5, seed 2019 run 58, accepted at scan 24, the track
    1.1-1.6 km off to the end).  By the refit (the new leg's bearings doubled) the range is
    observed, and one leg over both explains the bearings as well as two: the change is
    withdrawn when this ratio is not above the test's threshold (docs/filters.md, *a change
    withdrawn at its refit*).

    :param window: the window of both legs (``n`` rows, the previous leg's prior).
    :param states: ``(n, 4)`` the current solutions (on the new leg).
    :param restarts: ``(n, M, 4)`` more starts of the one-leg fit.
    :param candidates: ``(C,)`` candidate change scans.
    :param usable: ``(n, C)`` each row's.
    :param two_leg_cost: ``(n,)`` the refit's two-leg cost (the filter's loss).
    :param settings: the fits' and the test loss.
    :returns: the ratios ``(n,)`` and the one-leg solutions ``(n, 4)``.
    """
    n, fresh = states.shape[0], restarts.shape[1]
    starts = np.concatenate([states[:, None], restarts], axis=1).reshape(-1, 4)
    rows = np.repeat(np.arange(n), 1 + fresh)
    leaders = rows * (1 + fresh)
    one = levenberg_marquardt(
        window.take(rows), settings.loss, starts, settings.iterations, leaders
    )
    cost = one.cost.reshape(n, 1 + fresh)
    best = np.argmin(np.where(np.isfinite(cost), cost, np.inf), axis=1)
    one_leg = one.states.reshape(n, 1 + fresh, 4)[np.arange(n), best]
    if settings.test_loss is None:
        return 2.0 * (cost[np.arange(n), best] - two_leg_cost), one_leg
    test = leg_test(window, one_leg, candidates, usable, settings)
    ratio, _ = test_ratio(window, one_leg, candidates, usable, test, settings)
    return ratio, one_leg


TAIL_BEARINGS = 4
"""The newest bearings of a leg that raise an alarm (:func:`tail_alarms`) when they all lie
beyond :data:`TAIL_SIGMAS` on one side of the one-leg solution."""
TAIL_SIGMAS = 8.0
"""How far (standard deviations) each of the :data:`TAIL_BEARINGS` newest bearings lies on one
side of the one-leg solution for a tail alarm (:func:`tail_alarms`): where the Student-t
``nu = 3`` loss's ``psi`` has fallen to 0.42 of its peak, past what the score test sees.  At 3
sigma the alarm also fired inside the study's 222-s turns, before the arc had ended, and put
the change early (geometry-8 under t8: 1.31 -> 1.54 times the bound, median NEES 5.0 -> 9.3);
at 8 those cells are as before within their intervals (docs/filters.md, *a turn the score
test does not see*)."""


def tail_alarms(window: Window, states: FloatArray) -> BoolArray:
    """The rows whose :data:`TAIL_BEARINGS` newest bearings all lie more than
    :data:`TAIL_SIGMAS` standard deviations on one side of the one-leg solution ``(B,)``.

    The score statistic (:func:`leg_scores`) is local: it weighs each residual by the loss's
    ``psi``, which for the Student-t loss redescends (``nu = 3``: its largest at 1.7 sigma, a
    residual of 10 sigma weighs a fifth of that).  A turn whose first bearings after it were
    spurious, or that the test missed while its residuals were 2-4 sigma, is then never
    seen: the one-leg solution stays on the old leg, the new leg's residuals grow past the
    loss's peak and the statistic falls (issue 19's study, the +111 deg geometry under 10 %
    spurious bearings, run 34: the statistic 6-8 while the error grew by 165 m a scan to
    7.7 km; docs/filters.md, *a turn the score test does not see*).  The newest bearings all
    on one side, far out, are what such a turn leaves, and what independent outliers rarely
    do (four in a row beyond 8 sigma on one side: ``2 (p / 2)^4``, below ``1e-5`` a test at
    10 % spurious bearings); the two-leg ratio, a cost and not a score (the loss grows with
    the residual, it does not redescend), confirms it as it does the statistic's alarms.

    :param window: the window (``B`` rows, the current leg's terms).
    :param states: ``(B, 4)`` the one-leg solutions.
    """
    x, y = relative_positions(window, states)
    r = np.arctan2(y * window.sin_z - x * window.cos_z, x * window.sin_z + y * window.cos_z)
    u = r * window.inv_sigma
    present = window.present > 0.0
    newest = present & (np.cumsum(present[:, ::-1], axis=1)[:, ::-1] <= TAIL_BEARINGS)
    enough = np.add.reduce(newest, axis=1) == TAIL_BEARINGS
    above = np.all(~newest | (u > TAIL_SIGMAS), axis=1)
    below = np.all(~newest | (u < -TAIL_SIGMAS), axis=1)
    return np.asarray(enough & (above | below))


def detect_leg_changes(
    window: Window,
    states: FloatArray,
    candidates: IndexArray,
    valid: BoolArray,
    threshold: float,
    fisher_prior: GaussianPrior | None,
    settings: FitSettings,
    previous: FloatArray | None = None,
    hint: IndexArray | None = None,
    prior_weight: FloatArray | None = None,
) -> LegAlarms:
    """The leg changes of a window: the score statistic at every candidate change scan
    (:func:`leg_test`); where its largest exceeds ``threshold``, or the newest bearings all lie
    far on one side of the one-leg solution (:func:`tail_alarms`), the two-leg model is fitted
    over the leg (:func:`best_two_leg`, from ``hint`` where a run has one), and the change is
    accepted when the two-leg ratio ``2 (C_one - C_two)`` (:func:`test_ratio` under a test
    loss of its own) exceeds ``threshold`` too, and, given the previous scan's solutions, the
    change is found from them as well (:func:`confirmed_from_previous`); the accepted rows'
    two-leg fits under the filter's loss and their old legs folded there
    (:func:`~ppf_tma.core.filters.mle_two_leg.fold_old_leg`).

    :param window: the window (every run's row).
    :param states: ``(R, 4)`` the one-leg solutions.
    :param candidates: ``(C,)`` candidate scans (:func:`leg_candidates`).
    :param valid: ``(R, C)`` each run's.
    :param threshold: the test's threshold.
    :param fisher_prior: the Fisher side of the folded prior (every run's) or None.
    :param settings: how the two-leg model is fitted, and the test's loss.
    :param previous: ``(R, 4)`` the previous scan's solutions moved to this scan (None: no
        confirmation from them).
    :param hint: ``(R,)`` indices into ``candidates`` where a run's search starts (-1: the
        coarse grid; None: the grid for every run).
    :param prior_weight: ``(R,)`` the folded prior's weight in the score statistic
        (:func:`leg_scores`; None: 1); the ratio takes it whole.
    :returns: the accepted changes and the alarms not accepted, with their searches' best
        changes.
    """
    unconfirmed = np.full(states.shape[0], -1, dtype=np.intp)
    if candidates.size == 0:
        return LegAlarms(None, unconfirmed)
    loss = settings.loss
    test = leg_test(window, states, candidates, valid, settings, prior_weight)
    tail = tail_alarms(window, states) & valid.any(axis=1)
    runs = np.flatnonzero((test.statistic > threshold) | tail)
    if runs.size == 0:
        return LegAlarms(None, unconfirmed)
    sub, start = window.take(runs), states[runs]
    from_hint = None if hint is None else hint[runs]
    ratio, two_leg, best = _two_leg_ratio(
        sub, start, candidates, valid[runs], test.take(runs), settings, from_hint
    )
    accepted = np.isfinite(ratio) & (ratio > threshold)
    if previous is not None and accepted.any():
        rows = np.flatnonzero(accepted)
        accepted[rows] = confirmed_from_previous(
            sub.take(rows),
            start[rows],
            previous[runs[rows]],
            candidates,
            valid[runs[rows]],
            threshold,
            test.take(runs[rows]),
            settings,
        )
    unconfirmed[runs[~accepted]] = best[~accepted]
    if not accepted.any():
        return LegAlarms(None, unconfirmed)
    keep = np.flatnonzero(accepted)
    changed = runs[keep]
    if two_leg is not None:
        fit = two_leg.take(keep)
    else:
        fit = best_two_leg(sub.take(keep), start[keep], candidates, valid[changed], settings)
    new_leg = fit.fold(
        loss,
        None if fisher_prior is None else fisher_prior.take(changed),
        settings.velocity_sigma_mps,
    )
    change = LegChange(
        changed,
        fit.change,
        fit.solution[:, :4],
        new_leg,
        test.statistic[changed],
        ratio[keep],
        old_states(fit.window, fit.solution),
    )
    return LegAlarms(change, unconfirmed)

"""Robust track initiation: the prior is centred on a bearing the first ``M`` bearings agree
on, and a bearing they do not agree with is predicted across like a missed detection.

Every filter builds its prior (eq. 13, :func:`~ppf_tma.core.filters.moments.prior_moments`) on
the first bearing; a spurious first bearing puts the whole prior on the wrong line of sight,
and almost every remaining divergence under spurious bearings is such a run.  Initiation over
``M = init_scans`` bearings works over the :class:`~ppf_tma.core.filters.BearingFilter`
contract, so it serves every filter alike, and is one function for the Monte Carlo runner and
the tracker core (:func:`initiate`).

The consensus (:func:`initiation_consensus`) is a RANSAC over every pair of the window's
bearings (Fischler & Bolles 1981; with ``M <= 10`` the pairs are enumerated, not sampled): over
a few scans a bearing track is a straight line in time, ``z(t) = z_i + s (t - t_i)``, so the
line through two bearings predicts the others.  A bearing is an inlier of the line when its
wrapped residual is within ``k`` standard deviations of the residual of a consistent bearing,
``k sqrt(sigma_m^2 + (sigma_i^2 (t_m - t_j)^2 + sigma_j^2 (t_m - t_i)^2) / (t_j - t_i)^2)``
(the line's own error from two noisy bearings included); a line that turns more than half a
circle over the window is no bearing track and is not tried.  Each pair's set of inliers is then
refined twice against the weighted least-squares line of the set, each member left out of
the line it is tested against (so a near miss that a close pair's wide extrapolation let in
drops out).  The set with the most inliers wins; among equals, the one that fits best (the
smallest sum of squared normalised residuals), then the slowest line (smallest ``|s|``: a
line through a spurious bearing has to turn fast to reach it).  Its outliers are rejected.
So with ``M >= 3`` a single bearing farther from the others' line than the tolerance plus
twice their drift over the window is always rejected; two bearings cannot outvote each other,
so a window of two rejects nothing and centres the prior as one bearing does: ``M = 2`` is
``M = 1``.

The prior is built on one bearing of the window, the first one the consensus kept, as a
filter builds it on its first bearing: at the window's first time, centred on that bearing
itself when it is the first scan's (so a run whose first bearing is kept starts exactly as
with ``M = 1``), else on that bearing carried back to the first time by the bearing rate the
filter's own prior expects (:class:`RatePrior`: information the prior holds already).  The
window's other bearings are then applied as updates; the prior's own bearing and the
rejected ones are predicted across like missed detections.  So every bearing is counted
once: a centre fitted to the kept bearings (their least-squares line at the first time, as
this module did before) put their information into the prior, and their updates counted it
a second time (the posterior held five bearings' worth of bearing information from four,
``test_core_initiation``).  ``M = 1`` is the filters' own initialisation, number for number.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ppf_tma.core.arrays import BoolArray, FloatArray, IndexArray
from ppf_tma.core.filters.base import BearingFilter
from ppf_tma.core.filters.config import PriorConfig
from ppf_tma.core.filters.moments import Estimate
from ppf_tma.core.models import wrap_angle

MAX_INIT_SCANS = 10
"""Largest window (the pairs are enumerated: ``M (M - 1) / 2`` lines of ``M`` bearings)."""
INIT_TOLERANCE_SIGMA = 3.0
"""``k``: a bearing within ``k`` standard deviations of a line's prediction is its inlier."""
REFINEMENTS = 2
"""Least-squares refinements of every candidate set (:func:`_refine`)."""
FIT_TIE = 1e-9
"""Sums of squared normalised residuals this close are a tie (sets of two both fit at 0)."""


@dataclass(frozen=True)
class InitiationDecision:
    """What the consensus decided for every run of a window of scans.

    :param centre_rad: ``(R,)`` the bearing at the window's first time to centre the prior on.
    :param rejected: ``(R, W)`` the bearings of the window the consensus rejected.
    :param inliers: ``(R,)`` bearings of the window's first ``M`` the consensus kept (1 when
        there was nothing to compare, 0 for a run without a bearing in the window).
    :param prior_scan: ``(R,)`` the window's scan whose bearing the prior is built on (the
        first kept; -1 for a run without a bearing in the window).
    """

    centre_rad: FloatArray
    rejected: BoolArray
    inliers: IndexArray
    prior_scan: IndexArray

    @property
    def predicted_across(self) -> BoolArray:
        """``(R, W)`` the scans the window's steps predict across: the rejected bearings and
        the one the prior is built on (it is counted once, in the prior)."""
        across = self.rejected.copy()
        rows = np.flatnonzero(self.prior_scan >= 0)
        across[rows, self.prior_scan[rows]] = True
        return across


@dataclass(frozen=True)
class RatePrior:
    """The bearing rate a filter's prior (eq. 13) expects: the target at the prior range
    ``R̄`` with the relative velocity ``-v_o`` (the ownship's, reversed), so
    ``dz/dt = (-v_x cos z + v_y sin z) / R̄``.

    :param ownship_velocity: ``(R, 2)`` the ownship's ``[vx, vy]`` at the window's start.
    :param prior: the filter's prior.
    """

    ownship_velocity: FloatArray
    prior: PriorConfig

    def rate(self, bearing_rad: FloatArray) -> FloatArray:
        """The rate, rad/s, at each run's bearing ``(R,)``."""
        vx, vy = self.ownship_velocity[:, 0], self.ownship_velocity[:, 1]
        return np.asarray(
            (-vx * np.cos(bearing_rad) + vy * np.sin(bearing_rad)) / self.prior.range_m
        )


def check_init_scans(init_scans: int) -> int:
    """Validate ``init_scans``.

    :param init_scans: bearings of the initiation window, 1 to :data:`MAX_INIT_SCANS`.
    :raises ValueError: naming the value.
    """
    if isinstance(init_scans, bool) or not isinstance(init_scans, int | np.integer):
        raise ValueError(
            f"init_scans must be an integer in [1, {MAX_INIT_SCANS}], got {init_scans!r}"
        )
    if not 1 <= init_scans <= MAX_INIT_SCANS:
        raise ValueError(
            f"init_scans must be an integer in [1, {MAX_INIT_SCANS}], got {init_scans!r}"
        )
    return int(init_scans)


def window_scans(detected: BoolArray | None, scans: int, init_scans: int) -> int:
    """Scans ``W`` a batch's initiation needs: up to the ``M``-th bearing of its slowest run.

    :param detected: ``(R, K)`` detections (None: every scan has a bearing).
    :param scans: number of scans ``K``.
    :param init_scans: ``M``.
    :returns: ``W`` in ``[1, K]`` (``K`` when a run has fewer than ``M`` bearings).
    """
    if detected is None:
        return min(init_scans, scans)
    counts = np.cumsum(detected, axis=1)
    reached = counts >= init_scans
    if not reached[:, -1].all():
        return scans
    return int(np.argmax(reached, axis=1).max()) + 1


def initiation_consensus(
    bearings_rad: npt.ArrayLike,
    times_s: npt.ArrayLike,
    sigma_rad: float | npt.ArrayLike,
    init_scans: int,
    detected: npt.ArrayLike | None = None,
    tolerance_sigma: float = INIT_TOLERANCE_SIGMA,
    rate_prior: RatePrior | None = None,
) -> InitiationDecision:
    """The consensus of each run's first ``M`` bearings (see the module doc).

    :param bearings_rad: ``(R, W)`` bearings of the window's scans (a missed scan's value is
        ignored and may be NaN).
    :param times_s: ``(W,)`` the scans' times, increasing.
    :param sigma_rad: the bearings' standard deviation: a scalar or ``(W,)``.
    :param init_scans: ``M``, the bearings compared (the first ``M`` detected of each run).
    :param detected: ``(R, W)`` whether each scan has a bearing (None: all).
    :param tolerance_sigma: ``k`` of the inlier test.
    :param rate_prior: the bearing rate the filter's prior expects, to carry the prior's
        bearing back to the window's first time (None: not moved).
    :returns: the decision; a run's prior centre is its first bearing whenever that is kept.
    """
    m_scans = check_init_scans(init_scans)
    z_all = np.asarray(bearings_rad, dtype=np.float64)
    runs, width = z_all.shape
    times = np.asarray(times_s, dtype=np.float64)
    mask = np.ones((runs, width), dtype=bool) if detected is None else np.asarray(detected)
    sigma = np.broadcast_to(np.asarray(sigma_rad, dtype=np.float64), (width,))
    columns = np.argsort(~mask, axis=1, kind="stable")[:, :m_scans]  # first M detected
    valid = np.take_along_axis(mask, columns, axis=1)
    z = np.where(valid, np.take_along_axis(z_all, columns, axis=1), 0.0)
    t, s = times[columns] - times[0], sigma[columns]  # relative: stamps may be 1e9 s
    inlier = _best_line_inliers(z, t, s, valid, tolerance_sigma)
    # The prior's bearing: the first kept (fewer than three bearings are no consensus and
    # keep every one, so it is then the first).
    first = np.argmax(inlier, axis=1)
    has = inlier.any(axis=1)
    pick = np.arange(runs)
    z_first = z[pick, first]
    centre = z_first.copy()
    moved = has & (columns[pick, first] != 0)  # the first kept is not the first scan's
    if rate_prior is not None and moved.any():
        rate = rate_prior.rate(z_first)
        centre[moved] = wrap_angle(z_first[moved] - rate[moved] * t[pick, first][moved])
    rejected = np.zeros((runs, width), dtype=bool)
    np.put_along_axis(rejected, columns, valid & ~inlier, axis=1)
    prior_scan = np.where(has, columns[pick, first], -1)
    return InitiationDecision(centre, rejected, inlier.sum(axis=1), prior_scan)


def _best_line_inliers(
    z: FloatArray, t: FloatArray, s: FloatArray, valid: BoolArray, k: float
) -> BoolArray:
    """``(R, M)`` the inliers of each run's best line (every valid bearing without a pair).

    Every pair's line gives a first set of inliers, refined twice by the weighted
    least-squares line of the set (:func:`_refine`); the set with the most inliers wins, then
    the one that fits them best (the smallest sum of squared normalised residuals), then the
    slowest line.

    :param z: ``(R, M)`` bearings.
    :param t: ``(R, M)`` their times, relative to the window's first scan.
    :param s: ``(R, M)`` their standard deviations.
    :param valid: ``(R, M)`` which are bearings.
    :param k: the tolerance in standard deviations.
    """
    runs, m_scans = z.shape
    if m_scans < 2:
        return valid.copy()
    first, second = np.triu_indices(m_scans, 1)
    gap = t[:, second] - t[:, first]  # (R, P) > 0
    # Bearings unwrapped about each pair's first one: (R, P, M).
    u = wrap_angle(z[:, None, :] - z[:, first, None])
    slope = u[:, np.arange(first.size), second] / gap
    dt_i = t[:, None, :] - t[:, first, None]
    dt_j = t[:, None, :] - t[:, second, None]
    residual = wrap_angle(u - slope[:, :, None] * dt_i)
    variance = s[:, None, :] ** 2 + (
        (s[:, first, None] * dt_j) ** 2 + (s[:, second, None] * dt_i) ** 2
    ) / (gap[:, :, None] ** 2)
    # A line that turns more than half a circle over the window is no bearing track (and its
    # wrapped residuals could meet a bearing a whole turn later).
    span = np.where(valid, t, -np.inf).max(axis=1) - np.where(valid, t, np.inf).min(axis=1)
    plausible = np.abs(slope) * np.maximum(span, 0.0)[:, None] <= np.pi
    pair_valid = valid[:, first] & valid[:, second] & plausible
    point_valid = valid[:, None, :] & pair_valid[:, :, None]
    inliers = (residual**2 <= k**2 * variance) & point_valid
    chi2 = np.zeros(slope.shape)
    for _ in range(REFINEMENTS):
        inliers, chi2, slope = _refine(u, t, s, inliers, point_valid, k)
    counts = np.where(pair_valid, inliers.sum(axis=2), -1)
    best_count = counts.max(axis=1)
    candidates = counts == best_count[:, None]
    fit = np.where(candidates, chi2, np.inf)
    candidates &= fit <= fit.min(axis=1, keepdims=True) + FIT_TIE
    best = np.argmin(np.where(candidates, np.abs(slope), np.inf), axis=1)
    chosen = inliers[np.arange(runs), best]
    # A run with fewer than two bearings has no pair: it keeps what it has.
    return np.where((best_count >= 2)[:, None], chosen, valid)


def _refine(
    u: FloatArray,
    t: FloatArray,
    s: FloatArray,
    members: BoolArray,
    valid: BoolArray,
    k: float,
) -> tuple[BoolArray, FloatArray, FloatArray]:
    """One refinement of every candidate set: each bearing is tested against the weighted
    least-squares line of the set's other members (leave one out), with the line's own
    variance in the tolerance; a set of two keeps its members (one point makes no line).

    :param u: ``(R, P, M)`` bearings unwrapped about each candidate's reference.
    :param t: ``(R, M)`` times.
    :param s: ``(R, M)`` standard deviations.
    :param members: ``(R, P, M)`` the current sets.
    :param valid: ``(R, P, M)`` which bearings may be members.
    :param k: the tolerance in standard deviations.
    :returns: the new sets, their sums of squared normalised residuals and the slopes of
        their lines ``(R, P)``.
    """
    w = 1.0 / s[:, None, :] ** 2
    tt = t[:, None, :]
    own = np.where(members, w, 0.0)
    sums = [np.sum(own * x, axis=2, keepdims=True) for x in (1.0, tt, tt * tt, u, tt * u)]
    s0, s1, s2, su, stu = (
        total - own * x for total, x in zip(sums, (1.0, tt, tt * tt, u, tt * u), strict=True)
    )
    det = s0 * s2 - s1 * s1
    others = members.sum(axis=2, keepdims=True) - members
    fits = (others >= 2) & (det > 0.0)
    safe = np.where(fits, det, 1.0)
    slope = (s0 * stu - s1 * su) / safe
    predicted = (s2 * su - s1 * stu) / safe + slope * tt
    variance = 1.0 / w + (s2 - 2.0 * tt * s1 + tt * tt * s0) / safe
    residual = wrap_angle(u - predicted)
    inside = residual**2 <= k**2 * variance
    new = valid & np.where(fits, inside, members)
    chi2 = np.sum(np.where(new & fits, residual**2 / variance, 0.0), axis=2)
    own = np.where(new, w, 0.0)
    t0, t1, t2 = (np.sum(own * x, axis=2) for x in (1.0, tt, tt * tt))
    tu, uu = np.sum(own * tt * u, axis=2), np.sum(own * u, axis=2)
    full = t0 * t2 - t1 * t1
    line_slope = np.where(full > 0.0, (t0 * tu - t1 * uu) / np.where(full > 0.0, full, 1.0), 0.0)
    return new, chi2, line_slope


def initiate(
    flt: BearingFilter,
    bearings_rad: npt.ArrayLike,
    times_s: npt.ArrayLike,
    ownship: Sequence[npt.ArrayLike] | FloatArray,
    init_scans: int,
    detected: npt.ArrayLike | None = None,
    sigmas_rad: Sequence[float | None] | None = None,
    with_covariance: bool = False,
) -> Iterator[tuple[int, Estimate, InitiationDecision]]:
    """Initialise *flt* from a window of ``W`` scans and run it over them, one scan at a time.

    The prior is centred on the consensus bearing (:func:`initiation_consensus`) at the
    window's first time, then every later scan of the window is a :meth:`BearingFilter.step`
    whose rejected bearings, and the bearing the prior was built on, count as missed
    detections.  The Monte Carlo runner and the tracker both initialise through here.

    :param flt: a new filter of ``R`` runs.
    :param bearings_rad: ``(R, W)`` (or ``(W,)`` for one run) the window's bearings.
    :param times_s: ``(W,)`` their times, increasing.
    :param ownship: per scan the ownship state ``(4,)`` or ``(R, 4)`` (a ``(W, 4)`` or
        ``(W, R, 4)`` array, or a sequence of ``W``).
    :param init_scans: ``M``.
    :param detected: ``(R, W)`` (or ``(W,)``) whether each scan has a bearing (None: all);
        a run whose first scan has none is centred from its later bearings.
    :param sigmas_rad: per scan the bearing's standard deviation, None for the filter's.
    :param with_covariance: passed to the filter.
    :returns: yields ``(w, estimate, decision)`` after each scan ``w`` of the window (the
        tracker reads the filter between the scans).
    """
    runs = flt.runs
    z = np.asarray(bearings_rad, dtype=np.float64).reshape(runs, -1)
    times = np.asarray(times_s, dtype=np.float64)
    width = z.shape[1]
    mask = None if detected is None else np.asarray(detected, dtype=bool).reshape(runs, width)
    sigmas = list(sigmas_rad) if sigmas_rad is not None else [None] * width
    default = flt.config.bearing_sigma_rad
    sigma = np.array([default if v is None else v for v in sigmas], dtype=np.float64)
    own0 = np.broadcast_to(np.asarray(ownship[0], dtype=np.float64), (runs, 4))
    rate = RatePrior(own0[:, [1, 3]], flt.config.prior)
    decision = initiation_consensus(z, times, sigma, init_scans, mask, rate_prior=rate)
    across = decision.predicted_across
    use = ~across if mask is None else mask & ~across
    est = flt.initialise(decision.centre_rad, ownship[0], float(times[0]), with_covariance)
    yield 0, est, decision
    for w in range(1, width):
        column = use[:, w]
        est = flt.step(
            z[:, w],
            ownship[w],
            float(times[w]),
            sigma_rad=sigmas[w],
            with_covariance=with_covariance,
            detected=None if column.all() else column,
        )
        yield w, est, decision

"""How far a bearings-only solution can be trusted: its range, course and speed sigmas, the
bearing-rate residual, and a quality state (``unobservable``, ``converging``, ``solid``).

A pure function of the estimate, its covariance, the ownship and the contact's recent
bearings (:func:`solution_quality`), batched over leading axes so that the tracker (one
contact) and the Monte Carlo calibration of the thresholds (many runs) compute the same
numbers.

* **Sigmas** by the delta method from the ``[x, vx, y, vy]`` covariance ``P`` (the ownship is
  exact, so ``P`` is also the relative state's): range ``r = |p|`` of the relative position
  ``p``, gradient ``p / r``; course ``c = atan2(vx, vy)`` (nautical), gradient
  ``(vy, -vx) / s^2``; speed ``s = |v|``, gradient ``v / s``.  A first-order sigma of the
  course beyond ``pi`` means the course is unknown: it is reported as ``pi``.  At rest
  (``s = 0``, e.g. the prior of a new track) the gradients do not exist: the course sigma is
  ``pi`` and the speed sigma the RMS speed the covariance allows, ``sqrt(P_vx + P_vy)``.
* **Bearing-rate residual**: the slope over time of the residuals ``z_i - h(x(t_i))`` of the
  recent bearings against the solution moved back along its constant velocity, i.e. the
  measured bearing rate minus the solution's, rad/s.  The slope is Theil and Sen's (the
  median of the pairwise slopes), so that one spurious bearing in the window does not make
  it; its 1-sigma is the least-squares slope's, ``sigma / sqrt(sum (t_i - mean t)^2)``.  With
  it, the residuals' median (their bias), 1-sigma ``1.2533 sigma / sqrt(n)``.  A solution that
  explains the recent bearings has both within a few of their sigmas; a contact that
  manoeuvred after the solution's leg began does not (its bearing rate changed).
  Bearing-rate matching is the classical operator's check of a TMA solution (the "dot
  stack"; Le Cadre & Laurent-Michel 1999 use the bearing rate's information).
* **State** (:class:`QualityThresholds`): ``unobservable`` when the estimate is not valid or
  its relative range sigma ``sigma_r / r`` is above :attr:`~QualityThresholds.unobservable`
  (the geometry does not yet fix the range: before an ownship manoeuvre, the range is the
  prior's); ``solid`` when it is at most :attr:`~QualityThresholds.solid`, the window holds
  at least :attr:`~QualityThresholds.min_scans` bearings and the bearing-rate residual and
  the residuals' median are within :attr:`~QualityThresholds.residual_sigmas` of their
  sigmas; else ``converging``.  The
  thresholds were measured by ``ppf-tma quality-study`` (docs/quality/report.md): how often
  a state's actual range error is inside its sigma.

The sigmas are only as honest as the covariance: a filter whose covariance is too small
makes every state too optimistic (issue "Contacts that manoeuvre" makes them honest).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ppf_tma.core.arrays import FloatArray
from ppf_tma.core.models import bearing_residual

QUALITY_UNOBSERVABLE = 0
"""The geometry does not yet fix the range (``TrackEstimate.QUALITY_UNOBSERVABLE``)."""
QUALITY_CONVERGING = 1
"""The range is observable but not yet pinned down (``TrackEstimate.QUALITY_CONVERGING``)."""
QUALITY_SOLID = 2
"""The solution can be trusted to its sigmas (``TrackEstimate.QUALITY_SOLID``)."""
QUALITY_NAMES = ("unobservable", "converging", "solid")
"""The states' names, by code."""


@dataclass(frozen=True)
class QualityThresholds:
    """The thresholds of the quality state (see the module doc; measured in
    docs/quality/report.md).

    :param unobservable: relative range sigma ``sigma_r / r`` above which the range is
        unobservable.
    :param solid: relative range sigma at or below which a solution may be solid.
    :param residual_sigmas: largest bearing-rate residual of a solid solution, in its sigmas.
    :param min_scans: fewest bearings in the window for a solid solution.
    :param window_s: the bearing-rate residual's window: the bearings of the last this many
        seconds, s.
    :param window_scans: at most this many of them (the most recent).
    """

    unobservable: float = 0.3
    solid: float = 0.1
    residual_sigmas: float = 3.0
    min_scans: int = 5
    window_s: float = 600.0
    window_scans: int = 16

    def __post_init__(self) -> None:
        if not 0.0 < self.solid <= self.unobservable:
            raise ValueError(
                f"QualityThresholds: need 0 < solid <= unobservable, got solid = {self.solid!r}, "
                f"unobservable = {self.unobservable!r}"
            )
        if not self.residual_sigmas > 0.0:
            raise ValueError(f"residual_sigmas must be > 0, got {self.residual_sigmas!r}")
        if self.min_scans < 2 or self.window_scans < self.min_scans:
            raise ValueError(
                f"need 2 <= min_scans <= window_scans, got {self.min_scans!r}, "
                f"{self.window_scans!r}"
            )
        if not self.window_s > 0.0:
            raise ValueError(f"window_s must be > 0, got {self.window_s!r}")


DEFAULT_THRESHOLDS = QualityThresholds()
"""The thresholds the tracker uses."""


@dataclass(frozen=True)
class SolutionQuality:
    """The quality of solutions, one per leading index (arrays of the batch's shape).

    :param quality: :data:`QUALITY_UNOBSERVABLE`, :data:`QUALITY_CONVERGING` or
        :data:`QUALITY_SOLID`.
    :param range_sigma_m: 1-sigma of the range, m.
    :param course_sigma_rad: 1-sigma of the course, rad (at most ``pi``).
    :param speed_sigma_mps: 1-sigma of the speed, m/s.
    :param bearing_rate_residual_rad_s: measured minus the solution's bearing rate, rad/s
        (NaN with fewer than two bearings in the window).
    :param residual_sigma_rad_s: its 1-sigma, rad/s (NaN likewise).
    """

    quality: npt.NDArray[np.int64]
    range_sigma_m: FloatArray
    course_sigma_rad: FloatArray
    speed_sigma_mps: FloatArray
    bearing_rate_residual_rad_s: FloatArray
    residual_sigma_rad_s: FloatArray


def kinematic_sigmas(
    relative: npt.ArrayLike, covariance: npt.ArrayLike
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Range, course and speed 1-sigmas by the delta method (module doc).

    The course and speed are over ground: they need the absolute velocity, which equals the
    relative one plus the ownship's; the gradient is taken at the absolute velocity, so pass
    ``relative`` with its velocity replaced by the target's (:func:`solution_quality` does).

    :param relative: ``(..., 4)``: relative position ``[x, ., y, .]`` and the target's
        absolute velocity ``[., vx, ., vy]``.
    :param covariance: ``(..., 4, 4)``.
    :returns: ``sigma_r`` (m), ``sigma_c`` (rad, at most ``pi``), ``sigma_s`` (m/s).
    """
    s = np.asarray(relative, dtype=np.float64)
    cov = np.asarray(covariance, dtype=np.float64)
    if s.ndim == 1 and cov.ndim == 2:
        return _one_kinematic_sigmas(s, cov)
    return _batched_kinematic_sigmas(s, cov)


def _batched_kinematic_sigmas(
    s: FloatArray, cov: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """:func:`kinematic_sigmas` of any batch ``(..., 4)``."""
    x, vx, y, vy = s[..., 0], s[..., 1], s[..., 2], s[..., 3]
    # each gradient a contiguous (..., 4) array, its zeros written once
    g_range, g_course, g_speed = (np.zeros(s.shape) for _ in range(3))
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.hypot(x, y)
        speed = np.hypot(vx, vy)
        g_range[..., 0], g_range[..., 2] = x / r, y / r
        g_course[..., 1], g_course[..., 3] = vy / speed**2, -vx / speed**2
        g_speed[..., 1], g_speed[..., 3] = vx / speed, vy / speed
    sigmas = []
    for g in (g_range, g_course, g_speed):
        variance = np.einsum("...i,...ij,...j->...", g, cov, g)
        sigmas.append(np.sqrt(np.maximum(variance, 0.0)))
    at_rest = speed == 0.0
    course = np.where(at_rest, math.pi, sigmas[1])
    speed_sigma = np.where(
        at_rest, np.sqrt(np.maximum(cov[..., 1, 1] + cov[..., 3, 3], 0.0)), sigmas[2]
    )
    return sigmas[0], np.minimum(course, math.pi), speed_sigma


def _one_kinematic_sigmas(
    s: FloatArray, cov: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """:func:`kinematic_sigmas` of one state ``(4,)``: the same operations on the same
    ``float64`` scalars (``s[..., 0]`` of one state is 0-d, and a ufunc of 0-d arrays gives
    scalars: the batched code computes on scalars too, ``speed**2`` their ``pow``, not the
    square of an array), without a dozen array calls on one element (the tracker's path,
    every bearing)."""
    x, vx, y, vy = s[0], s[1], s[2], s[3]  # float64 scalars
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.hypot(x, y)
        speed = np.hypot(vx, vy)
        speed2 = speed**2  # a scalar's pow, as the batched code's (x * x differs in an ulp)
        gradients = (
            np.array([x / r, 0.0, y / r, 0.0]),
            np.array([0.0, vy / speed2, 0.0, -vx / speed2]),
            np.array([0.0, vx / speed, 0.0, vy / speed]),
        )
    sigmas = [
        np.sqrt(np.maximum(np.einsum("...i,...ij,...j->...", g, cov, g), 0.0)) for g in gradients
    ]
    if speed == 0.0:
        course, speed_sigma = math.pi, np.sqrt(np.maximum(cov[1, 1] + cov[3, 3], 0.0))
    else:
        course, speed_sigma = sigmas[1], sigmas[2]
    return (
        np.asarray(sigmas[0]),
        np.asarray(np.minimum(course, math.pi), dtype=np.float64),
        np.asarray(speed_sigma),
    )


def median_ignoring_nan(values: npt.ArrayLike) -> FloatArray:
    """The median of ``values`` along the last axis, NaN entries left out (NaN where all are):
    :func:`numpy.nanmedian`'s numbers on plain arrays, by one sort and two picks.

    ``nanmedian`` of a short axis goes through masked arrays, which cost the tracker a third
    of its time per bearing; this is the same sort and the same mean of the two middle values
    (``(low + high) / 2``; ``low == high`` for an odd count), so the same numbers
    (``test/test_core_quality.py`` holds them to the old implementation's, bit for bit).

    :param values: ``(..., W)``.
    """
    v = np.asarray(values, dtype=np.float64)
    if v.ndim == 1:
        return _one_median_ignoring_nan(v)
    count = (~np.isnan(v)).sum(axis=-1)  # count_nonzero with an axis is Python-level
    if v.shape[-1] == 0:
        return np.full(count.shape, np.nan)
    rows = np.sort(v, axis=-1).reshape(-1, v.shape[-1])  # NaN last
    flat = count.reshape(-1)
    high = flat // 2
    low = np.maximum(high - 1 + flat % 2, 0)  # = high for an odd count
    index = np.arange(rows.shape[0])
    middle = (rows[index, low] + rows[index, np.minimum(high, v.shape[-1] - 1)]) / 2.0
    return np.where(count > 0, middle.reshape(count.shape), np.nan)


def _one_median_ignoring_nan(v: FloatArray) -> FloatArray:
    """:func:`median_ignoring_nan` of one window ``(W,)`` (0-d): the same sort and the same
    ``(low + high) / 2`` of two ``float64`` values, without the batch's fancy indexing (the
    tracker's path, twice a bearing)."""
    count = int(np.count_nonzero(~np.isnan(v)))
    if count == 0:
        return np.asarray(np.nan)
    ordered = np.sort(v)  # NaN last
    high = count // 2
    low = max(high - 1 + count % 2, 0)  # = high for an odd count
    return np.asarray((ordered[low] + ordered[high]) / 2.0)


@functools.lru_cache(maxsize=64)
def _pairs(width: int) -> tuple[npt.NDArray[np.intp], npt.NDArray[np.intp]]:
    """The index pairs ``i < j`` of a window of *width* (read-only)."""
    first, second = np.triu_indices(width, 1)
    first.flags.writeable = second.flags.writeable = False
    return first, second


def theil_sen_slope(
    times_s: npt.ArrayLike, values: npt.ArrayLike, mask: npt.ArrayLike
) -> FloatArray:
    """Theil and Sen's slope (the median of the pairwise slopes) of ``values`` over
    ``times_s`` where ``mask`` is True, along the last axis (NaN with fewer than two
    distinct times).

    The pairs are those ``i < j`` of the window with both entries masked in and
    ``t_j > t_i``; their slopes' median is :func:`median_ignoring_nan`'s.

    :param times_s: ``(..., W)``.
    :param values: ``(..., W)``.
    :param mask: ``(..., W)`` bool.
    """
    t = np.asarray(times_s, dtype=np.float64)
    v = np.asarray(values, dtype=np.float64)
    m = np.asarray(mask, dtype=bool)
    first, second = _pairs(t.shape[-1])
    dt = t[..., second] - t[..., first]
    pair = dt > 0.0 if m.all() else m[..., first] & m[..., second] & (dt > 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        if pair.all():  # the tracker's full window of distinct times: the wheres keep all
            slopes = (v[..., second] - v[..., first]) / dt
        else:
            slopes = np.where(
                pair, (v[..., second] - v[..., first]) / np.where(pair, dt, 1.0), np.nan
            )
    return median_ignoring_nan(slopes)


@dataclass(frozen=True)
class ResidualTests:
    """What the recent bearings say of a solution (module doc), arrays of the batch's shape.

    :param rate_rad_s: the bearing-rate residual (Theil-Sen slope of the residuals), rad/s.
    :param rate_sigma_rad_s: its 1-sigma, rad/s.
    :param bias_rad: the residuals' median, rad.
    :param bias_sigma_rad: its 1-sigma, ``1.2533 sigma / sqrt(n)`` (the median of ``n``
        Gaussian values), rad.
    """

    rate_rad_s: FloatArray
    rate_sigma_rad_s: FloatArray
    bias_rad: FloatArray
    bias_sigma_rad: FloatArray

    def consistent(self, sigmas: float) -> npt.NDArray[np.bool_]:
        """Whether both are within *sigmas* of their 1-sigma (False when unknown)."""
        with np.errstate(invalid="ignore"):
            rate = np.abs(self.rate_rad_s) <= sigmas * self.rate_sigma_rad_s
            bias = np.abs(self.bias_rad) <= sigmas * self.bias_sigma_rad
        return np.asarray(rate & bias)


MEDIAN_EFFICIENCY_FACTOR = math.sqrt(math.pi / 2.0)
"""The standard deviation of the median of ``n`` Gaussian values is this times
``sigma / sqrt(n)`` (for large ``n``)."""


def _where_all(
    full: bool, mask: npt.NDArray[np.bool_], values: FloatArray, fill: float
) -> FloatArray:
    """``np.where(mask, values, fill)``: *values* themselves when *full* (every entry of
    *mask* True) and they have the mask's shape (the same numbers without the copy).

    :param full: whether every entry of *mask* is True.
    :param mask: ``(..., W)``.
    :param values: broadcastable to the mask's shape.
    :param fill: the value where the mask is False.
    """
    if full and values.shape == mask.shape:
        return values
    return np.where(mask, values, fill)


def residual_tests(
    state: npt.ArrayLike,
    time_s: npt.ArrayLike,
    times_s: npt.ArrayLike,
    bearings_rad: npt.ArrayLike,
    ownships: npt.ArrayLike,
    sigma_rad: npt.ArrayLike,
    mask: npt.ArrayLike,
) -> ResidualTests:
    """The recent bearings' residuals against the solution moved back along its velocity:
    their rate (the bearing-rate residual) and their median, with their sigmas (module doc).

    :param state: absolute target state ``(..., 4)`` at *time_s*.
    :param time_s: its time ``(...)``.
    :param times_s: the window's bearing times ``(..., W)``.
    :param bearings_rad: its true bearings ``(..., W)``, nautical.
    :param ownships: the ownship states at those times ``(..., W, 4)``.
    :param sigma_rad: the bearings' sigma, broadcastable to ``(..., W)``.
    :param mask: ``(..., W)``: which entries of the window hold a bearing.
    """
    x = np.asarray(state, dtype=np.float64)
    t = np.asarray(times_s, dtype=np.float64)
    m = np.asarray(mask, dtype=bool)
    own = np.asarray(ownships, dtype=np.float64)
    dt = t - np.asarray(time_s, dtype=np.float64)[..., None]
    east = x[..., None, 0] + x[..., None, 1] * dt - own[..., 0]
    north = x[..., None, 2] + x[..., None, 3] * dt - own[..., 2]
    residuals = bearing_residual(east, north, bearings_rad)
    slope = theil_sen_slope(t, residuals, m)
    # every entry a bearing (the tracker's window once it holds window_scans): each where
    # below keeps every value, so the sums and the median are those of the arrays themselves
    full = bool(m.all())
    count = m.sum(axis=-1)
    t_mean = _where_all(full, m, t, 0.0).sum(axis=-1) / np.maximum(count, 1)
    spread = _where_all(full, m, (t - t_mean[..., None]) ** 2, 0.0).sum(axis=-1)
    sigma = np.asarray(sigma_rad, dtype=np.float64)  # broadcast to (..., W) by the where
    sigma_mean = _where_all(full, m, sigma, 0.0).sum(axis=-1) / np.maximum(count, 1)
    bias = median_ignoring_nan(_where_all(full, m, residuals, np.nan))
    with np.errstate(divide="ignore", invalid="ignore"):
        slope_sigma = np.where(spread > 0.0, sigma_mean / np.sqrt(spread), np.nan)
        bias_sigma = np.where(
            count > 0, MEDIAN_EFFICIENCY_FACTOR * sigma_mean / np.sqrt(count), np.nan
        )
    return ResidualTests(slope, slope_sigma, bias, bias_sigma)


def solution_quality(
    state: npt.ArrayLike,
    covariance: npt.ArrayLike,
    ownship: npt.ArrayLike,
    time_s: npt.ArrayLike,
    times_s: npt.ArrayLike,
    bearings_rad: npt.ArrayLike,
    ownships: npt.ArrayLike,
    sigma_rad: npt.ArrayLike,
    mask: npt.ArrayLike | None = None,
    thresholds: QualityThresholds = DEFAULT_THRESHOLDS,
) -> SolutionQuality:
    """The quality of solutions (module doc), batched over the leading axes ``(...)``.

    The window is the bearings of *times_s* within :attr:`QualityThresholds.window_s` of
    *time_s* (and *mask*); the caller keeps at most
    :attr:`QualityThresholds.window_scans` of them.

    :param state: absolute target states ``(..., 4)`` (ENU metres, m/s).
    :param covariance: their covariances ``(..., 4, 4)``.
    :param ownship: the ownship states ``(..., 4)`` at *time_s*.
    :param time_s: the estimates' times ``(...)``, s.
    :param times_s: the recent bearings' times ``(..., W)``, s (the estimate's own last).
    :param bearings_rad: the recent true bearings ``(..., W)``, nautical.
    :param ownships: the ownship states at those times ``(..., W, 4)``.
    :param sigma_rad: the bearings' sigma, broadcastable to ``(..., W)``.
    :param mask: ``(..., W)``: which window entries hold a bearing (None: all).
    :param thresholds: the state's thresholds.
    """
    x = np.asarray(state, dtype=np.float64)
    cov = np.asarray(covariance, dtype=np.float64)
    own = np.asarray(ownship, dtype=np.float64)
    t = np.asarray(times_s, dtype=np.float64)
    now = np.asarray(time_s, dtype=np.float64)
    m = (t >= now[..., None] - thresholds.window_s) & (t <= now[..., None])
    if mask is not None:
        m = m & np.asarray(mask, dtype=bool)
    relative = x - own
    kinematic = x.copy()  # the relative position, the target's velocity
    kinematic[..., 0::2] = relative[..., 0::2]
    sigma_r, sigma_c, sigma_s = kinematic_sigmas(kinematic, cov)
    tests = residual_tests(x, now, t, bearings_rad, ownships, sigma_rad, m)
    with np.errstate(divide="ignore", invalid="ignore"):
        fraction = sigma_r / np.hypot(relative[..., 0], relative[..., 2])
    sigmas = (sigma_r, sigma_c, sigma_s)
    if x.ndim == 1:
        return _one_quality(x, cov, m, fraction, sigmas, tests, thresholds)
    return _batched_quality(x, cov, m, fraction, sigmas, tests, thresholds)


def _batched_quality(
    x: FloatArray,
    cov: FloatArray,
    m: npt.NDArray[np.bool_],
    fraction: FloatArray,
    sigmas: tuple[FloatArray, FloatArray, FloatArray],
    tests: ResidualTests,
    thresholds: QualityThresholds,
) -> SolutionQuality:
    """:func:`solution_quality`'s state of any batch (the arguments of :func:`_one_quality`)."""
    consistent = tests.consistent(thresholds.residual_sigmas)
    solid = (fraction <= thresholds.solid) & consistent & (m.sum(axis=-1) >= thresholds.min_scans)
    valid = np.isfinite(x).all(axis=-1) & np.isfinite(cov).all(axis=(-2, -1))
    unobservable = ~valid | ~(fraction <= thresholds.unobservable)
    quality = np.where(
        unobservable, QUALITY_UNOBSERVABLE, np.where(solid, QUALITY_SOLID, QUALITY_CONVERGING)
    ).astype(np.int64)
    return SolutionQuality(quality, *sigmas, tests.rate_rad_s, tests.rate_sigma_rad_s)


def _one_quality(
    state: FloatArray,
    covariance: FloatArray,
    mask: npt.NDArray[np.bool_],
    fraction: FloatArray,
    sigmas: tuple[FloatArray, FloatArray, FloatArray],
    tests: ResidualTests,
    thresholds: QualityThresholds,
) -> SolutionQuality:
    """The state of one estimate (:func:`solution_quality`'s rule on scalars: comparisons
    and products of ``float64`` values are the arrays')."""
    consistent = bool(tests.consistent(thresholds.residual_sigmas))
    solid = (
        bool(fraction <= thresholds.solid)
        and consistent
        and int(np.count_nonzero(mask)) >= thresholds.min_scans
    )
    valid = bool(np.isfinite(state).all() and np.isfinite(covariance).all())
    if not valid or not fraction <= thresholds.unobservable:
        quality = QUALITY_UNOBSERVABLE
    else:
        quality = QUALITY_SOLID if solid else QUALITY_CONVERGING
    return SolutionQuality(
        np.asarray(quality, dtype=np.int64),
        *sigmas,
        np.asarray(tests.rate_rad_s),
        np.asarray(tests.rate_sigma_rad_s),
    )

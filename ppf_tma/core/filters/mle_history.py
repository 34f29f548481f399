"""The bearing history of the batch estimator (:mod:`~ppf_tma.core.filters.mle`) and the
algebra of moving a Gaussian prior on the target state in time (and of ageing its information
with process noise, :func:`age_information`)."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ppf_tma.core.arrays import BoolArray, FloatArray
from ppf_tma.core.filters.config import MLEOptions
from ppf_tma.core.filters.kalman_common import transpose
from ppf_tma.core.filters.mle_cost import GaussianPrior
from ppf_tma.core.filters.mle_solver import spd_inverse
from ppf_tma.core.models import STATE_DIM, propagate_cv

COLUMNS = ("times_s", "inv_sigma", "sin_z", "cos_z", "own_x", "own_y", "present")
"""The arrays of :class:`HistoryBuffer`, in the order of :class:`History`'s properties."""
MIN_CAPACITY = 16
"""Scans a new :class:`HistoryBuffer` has room for at least."""


class HistoryBuffer:
    """The storage of a :class:`History`: every array with room for more scans than it holds
    (the scan axis last), shared by the histories of successive steps.

    An append writes the new scan into the first free column and returns a new
    :class:`History` that views one more column; the previous history's view is untouched, so
    a step that fails keeps it (the next append overwrites the column nobody views).  When
    the buffer is full the live columns move into one of twice their number: appends are
    amortised O(1) (a step used to copy every array, O(K)).

    :param runs: ``R``.
    :param capacity: scans it has room for.
    """

    def __init__(self, runs: int, capacity: int) -> None:
        self.capacity = capacity
        self.times_s = np.zeros(capacity)
        self.inv_sigma = np.zeros(capacity)
        self.sin_z = np.zeros((runs, capacity))
        self.cos_z = np.ones((runs, capacity))
        self.own_x = np.zeros((runs, capacity))
        self.own_y = np.zeros((runs, capacity))
        self.present = np.zeros((runs, capacity))
        self.end = 0
        """One past the last column any history views."""

    def moved(self, start: int, stop: int, capacity: int) -> HistoryBuffer:
        """A new buffer of ``capacity`` with columns ``start:stop`` of this one at its front.

        :param start: first live column.
        :param stop: one past the last.
        :param capacity: the new buffer's room.
        """
        runs = self.present.shape[0]
        out = HistoryBuffer(runs, capacity)
        count = stop - start
        for name in COLUMNS:  # the scan axis last
            getattr(out, name)[..., :count] = getattr(self, name)[..., start:stop]
        out.end = count
        return out


@dataclass(frozen=True)
class History:
    """The scans in the window, every run's: columns ``start:stop`` of a
    :class:`HistoryBuffer` (a step builds a new history; the arrays it views are not
    written again).

    :param buffer: the storage.
    :param start: the window's first column.
    :param stop: one past its last.
    :param first_scan_time_s: time of the first scan while it is in the window (None after).
    :param start_time_s: time up to which the folded prior has been aged (the first scan's
        time, then the window's start).
    """

    buffer: HistoryBuffer
    start: int
    stop: int
    first_scan_time_s: float | None
    start_time_s: float

    @classmethod
    def empty(cls, runs: int, time_s: float, capacity: int = MIN_CAPACITY) -> History:
        """A history without scans, its first scan and start at ``time_s``.

        :param runs: ``R``.
        :param time_s: the first scan's time.
        :param capacity: scans of room to start with.
        """
        return cls(HistoryBuffer(runs, max(capacity, 1)), 0, 0, time_s, time_s)

    @property
    def times_s(self) -> FloatArray:
        """Scan times ``(K,)``."""
        return self.buffer.times_s[self.start : self.stop]

    @property
    def inv_sigma(self) -> FloatArray:
        """``1 / sigma`` per scan ``(K,)``."""
        return self.buffer.inv_sigma[self.start : self.stop]

    @property
    def sin_z(self) -> FloatArray:
        """``sin`` of the bearings ``(R, K)`` (0 where missed)."""
        return self.buffer.sin_z[:, self.start : self.stop]

    @property
    def cos_z(self) -> FloatArray:
        """``cos`` of the bearings ``(R, K)`` (1 where missed)."""
        return self.buffer.cos_z[:, self.start : self.stop]

    @property
    def own_x(self) -> FloatArray:
        """Ownship east ``(R, K)``."""
        return self.buffer.own_x[:, self.start : self.stop]

    @property
    def own_y(self) -> FloatArray:
        """Ownship north ``(R, K)``."""
        return self.buffer.own_y[:, self.start : self.stop]

    @property
    def present(self) -> FloatArray:
        """1.0 where the scan has a bearing, 0.0 where it was missed ``(R, K)``."""
        return self.buffer.present[:, self.start : self.stop]

    def append(
        self,
        time_s: float,
        sigma_rad: float,
        bearing_rad: FloatArray,
        own: FloatArray,
        detected: BoolArray,
    ) -> History:
        """The history with one more scan (amortised O(1): :class:`HistoryBuffer`).

        :param time_s: its time.
        :param sigma_rad: its bearing sigma.
        :param bearing_rad: bearings ``(R,)``.
        :param own: ownship states ``(R, 4)``.
        :param detected: ``(R,)``.
        """
        buffer, start, stop = self.buffer, self.start, self.stop
        if stop < buffer.end:  # a failed step's column: nobody views it
            buffer.end = stop
        if stop == buffer.capacity:
            live = stop - start
            buffer = buffer.moved(start, stop, max(2 * live, MIN_CAPACITY))
            start, stop = 0, live
        k = stop
        buffer.times_s[k] = time_s
        buffer.inv_sigma[k] = 1.0 / sigma_rad
        buffer.sin_z[:, k] = np.where(detected, np.sin(bearing_rad), 0.0)
        buffer.cos_z[:, k] = np.where(detected, np.cos(bearing_rad), 1.0)
        buffer.own_x[:, k] = own[:, 0]
        buffer.own_y[:, k] = own[:, 2]
        buffer.present[:, k] = detected.astype(np.float64)
        buffer.end = k + 1
        return replace(self, buffer=buffer, start=start, stop=k + 1)

    def head(self, count: int) -> History:
        """The history of its ``count`` oldest scans (with the range prior's first scan).

        :param count: scans.
        """
        return replace(self, stop=self.start + count)

    def drop(self, count: int) -> History:
        """The history without its ``count`` oldest scans (and with the first of them the
        range prior's first scan)."""
        return replace(
            self,
            start=self.start + count,
            first_scan_time_s=None,
            start_time_s=float(self.buffer.times_s[self.start + count]),
        )

    @property
    def scans(self) -> int:
        """``K``."""
        return self.stop - self.start


def move_prior(prior: GaussianPrior, dt_s: float) -> GaussianPrior:
    """A Gaussian on the state at ``t`` as one on the state at ``t + dt`` (no process noise):
    ``m' = F m``, ``L' = F^-T L F^-1``.

    :param prior: the Gaussian.
    :param dt_s: the interval.
    """
    info = np.array(prior.information)
    info[..., :, 1] -= dt_s * info[..., :, 0]  # L F^-1, F^-1 = I - dt (E_01 + E_23)
    info[..., :, 3] -= dt_s * info[..., :, 2]
    info[..., 1, :] -= dt_s * info[..., 0, :]  # F^-T (L F^-1)
    info[..., 3, :] -= dt_s * info[..., 2, :]
    return GaussianPrior(propagate_cv(prior.mean, dt_s), 0.5 * (info + transpose(info)))


WINDOW_BYTES_PER_ROW_SCAN = 320
"""Peak bytes per start row and window scan of a step: the window's copies per start, the
residuals, weights and the 14 products of :func:`~ppf_tma.core.filters.mle_cost.normal_equations`
per scan (measured with ``tracemalloc`` over a full window and its folds: 297 to 584 bytes,
less as the window grows, above its fixed part, until the normal equations summed their
products in a cache-sized buffer (cd49712); since then 220 to 293 bytes on windows of 300
and 600 scans, and the fixed part alone on short ones, so 320 keeps the estimate above the
peak and within twice it, ``test_reliab``)."""
WINDOW_FIXED_BYTES = 128 * 1024
"""Peak bytes of a step beside the window's (its 4 x 4 matrices, the solver's bookkeeping)."""


LEG_FIT_MIN_ROWS = 4
"""Two-leg fits one solver call holds at least (a leg-change search of one run in 4 calls
of its 16 coarse candidates, not 16)."""
LEG_FIT_ROW_FACTOR = 1.5
"""A two-leg fit's row costs this many start rows (its old and new windows, evaluated one
after the other, and their copies)."""
LEG_SCORE_ROWS = 3.0
"""The leg-change test of a run costs this many start rows (its prefix sums and per-candidate
matrices: 600-1100 bytes per scan, measured with ``tracemalloc`` at 120 and 300 scans)."""


def leg_fit_rows(runs: int, restarts: int) -> int:
    """Two-leg fits per solver call: as many as keep a search within the memory of a step's
    start rows ``R (1 + restarts)``, at least :data:`LEG_FIT_MIN_ROWS`.

    :param runs: ``R``.
    :param restarts: fresh starts per scan.
    """
    return max(int(runs * (1 + restarts) / LEG_FIT_ROW_FACTOR), LEG_FIT_MIN_ROWS)


def window_bytes(window_scans: int, restarts: int, runs: int, legs: bool = False) -> int:
    """Peak bytes of the batch estimator with a full window: its start rows, ``R (1 +
    restarts)``, or (``legs``) a leg-change search's :func:`leg_fit_rows` (each
    :data:`LEG_FIT_ROW_FACTOR` rows) or test (:data:`LEG_SCORE_ROWS` per run), whichever is
    more, over ``window_scans`` scans at
    :data:`WINDOW_BYTES_PER_ROW_SCAN`, plus :data:`WINDOW_FIXED_BYTES` and 8 kB per run.

    :param window_scans: ``W``.
    :param restarts: fresh starts per scan.
    :param runs: ``R``.
    :param legs: whether leg changes are detected.
    """
    rows: float = runs * (1 + restarts)
    if legs:
        fits = LEG_FIT_ROW_FACTOR * leg_fit_rows(runs, restarts)
        rows = max(rows, fits, LEG_SCORE_ROWS * runs)
    peak = WINDOW_BYTES_PER_ROW_SCAN * rows * window_scans
    return int(peak) + WINDOW_FIXED_BYTES + 8192 * runs


FOLD_BLOCKS = 16
"""The window is folded in blocks of ``window_scans // FOLD_BLOCKS`` scans (at least one):
a fold costs about one solve whatever its size, so folding every scan would double the mean
cost of a step on a long track."""


def fold_block(window_scans: int) -> int:
    """Scans folded at once when the window overflows (``window_scans`` between ``W + 1 -
    block`` and ``W``).

    :param window_scans: ``W``.
    """
    return max(1, window_scans // FOLD_BLOCKS)


def fold_count(times_s: FloatArray, time_s: float, options: MLEOptions) -> int:
    """Scans to fold out of a window at ``times_s`` (the newest at ``time_s``): none while
    it holds at most ``options.window_scans`` scans and at most ``options.window_s``
    seconds; else its oldest in a block that makes room for :data:`FOLD_BLOCKS` more (a
    window over ``W`` scans keeps ``W + 1 - fold_block(W)``, one over ``window_s`` keeps the
    scans of its last ``window_s (1 - 1 / FOLD_BLOCKS)`` seconds).

    :param times_s: the window's scan times ``(K,)``, the new scan's included.
    :param time_s: the new scan's time.
    :param options: the window's limits.
    """
    scans = times_s.shape[0]
    count = 0
    if scans > options.window_scans:
        count = scans - options.window_scans - 1 + fold_block(options.window_scans)
    if options.window_s > 0.0 and time_s - times_s[0] > options.window_s:
        keep_s = options.window_s * (1.0 - 1.0 / FOLD_BLOCKS)
        count = max(count, int(np.searchsorted(times_s, time_s - keep_s)))
    return min(count, scans - 1)


def transition(dt_s: float) -> FloatArray:
    """``F(dt)`` of eq. (3) for any ``dt`` (also negative).

    :param dt_s: the interval.
    """
    f = np.eye(STATE_DIM)
    f[0, 1] = f[2, 3] = dt_s
    return f


def age_information(information: FloatArray, noise: FloatArray) -> tuple[FloatArray, BoolArray]:
    """``(L^-1 + N)^-1`` ``(B, 4, 4)`` of informations ``L`` that may be singular (positive
    semi-definite), as ``L - L (N^-1 + L)^-1 L``; where ``N`` is 0 (no fold noise), ``L``.

    :param information: ``L`` ``(B, 4, 4)``.
    :param noise: ``N`` ``(4, 4)``, positive definite or 0.
    :returns: the aged informations and whether each is finite (its inner inverse exists).
    """
    finite: BoolArray = np.asarray(np.isfinite(information).all(axis=(1, 2)))
    if not np.any(noise):
        return information.copy(), finite
    noise_info, ok_noise = spd_inverse(np.asarray(noise[None]))
    inner, ok = spd_inverse(noise_info + np.where(finite[:, None, None], information, 0.0))
    aged = information - information @ inner @ information
    aged = 0.5 * (aged + np.swapaxes(aged, -1, -2))
    good = ok & finite & bool(ok_noise.all()) & np.isfinite(aged).all(axis=(1, 2))
    return aged, np.asarray(good)

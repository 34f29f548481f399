"""The bearing history of the batch estimator (:mod:`~ppf_tma.core.filters.mle`) and the
algebra of moving a Gaussian prior on the target state in time."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ppf_tma.core.filters.kalman_common import BoolArray, FloatArray, transpose
from ppf_tma.core.filters.mle_cost import GaussianPrior
from ppf_tma.core.models import STATE_DIM, propagate_cv


@dataclass(frozen=True)
class History:
    """The scans in the window, every run's (immutable: a step builds a new one).

    :param times_s: scan times ``(K,)``.
    :param inv_sigma: ``1 / sigma`` per scan ``(K,)``.
    :param sin_z: ``sin`` of the bearings ``(R, K)`` (0 where missed).
    :param cos_z: ``cos`` of the bearings ``(R, K)`` (1 where missed).
    :param own_x: ownship east ``(R, K)``.
    :param own_y: ownship north ``(R, K)``.
    :param present: 1.0 where the scan has a bearing, 0.0 where it was missed ``(R, K)``.
    :param origin_time_s: time of the first scan while it is in the window (None after).
    :param start_time_s: time up to which the folded prior has been aged (the first scan's
        time, then the window's start).
    """

    times_s: FloatArray
    inv_sigma: FloatArray
    sin_z: FloatArray
    cos_z: FloatArray
    own_x: FloatArray
    own_y: FloatArray
    present: FloatArray
    origin_time_s: float | None
    start_time_s: float

    def append(
        self,
        time_s: float,
        sigma_rad: float,
        bearing_rad: FloatArray,
        own: FloatArray,
        detected: BoolArray,
    ) -> History:
        """The history with one more scan.

        :param time_s: its time.
        :param sigma_rad: its bearing sigma.
        :param bearing_rad: bearings ``(R,)``.
        :param own: ownship states ``(R, 4)``.
        :param detected: ``(R,)``.
        """

        def add(old: FloatArray, new: FloatArray) -> FloatArray:
            return np.concatenate([old, new[:, None]], axis=1)

        return replace(
            self,
            times_s=np.append(self.times_s, time_s),
            inv_sigma=np.append(self.inv_sigma, 1.0 / sigma_rad),
            sin_z=add(self.sin_z, np.where(detected, np.sin(bearing_rad), 0.0)),
            cos_z=add(self.cos_z, np.where(detected, np.cos(bearing_rad), 1.0)),
            own_x=add(self.own_x, own[:, 0]),
            own_y=add(self.own_y, own[:, 2]),
            present=add(self.present, detected.astype(np.float64)),
        )

    def drop(self, count: int) -> History:
        """The history without its ``count`` oldest scans (and the origin with them)."""
        return replace(
            self,
            times_s=self.times_s[count:],
            inv_sigma=self.inv_sigma[count:],
            sin_z=self.sin_z[:, count:],
            cos_z=self.cos_z[:, count:],
            own_x=self.own_x[:, count:],
            own_y=self.own_y[:, count:],
            present=self.present[:, count:],
            origin_time_s=None,
            start_time_s=float(self.times_s[count]),
        )

    @property
    def scans(self) -> int:
        """``K``."""
        return int(self.times_s.shape[0])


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


WINDOW_BYTES_PER_ROW_SCAN = 400
"""Peak bytes per start row and window scan of a step: the window's copies per start, the
residuals, weights and the 15 products of :func:`~ppf_tma.core.filters.mle_cost.bearing_sums`
per scan (measured with ``tracemalloc`` over a full window and its folds: 297 to 584 bytes,
less as the window grows, above its fixed part)."""
WINDOW_FIXED_BYTES = 128 * 1024
"""Peak bytes of a step beside the window's (its 4 x 4 matrices, the solver's bookkeeping)."""


def window_bytes(window_scans: int, restarts: int, runs: int) -> int:
    """Peak bytes of the batch estimator with a full window: ``R (1 + restarts)`` start rows
    over ``window_scans`` scans at :data:`WINDOW_BYTES_PER_ROW_SCAN`, plus
    :data:`WINDOW_FIXED_BYTES` and 8 kB per run.

    :param window_scans: ``W``.
    :param restarts: fresh starts per scan.
    :param runs: ``R``.
    """
    rows = runs * (1 + restarts)
    return WINDOW_BYTES_PER_ROW_SCAN * rows * window_scans + WINDOW_FIXED_BYTES + 8192 * runs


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


def transition(dt_s: float) -> FloatArray:
    """``F(dt)`` of eq. (3) for any ``dt`` (also negative).

    :param dt_s: the interval.
    """
    f = np.eye(STATE_DIM)
    f[0, 1] = f[2, 3] = dt_s
    return f

"""Error metrics of TMA runs: position errors, RMS, divergence."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ppf_tma.core.arrays import BoolArray, FloatArray


def position_error(estimate: npt.ArrayLike, truth: npt.ArrayLike) -> FloatArray:
    """Euclidean position error of states ``[x, vx, y, vy]``.

    :param estimate: estimated states ``(..., 4)``.
    :param truth: true states ``(..., 4)`` (broadcastable).
    :returns: errors ``(...)`` in metres.
    """
    e = np.asarray(estimate, dtype=np.float64) - np.asarray(truth, dtype=np.float64)
    # sqrt, * and + are correctly rounded on every code path; hypot's SIMD and strided
    # paths differ in the last bit, which would make results depend on the batch size.
    return np.sqrt(e[..., 0] * e[..., 0] + e[..., 2] * e[..., 2])


def rms(errors: npt.ArrayLike, axis: int = 0) -> FloatArray:
    """Root mean square over an axis (the Monte Carlo runs by default).

    :param errors: errors, e.g. ``(R, K)``.
    :param axis: the axis to average.
    """
    e = np.asarray(errors, dtype=np.float64)
    return np.sqrt(np.mean(e * e, axis=axis))


def diverged(final_error_m: npt.ArrayLike, threshold_m: float = 1000.0) -> BoolArray:
    """Divergence flags: final position error larger than the threshold (paper: 1 km).

    :param final_error_m: final position errors ``(R,)``.
    :param threshold_m: threshold in metres.
    """
    return np.asarray(final_error_m, dtype=np.float64) > threshold_m

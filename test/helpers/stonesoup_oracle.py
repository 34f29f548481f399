"""Stone Soup as a test oracle: what the Kalman and IMM cross-checks share (the frames and
conventions are explained in ``test_core_kalman_stonesoup``).  Import it only after
``pytest.importorskip("stonesoup")``."""

from __future__ import annotations

import datetime as dt

import numpy as np
from stonesoup.models.measurement.nonlinear import Cartesian2DToBearing
from stonesoup.types.state import GaussianState

EPOCH = dt.datetime(2020, 1, 1)
"""Stone Soup's clock starts here (our t = 0)."""


class AnalyticBearing(Cartesian2DToBearing):
    """Stone Soup's ``Cartesian2DToBearing`` with the exact Jacobian of its function.

    ``phi = atan2(d1, d0)`` with ``d_i = s[mapping[i]] - offset[i]`` (no rotation), so
    ``dphi/ds[m0] = -d1 / (d0^2 + d1^2)`` and ``dphi/ds[m1] = d0 / (d0^2 + d1^2)``.
    """

    def jacobian(self, state: GaussianState, **kwargs: object) -> np.ndarray:
        assert not np.any(self.rotation_offset)
        vec = np.asarray(state.state_vector, dtype=float).ravel()
        d0 = vec[self.mapping[0]] - float(self.translation_offset[0, 0])
        d1 = vec[self.mapping[1]] - float(self.translation_offset[1, 0])
        jac = np.zeros((1, self.ndim_state))
        jac[0, self.mapping[0]] = -d1 / (d0 * d0 + d1 * d1)
        jac[0, self.mapping[1]] = d0 / (d0 * d0 + d1 * d1)
        return jac


def rotate(states: np.ndarray, angle_deg: float) -> np.ndarray:
    """Turn ``[x, vx, y, vy]`` clockwise by ``angle`` about the origin: bearings grow by it."""
    c, s = np.cos(np.radians(angle_deg)), np.sin(np.radians(angle_deg))
    out = states.copy()
    for pos, vel in ((0, 2), (1, 3)):
        out[..., pos] = c * states[..., pos] + s * states[..., vel]
        out[..., vel] = -s * states[..., pos] + c * states[..., vel]
    return out


def relative_difference(ours: np.ndarray, theirs: np.ndarray) -> float:
    """Largest ``|a - b| / max(|b|, floor)`` with a floor per quantity: 1e-3 of the largest
    magnitude of the same entry over the run (so that a covariance entry crossing zero is
    compared against its own scale, not against 0)."""
    floor = 1e-3 * np.abs(theirs).max(axis=0, keepdims=True)
    return float((np.abs(ours - theirs) / np.maximum(np.abs(theirs), floor)).max())

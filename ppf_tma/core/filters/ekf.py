"""Cartesian extended Kalman filter of bearings-only TMA (the classical baseline).

State: the relative state ``[x, vx, y, vy]`` of the paper's eq. (1)-(3).  Prediction is the
exact linear one, ``x = F x - U``, ``P = F P F^T + Q``; the update linearises the nautical
bearing ``h(x) = atan2(x, y)`` (eq. 4) about the predicted mean, with the wrapped innovation
and the Joseph-form covariance (with the gate and the robust updates of
:mod:`~ppf_tma.core.filters.kalman_robust` when the configuration asks for them).  The
Cartesian EKF is known to be optimistic (its covariance
collapses across range) before the ownship manoeuvre makes the range observable (Aidala and
Hammel 1983; Ristic, Arulampalam and Gordon 2004, ch. 6).
"""

from __future__ import annotations

import numpy as np

from ppf_tma.core.arrays import BoolArray, FloatArray, IndexArray
from ppf_tma.core.filters.kalman_base import (
    CartesianKalmanFilter,
    DetectedRuns,
    KalmanState,
    StateUpdate,
)
from ppf_tma.core.filters.kalman_common import (
    linearised_update,
    require,
)
from ppf_tma.core.filters.kalman_robust import RobustUpdate, UpdateRule, robust_linearised_update
from ppf_tma.core.models import bearing_residual

MIN_RANGE_M = 1.0
"""Smallest predicted range at which the bearing is linearised: below it ``H ~ 1/r`` blows up
and the update is refused (``ValueError``) instead of producing a meaningless state."""


def require_range(mean: FloatArray, filter_name: str, runs: IndexArray | None = None) -> None:
    """Raise a ``ValueError`` naming the runs whose predicted range (any component's) is
    below :data:`MIN_RANGE_M`.

    :param mean: predicted relative states ``(R, ..., 4)``.
    :param filter_name: the filter, for the message.
    :param runs: the batch index of each row (None: row ``i`` is run ``i``).
    """
    range2 = mean[..., 0] ** 2 + mean[..., 2] ** 2
    require(range2 >= MIN_RANGE_M**2, filter_name, f"predicted range below {MIN_RANGE_M} m", runs)


def bearing_gradient(mean: FloatArray) -> FloatArray:
    """Jacobian of ``h(x) = atan2(x, y)`` (eq. 4): ``H = [y/r^2, 0, -x/r^2, 0]``.

    :param mean: relative states ``(..., 4)``.
    :returns: ``(..., 4)``.
    """
    x, y = mean[..., 0], mean[..., 2]
    r2 = x * x + y * y
    h_row = np.zeros(mean.shape)
    h_row[..., 0] = y / r2
    h_row[..., 2] = -x / r2
    return h_row


def ekf_update(
    mean: FloatArray, cov: FloatArray, bearing_rad: FloatArray, sigma_rad: float
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """EKF bearing update: innovation ``wrap(z - h(x))`` in ``(-pi, pi]``, gradient ``H``,
    Joseph form (see :func:`~ppf_tma.core.filters.kalman_common.linearised_update`).

    :param mean: predicted relative states ``(R, ..., 4)``.
    :param cov: predicted covariances ``(R, ..., 4, 4)``.
    :param bearing_rad: bearings ``(R,)`` (broadcast over a bank's axis).
    :param sigma_rad: bearing standard deviation.
    :returns: updated mean and covariance, innovation ``nu`` and its variance ``S`` (the
        last two ``(R, ...)``).
    """
    z = bearing_rad.reshape(bearing_rad.shape + (1,) * (mean.ndim - 2))
    innovation = bearing_residual(mean[..., 0], mean[..., 2], z)
    new_mean, new_cov, s = linearised_update(
        mean, cov, bearing_gradient(mean), innovation, sigma_rad * sigma_rad
    )
    return new_mean, new_cov, innovation, s


def robust_ekf_update(
    rule: UpdateRule,
    mean: FloatArray,
    cov: FloatArray,
    bearing_rad: FloatArray,
    sigma_rad: float,
    forced: BoolArray,
) -> RobustUpdate:
    """The EKF bearing update under a gate and a robust likelihood
    (:func:`~ppf_tma.core.filters.kalman_robust.robust_linearised_update`).

    :param rule: the update rule.
    :param mean: predicted relative states ``(R, ..., 4)``.
    :param cov: predicted covariances ``(R, ..., 4, 4)``.
    :param bearing_rad: bearings ``(R,)`` (broadcast over a bank's axis).
    :param sigma_rad: bearing standard deviation.
    :param forced: ``(R,)`` runs the lock-out guard makes take their bearing.
    """
    z = bearing_rad.reshape(bearing_rad.shape + (1,) * (mean.ndim - 2))
    innovation = bearing_residual(mean[..., 0], mean[..., 2], z)
    return robust_linearised_update(
        rule, mean, cov, bearing_gradient(mean), innovation, sigma_rad * sigma_rad, forced
    )


class ExtendedKalmanFilter(CartesianKalmanFilter):
    """Cartesian EKF on the relative state, vectorised over runs.

    Initialised from exactly the particle filters' prior: the mean and covariance of
    :func:`~ppf_tma.core.filters.moments.prior_moments` (paper Section 5, eq. 13), no sampling.
    ``map_state`` equals ``state`` (a Gaussian's mode is its mean).  The update:
    :func:`ekf_update`, or :func:`robust_ekf_update` under a rule that is not plain; a
    predicted range below :data:`MIN_RANGE_M`, or a non-finite or non-positive-definite
    posterior, raises ``ValueError`` (filter unchanged).

    :param config: filter configuration (``particles`` and ``ppf`` ignored).
    :param rng: one generator or one per run (never drawn from).
    """

    name = "ekf"

    def _update(self, predicted: KalmanState, detected: DetectedRuns) -> StateUpdate:
        mean, cov = predicted
        z, sigma = detected.bearing_rad, detected.sigma_rad
        require_range(mean, self.name, detected.runs)
        if self.rule.plain:
            new_mean, new_cov, _, _ = ekf_update(mean, cov, z, sigma)
            outside = np.zeros(mean.shape[0], dtype=bool)
        else:
            update = robust_ekf_update(self.rule, mean, cov, z, sigma, detected.forced)
            new_mean, new_cov, outside = update.mean, update.cov, update.outside
        return self._posterior(predicted, (new_mean, new_cov), outside, detected), outside

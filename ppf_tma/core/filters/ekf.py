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

from ppf_tma.core.filters.kalman_base import KalmanFilterBase, KalmanState
from ppf_tma.core.filters.kalman_common import (
    BoolArray,
    FloatArray,
    IntArray,
    bad_runs,
    cv_predict,
    linearised_update,
    require,
)
from ppf_tma.core.filters.kalman_robust import RobustUpdate, UpdateRule, robust_linearised_update
from ppf_tma.core.filters.moments import prior_moments
from ppf_tma.core.models import bearing_residual

MIN_RANGE_M = 1.0
"""Smallest predicted range at which the bearing is linearised: below it ``H ~ 1/r`` blows up
and the update is refused (``ValueError``) instead of producing a meaningless state."""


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


def checked_ekf_update(
    pred_mean: FloatArray,
    pred_cov: FloatArray,
    bearing_rad: FloatArray,
    sigma_rad: float,
    filter_name: str,
    runs: IntArray | None = None,
    rule: UpdateRule | None = None,
    forced: BoolArray | None = None,
) -> tuple[FloatArray, FloatArray, BoolArray]:
    """The EKF update (:func:`ekf_update`, or :func:`robust_ekf_update` under a rule that
    is not plain) of predicted runs with the numerical checks.

    :param pred_mean: predicted means ``(R, 4)``.
    :param pred_cov: predicted covariances ``(R, 4, 4)``.
    :param bearing_rad: bearings ``(R,)``.
    :param sigma_rad: bearing standard deviation.
    :param filter_name: for the error messages.
    :param runs: the batch index of each row, for the error messages (None: row ``i``).
    :param rule: the update rule (None: the Gaussian update without a gate).
    :param forced: ``(R,)`` runs the lock-out guard makes take their bearing (None: none).
    :returns: updated mean and covariance (the prediction of the runs the rule holds) and
        the runs whose bearing is beyond the gate.
    :raises ValueError: when a predicted range is below :data:`MIN_RANGE_M` or a result is
        non-finite or not positive definite.
    """
    range2 = pred_mean[..., 0] ** 2 + pred_mean[..., 2] ** 2
    require(range2 >= MIN_RANGE_M**2, filter_name, f"predicted range below {MIN_RANGE_M} m", runs)
    outside = np.zeros(pred_mean.shape[0], dtype=bool)
    if rule is None or rule.plain:
        new_mean, new_cov, _, _ = ekf_update(pred_mean, pred_cov, bearing_rad, sigma_rad)
    else:
        if forced is None:
            forced = np.zeros(pred_mean.shape[0], dtype=bool)
        update = robust_ekf_update(rule, pred_mean, pred_cov, bearing_rad, sigma_rad, forced)
        outside = update.outside
        held = rule.held(outside, forced)
        new_mean = np.where(held[:, None], pred_mean, update.mean)
        new_cov = np.where(held[:, None, None], pred_cov, update.cov)
    require(~bad_runs(new_mean, new_cov), filter_name, "non-finite or non-PD posterior", runs)
    return new_mean, new_cov, outside


class ExtendedKalmanFilter(KalmanFilterBase):
    """Cartesian EKF on the relative state, vectorised over runs.

    Initialised from exactly the particle filters' prior: the mean and covariance of
    :func:`~ppf_tma.core.filters.moments.prior_moments` (paper Section 5, eq. 13), no sampling.
    ``map_state`` equals ``state`` (a Gaussian's mode is its mean).

    :param config: filter configuration (``particles`` and ``ppf`` ignored).
    :param rng: one generator or one per run (never drawn from).
    """

    name = "ekf"

    def _initial_state(self, bearing_rad: FloatArray, ownship: FloatArray) -> KalmanState:
        return prior_moments(bearing_rad, ownship[:, [1, 3]], self.config.prior)

    def _state(self) -> KalmanState:
        return self.mean, self.cov

    def _set_state(self, state: KalmanState) -> None:
        self.mean, self.cov = state

    def _predict(self, dt_s: float, ownship_u: FloatArray) -> KalmanState:
        return cv_predict(self.mean, self.cov, dt_s, ownship_u, self.config.process_noise)

    def _update(
        self,
        predicted: KalmanState,
        previous: KalmanState,
        bearing_rad: FloatArray,
        sigma_rad: float,
        runs: IntArray | None,
        forced: BoolArray,
    ) -> tuple[KalmanState, BoolArray]:
        mean, cov = predicted
        new_mean, new_cov, outside = checked_ekf_update(
            mean, cov, bearing_rad, sigma_rad, self.name, runs, self.rule, forced
        )
        return (new_mean, new_cov), outside

    def _moments(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        return self.mean.copy(), self.cov.copy(), self.mean.copy()

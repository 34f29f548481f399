"""Unscented Kalman filter of bearings-only TMA, in Cartesian relative coordinates.

Scaled unscented transform (Julier and Uhlmann 1997; Wan and van der Merwe 2000) with the
parameters of :class:`~ppf_tma.core.filters.config.UKFOptions`.  The motion model is linear,
so the prediction is the exact linear one (``x = F x - U``, ``P = F P F^T + Q``, eq. 2-3):
propagating sigma points through ``F`` and recombining them gives the same moments in exact
arithmetic (the points are symmetric about the mean).  The update draws ``2n + 1`` sigma
points from the predicted Gaussian, takes the nautical bearing ``atan2(x, y)`` (eq. 4) of
each, and handles the angle as Stone Soup 1.9 does: the predicted bearing is the weighted
circular mean ``atan2(sum W_m sin b_i, sum W_m cos b_i)``, and every deviation (sigma-point
bearing minus that mean, and the innovation) is wrapped into ``(-pi, pi]``.
"""

from __future__ import annotations

import math

import numpy as np

from ppf_tma.core.arrays import BoolArray, FloatArray
from ppf_tma.core.filters.config import UKFOptions
from ppf_tma.core.filters.kalman_base import (
    CartesianKalmanFilter,
    DetectedRuns,
    KalmanState,
    StateUpdate,
)
from ppf_tma.core.filters.kalman_common import (
    cholesky,
    outer,
    require,
    symmetrise,
    wrap_innovation,
)
from ppf_tma.core.filters.kalman_robust import (
    UpdateRule,
    covariance_variance,
    inflated,
    robust_variance,
)
from ppf_tma.core.models import STATE_DIM


def sigma_weights(options: UKFOptions, n: int = STATE_DIM) -> tuple[float, FloatArray, FloatArray]:
    """Scale and weights of the scaled unscented transform.

    ``lambda = alpha^2 (n + kappa) - n``, ``c = n + lambda``; ``W_m = [lambda / c, 1/(2c),
    ...]``, ``W_c = W_m`` except ``W_c[0] = lambda / c + 1 - alpha^2 + beta``.

    :param options: ``alpha``, ``beta``, ``kappa``.
    :param n: state dimension.
    :returns: ``c`` and the mean and covariance weights ``(2n + 1,)``.
    """
    alpha2 = options.alpha * options.alpha
    lam = alpha2 * (n + options.kappa) - n
    scale = n + lam
    mean_w = np.full(2 * n + 1, 0.5 / scale)
    mean_w[0] = lam / scale
    cov_w = mean_w.copy()
    cov_w[0] = lam / scale + (1.0 - alpha2 + options.beta)
    return scale, mean_w, cov_w


def sigma_points(mean: FloatArray, chol: FloatArray, scale: float) -> FloatArray:
    """``[m, m + sqrt(c) L_j (j = 1..n), m - sqrt(c) L_j (j = 1..n)]``, ``(..., 2n + 1, n)``.

    :param mean: ``(..., n)``.
    :param chol: lower Cholesky factors ``(..., n, n)`` of the covariance.
    :param scale: ``c = n + lambda``.
    """
    spread = math.sqrt(scale) * np.swapaxes(chol, -1, -2)  # row j: column j of L
    return np.concatenate(
        [mean[..., None, :], mean[..., None, :] + spread, mean[..., None, :] - spread], axis=-2
    )


def unscented_bearing(
    mean: FloatArray, cov: FloatArray, sigma_rad: float, options: UKFOptions
) -> tuple[FloatArray, FloatArray, FloatArray, BoolArray]:
    """The unscented moments of the bearing (module docstring).

    :param mean: predicted relative states ``(R, 4)``.
    :param cov: predicted covariances ``(R, 4, 4)``.
    :param sigma_rad: bearing standard deviation.
    :param options: sigma-point parameters.
    :returns: the predicted bearing (circular mean) ``(R,)``, its variance with the noise
        ``S`` ``(R,)``, the state-bearing cross-covariance ``(R, 4)`` and a mask ``(R,)`` of
        the runs whose predicted covariance had a Cholesky factor.
    """
    scale, mean_w, cov_w = sigma_weights(options)
    chol, factored = cholesky(cov)
    points = sigma_points(mean, np.where(factored[:, None, None], chol, 0.0), scale)
    bearings = np.arctan2(points[..., 0], points[..., 2])  # (R, 2n + 1)
    sin_sum, cos_sum = mean_w[0] * np.sin(bearings[:, 0]), mean_w[0] * np.cos(bearings[:, 0])
    for i in range(1, bearings.shape[1]):
        sin_sum = sin_sum + mean_w[i] * np.sin(bearings[:, i])
        cos_sum = cos_sum + mean_w[i] * np.cos(bearings[:, i])
    predicted = np.arctan2(sin_sum, cos_sum)
    deviation = wrap_innovation(bearings - predicted[:, None])
    state_dev = points - points[:, :1, :]
    s = np.full(mean.shape[0], sigma_rad * sigma_rad)
    cross = np.zeros(mean.shape)
    for i in range(bearings.shape[1]):
        s = s + cov_w[i] * deviation[:, i] * deviation[:, i]
        cross = cross + (cov_w[i] * deviation[:, i])[:, None] * state_dev[:, i]
    return predicted, s, cross, factored


def ukf_update(
    mean: FloatArray,
    cov: FloatArray,
    bearing_rad: FloatArray,
    sigma_rad: float,
    options: UKFOptions,
) -> tuple[FloatArray, FloatArray, FloatArray, BoolArray]:
    """Unscented bearing update (module docstring), ``P = P - K S K^T``.

    :param mean: predicted relative states ``(R, 4)``.
    :param cov: predicted covariances ``(R, 4, 4)``.
    :param bearing_rad: bearings ``(R,)``.
    :param sigma_rad: bearing standard deviation.
    :param options: sigma-point parameters.
    :returns: updated mean and covariance, the innovation ``(R,)`` and a mask ``(R,)`` of the
        runs whose predicted covariance had a Cholesky factor.
    """
    predicted, s, cross, factored = unscented_bearing(mean, cov, sigma_rad, options)
    gain = cross / s[:, None]
    innovation = wrap_innovation(bearing_rad - predicted)
    new_cov = symmetrise(cov - s[:, None, None] * outer(gain, gain))
    return mean + gain * innovation[:, None], new_cov, innovation, factored


def robust_ukf_update(
    rule: UpdateRule,
    mean: FloatArray,
    cov: FloatArray,
    bearing_rad: FloatArray,
    sigma_rad: float,
    options: UKFOptions,
    forced: BoolArray,
) -> tuple[FloatArray, FloatArray, BoolArray, BoolArray]:
    """The unscented update under a gate and a robust likelihood: the gate and the robust
    variance act on the sigma points' bearing variance ``a = S - sigma^2``; the guard's
    inflation ``P -> lambda P`` scales ``a`` and the cross-covariance by ``lambda`` (exact
    for the spread of the points, to first order for the bearing's nonlinearity); the
    covariance is updated with the variance of
    :func:`~ppf_tma.core.filters.kalman_robust.covariance_variance`
    (``P - S K K^T`` with ``K = C / S``, ``S = a + var``; the mean's gain takes the robust
    variance).

    :param rule: the update rule.
    :param mean: predicted relative states ``(R, 4)``.
    :param cov: predicted covariances ``(R, 4, 4)``.
    :param bearing_rad: bearings ``(R,)``.
    :param sigma_rad: bearing standard deviation.
    :param options: sigma-point parameters.
    :param forced: ``(R,)`` runs the lock-out guard makes take their bearing.
    :returns: updated mean and covariance, the runs whose bearing is beyond the gate and
        the factored mask.
    """
    var = sigma_rad * sigma_rad
    predicted, s, cross, factored = unscented_bearing(mean, cov, sigma_rad, options)
    innovation = wrap_innovation(bearing_rad - predicted)
    prior_var = s - var
    factor, outside = inflated(rule, innovation, prior_var, var, forced)
    if factor is not None:
        cov = cov * factor[:, None, None]
        cross = cross * factor[:, None]
        prior_var = prior_var * factor
    noise_var = robust_variance(rule, innovation, prior_var, var)
    s = prior_var + noise_var
    gain = cross / s[:, None]
    cov_var = covariance_variance(rule, noise_var, var)
    if cov_var is not noise_var:
        s = prior_var + cov_var
    cov_gain = cross / s[:, None]
    new_cov = symmetrise(cov - s[:, None, None] * outer(cov_gain, cov_gain))
    return mean + gain * innovation[:, None], new_cov, outside, factored


class UnscentedKalmanFilter(CartesianKalmanFilter):
    """Cartesian UKF on the relative state, vectorised over runs (module docstring).

    Initialised from the particle filters' prior (mean and covariance of
    :func:`~ppf_tma.core.filters.moments.prior_moments`, eq. 13).  ``map_state`` equals
    ``state``.  A predicted covariance without a Cholesky factor, or a non-finite /
    non-positive-definite posterior, raises ``ValueError`` (filter unchanged).

    :param config: filter configuration (``config.ukf`` holds ``alpha``, ``beta``, ``kappa``;
        ``particles`` and ``ppf`` are ignored; the gate and the robust updates:
        :func:`robust_ukf_update`).
    :param rng: one generator or one per run (never drawn from).
    """

    name = "ukf"

    def _update(self, predicted: KalmanState, detected: DetectedRuns) -> StateUpdate:
        pred_mean, pred_cov = predicted
        z, sigma, options = detected.bearing_rad, detected.sigma_rad, self.config.ukf
        if self.rule.plain:
            mean, cov, _, factored = ukf_update(pred_mean, pred_cov, z, sigma, options)
            outside = np.zeros(pred_mean.shape[0], dtype=bool)
        else:
            mean, cov, outside, factored = robust_ukf_update(
                self.rule, pred_mean, pred_cov, z, sigma, options, detected.forced
            )
        require(
            factored, self.name, "predicted covariance is not positive definite", detected.runs
        )
        return self._posterior(predicted, (mean, cov), outside, detected), outside

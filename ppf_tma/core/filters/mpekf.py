"""Modified-polar-coordinates EKF (Aidala and Hammel, IEEE TAC 28(3), 1983).

MP state ``y = [w, g, b, s] = [beta_dot, r_dot / r, beta, 1 / r]``, in that order, with the
paper's nautical bearing ``beta = atan2(x, y)`` (clockwise from north, eq. 4) and
``r = sqrt(x^2 + y^2)`` of the relative state ``[x, vx, y, vy]``, so

``x = sin(b) / s``, ``y = cos(b) / s``, ``vx = (g sin b + w cos b) / s``,
``vy = (g cos b - w sin b) / s``, and back ``w = (vx y - vy x) / r^2``,
``g = (x vx + y vy) / r^2``.

The bearing is a state, so the update is linear (``h(y) = b``); the range enters only
through ``s``, which is unobservable (its information stays with the prior) until the
ownship manoeuvres, without corrupting the observable components.  The prediction is the
exact MP transition of a constant-velocity target under any ownship motion: with
``c~ = c / r = [sin b, g sin b + w cos b, cos b, g cos b - w sin b]`` (known without the
range), ``u = F c~ - s U`` (eq. 2-3 divided by ``r``), and ``y' = [(u1 u2 - u3 u0)/rho^2,
(u0 u1 + u2 u3)/rho^2, atan2(u0, u2), s / rho]`` with ``rho^2 = u0^2 + u2^2`` (Aidala and
Hammel's eq. for the MP propagation, written with our state and bearing conventions).
"""

from __future__ import annotations

import numpy as np

from ppf_tma.core.arrays import FloatArray
from ppf_tma.core.filters.config import PriorConfig
from ppf_tma.core.filters.ekf import require_range
from ppf_tma.core.filters.kalman_base import (
    DetectedRuns,
    KalmanFilterBase,
    KalmanState,
    StateUpdate,
)
from ppf_tma.core.filters.kalman_common import (
    linearised_update,
    matmul,
    representable_covariance,
    sandwich,
)
from ppf_tma.core.filters.kalman_robust import robust_linearised_update
from ppf_tma.core.filters.moments import prior_moments
from ppf_tma.core.models import (
    STATE_DIM,
    bearing_residual,
    check_interval,
    process_noise_cov,
    wrap_angle,
)

W, G, B, S = 0, 1, 2, 3
"""Indices of ``beta_dot``, ``r_dot / r``, ``beta`` and ``1 / r`` in the MP state."""
MAX_RANGE_M = 1.0e6
"""An update that leaves ``1 / r`` below ``1 / MAX_RANGE_M`` (including negative, a target
"behind" the ownship) is repaired by setting ``1 / r = 1 / MAX_RANGE_M``: the bearing and
its rates are kept, the range is held at 1000 km, the covariance is kept."""


def cartesian_to_mp(c: FloatArray) -> FloatArray:
    """Relative Cartesian ``[x, vx, y, vy]`` to MP ``[w, g, b, s]``.

    :param c: ``(..., 4)`` with a non-zero position.
    :returns: ``(..., 4)``, ``b`` in ``(-pi, pi]``.
    """
    x, vx, y, vy = c[..., 0], c[..., 1], c[..., 2], c[..., 3]
    r2 = x * x + y * y
    out = np.empty(c.shape)
    out[..., W] = (vx * y - vy * x) / r2
    out[..., G] = (x * vx + y * vy) / r2
    out[..., B] = np.arctan2(x, y)
    out[..., S] = 1.0 / np.sqrt(r2)
    return out


def scaled_cartesian(y: FloatArray) -> FloatArray:
    """``c / r = [sin b, g sin b + w cos b, cos b, g cos b - w sin b]``: the Cartesian state
    divided by the range, known without the range.

    :param y: MP states ``(..., 4)``.
    :returns: ``(..., 4)``.
    """
    sb, cb = np.sin(y[..., B]), np.cos(y[..., B])
    w, g = y[..., W], y[..., G]
    return np.stack([sb, g * sb + w * cb, cb, g * cb - w * sb], axis=-1)


def mp_to_cartesian(y: FloatArray) -> FloatArray:
    """MP ``[w, g, b, s]`` to relative Cartesian ``[x, vx, y, vy]``.

    :param y: MP states ``(..., 4)`` with ``s > 0``.
    :returns: ``(..., 4)``.
    """
    return scaled_cartesian(y) / y[..., S : S + 1]


def mp_moments_to_cartesian(y: FloatArray, cov: FloatArray) -> tuple[FloatArray, FloatArray]:
    """MP Gaussians as published in Cartesian coordinates: the mean :func:`mp_to_cartesian`,
    the covariance ``J_c P J_c^T`` to first order, made representable
    (:func:`~ppf_tma.core.filters.kalman_common.representable_covariance`: with ``1 / r``
    held at its floor, ``J_c`` scales the line of sight by ``1 / s^2`` and rounding took the
    other eigenvalues, once to -0.04 at a condition of ~3e18).

    :param y: MP means ``(..., 4)``.
    :param cov: their covariances ``(..., 4, 4)``.
    """
    cartesian_cov = sandwich(mp_to_cartesian_jacobian(y), cov)
    return mp_to_cartesian(y), representable_covariance(cartesian_cov)


def scaled_cartesian_jacobian(y: FloatArray) -> FloatArray:
    """``d(c / r) / dy`` (the ``s`` column is zero).

    :param y: MP states ``(..., 4)``.
    :returns: ``(..., 4, 4)``.
    """
    sb, cb = np.sin(y[..., B]), np.cos(y[..., B])
    w, g = y[..., W], y[..., G]
    jac = np.zeros((*y.shape, STATE_DIM))
    jac[..., 0, B] = cb
    jac[..., 1, W], jac[..., 1, G], jac[..., 1, B] = cb, sb, g * cb - w * sb
    jac[..., 2, B] = -sb
    jac[..., 3, W], jac[..., 3, G], jac[..., 3, B] = -sb, cb, -g * sb - w * cb
    return jac


def mp_to_cartesian_jacobian(y: FloatArray) -> FloatArray:
    """``dc / dy`` of :func:`mp_to_cartesian`.

    :param y: MP states ``(..., 4)`` with ``s > 0``.
    :returns: ``(..., 4, 4)``.
    """
    s = y[..., S]
    jac = scaled_cartesian_jacobian(y) / s[..., None, None]
    jac[..., :, S] = -scaled_cartesian(y) / (s * s)[..., None]
    return jac


def _mp_of_direction(u: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """``w, g, b`` of a vector proportional to a Cartesian state, and ``rho^2``."""
    rho2 = u[..., 0] ** 2 + u[..., 2] ** 2
    w = (u[..., 1] * u[..., 2] - u[..., 3] * u[..., 0]) / rho2
    g = (u[..., 0] * u[..., 1] + u[..., 2] * u[..., 3]) / rho2
    return w, g, np.arctan2(u[..., 0], u[..., 2]), rho2


def _direction_jacobian(
    u: FloatArray, w: FloatArray, g: FloatArray, rho2: FloatArray
) -> FloatArray:
    """``d[w, g, b] / du`` in rows 0-2 of a ``(..., 4, 4)`` array (row 3 left zero)."""
    u0, u1, u2, u3 = u[..., 0], u[..., 1], u[..., 2], u[..., 3]
    jac = np.zeros((*u.shape, STATE_DIM))
    jac[..., W, 0], jac[..., W, 1] = -u3 - 2.0 * u0 * w, u2
    jac[..., W, 2], jac[..., W, 3] = u1 - 2.0 * u2 * w, -u0
    jac[..., G, 0], jac[..., G, 1] = u1 - 2.0 * u0 * g, u0
    jac[..., G, 2], jac[..., G, 3] = u3 - 2.0 * u2 * g, u2
    jac[..., B, 0], jac[..., B, 2] = u2, -u0
    return jac / rho2[..., None, None]


def cartesian_to_mp_jacobian(c: FloatArray) -> FloatArray:
    """``dy / dc`` of :func:`cartesian_to_mp`.

    :param c: relative Cartesian states ``(..., 4)`` with a non-zero position.
    :returns: ``(..., 4, 4)``.
    """
    w, g, _, r2 = _mp_of_direction(c)
    jac = _direction_jacobian(c, w, g, r2)
    r3 = r2 * np.sqrt(r2)
    jac[..., S, 0], jac[..., S, 2] = -c[..., 0] / r3, -c[..., 2] / r3
    return jac


def mp_predict(y: FloatArray, dt_s: float, ownship_u: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Exact MP transition of a constant-velocity target and its Jacobian.

    :param y: MP states ``(..., 4)`` with ``s > 0``.
    :param dt_s: interval ``T``.
    :param ownship_u: ownship term ``U_{k,k-1}`` of eq. (2)-(3), ``(..., 4)``.
    :returns: predicted MP states and ``dy'/dy``, ``(..., 4, 4)``.
    """
    dt = check_interval(dt_s)
    s = y[..., S]
    scaled = scaled_cartesian(y)
    u = scaled.copy()
    u[..., 0] += dt * scaled[..., 1]
    u[..., 2] += dt * scaled[..., 3]
    u -= s[..., None] * ownship_u
    w, g, b, rho2 = _mp_of_direction(u)
    rho = np.sqrt(rho2)
    pred = np.stack([w, g, b, s / rho], axis=-1)
    # chain rule: dy'/dy = dy'/du . du/dy, du/dy = F d(c~)/dy - U e_s^T, plus ds'/ds = 1/rho
    du_dy = scaled_cartesian_jacobian(y)
    du_dy[..., 0, :] += dt * du_dy[..., 1, :]
    du_dy[..., 2, :] += dt * du_dy[..., 3, :]
    du_dy[..., :, S] -= ownship_u
    dy_du = _direction_jacobian(u, w, g, rho2)
    rho3 = rho2 * rho
    dy_du[..., S, 0], dy_du[..., S, 2] = -s * u[..., 0] / rho3, -s * u[..., 2] / rho3
    jac = matmul(dy_du, du_dy)
    jac[..., S, S] += 1.0 / rho
    return pred, jac


def mp_prior(
    bearing_rad: FloatArray, ownship: FloatArray, prior: PriorConfig
) -> tuple[FloatArray, FloatArray]:
    """The prior of a first bearing (eq. 13) in MP coordinates: the mean of
    :func:`~ppf_tma.core.filters.moments.prior_moments` by :func:`cartesian_to_mp` (so
    ``b = z_1``, ``s = 1/R̄``), the covariance to first order, ``G P_1 G^T`` with ``G`` the
    Jacobian of Cartesian to MP at the prior mean.

    :param bearing_rad: first bearings ``(R,)``.
    :param ownship: ownship states ``(R, 4)``.
    :param prior: the prior.
    :returns: MP means ``(R, 4)`` and covariances ``(R, 4, 4)``.
    """
    mean, cov = prior_moments(bearing_rad, ownship[:, [1, 3]], prior)
    return cartesian_to_mp(mean), sandwich(cartesian_to_mp_jacobian(mean), cov)


def checked_mp_predict(
    y: FloatArray, dt_s: float, ownship_u: FloatArray, filter_name: str
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """:func:`mp_predict` and the predicted Cartesian states; a predicted range below
    ``MIN_RANGE_M`` raises (the MP state itself breaks down there, with or without a
    bearing).

    :param y: MP states ``(..., 4)``.
    :param dt_s: interval ``T``.
    :param ownship_u: ownship term ``U`` broadcast against ``y``.
    :param filter_name: for the error messages.
    :returns: predicted MP states, their Jacobian ``dy'/dy`` and the predicted Cartesian
        states.
    """
    with np.errstate(divide="ignore", invalid="ignore"):  # a zero range is caught below
        pred, jac = mp_predict(y, dt_s, ownship_u)
        pred_cart = mp_to_cartesian(pred)
    require_range(pred_cart, filter_name)
    return pred, jac, pred_cart


def mp_innovation(mean: FloatArray, bearing_rad: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The update's measurement ``h(y) = b`` of MP states: the wrapped innovation
    ``z - b`` in ``(-pi, pi]`` and the gradient ``h`` (1 at ``b``), for this filter and the
    IMM's modified-polar models (:mod:`~ppf_tma.core.filters.imm_coordinates`).

    :param mean: predicted MP states ``(..., 4)``.
    :param bearing_rad: bearings broadcast against ``mean[..., B]``.
    :returns: innovations ``(...)`` and gradients ``(..., 4)``.
    """
    innovation = bearing_residual(np.sin(mean[..., B]), np.cos(mean[..., B]), bearing_rad)
    h_row = np.zeros(mean.shape)
    h_row[..., B] = 1.0
    return innovation, h_row


def mp_repair(mean: FloatArray) -> None:
    """An updated MP state made valid, in place: ``b`` wrapped and ``1/r`` held at
    ``1/MAX_RANGE_M`` or above (:data:`MAX_RANGE_M`).

    :param mean: updated MP states ``(..., 4)``.
    """
    mean[..., B] = wrap_angle(mean[..., B])
    mean[..., S] = np.maximum(mean[..., S], 1.0 / MAX_RANGE_M)


class ModifiedPolarEKF(KalmanFilterBase):
    """EKF in modified polar coordinates, vectorised over runs (module docstring).

    Initialisation: the prior of :func:`~ppf_tma.core.filters.moments.prior_moments` (paper
    eq. 13) mapped to MP, the mean by :func:`cartesian_to_mp` (so ``b = z_1``,
    ``s = 1/R̄``) and the covariance to first order, ``G P_1 G^T`` with ``G`` the Jacobian
    of Cartesian to MP at the prior mean.  Prediction: the exact transition
    :func:`mp_predict`, ``P = J P J^T + G Q G^T`` with ``J`` its Jacobian and ``G`` that of
    Cartesian to MP at the predicted point (the Cartesian ``Q`` mapped to MP).  Update:
    ``h(y) = b``, innovation ``wrap(z - b)`` in ``(-pi, pi]``, Joseph form.  Output: the
    Cartesian state of the MP mean, with the covariance ``J_c P J_c^T`` (first order,
    representable: :func:`mp_moments_to_cartesian`); ``map_state`` equals ``state``.
    Repair: ``1/r`` below ``1/MAX_RANGE_M`` after an update is set to ``1/MAX_RANGE_M`` (see
    :data:`MAX_RANGE_M`); a predicted range below ``MIN_RANGE_M`` or a non-finite / non-PD
    result raises ``ValueError``.

    :param config: filter configuration (``particles``, ``ppf`` and ``likelihood`` ignored).
    :param rng: one generator or one per run (never drawn from).
    """

    name = "mpekf"

    def _initial_state(self, bearing_rad: FloatArray, ownship: FloatArray) -> KalmanState:
        return mp_prior(bearing_rad, ownship, self.config.prior)

    def _state(self) -> KalmanState:
        return self.mp_mean, self.mp_cov

    def _set_state(self, state: KalmanState) -> None:
        self.mp_mean, self.mp_cov = state

    def _predict(self, dt_s: float, ownship_u: FloatArray) -> KalmanState:
        """The exact MP transition (:func:`checked_mp_predict`)."""
        pred, jac, pred_cart = checked_mp_predict(self.mp_mean, dt_s, ownship_u, self.name)
        q_mp = sandwich(
            cartesian_to_mp_jacobian(pred_cart), process_noise_cov(dt_s, self.config.process_noise)
        )
        return pred, sandwich(jac, self.mp_cov) + q_mp

    def _update(self, predicted: KalmanState, detected: DetectedRuns) -> StateUpdate:
        pred, pred_cov = predicted
        z, var = detected.bearing_rad, detected.sigma_rad**2
        innovation, h_row = mp_innovation(pred, z)
        outside = np.zeros(pred.shape[0], dtype=bool)
        if self.rule.plain:
            mean, cov, _ = linearised_update(pred, pred_cov, h_row, innovation, var)
        else:
            update = robust_linearised_update(
                self.rule, pred, pred_cov, h_row, innovation, var, detected.forced
            )
            mean, cov, outside = update.mean, update.cov, update.outside
        mp_repair(mean)
        return self._posterior(predicted, (mean, cov), outside, detected), outside

    def _moments(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        state, cov = mp_moments_to_cartesian(self.mp_mean, self.mp_cov)
        return state, cov, state.copy()

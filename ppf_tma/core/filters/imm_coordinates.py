"""The state coordinates the IMM's models are filtered in (:mod:`ppf_tma.core.filters.imm`):
each coordinate system's prior of a first bearing, difference of two states, prediction of
every model, bearing update and way back to Cartesian.  :data:`CARTESIAN` is the ``ekf``'s
arithmetic (:mod:`ppf_tma.core.filters.ekf`), :data:`MODIFIED_POLAR` the ``mpekf``'s
(:mod:`ppf_tma.core.filters.mpekf`); ``IMMOptions.coordinates`` names one of
:data:`COORDINATES`."""

from __future__ import annotations

from dataclasses import dataclass

from ppf_tma.core.arrays import FloatArray
from ppf_tma.core.filters.config import PriorConfig
from ppf_tma.core.filters.ekf import require_range, robust_ekf_update
from ppf_tma.core.filters.kalman_base import DetectedRuns
from ppf_tma.core.filters.kalman_common import cv_sandwich, sandwich, wrap_innovation
from ppf_tma.core.filters.kalman_robust import RobustUpdate, UpdateRule, robust_linearised_update
from ppf_tma.core.filters.moments import prior_moments
from ppf_tma.core.filters.mpekf import (
    B,
    cartesian_to_mp_jacobian,
    checked_mp_predict,
    mp_innovation,
    mp_moments_to_cartesian,
    mp_prior,
    mp_repair,
)
from ppf_tma.core.models import process_noise_cov, propagate_cv


@dataclass(frozen=True)
class Coordinates:
    """The state coordinates the IMM's models are filtered in: Cartesian (:data:`CARTESIAN`,
    the ``ekf``'s arithmetic); :class:`ModifiedPolar` overrides each step with the
    ``mpekf``'s.

    :param name: the coordinates' name of :data:`~ppf_tma.core.filters.config.IMM_COORDINATES`.
    """

    name: str = "cartesian"

    def initial(
        self, bearing_rad: FloatArray, ownship: FloatArray, prior: PriorConfig
    ) -> tuple[FloatArray, FloatArray]:
        """The prior of a first bearing (eq. 13) in these coordinates, ``(R, 4)`` and
        ``(R, 4, 4)``.

        :param bearing_rad: first bearings ``(R,)``.
        :param ownship: ownship states ``(R, 4)``.
        :param prior: the prior.
        """
        return prior_moments(bearing_rad, ownship[:, [1, 3]], prior)

    def deviation(self, a: FloatArray, b: FloatArray) -> FloatArray:
        """``a - b``.

        :param a: states ``(..., 4)``.
        :param b: states ``(..., 4)``.
        """
        return a - b

    def predict(
        self, mean: FloatArray, cov: FloatArray, dt_s: float, ownship_u: FloatArray, name: str
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Every model moved over ``dt_s`` (eq. 2-3): its predicted mean, ``F P F^T``, and
        the process noise's covariance of unit intensity in these coordinates (the IMM
        scales it by each model's ``q_j``).

        :param mean: mixed means ``(R, M, 4)``.
        :param cov: mixed covariances ``(R, M, 4, 4)``.
        :param dt_s: interval.
        :param ownship_u: ownship term ``U`` ``(R, 4)``.
        :param name: the filter, for the error messages.
        """
        moved = propagate_cv(mean, dt_s) - ownship_u[:, None, :]
        return moved, cv_sandwich(cov, dt_s), process_noise_cov(dt_s, 1.0)

    def update(
        self, rule: UpdateRule, mean: FloatArray, cov: FloatArray, rows: DetectedRuns, name: str
    ) -> RobustUpdate:
        """Every model's bearing update under the rule (the linearised bearing of eq. 4).

        :param rule: the update rule.
        :param mean: predicted means ``(R, M, 4)``.
        :param cov: predicted covariances ``(R, M, 4, 4)``.
        :param rows: the detected runs (bearings ``(R,)``, sigma, the guard's forced runs,
            their indices for the error messages).
        :param name: the filter, for the error messages.
        :raises ValueError: when a model's predicted range is below ``MIN_RANGE_M``.
        """
        require_range(mean, name, rows.runs)
        return robust_ekf_update(rule, mean, cov, rows.bearing_rad, rows.sigma_rad, rows.forced)

    def cartesian(self, mean: FloatArray, cov: FloatArray) -> tuple[FloatArray, FloatArray]:
        """The models' Cartesian relative states and covariances (copies).

        :param mean: ``(R, M, 4)``.
        :param cov: ``(R, M, 4, 4)``.
        """
        return mean.copy(), cov.copy()


@dataclass(frozen=True)
class ModifiedPolar(Coordinates):
    """Modified polar coordinates ``[w, g, b, s]`` (:mod:`~ppf_tma.core.filters.mpekf`)."""

    name: str = "mp"

    def initial(
        self, bearing_rad: FloatArray, ownship: FloatArray, prior: PriorConfig
    ) -> tuple[FloatArray, FloatArray]:
        return mp_prior(bearing_rad, ownship, prior)

    def deviation(self, a: FloatArray, b: FloatArray) -> FloatArray:
        out = a - b
        out[..., B] = wrap_innovation(out[..., B])
        return out

    def predict(
        self, mean: FloatArray, cov: FloatArray, dt_s: float, ownship_u: FloatArray, name: str
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The exact MP transition of each model (:func:`checked_mp_predict`), ``J P J^T``
        and ``G Q_1 G^T`` (``G`` the Jacobian of Cartesian to MP at the model's predicted
        point, ``Q_1`` the Cartesian ``Q`` of unit intensity)."""
        pred, jac, pred_cart = checked_mp_predict(mean, dt_s, ownship_u[:, None, :], name)
        unit = sandwich(cartesian_to_mp_jacobian(pred_cart), process_noise_cov(dt_s, 1.0))
        return pred, sandwich(jac, cov), unit

    def update(
        self, rule: UpdateRule, mean: FloatArray, cov: FloatArray, rows: DetectedRuns, name: str
    ) -> RobustUpdate:
        """``h(y) = b``: the linear update of each model, then the ``mpekf``'s repair
        (:func:`~ppf_tma.core.filters.mpekf.mp_innovation`,
        :func:`~ppf_tma.core.filters.mpekf.mp_repair`)."""
        z, var = rows.bearing_rad[:, None], rows.sigma_rad * rows.sigma_rad
        innovation, h_row = mp_innovation(mean, z)
        update = robust_linearised_update(rule, mean, cov, h_row, innovation, var, rows.forced)
        mp_repair(update.mean)
        return update

    def cartesian(self, mean: FloatArray, cov: FloatArray) -> tuple[FloatArray, FloatArray]:
        return mp_moments_to_cartesian(mean, cov)


CARTESIAN = Coordinates()
"""The Cartesian models."""
MODIFIED_POLAR = ModifiedPolar()
"""The modified-polar models."""
COORDINATES: dict[str, Coordinates] = {c.name: c for c in (MODIFIED_POLAR, CARTESIAN)}
"""The IMM's coordinates by name (``IMMOptions.coordinates``)."""

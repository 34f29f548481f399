"""Innovation gating and robust measurement updates of the Kalman-family filters.

Every Kalman filter's bearing update reduces to scalars per run (or per bank component):
the wrapped innovation ``nu``, the predicted bearing variance without the noise ``a``
(``h P h^T`` of an EKF, ``P_bb`` of the MP-EKF, the sigma points' bearing variance of the UKF)
and the bearing noise variance ``sigma^2``.  This module decides, from those scalars alone,

* the **gate** (:func:`gate_scan`): a scan whose normalised innovation
  ``|nu| / sqrt(a + sigma^2)`` exceeds ``gate_sigma`` is predicted across like a missed
  detection (Bar-Shalom, Li and Kirubarajan 2001, sec. 5.4: the validation region).  A hard
  gate locks a track out once its prediction is wrong (a spurious first bearing, a drift
  under heavy tails): every later bearing falls outside it.  So after
  ``gate_max_consecutive`` gated scans in a row, a bearing beyond the gate that agrees with
  the gated ones before it (bearings that agree with each other and not with the track say
  the track is lost; the test, on the line of the last two gated bearings, is
  :meth:`~ppf_tma.core.filters.kalman_base.KalmanFilterBase._agrees_with_gated`) is taken
  by the **guard**, in one of two ways:

  - ``restart`` (the default): the run starts again from that bearing, with the prior of a
    first bearing (the track is declared lost and re-initiated, as a tracker's track
    management does);
  - ``inflate``: the predicted covariance is scaled by the fading factor
    ``lambda = (nu^2 / g^2 - sigma^2) / a`` that puts the bearing on the gate's edge (the
    innovation-matched fading factor of Xia, Rao, Ying and Shen 1994, "Adaptive fading
    Kalman filter with an application", Automatica 30(8)), and the update is taken.  It
    suits a track that drifted a few degrees; across tens of degrees the Cartesian
    filters' linearisation fails (measured in docs/filters.md);
* the **effective noise variance** ``sigma^2 / lambda`` of a robust update
  (:func:`robust_variance`), after which the ordinary Kalman update is applied, and the
  bank's **predictive log-likelihood** of a component's innovation
  (:func:`predictive_log_likelihood`): each is the likelihood model's
  (:meth:`~ppf_tma.core.noise.LikelihoodModel.kalman_variance`,
  :meth:`~ppf_tma.core.noise.LikelihoodModel.predictive_log_likelihood`): ``student-t``'s
  variational-Bayes update (Agamennoni, Nieto and Nebot 2012), ``huber``'s M-estimate
  (Karlgaard and Schaub 2007), ``gaussian``'s ``lambda = 1`` (:mod:`ppf_tma.core.noise`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ppf_tma.core.arrays import BoolArray, FloatArray
from ppf_tma.core.filters.config import GATE_GUARD, GATE_MAX_CONSECUTIVE, FilterConfig
from ppf_tma.core.filters.kalman_common import (
    dot,
    joseph,
    matvec,
)
from ppf_tma.core.noise import DEFAULT_LIKELIHOOD, LikelihoodModel, likelihood_model


@dataclass(frozen=True)
class UpdateRule:
    """What a Kalman filter's bearing update does beyond the Gaussian one (from a
    :class:`FilterConfig`).

    :param model: the likelihood's object (:mod:`ppf_tma.core.noise`; a configuration's
        :attr:`FilterConfig.likelihood_model`, the one resolution of its name): what the
        robust update asks.
    :param gate_sigma: the gate on the normalised innovation (0: off).
    :param gate_max_consecutive: gated scans in a row after which the next is taken (0: never,
        a hard gate); the default is :class:`FilterConfig`'s
        (:data:`~ppf_tma.core.filters.config.GATE_MAX_CONSECUTIVE`).
    :param guard: how the guard takes it: ``inflate`` (the fading factor) or ``restart``
        (the run starts again from it, with the prior of a first bearing; the default,
        :data:`~ppf_tma.core.filters.config.GATE_GUARD`).
    :param covariance_floor: bound a robust update's covariance by a bearing's Fisher
        information (:func:`covariance_variance`); False: the covariance of the robust
        variance, as the mean's.
    """

    model: LikelihoodModel = field(default_factory=lambda: likelihood_model(DEFAULT_LIKELIHOOD))
    gate_sigma: float = 0.0
    gate_max_consecutive: int = GATE_MAX_CONSECUTIVE
    guard: str = GATE_GUARD
    covariance_floor: bool = True

    @classmethod
    def of(cls, config: FilterConfig, covariance_floor: bool = True) -> UpdateRule:
        """The rule of a filter configuration.

        :param config: the configuration.
        :param covariance_floor: see the class doc.
        """
        return cls(
            config.likelihood_model,
            config.gate_sigma,
            config.gate_max_consecutive,
            config.gate_guard,
            covariance_floor,
        )

    @property
    def plain(self) -> bool:
        """Whether the update is the Gaussian one without a gate (the original code path)."""
        return self.model.gaussian and self.gate_sigma <= 0.0

    def held(self, outside: BoolArray, forced: BoolArray) -> BoolArray:
        """Runs that keep their prediction: beyond the gate, unless the guard forces them and
        inflates (a restarted run is replaced by the caller).

        :param outside: ``(R,)`` bearings beyond the gate.
        :param forced: ``(R,)`` runs the guard makes take their bearing.
        """
        return outside if self.guard == "restart" else np.asarray(outside & ~forced)

    def forced(self, consecutive: FloatArray | np.ndarray) -> BoolArray:
        """Runs whose next bearing is taken whatever its innovation (the lock-out guard).

        :param consecutive: gated scans in a row per run.
        """
        k = self.gate_max_consecutive
        return np.asarray(consecutive >= k) if k > 0 else np.zeros(np.shape(consecutive), bool)


@dataclass(frozen=True)
class GateDecision:
    """The gate's verdict on each innovation.

    :param outside: the innovation is beyond the gate.
    :param inflation: the covariance factor ``lambda >= 1`` of a forced update (1 elsewhere).
    """

    outside: BoolArray
    inflation: FloatArray


def gate_scan(
    innovation: FloatArray,
    prior_var: FloatArray,
    var: float,
    gate_sigma: float,
    forced: BoolArray,
) -> GateDecision:
    """Which innovations are beyond the gate, and the fading factor of the forced ones.

    :param innovation: wrapped innovations ``nu`` ``(R, ...)``.
    :param prior_var: predicted bearing variances without the noise ``a`` ``(R, ...)``.
    :param var: the bearing noise variance ``sigma^2``.
    :param gate_sigma: the gate ``g`` (> 0).
    :param forced: ``(R,)`` runs whose bearing is taken whatever its innovation.
    :returns: the decision; ``inflation = max(1, (nu^2 / g^2 - sigma^2) / a)`` where
        ``forced`` and the innovation is outside, 1 elsewhere.
    """
    nu2 = innovation * innovation
    gate2 = gate_sigma * gate_sigma
    outside = nu2 > gate2 * (prior_var + var)
    force = forced.reshape(forced.shape + (1,) * (innovation.ndim - 1))
    with np.errstate(divide="ignore", invalid="ignore"):
        fading = (nu2 / gate2 - var) / prior_var
    inflation = np.where(force & outside & np.isfinite(fading), np.maximum(fading, 1.0), 1.0)
    return GateDecision(outside, inflation)


def robust_variance(
    rule: UpdateRule, innovation: FloatArray, prior_var: FloatArray, var: float
) -> FloatArray:
    """The effective noise variance ``sigma^2 / lambda`` of the robust update (module doc).

    :param rule: the likelihood and its parameters.
    :param innovation: wrapped innovations ``(R, ...)``.
    :param prior_var: predicted bearing variances without the noise ``a`` ``(R, ...)``.
    :param var: the bearing noise variance ``sigma^2``.
    :returns: ``(R, ...)``; ``sigma^2`` everywhere for the Gaussian likelihood.
    """
    return rule.model.kalman_variance(innovation, prior_var, var)


def covariance_variance(rule: UpdateRule, noise_var: FloatArray, var: float) -> FloatArray:
    """The noise variance of the covariance's update: the robust variance ``sigma^2 / lambda``
    of the mean's update, but never below ``1 / I``, the variance of one bearing's Fisher
    information under the likelihood's own density
    (:meth:`~ppf_tma.core.noise.NoiseModel.information`: ``sigma^2 (nu + 3) / (nu + 1)`` for
    Student-t, ``sigma^2 / 0.774`` for Huber at ``c = 1.345``; ``sigma^2`` for the Gaussian,
    whose update is unchanged).

    A robust update weighs a bearing by ``lambda``, and the ordinary update with
    ``sigma^2 / lambda`` then claims ``lambda / sigma^2`` of information from it.  For the
    variational-Bayes Student-t update ``E[lambda] = 1`` under its own noise (the posterior
    mean of the scale mixture's precision averages to the prior's), so its covariance
    claimed the information of a Gaussian bearing, ``1 / sigma^2``, where a Student-t bearing
    holds ``(nu + 1) / ((nu + 3) sigma^2)``, two thirds of it at ``nu = 3``: the mean-field
    approximation's known optimism about the variance.  Bounding the covariance's variance
    by ``1 / I`` gives the asymptotic covariance of the M-estimate under the likelihood's
    density (Huber 1981, sec. 3.2: ``E[psi^2] / E[psi']^2 = 1 / I`` for the maximum-likelihood
    ``psi``) while a down-weighted bearing (``sigma^2 / lambda > 1 / I``) still adds only
    what its weight says.  The mean is the robust update's, as before.

    :param rule: the likelihood.
    :param noise_var: the robust variances ``sigma^2 / lambda`` ``(R, ...)``.
    :param var: the bearing noise variance ``sigma^2``.
    :returns: ``(R, ...)``; *noise_var* itself for the Gaussian likelihood (and without
        :attr:`UpdateRule.covariance_floor`).
    """
    if rule.model.gaussian or not rule.covariance_floor:
        return noise_var
    floor = 1.0 / rule.model.information(math.sqrt(var))
    return np.maximum(noise_var, floor)


def predictive_log_likelihood(
    rule: UpdateRule, innovation: FloatArray, innovation_var: FloatArray
) -> FloatArray:
    """Log predictive density of the innovations (module doc), up to a constant shared by
    every component of a bank.

    :param rule: the likelihood.
    :param innovation: innovations ``(R, M)``.
    :param innovation_var: their variances ``S = a + sigma^2`` ``(R, M)``.
    """
    return rule.model.predictive_log_likelihood(innovation, innovation_var)


@dataclass(frozen=True)
class RobustUpdate:
    """A linearised bearing update under an :class:`UpdateRule`.

    :param mean: updated means ``(R, ..., 4)`` (garbage where ``gated``: keep the prediction).
    :param cov: updated covariances ``(R, ..., 4, 4)``.
    :param innovation: the innovations ``(R, ...)``.
    :param innovation_var: ``S = lambda a + sigma^2`` with the nominal noise, the variance of
        the predictive likelihood ``(R, ...)``.
    :param outside: innovations beyond the gate ``(R, ...)`` (all False without a gate).
    """

    mean: FloatArray
    cov: FloatArray
    innovation: FloatArray
    innovation_var: FloatArray
    outside: BoolArray


def inflated(
    rule: UpdateRule,
    innovation: FloatArray,
    prior_var: FloatArray,
    var: float,
    forced: BoolArray,
) -> tuple[FloatArray | None, BoolArray]:
    """The covariance factor of each innovation (the guard's fading factor where forced and
    the guard inflates, else 1; None when it is 1 everywhere) and the innovations beyond the
    gate.

    :param rule: the gate.
    :param innovation: ``(R, ...)``.
    :param prior_var: ``a`` ``(R, ...)``.
    :param var: ``sigma^2``.
    :param forced: ``(R,)``.
    """
    if rule.gate_sigma <= 0.0:
        return None, np.zeros(innovation.shape, dtype=bool)
    decision = gate_scan(innovation, prior_var, var, rule.gate_sigma, forced)
    if rule.guard != "inflate" or not forced.any():
        return None, decision.outside
    return decision.inflation, decision.outside


def robust_linearised_update(
    rule: UpdateRule,
    mean: FloatArray,
    cov: FloatArray,
    h_row: FloatArray,
    innovation: FloatArray,
    var: float,
    forced: BoolArray,
) -> RobustUpdate:
    """The Kalman update of one scalar bearing with gradient ``h`` (Joseph form) under the
    rule: the gate's verdict, the guard's inflation ``P -> lambda P`` of forced runs, then the
    update of the mean with the robust variance (:func:`robust_variance`) and of the
    covariance with :func:`covariance_variance` (the same for the Gaussian likelihood).

    :param rule: the rule.
    :param mean: predicted means ``(R, ..., 4)``.
    :param cov: predicted covariances ``(R, ..., 4, 4)``.
    :param h_row: gradients ``(R, ..., 4)``.
    :param innovation: wrapped innovations ``(R, ...)``.
    :param var: the bearing noise variance ``sigma^2``.
    :param forced: ``(R,)`` runs whose bearing is taken whatever its innovation.
    """
    p_h = matvec(cov, h_row)
    prior_var = dot(h_row, p_h)
    factor, outside = inflated(rule, innovation, prior_var, var, forced)
    if factor is not None:
        cov = cov * factor[..., None, None]
        p_h = p_h * factor[..., None]
        prior_var = prior_var * factor
    noise_var = robust_variance(rule, innovation, prior_var, var)
    gain = p_h / (prior_var + noise_var)[..., None]
    cov_var = covariance_variance(rule, noise_var, var)
    cov_gain = gain if cov_var is noise_var else p_h / (prior_var + cov_var)[..., None]
    new_cov = joseph(cov, cov_gain, h_row, p_h, cov_var[..., None, None])
    return RobustUpdate(
        mean + gain * innovation[..., None], new_cov, innovation, prior_var + var, outside
    )

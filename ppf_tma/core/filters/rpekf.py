"""Range-parameterised EKF: a bank of Cartesian EKFs over a range interval (Peach, IEE Proc.
F 142(1), 1995; as compared with the PF in Arulampalam and Ristic, SPIE 4048, 2000, and in
Ristic, Arulampalam and Gordon, *Beyond the Kalman Filter*, 2004, ch. 6).

The interval ``[r_min, r_max]`` is cut into ``M`` sub-intervals of constant ratio
``rho = (r_max / r_min)^(1/M)``; component ``i = 1..M`` starts at the sub-interval's centre
``r_i = r_min rho^(i-1) (rho + 1) / 2`` with ``sigma_i = C_v r_i`` and Peach's coefficient
of variation ``C_v = 2 (rho - 1) / (sqrt(12) (rho + 1))`` (the standard deviation of a
uniform distribution over the sub-interval divided by its centre), along the first bearing,
with the bearing and velocity parts of the particle filters' prior.  Each component is our
:mod:`~ppf_tma.core.filters.ekf`; the weights start equal and are multiplied by the
innovation likelihood ``N(nu_i; 0, S_i)`` of every bearing (log space, normalised by their
sum).  The estimate is the mixture's mean and covariance.

Robust updates and the gate (:mod:`~ppf_tma.core.filters.kalman_robust`): each component
takes the robust update of its own innovation, and the weights are multiplied by the robust
predictive likelihood (Student-t or Huber) instead of the Gaussian one.  The gate is the
bank's validation region, the union of the components' gates: a scan is gated (predicted
across, every weight unchanged, like a missed detection) when every live component's
normalised innovation exceeds ``gate_sigma``; otherwise every component is updated and the
weights tell the components apart.  The lock-out guard inflates each component's
covariance by its own fading factor.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ppf_tma.core.arrays import FloatArray
from ppf_tma.core.filters.config import FilterConfig, PriorConfig, RangeBankOptions
from ppf_tma.core.filters.ekf import MIN_RANGE_M, ekf_update, robust_ekf_update
from ppf_tma.core.filters.kalman_base import (
    DetectedRuns,
    KalmanFilterBase,
    KalmanState,
    StateUpdate,
    where_held,
)
from ppf_tma.core.filters.kalman_common import (
    bad_entries,
    bad_runs,
    cv_predict,
    outer,
    require,
    symmetrise,
)
from ppf_tma.core.filters.kalman_robust import predictive_log_likelihood
from ppf_tma.core.filters.moments import prior_moments

MIN_DERIVED_RANGE_M = 1000.0
"""Floor of the derived ``r_min``: a bank reaching down to the ownship would spend its
components on ranges a sonar contact practically never has, and ``rho`` would explode."""


def range_interval(prior: PriorConfig, options: RangeBankOptions) -> tuple[float, float]:
    """The bank's range interval.

    A bound of 0 is derived from the prior: ``r_min = max(R̄ - 3 sigma_R, 1 km)``,
    ``r_max = R̄ + 3 sigma_R`` (with the paper's prior: 1 km to 20.5 km).

    :param prior: the prior (``range_m``, ``range_sigma_m``).
    :param options: the bank's options.
    :returns: ``(r_min, r_max)``.
    :raises ValueError: when the interval is empty.
    """
    r_min = options.range_min_m or max(
        prior.range_m - 3.0 * prior.range_sigma_m, MIN_DERIVED_RANGE_M
    )
    r_max = options.range_max_m or prior.range_m + 3.0 * prior.range_sigma_m
    if not r_max > r_min > 0.0:
        raise ValueError(
            f"range_bank interval must have 0 < range_min_m < range_max_m, got "
            f"[{r_min!r}, {r_max!r}] (0 means derived from the prior)"
        )
    return r_min, r_max


def bank_ranges(r_min: float, r_max: float, components: int) -> tuple[FloatArray, FloatArray]:
    """Initial ranges ``r_i`` and their standard deviations ``sigma_i = C_v r_i``.

    :param r_min: smallest range (> 0).
    :param r_max: largest range (> ``r_min``).
    :param components: ``M``.
    :returns: ``(M,)`` ranges and ``(M,)`` sigmas.
    """
    rho = (r_max / r_min) ** (1.0 / components)
    coeff_var = 2.0 * (rho - 1.0) / (math.sqrt(12.0) * (rho + 1.0))
    ranges = r_min * rho ** np.arange(components) * (rho + 1.0) / 2.0
    return ranges, coeff_var * ranges


def component_priors(
    prior: PriorConfig, ranges: FloatArray, sigmas: FloatArray
) -> list[PriorConfig]:
    """The prior of each component: the bank's range and sigma, the rest as ``prior``.

    :param prior: the filters' prior.
    :param ranges: ``(M,)`` initial ranges.
    :param sigmas: ``(M,)`` their standard deviations.
    """
    return [
        replace(prior, range_m=float(r), range_sigma_m=float(s))
        for r, s in zip(ranges, sigmas, strict=True)
    ]


def normalise_log_weights(log_w: FloatArray) -> FloatArray:
    """``log w - log sum exp(log w)`` over the last axis, summed in order (batch-stable).

    :param log_w: ``(R, M)`` with at least one finite entry per run.
    """
    top = log_w.max(axis=1, keepdims=True)
    shifted = np.exp(log_w - top)
    total = shifted[:, 0].copy()
    for i in range(1, log_w.shape[1]):
        total += shifted[:, i]
    return np.asarray(log_w - (top + np.log(total)[:, None]))


def mixture_moments(
    log_w: FloatArray, means: FloatArray, covs: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Mean ``sum w_i m_i`` and covariance ``sum w_i (P_i + (m_i - m)(m_i - m)^T)``.

    :param log_w: normalised log-weights ``(R, M)``.
    :param means: ``(R, M, 4)``.
    :param covs: ``(R, M, 4, 4)``.
    """
    weights = np.exp(log_w)
    mean = weights[:, 0, None] * means[:, 0]
    for i in range(1, means.shape[1]):
        mean = mean + weights[:, i, None] * means[:, i]
    cov = np.zeros(covs.shape[:1] + covs.shape[2:])
    for i in range(means.shape[1]):
        spread = means[:, i] - mean
        cov = cov + weights[:, i, None, None] * (covs[:, i] + outer(spread, spread))
    return mean, symmetrise(cov)


class RangeParameterisedEKF(KalmanFilterBase):
    """Bank of ``M`` Cartesian EKFs over a range interval (module docstring).

    Arrays: ``means (R, M, 4)``, ``covs (R, M, 4, 4)``, ``log_weights (R, M)``.
    ``map_state`` is the mean of the component of largest weight.  Pruning: a component
    whose update fails (predicted range below ``MIN_RANGE_M``, or a non-finite or
    non-positive-definite posterior) is dropped: its weight becomes 0 (log ``-inf``) and its
    mean and covariance are frozen; the others continue.  Components of merely negligible
    weight are kept and updated (vectorised, they cost nothing extra and may recover).  A run
    that would lose every component raises ``ValueError`` (filter unchanged).  A scan without
    a bearing predicts the live components and leaves every weight as it was.

    :param config: filter configuration (``config.range_bank``: ``M``, ``r_min``, ``r_max``;
        ``particles`` and ``ppf`` ignored).
    :param rng: one generator or one per run (never drawn from).
    """

    name = "rpekf"

    @classmethod
    def components(cls, config: FilterConfig) -> int:
        """The bank's ``M`` EKFs (``config.range_bank.components``).

        :param config: the filter's configuration.
        """
        return config.range_bank.components

    def _initial_state(self, bearing_rad: FloatArray, ownship: FloatArray) -> KalmanState:
        r_min, r_max = range_interval(self.config.prior, self.config.range_bank)
        self.ranges, self.sigmas = bank_ranges(r_min, r_max, self.config.range_bank.components)
        parts = [
            prior_moments(bearing_rad, ownship[:, [1, 3]], prior)
            for prior in component_priors(self.config.prior, self.ranges, self.sigmas)
        ]
        count = self.ranges.shape[0]
        return (
            np.stack([mean for mean, _ in parts], axis=1),
            np.stack([cov for _, cov in parts], axis=1),
            np.full((bearing_rad.shape[0], count), -math.log(count)),
        )

    def _state(self) -> KalmanState:
        return self.means, self.covs, self.log_weights

    def _set_state(self, state: KalmanState) -> None:
        self.means, self.covs, self.log_weights = state

    def _predict(self, dt_s: float, ownship_u: FloatArray) -> KalmanState:
        """Every live component predicted, the pruned ones left frozen, the weights as they
        are (a scan without a bearing carries no likelihood)."""
        pred_mean, pred_cov = cv_predict(
            self.means, self.covs, dt_s, ownship_u, self.config.process_noise
        )
        live = np.isfinite(self.log_weights)
        return (
            np.where(live[..., None], pred_mean, self.means),
            np.where(live[..., None, None], pred_cov, self.covs),
            self.log_weights,
        )

    def _update(self, predicted: KalmanState, detected: DetectedRuns) -> StateUpdate:
        pred_mean, pred_cov, log_weights = predicted
        old_means, old_covs, _ = detected.previous
        z, sigma = detected.bearing_rad, detected.sigma_rad
        forced, runs = detected.forced, detected.runs
        range2 = pred_mean[..., 0] ** 2 + pred_mean[..., 2] ** 2
        outside = held = np.zeros(pred_mean.shape[0], dtype=bool)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            if self.rule.plain:
                means, covs, innovation, s = ekf_update(pred_mean, pred_cov, z, sigma)
                log_lik = -0.5 * (innovation * innovation / s + np.log(2.0 * math.pi * s))
            else:
                update = robust_ekf_update(self.rule, pred_mean, pred_cov, z, sigma, forced)
                means, covs = update.mean, update.cov
                log_lik = predictive_log_likelihood(
                    self.rule, update.innovation, update.innovation_var
                )
                live = np.isfinite(log_weights)
                outside = np.asarray((update.outside | ~live).all(axis=1))
                held = self.rule.held(outside, forced)
        alive = (
            np.isfinite(log_weights)
            & (range2 >= MIN_RANGE_M**2)
            & np.isfinite(log_lik)
            & ~bad_entries(means, covs)
        )
        require(
            np.asarray(alive.any(axis=1) | held),
            self.name,
            "every component of the bank failed",
            runs,
        )
        with np.errstate(invalid="ignore"):  # a gated run may have no component left
            state = (
                np.where(alive[..., None], means, old_means),
                np.where(alive[..., None, None], covs, old_covs),
                normalise_log_weights(
                    np.where(alive, log_weights + np.where(alive, log_lik, 0.0), -np.inf)
                ),
            )
        if not held.any():
            return state, outside
        rows = np.flatnonzero(held)
        bad = bad_runs(pred_mean[rows], pred_cov[rows])
        require(~bad, self.name, "non-finite prediction", rows if runs is None else runs[rows])
        return where_held(held, predicted, state), outside  # weights included

    def _moments(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        mean, cov = mixture_moments(self.log_weights, self.means, self.covs)
        best = np.argmax(self.log_weights, axis=1)
        return mean, cov, np.array(self.means[np.arange(self.runs), best])

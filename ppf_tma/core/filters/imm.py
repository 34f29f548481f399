"""Interacting multiple model (IMM) filter of bearings-only TMA, with leg-change detection.

Blom and Bar-Shalom (1988), "The interacting multiple model algorithm for systems with
Markovian switching coefficients", IEEE TAC 33(8); the cycle as Bar-Shalom, Li and
Kirubarajan (2001), *Estimation with Applications to Tracking and Navigation*, sec. 11.6.6,
write it.  Two nearly-constant-velocity models of the relative state (eq. 2-3) that differ in
their process noise: the *quiet* model ``q_0`` (a contact holding its leg) and the
*manoeuvre* model ``q_1`` (a contact changing course or speed: the velocity random walk of a
turn).  The model switches as a two-state Markov chain in continuous time with mean sojourn
times ``tau_0`` (a leg) and ``tau_1`` (a manoeuvre), so over an interval ``T`` (any scan
rate, irregular scans and missed scans alike)

``p_01 = tau_1 / (tau_0 + tau_1) (1 - e^(-T (1/tau_0 + 1/tau_1)))``,
``p_10 = tau_0 / (tau_0 + tau_1) (1 - e^(-T (1/tau_0 + 1/tau_1)))``,

``p_00 = 1 - p_01``, ``p_11 = 1 - p_10``; the first bearing starts the chain at its
stationary distribution ``[tau_0, tau_1] / (tau_0 + tau_1)``.  One cycle (sec. 11.6.6):

1. predicted model probabilities ``c_j = sum_i p_ij mu_i`` and mixing probabilities
   ``mu_(i|j) = p_ij mu_i / c_j``;
2. mixing: ``x0_j = sum_i mu_(i|j) x_i``,
   ``P0_j = sum_i mu_(i|j) (P_i + (x_i - x0_j)(x_i - x0_j)^T)``;
3. model-matched prediction from ``(x0_j, P0_j)`` with ``q_j`` and update with the bearing,
   each model with its own innovation ``nu_j`` and its variance ``S_j``;
4. model probabilities ``mu_j = c_j L_j / sum_l c_l L_l`` with the predictive likelihood
   ``L_j = N(nu_j; 0, S_j)`` (log space);
5. output: the mixture's moments ``x = sum_j mu_j x_j``,
   ``P = sum_j mu_j (P_j + (x_j - x)(x_j - x)^T)`` -- the covariance the filter reports is
   the mixture's, spread between the models included.

The models live in Cartesian coordinates (the ``ekf``'s; the default) or modified polar ones
(the ``mpekf``'s: exact MP prediction, a linear bearing update)
(:mod:`~ppf_tma.core.filters.imm_coordinates`; measured on turning targets in
docs/filters.md: the MP models lost two thirds of a 60-degree starboard turn's runs, the
Cartesian ones 1 %); the output is Cartesian, each model mapped to first order before the
mixture's moments are taken.  In MP
coordinates the bearing component is mixed through wrapped differences.

Robust updates and the gate (:mod:`~ppf_tma.core.filters.kalman_robust`), as the RP-EKF's
bank: each model takes the robust update of its own innovation and its probability is
updated with the robust predictive likelihood (Student-t ``t_nu(nu; 0, S)`` or Huber's); a
scan is gated (predicted across: the mixed prediction with the probabilities ``c_j``, as a
missed detection) when every model's normalised innovation exceeds ``gate_sigma`` -- the
validation region is the union of the models', so the manoeuvre model's wider one keeps the
bearings of a turn.  The lock-out guard restarts the run from its bearing, or inflates each
model's covariance by its own fading factor.

Leg changes (:func:`detect_legs`): a leg change is declared when the manoeuvre model's
probability reaches ``leg_on``; the detector re-arms when it falls to ``leg_off`` or below
(hysteresis), and the new leg's start is the time the probability last rose above
``leg_off`` (the onset of the manoeuvre).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ppf_tma.core.arrays import BoolArray, FloatArray
from ppf_tma.core.filters.base import Scan
from ppf_tma.core.filters.config import FilterConfig, IMMOptions
from ppf_tma.core.filters.imm_coordinates import COORDINATES
from ppf_tma.core.filters.kalman_base import (
    DetectedRuns,
    KalmanFilterBase,
    KalmanState,
    StateUpdate,
)
from ppf_tma.core.filters.kalman_common import outer, symmetrise
from ppf_tma.core.filters.kalman_robust import predictive_log_likelihood
from ppf_tma.core.filters.moments import Estimate
from ppf_tma.core.filters.rpekf import mixture_moments, normalise_log_weights
from ppf_tma.core.models import check_interval

QUIET, MANOEUVRE = 0, 1
"""Indices of the quiet and the manoeuvre model on the models' axis."""
MODELS = 2
"""Models of the IMM."""


# -- the Markov chain and the mixing --------------------------------------------------------


def stationary_probabilities(options: IMMOptions) -> FloatArray:
    """The chain's stationary distribution ``[tau_0, tau_1] / (tau_0 + tau_1)``: the model
    probabilities of a first bearing.

    :param options: the IMM's options.
    :returns: ``(2,)``.
    """
    total = options.quiet_sojourn_s + options.manoeuvre_sojourn_s
    return np.array([options.quiet_sojourn_s / total, options.manoeuvre_sojourn_s / total])


def model_transitions(dt_s: float, options: IMMOptions) -> FloatArray:
    """Transition probabilities ``p_ij`` (from model ``i`` to ``j``) over an interval: the
    two-state chain of mean sojourn times ``tau_0``, ``tau_1`` (module docstring).

    :param dt_s: interval ``T``, s (> 0).
    :param options: the IMM's options.
    :returns: ``(2, 2)``, each row summing to 1.
    """
    dt = check_interval(dt_s)
    tau_0, tau_1 = options.quiet_sojourn_s, options.manoeuvre_sojourn_s
    moved = -math.expm1(-dt * (1.0 / tau_0 + 1.0 / tau_1))
    p_01 = tau_1 / (tau_0 + tau_1) * moved
    p_10 = tau_0 / (tau_0 + tau_1) * moved
    return np.array([[1.0 - p_01, p_01], [p_10, 1.0 - p_10]])


def mixing_weights(
    log_probs: FloatArray, transitions: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Step 1 of the cycle: the predicted model probabilities and the mixing probabilities.

    :param log_probs: log model probabilities ``log mu_i`` ``(R, M)``, normalised.
    :param transitions: ``p_ij`` ``(M, M)``.
    :returns: ``log c_j`` ``(R, M)`` and ``mu_(i|j)`` ``(R, M_i, M_j)`` (each column ``j``
        summing to 1).
    """
    probs = np.exp(log_probs)
    joint = probs[:, :, None] * transitions[None, :, :]  # p_ij mu_i
    predicted = joint[:, 0, :].copy()
    for i in range(1, joint.shape[1]):
        predicted += joint[:, i, :]
    with np.errstate(divide="ignore"):  # a model the chain cannot reach has c_j = 0
        log_predicted = np.log(predicted)
    return log_predicted, joint / np.where(predicted > 0.0, predicted, 1.0)[:, None, :]


Deviation = Callable[[FloatArray, FloatArray], FloatArray]
"""``a - b`` of two states in a model's coordinates (an angle's difference wrapped)."""


def mix(
    weights: FloatArray, means: FloatArray, covs: FloatArray, deviation: Deviation
) -> tuple[FloatArray, FloatArray]:
    """Step 2 of the cycle: each model's mixed initial condition, summed over ``i`` in order.

    ``x0_j = x_j + sum_i mu_(i|j) (x_i - x_j)`` (the differences through *deviation*, so a
    bearing is averaged on the circle) and ``P0_j = sum_i mu_(i|j) (P_i + d_ij d_ij^T)``,
    ``d_ij = x_i - x0_j``.

    :param weights: ``mu_(i|j)`` ``(R, M, M)``.
    :param means: ``(R, M, n)``.
    :param covs: ``(R, M, n, n)``.
    :param deviation: the coordinates' difference.
    :returns: mixed means ``(R, M, n)`` and covariances ``(R, M, n, n)``.
    """
    count = means.shape[1]
    mixed_means = np.empty(means.shape)
    mixed_covs = np.empty(covs.shape)
    for j in range(count):
        shift = weights[:, 0, j, None] * deviation(means[:, 0], means[:, j])
        for i in range(1, count):
            shift = shift + weights[:, i, j, None] * deviation(means[:, i], means[:, j])
        centre = means[:, j] + shift
        cov = np.zeros(covs.shape[:1] + covs.shape[2:])
        for i in range(count):
            spread = deviation(means[:, i], centre)
            cov = cov + weights[:, i, j, None, None] * (covs[:, i] + outer(spread, spread))
        mixed_means[:, j], mixed_covs[:, j] = centre, symmetrise(cov)
    return mixed_means, mixed_covs


# -- leg changes ----------------------------------------------------------------------------


@dataclass(frozen=True)
class LegDecision:
    """What the leg-change detector decided on a scan.

    :param new_leg: ``(R,)`` runs whose manoeuvre probability reached ``leg_on``.
    :param armed: ``(R,)`` runs that may declare the next leg change.
    :param onset_s: ``(R,)`` the time the manoeuvre probability last rose above ``leg_off``
        (NaN while it is at or below it).
    """

    new_leg: BoolArray
    armed: BoolArray
    onset_s: FloatArray


def detect_legs(
    manoeuvre_probability: FloatArray,
    armed: BoolArray,
    onset_s: FloatArray,
    time_s: float,
    options: IMMOptions,
) -> LegDecision:
    """The leg-change detector with hysteresis: an armed run whose manoeuvre probability
    reaches ``leg_on`` declares a leg change and disarms; a run re-arms when it falls to
    ``leg_off`` or below.

    :param manoeuvre_probability: ``(R,)`` after this scan.
    :param armed: ``(R,)`` before this scan.
    :param onset_s: ``(R,)`` before this scan.
    :param time_s: the scan's time.
    :param options: ``leg_on`` and ``leg_off``.
    """
    low = manoeuvre_probability <= options.leg_off
    onset = np.where(low, math.nan, np.where(np.isnan(onset_s), time_s, onset_s))
    new_leg = armed & (manoeuvre_probability >= options.leg_on)
    return LegDecision(new_leg, np.asarray((armed & ~new_leg) | low), onset)


# -- the filter -----------------------------------------------------------------------------


class InteractingMultipleModelFilter(KalmanFilterBase):
    """The IMM of a quiet and a manoeuvre model, vectorised over runs (module docstring).

    Arrays: ``means (R, 2, 4)`` and ``covs (R, 2, 4, 4)`` in the models' coordinates,
    ``log_probs (R, 2)`` (normalised log model probabilities).  Initialised from the prior of
    :func:`~ppf_tma.core.filters.moments.prior_moments` (eq. 13) in both models, with the
    chain's stationary probabilities.  ``map_state`` is the mean of the more probable model.
    A scan without a bearing (or a gated one) keeps the mixed prediction and the predicted
    probabilities ``c_j``.  Leg changes: :attr:`legs` and :attr:`leg_start_s`
    (:func:`detect_legs`); a run the guard restarts keeps its leg count and re-arms.

    :param config: filter configuration (``config.imm``; ``process_noise`` is the quiet
        model's unless ``imm.quiet_noise`` is set; ``particles``, ``ppf`` ignored).
    :param rng: one generator or one per run (never drawn from).
    :ivar leg_armed: ``(R,)`` runs that may declare their next leg change.
    :ivar leg_onset_s: ``(R,)`` the time the manoeuvre probability last rose above
        ``leg_off`` (NaN while below).
    """

    covariance_floor = False
    """The IMM's mode-matched robust updates keep the covariance of their robust variance:
    the Fisher-information bound of the other Kalman filters changes its model probabilities
    (on ``manoeuvre60``, 100 runs: leg changes declared in 61 % of the turns against 37 %
    with the bound, lost on ``manoeuvre_cv`` 2 % against 6 %, while the final RMS after a
    turn fell 431 -> 310 m; docs/filters.md), which its own tuning has to weigh."""

    name = "imm"

    @classmethod
    def components(cls, config: FilterConfig) -> int:
        """The IMM's two models.

        :param config: the filter's configuration.
        """
        return MODELS

    def __init__(
        self, config: FilterConfig, rng: np.random.Generator | Sequence[np.random.Generator]
    ) -> None:
        super().__init__(config, rng)
        options = config.imm
        self.coordinates = COORDINATES[options.coordinates]
        self.model_noise = np.array(
            [options.quiet_noise or config.process_noise, options.manoeuvre_noise]
        )
        self.leg_armed: BoolArray = np.ones(self.runs, dtype=bool)
        self.leg_onset_s: FloatArray = np.full(self.runs, math.nan)

    @property
    def model_probabilities(self) -> FloatArray:
        """``(R, 2)`` the quiet and the manoeuvre model's probabilities."""
        return np.exp(self.log_probs)

    @property
    def manoeuvre_probability(self) -> FloatArray:
        """``(R,)`` the manoeuvre model's probability."""
        return np.exp(self.log_probs[:, MANOEUVRE])

    def _initialise(
        self, bearing_rad: FloatArray, ownship: FloatArray, time_s: float, with_covariance: bool
    ) -> Estimate:
        """Both models at the prior, the stationary probabilities, leg 0 starting now (see
        :meth:`KalmanFilterBase._initialise`)."""
        est = super()._initialise(bearing_rad, ownship, time_s, with_covariance)
        self.legs = np.zeros(self.runs, dtype=np.int64)
        self.leg_start_s = np.full(self.runs, self.time_s)
        self.leg_armed = np.ones(self.runs, dtype=bool)
        self.leg_onset_s = np.full(self.runs, math.nan)
        self._detect_legs(np.zeros(self.runs, dtype=bool))
        return est

    def _step(self, scan: Scan, with_covariance: bool) -> Estimate:
        """One IMM cycle (see :meth:`KalmanFilterBase._step`), then the leg-change detector."""
        guarded = self.guarded_scans
        est = super()._step(scan, with_covariance)
        if self.rule.guard == "restart":
            restarted = np.asarray(self.guarded_scans > guarded)
        else:
            restarted = np.zeros(self.runs, dtype=bool)
        self._detect_legs(restarted)
        return est

    def _detect_legs(self, restarted: BoolArray) -> None:
        armed = self.leg_armed | restarted
        onset = np.where(restarted, math.nan, self.leg_onset_s)
        decision = detect_legs(
            self.manoeuvre_probability, armed, onset, self.time_s, self.config.imm
        )
        self.legs = self.legs + decision.new_leg
        self.leg_start_s = np.where(decision.new_leg, decision.onset_s, self.leg_start_s)
        self.leg_armed, self.leg_onset_s = decision.armed, decision.onset_s

    def _initial_state(self, bearing_rad: FloatArray, ownship: FloatArray) -> KalmanState:
        mean, cov = self.coordinates.initial(bearing_rad, ownship, self.config.prior)
        count = bearing_rad.shape[0]
        return (
            np.repeat(mean[:, None], MODELS, axis=1),
            np.repeat(cov[:, None], MODELS, axis=1),
            np.tile(np.log(stationary_probabilities(self.config.imm)), (count, 1)),
        )

    def _state(self) -> KalmanState:
        return self.means, self.covs, self.log_probs

    def _set_state(self, state: KalmanState) -> None:
        self.means, self.covs, self.log_probs = state

    def _predict(self, dt_s: float, ownship_u: FloatArray) -> KalmanState:
        """Steps 1-3 up to the bearing: mixing, then each model's prediction; the model
        probabilities become the predicted ``c_j``."""
        log_predicted, weights = mixing_weights(
            self.log_probs, model_transitions(dt_s, self.config.imm)
        )
        mean, cov = mix(weights, self.means, self.covs, self.coordinates.deviation)
        pred_mean, moved_cov, unit = self.coordinates.predict(
            mean, cov, dt_s, ownship_u, self.name
        )
        return pred_mean, moved_cov + self.model_noise[:, None, None] * unit, log_predicted

    def _update(self, predicted: KalmanState, detected: DetectedRuns) -> StateUpdate:
        """Steps 3-4: each model's update and the model probabilities; a run beyond every
        model's gate keeps its prediction (unless the guard inflates)."""
        pred_mean, pred_cov, log_predicted = predicted
        update = self.coordinates.update(self.rule, pred_mean, pred_cov, detected, self.name)
        log_lik = predictive_log_likelihood(self.rule, update.innovation, update.innovation_var)
        with np.errstate(invalid="ignore"):
            log_probs = normalise_log_weights(log_predicted + log_lik)
        outside = np.asarray(update.outside.all(axis=1))
        updated = (update.mean, update.cov, log_probs)
        return self._posterior(predicted, updated, outside, detected), outside

    def _moments(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        means, covs = self.coordinates.cartesian(self.means, self.covs)
        mean, cov = mixture_moments(self.log_probs, means, covs)
        best = np.argmax(self.log_probs, axis=1)
        return mean, cov, np.array(means[np.arange(self.runs), best])

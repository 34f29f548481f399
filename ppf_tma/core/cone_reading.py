"""One mirror hypothesis's reading of a towed array's cone angle: the bearing it predicts,
the two true bearings the cone angle allows, their likelihood and the bearing and sigma its
filter is given (:func:`read_cone`); the hypotheses are
:class:`~ppf_tma.core.ambiguity.MirrorPair`'s.

**Likelihoods.**  Before its update, each hypothesis predicts the bearing (its estimate moved
to the scan's time at constant velocity, covariance ``F P F^T + Q``) and scores the cone
angle with the filter's likelihood model's predictive density
(:meth:`~ppf_tma.core.noise.LikelihoodModel.predictive_log_likelihood`, innovation variance
``H P H^T + sigma^2`` with the endfire-widened sigma) summed over the two true bearings the
cone angle allows (:func:`read_cone`: the map from bearing to cone angle is two to one).  The
chain rule ``log p(theta_1..k | h) = sum_j log p(theta_j | theta_1..j-1, h)`` makes the sum
over the scans the hypothesis's log-likelihood (the prediction-error decomposition; Harvey,
*Forecasting, structural time series models and the Kalman filter*, 1989, sec. 3.4), and
:attr:`~ppf_tma.core.ambiguity.MirrorPair.log_ratio` is the difference of the two sums, the
log likelihood ratio of the starboard-born hypothesis against the port-born one.  Each
hypothesis's filter is given the candidate its prediction favours (:func:`read_cone`; its
sigma: *Endfire* below): near endfire, where both candidates are plausible, their weighted
mean with the spread between them added to the sigma, so that a contact crossing the axis
does not push a hypothesis onto the wrong side with a confident bearing.  This is the
two-component Gaussian-sum view of Das, Tiwari and Bhaumik (arXiv 2302.01729) with each
component a full filter, and the per-side comparison by likelihood of PAMGuard's Simplex2D
localiser.  Before a turn a spurious cone angle moves the ratio by nothing either: the two
hypotheses are mirrors, and so are the two readings of any cone angle (exactly for the
deterministic filters; the particle filters' clouds are mirrors up to their own random
numbers).

**Endfire.**  The array's noise is in the direction cosine, so a cone angle's sigma is
``sigma / sin(theta)`` (:func:`~ppf_tma.core.conical.endfire_sigma`) at the contact's true
cone angle.  The sigma a hypothesis gives its filter with a reading is widened at its own
*predicted* cone angle (:func:`predicted_sigma`; the linearisation at the prediction, as an
extended Kalman filter linearises), not at the measured one: near endfire the measured cone
angle's error and its distance from endfire go together (a cone angle read farther from
endfire than the contact is gets a tighter sigma than one read nearer), so sigmas taken at
the measurements weigh the readings that fell away from the axis most and push both
hypotheses off it.  A contact crossing the axis on a straight leg (towed-study geometry g17
of issue 23: 4.4 km on the port quarter, crossing astern before the turn) then seemed to
stop short of the axis and turn back on each side, neither hypothesis following it across;
after the turn both read the contact's side, and the ratio compared two wrong histories
(never resolved, or resolved to the hypothesis born on the other side).  The candidates'
likelihoods, and so the ratio, keep the sigma of the measured cone angle (the density of
what was measured, the same for both hypotheses).  Only until the axis has turned
``min_turn_rad`` (the straight leg on which the pair waits for the turn, and on which it
cannot resolve): from then on the hypotheses widen at the measured cone angle again, because
after the turn the same bias is what keeps a contact that lingers near endfire on its side
(the encounter of ``test_core_conical``'s axis-crossing test, 24 seeds: final RMS 2.4 km
either way, 3.5 km with the predicted sigma throughout).  The rule depends on the axis's
turn, which a recording shares with the pair, so
:func:`~ppf_tma.core.ambiguity_rule.replay` stays what the pair does.

**Endfire crossings.**  The mixture is a reading of two candidates within the noise of each
other.  When they are apart (more than :data:`CROSSING_GAP_SIGMAS` update sigmas) and yet
both plausible under the prediction (the farther keeps :data:`CROSSING_WEIGHT`, the nearer
within :data:`CROSSING_NEAR_SIGMAS`), the reading is a *crossing* (:func:`is_crossing`): the
prediction sits near the axis and cannot tell on which side the contact is, and the mixture
would hand the filter a bearing between the two, near its own prediction, scan after scan
(a hypothesis stuck at endfire).  The pair then branches the hypothesis
(:mod:`ppf_tma.core.ambiguity`, *Endfire crossings*); the branch reads its side's candidate
(``side`` of :func:`read_cone`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ppf_tma.core.arrays import FloatArray
from ppf_tma.core.conical import MIRROR_SIDES, cone_angle, endfire_sigma, mirror_bearings
from ppf_tma.core.models import bearing_of, process_noise_cov, transition_matrix, wrap_angle
from ppf_tma.core.noise import LikelihoodModel


@dataclass(frozen=True)
class ConeReading:
    """What one hypothesis makes of a cone angle (:func:`read_cone`).

    :param side: the side of the more likely candidate, ``+1`` starboard or ``-1`` port.
    :param bearing_rad: the true bearing its filter is given.
    :param sigma_rad: the sigma its filter is given.
    :param log_likelihood: the cone angle's predictive log-likelihood, nats (up to the
        likelihood model's constant, the same for every hypothesis).
    :param crossing: both candidates are plausible and apart (:func:`is_crossing`): the
        reading cannot tell which side of the axis the contact is on.
    """

    side: int
    bearing_rad: float
    sigma_rad: float
    log_likelihood: float
    crossing: bool = False


def read_cone(
    cone_rad: float,
    axis_rad: float,
    predicted_rad: float,
    predicted_var: float,
    sigma_rad: float,
    model: LikelihoodModel,
    update_sigma_rad: float | None = None,
    side: int | None = None,
) -> ConeReading:
    """A hypothesis's reading of a cone angle from its predicted bearing.

    The two candidates ``z_s = psi + s theta`` get the predictive log-densities
    ``l_s = log p(z_s - h; S)`` of *model* with ``S = H P H^T + sigma^2``; the cone angle's is
    ``log(e^l_+ + e^l_-)``, and the candidates' weights ``w_s = e^(l_s - l)``.  The filter is
    given their moment-matched mixture: the mean ``z_n + w_f wrap(z_f - z_n)`` (``n`` the more
    likely, ``f`` the other) with the variance ``sigma_u^2 + w_+ w_- wrap(z_+ - z_-)^2``,
    which away from endfire is the nearer candidate with its own sigma (``w_f`` is then 0 to
    many digits; a spurious cone angle far from both, in the likelihood's tails, keeps some
    of the spread); ``sigma_u`` is *update_sigma_rad* (module doc, *Endfire*),
    *sigma_rad* when None.

    :param cone_rad: the cone angle ``theta``.
    :param axis_rad: the axis heading ``psi``.
    :param predicted_rad: the hypothesis's predicted bearing ``h``.
    :param predicted_var: its variance ``H P H^T``, rad^2.
    :param sigma_rad: the cone angle's sigma (endfire-widened at the measured cone angle).
    :param model: the filter's likelihood model.
    :param update_sigma_rad: the sigma the filter's update is given with the reading (None:
        *sigma_rad*).
    :param side: read the candidate on this side (``+1``/``-1``) with ``sigma_u``, whatever
        the prediction favours (a crossing branch sent to that side: module doc, *Endfire
        crossings*); None: the mixture.
    """
    update = sigma_rad if update_sigma_rad is None else update_sigma_rad
    candidates = np.array(mirror_bearings(cone_rad, axis_rad), dtype=np.float64)
    innovation = wrap_angle(candidates - predicted_rad)
    total = np.full(2, predicted_var + sigma_rad * sigma_rad)
    log_density = np.asarray(model.predictive_log_likelihood(innovation, total), dtype=np.float64)
    if not np.isfinite(log_density).any():
        near = int(np.argmin(np.abs(innovation))) if side is None else MIRROR_SIDES.index(side)
        return ConeReading(MIRROR_SIDES[near], float(candidates[near]), update, -math.inf)
    log_like = float(np.logaddexp(log_density[0], log_density[1]))
    weights = np.exp(log_density - log_like)
    near = int(np.argmax(weights))
    far = 1 - near
    gap = float(wrap_angle(candidates[far] - candidates[near]))
    crossing = is_crossing(
        float(weights[far]), gap, float(innovation[near]), float(total[near]), update
    )
    if side is not None:
        chosen = MIRROR_SIDES.index(side)
        return ConeReading(side, float(candidates[chosen]), update, log_like, crossing)
    bearing = float(wrap_angle(candidates[near] + weights[far] * gap))
    sigma = math.sqrt(update * update + float(weights[0] * weights[1]) * gap * gap)
    return ConeReading(MIRROR_SIDES[near], bearing, sigma, log_like, crossing)


CROSSING_WEIGHT = 0.05
"""The far candidate's weight from which a reading is a crossing (:func:`is_crossing`)."""
CROSSING_GAP_SIGMAS = 2.0
"""The candidates' gap, in update sigmas, from which they are apart (:func:`is_crossing`)."""
CROSSING_NEAR_SIGMAS = 3.0
"""The nearer candidate's innovation, in predictive sigmas, up to which it is plausible: a
cone angle far from both (spurious) is no crossing (:func:`is_crossing`)."""


def is_crossing(
    far_weight: float, gap_rad: float, innovation_rad: float, total_var: float, sigma_rad: float
) -> bool:
    """Whether a reading cannot tell the side of a contact near endfire (module doc,
    *Endfire crossings*): the nearer candidate is plausible (its innovation within
    :data:`CROSSING_NEAR_SIGMAS` predictive sigmas), the farther one keeps at least
    :data:`CROSSING_WEIGHT`, and the two are :data:`CROSSING_GAP_SIGMAS` update sigmas
    apart (nearer, they are one bearing and the mixture is their reading).

    :param far_weight: the farther candidate's weight.
    :param gap_rad: the gap between the candidates.
    :param innovation_rad: the nearer candidate's innovation.
    :param total_var: its predictive variance ``H P H^T + sigma^2``.
    :param sigma_rad: the update sigma.
    """
    return (
        far_weight >= CROSSING_WEIGHT
        and abs(gap_rad) >= CROSSING_GAP_SIGMAS * sigma_rad
        and abs(innovation_rad) <= CROSSING_NEAR_SIGMAS * math.sqrt(total_var)
    )


def predicted_sigma(predicted_rad: float, axis_rad: float, sigma_rad: float) -> float:
    """The sigma a hypothesis gives a cone angle: the broadside *sigma_rad* widened
    (:func:`~ppf_tma.core.conical.endfire_sigma`) at the cone angle of its *predicted*
    bearing, not at the measured one (module doc, *Endfire*).

    :param predicted_rad: the hypothesis's predicted true bearing.
    :param axis_rad: the array axis's true heading.
    :param sigma_rad: the cone angle's broadside sigma, radians (> 0).
    """
    return float(endfire_sigma(cone_angle(predicted_rad, axis_rad), sigma_rad))


def bearing_prediction(
    relative: FloatArray,
    covariance: FloatArray,
    ownship_prev: FloatArray,
    ownship_now: FloatArray,
    dt_s: float,
    process_noise: float,
) -> tuple[FloatArray, FloatArray]:
    """The predicted bearing and its variance ``H P H^T`` of estimates moved over ``dt_s``
    at constant velocity (``P = F P F^T + Q``), batched over a leading axis.

    :param relative: relative states ``(..., 4)`` at the previous scan.
    :param covariance: their covariances ``(..., 4, 4)``.
    :param ownship_prev: the observer's states ``(..., 4)`` at the previous scan.
    :param ownship_now: its states ``(..., 4)`` at the new scan.
    :param dt_s: the interval, s (> 0).
    :param process_noise: ``q`` of the prediction, m^2/s^3.
    :returns: bearings ``(...)`` and variances ``(...)``.
    """
    f = transition_matrix(dt_s)
    target = (relative + ownship_prev) @ f.T
    rel = target - ownship_now
    cov = f @ covariance @ f.T + process_noise_cov(dt_s, process_noise)
    x, y = rel[..., 0], rel[..., 2]
    r2 = np.maximum(x * x + y * y, 1.0)
    jac = np.zeros(rel.shape)
    jac[..., 0], jac[..., 2] = y / r2, -x / r2
    variance = np.einsum("...i,...ij,...j->...", jac, cov, jac)
    return bearing_of(rel), np.asarray(variance)

"""A towed array's left/right ambiguity: two mirror hypotheses per contact, weighted by their
likelihoods, resolved by the ownship's turns.

A conical bearing ``theta`` (:mod:`ppf_tma.core.conical`) allows two true bearings,
``psi + theta`` and ``psi - theta`` about the array axis ``psi``.  :class:`MirrorPair` runs one
filter per hypothesis (any filter of :data:`~ppf_tma.core.filters.FILTERS`, the tracker's
configured one): hypothesis 0 is born to starboard, 1 to port.  A hypothesis is a contact,
not a side: at each scan it takes the side its own prediction is on, so a contact that
crosses the axis (through endfire, or the axis turning past it) keeps its hypothesis; at its
first bearing and through an initiation window it keeps its birth side.

**Likelihoods.**  Before its update, each hypothesis predicts the bearing (its estimate moved
to the scan's time at constant velocity, covariance ``F P F^T + Q``) and scores the cone
angle with the filter's likelihood model's predictive density
(:meth:`~ppf_tma.core.noise.LikelihoodModel.predictive_log_likelihood`, innovation variance
``H P H^T + sigma^2`` with the endfire-widened sigma) summed over the two true bearings the
cone angle allows (:func:`read_cone`: the map from bearing to cone angle is two to one).  The
chain rule ``log p(theta_1..k | h) = sum_j log p(theta_j | theta_1..j-1, h)`` makes the sum
over the scans the hypothesis's log-likelihood (the prediction-error decomposition; Harvey,
*Forecasting, structural time series models and the Kalman filter*, 1989, sec. 3.4), and
:attr:`MirrorPair.log_ratio` is the difference of the two sums, the log likelihood ratio of
the starboard-born hypothesis against the port-born one.  Each hypothesis's filter is given
the candidate its prediction favours (:func:`read_cone`; its sigma: *Endfire* below): near
endfire, where both candidates are plausible, their weighted mean with the spread between
them added to the sigma, so that a contact crossing the axis does not push a hypothesis onto
the wrong side with a confident bearing.  This is the two-component Gaussian-sum view of
Das, Tiwari and Bhaumik (arXiv 2302.01729) with each component a full filter, and the
per-side comparison by likelihood of PAMGuard's Simplex2D localiser.  Before a turn a
spurious cone angle moves the ratio by nothing either: the two hypotheses are mirrors, and
so are the two readings of any cone angle (exactly for the deterministic filters; the
particle filters' clouds are mirrors up to their own random numbers).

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
turn, which a recording shares with the pair, so :func:`replay` stays what the pair does.

**Why a turn.**  While the array axis keeps its heading and the array moves along it, the
mirror of a constant-velocity contact about the array's track is a constant-velocity contact
that gives exactly the same cone angles: the two hypotheses are equally good whatever the
data, and any ratio is noise.  After a turn of the axis by ``d`` the mirror's true bearing
jumps by about ``2 d`` against its track, which no constant-velocity mirror explains.  So the
pair is **resolved** only when both

* the axis has turned: its heading (unwrapped) has spanned at least ``min_turn_rad`` over
  the contact's bearings (:attr:`MirrorPair.turn_rad`), an explicit guard: on a straight leg
  the pair never resolves, whatever its ratio; and
* ``|log_ratio| >= threshold_nats``, or the pair has **merged**: both hypotheses took the
  same side at the scan and their states are within :data:`MERGE_CHI2` of each other
  (:func:`same_contact`), and one leads by :data:`LEADER_HYSTERESIS_NATS`.  A contact near
  endfire at the turn (within about the turn's size of the axis) leaves both hypotheses near
  it: after the turn the mirror's cone angles are far from both, both read the contact's
  side and each filter's refit comes onto the same track, so the ratio stops growing (both
  explain the bearings) short of the threshold.  Then there is no mirror left to be wrong
  about: dropping either hypothesis drops a copy of the contact, and the more likely is
  kept.

The more likely side is then kept and the other dropped (its filter and memory freed); a
wrong resolution cannot be undone, which is what the threshold is for
(:data:`DEFAULT_THRESHOLD_NATS`, measured by ``ppf-tma towed-study``: docs/towed/report.md).
Until then the published estimate is one side with the other as its mirror
(:attr:`MirrorPair.leader`): the starboard-born one until the axis has turned (by convention:
the data cannot prefer either), then the more likely.  A hypothesis whose filter refuses a
bearing (``ValueError``) is eliminated: its likelihood is 0, the ratio infinite, and the pair
still waits for the turn to call itself resolved.  :func:`replay` applies the same rule to a
recorded pair.

One contact: the filters have one run (the tracker's; the Monte Carlo runner makes a pair per
run, :mod:`ppf_tma.core.conical_runs`), because the widened sigma is per bearing and a
filter takes one sigma per scan.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ppf_tma.core.arrays import FloatArray
from ppf_tma.core.conical import (
    PORT,
    STARBOARD,
    cone_angle,
    endfire_sigma,
    mirror_bearings,
    true_bearing,
)
from ppf_tma.core.filters import BearingFilter, Estimate
from ppf_tma.core.initiation import InitiationDecision, initiate
from ppf_tma.core.models import (
    bearing_of,
    check_interval,
    process_noise_cov,
    transition_matrix,
    wrap_angle,
)
from ppf_tma.core.noise import LikelihoodModel

DEFAULT_THRESHOLD_NATS = 9.0
"""Log likelihood ratio (nats) at which a pair resolves: odds of about 8000 to 1 (measured
by ``ppf-tma towed-study``, docs/towed/report.md)."""
DEFAULT_MIN_TURN_DEG = 5.0
"""Turn of the array axis, degrees, before which a pair never resolves."""
LEADER_HYSTERESIS_NATS = 1.0
"""Lead in log likelihood ratio the other hypothesis needs to become the published one
before the pair resolves."""
MERGE_CHI2 = 13.28
"""Two hypotheses whose states differ by at most this squared Mahalanobis distance (under
the sum of their covariances; the 99 % point of chi-square with 4 degrees of freedom) are
one contact: a *merged* pair (module doc)."""
BIRTH_SIDES = (STARBOARD, PORT)
"""The side each hypothesis is born on."""
SIDE_NAMES = {STARBOARD: "starboard", PORT: "port"}
"""Names of the sides."""


@dataclass(frozen=True)
class AmbiguityConfig:
    """When a pair resolves (module doc).

    :param threshold_nats: ``|log_ratio|`` needed, nats (> 0).
    :param min_turn_rad: the axis's heading span needed, radians (> 0).
    :param merge: also resolve a merged pair (False: by the ratio only, as a recording for
        :func:`replay` runs).
    """

    threshold_nats: float = DEFAULT_THRESHOLD_NATS
    min_turn_rad: float = math.radians(DEFAULT_MIN_TURN_DEG)
    merge: bool = True

    def __post_init__(self) -> None:
        for name in ("threshold_nats", "min_turn_rad"):
            value = getattr(self, name)
            if not isinstance(value, int | float) or not math.isfinite(value) or value <= 0.0:
                raise ValueError(f"ambiguity {name} must be finite and > 0, got {value!r}")


@dataclass(frozen=True)
class PairEstimate:
    """A pair's output after one scan.

    :param leader: the published hypothesis (0 born starboard, 1 born port).
    :param estimate: its estimate (one run).
    :param bearing_rad: the true bearing it used (NaN on a missed scan).
    :param sigma_rad: the sigma it used (NaN on a missed scan).
    :param side: the side it took, ``+1`` starboard or ``-1`` port of the axis.
    :param mirror: the other hypothesis's estimate (None once dropped).
    :param resolved: whether the ambiguity is resolved.
    :param log_ratio: the log likelihood ratio, hypothesis 0 against 1, nats.
    :param turn_rad: the axis's heading span so far, radians.
    :param just_resolved: this scan resolved it.
    :param merged: the two hypotheses are one contact (:func:`same_contact`; False once one
        is dropped).
    """

    leader: int
    estimate: Estimate
    bearing_rad: float
    sigma_rad: float
    side: int
    mirror: Estimate | None
    resolved: bool
    log_ratio: float
    turn_rad: float
    just_resolved: bool = False
    merged: bool = False


@dataclass(frozen=True)
class ConeReading:
    """What one hypothesis makes of a cone angle (:func:`read_cone`).

    :param side: the side of the more likely candidate, ``+1`` starboard or ``-1`` port.
    :param bearing_rad: the true bearing its filter is given.
    :param sigma_rad: the sigma its filter is given.
    :param log_likelihood: the cone angle's predictive log-likelihood, nats (up to the
        likelihood model's constant, the same for every hypothesis).
    """

    side: int
    bearing_rad: float
    sigma_rad: float
    log_likelihood: float


def read_cone(
    cone_rad: float,
    axis_rad: float,
    predicted_rad: float,
    predicted_var: float,
    sigma_rad: float,
    model: LikelihoodModel,
    update_sigma_rad: float | None = None,
) -> ConeReading:
    """A hypothesis's reading of a cone angle from its predicted bearing.

    The two candidates ``z_s = psi + s theta`` get the predictive log-densities
    ``l_s = log p(z_s - h; S)`` of *model* with ``S = H P H^T + sigma^2``; the cone angle's is
    ``log(e^l_+ + e^l_-)``, and the candidates' weights ``w_s = e^(l_s - l)``.  The filter is
    given their moment-matched mixture: the mean ``z_n + w_f wrap(z_f - z_n)`` (``n`` the more
    likely, ``f`` the other) with the variance ``sigma_u^2 + w_+ w_- wrap(z_+ - z_-)^2``,
    which away from endfire is the nearer candidate with its own sigma (``w_f`` is then 0 to
    many digits; a spurious cone angle far from both, in the likelihood's tails, keeps some
    of the spread); ``sigma_u`` is *update_sigma_rad* (the module doc, *Endfire*),
    *sigma_rad* when None.

    :param cone_rad: the cone angle ``theta``.
    :param axis_rad: the axis heading ``psi``.
    :param predicted_rad: the hypothesis's predicted bearing ``h``.
    :param predicted_var: its variance ``H P H^T``, rad^2.
    :param sigma_rad: the cone angle's sigma (endfire-widened at the measured cone angle).
    :param model: the filter's likelihood model.
    :param update_sigma_rad: the sigma the filter's update is given with the reading (None:
        *sigma_rad*).
    """
    update = sigma_rad if update_sigma_rad is None else update_sigma_rad
    candidates = np.array(mirror_bearings(cone_rad, axis_rad), dtype=np.float64)
    innovation = wrap_angle(candidates - predicted_rad)
    total = np.full(2, predicted_var + sigma_rad * sigma_rad)
    log_density = np.asarray(model.predictive_log_likelihood(innovation, total), dtype=np.float64)
    if not np.isfinite(log_density).any():
        near = int(np.argmin(np.abs(innovation)))
        return ConeReading(BIRTH_SIDES[near], float(candidates[near]), update, -math.inf)
    log_like = float(np.logaddexp(log_density[0], log_density[1]))
    weights = np.exp(log_density - log_like)
    near = int(np.argmax(weights))
    far = 1 - near
    gap = float(wrap_angle(candidates[far] - candidates[near]))
    bearing = float(wrap_angle(candidates[near] + weights[far] * gap))
    sigma = math.sqrt(update * update + float(weights[0] * weights[1]) * gap * gap)
    return ConeReading(BIRTH_SIDES[near], bearing, sigma, log_like)


def predicted_sigma(predicted_rad: float, axis_rad: float, sigma_rad: float) -> float:
    """The sigma a hypothesis gives a cone angle: the broadside *sigma_rad* widened
    (:func:`~ppf_tma.core.conical.endfire_sigma`) at the cone angle of its *predicted*
    bearing, not at the measured one (the module doc, *Endfire*).

    :param predicted_rad: the hypothesis's predicted true bearing.
    :param axis_rad: the array axis's true heading.
    :param sigma_rad: the cone angle's broadside sigma, radians (> 0).
    """
    return float(endfire_sigma(cone_angle(predicted_rad, axis_rad), sigma_rad))


def same_contact(
    sides: Sequence[int], estimates: Sequence[Estimate | None], chi2: float = MERGE_CHI2
) -> bool:
    """Whether two hypotheses are one contact: both took the same side at their last
    bearing and their states differ by at most *chi2* in squared Mahalanobis distance under
    the sum of their covariances.

    :param sides: the side each took.
    :param estimates: their estimates (None: dropped).
    :param chi2: the bound (:data:`MERGE_CHI2`).
    """
    a, b = estimates
    if a is None or b is None or sides[0] != sides[1]:
        return False
    if a.covariance is None or b.covariance is None:
        return False
    gap = np.asarray(a.state[0] - b.state[0], dtype=np.float64)
    total = np.asarray(a.covariance[0] + b.covariance[0], dtype=np.float64)
    try:
        distance = float(gap @ np.linalg.solve(total, gap))
    except np.linalg.LinAlgError:
        return False
    return math.isfinite(distance) and distance <= chi2


def resolves(
    log_ratio: float, turn_rad: float, config: AmbiguityConfig, merged: bool = False
) -> bool:
    """The resolution rule: the axis has turned ``min_turn_rad`` and either ``|log_ratio|``
    has reached ``threshold_nats`` or the pair has *merged* and one hypothesis leads by
    :data:`LEADER_HYSTERESIS_NATS` (with ``config.merge``; the module doc).

    :param log_ratio: the log likelihood ratio so far, nats.
    :param turn_rad: the axis's heading span so far, radians.
    :param config: the rule's numbers.
    :param merged: whether the two hypotheses are one contact (:func:`same_contact`).
    """
    if turn_rad < config.min_turn_rad:
        return False
    if abs(log_ratio) >= config.threshold_nats:
        return True
    return config.merge and merged and abs(log_ratio) >= LEADER_HYSTERESIS_NATS


def next_leader(leader: int, log_ratio: float, turned: bool) -> int:
    """The published hypothesis after a scan of an unresolved pair: unchanged until the axis
    has *turned*, then the other one when it leads by :data:`LEADER_HYSTERESIS_NATS`.

    :param leader: the published hypothesis before the scan.
    :param log_ratio: the log likelihood ratio after it.
    :param turned: whether the axis has turned ``min_turn_rad``.
    """
    if turned and leader == 0 and log_ratio < -LEADER_HYSTERESIS_NATS:
        return 1
    if turned and leader == 1 and log_ratio > LEADER_HYSTERESIS_NATS:
        return 0
    return leader


@dataclass(frozen=True)
class Replay:
    """A recorded pair's outcome under a resolution rule (:func:`replay`).

    :param resolved_scan: ``(R,)`` the scan index at which each run resolves (-1: never).
    :param winner: ``(R,)`` the hypothesis it resolves to (-1: never).
    :param leader: ``(R, K)`` the published hypothesis at every scan.
    """

    resolved_scan: npt.NDArray[np.int64]
    winner: npt.NDArray[np.int64]
    leader: npt.NDArray[np.int64]


def replay(
    log_ratio: npt.ArrayLike,
    turn_rad: npt.ArrayLike,
    config: AmbiguityConfig,
    merged: npt.ArrayLike | None = None,
) -> Replay:
    """What pairs would have published under *config*, from their recorded log likelihood
    ratios, turns and merges (the pairs run without resolving, both hypotheses to the end:
    ``merge`` False): the rule of :class:`MirrorPair` (:func:`resolves`,
    :func:`next_leader`), scan by scan.  Dropping the loser changes nothing of the winner's
    filter, so a replay is what the pair would have done; one recording serves every
    threshold.

    :param log_ratio: ``(R, K)`` the ratio after each scan (NaN: a scan before the first).
    :param turn_rad: ``(R, K)`` the axis's span after each scan.
    :param config: the rule.
    :param merged: ``(R, K)`` whether the pair was merged after each scan (None: never).
    """
    ratio = np.asarray(log_ratio, dtype=np.float64)
    turn = np.asarray(turn_rad, dtype=np.float64)
    joined = (
        np.zeros(ratio.shape, dtype=bool) if merged is None else np.asarray(merged, dtype=bool)
    )
    runs, scans = ratio.shape
    resolved = np.full(runs, -1, dtype=np.int64)
    winner = np.full(runs, -1, dtype=np.int64)
    leader = np.zeros((runs, scans), dtype=np.int64)
    for r in range(runs):
        current = 0
        for k in range(scans):
            if resolved[r] < 0:
                turned = bool(turn[r, k] >= config.min_turn_rad)
                current = next_leader(current, float(ratio[r, k]), turned)
                if resolves(float(ratio[r, k]), float(turn[r, k]), config, bool(joined[r, k])):
                    resolved[r], winner[r] = k, 0 if ratio[r, k] > 0.0 else 1
                    current = int(winner[r])
            leader[r, k] = current
    return Replay(resolved, winner, leader)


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


class MirrorPair:
    """Two hypotheses of one contact seen by a towed array (see the module doc).

    :param filters: the two new filters (one run each): born starboard, born port.
    :param config: when the pair resolves.
    """

    def __init__(
        self, filters: tuple[BearingFilter, BearingFilter], config: AmbiguityConfig
    ) -> None:
        if len(filters) != 2 or any(f.runs != 1 for f in filters):
            raise ValueError("a MirrorPair takes two filters of one run each")
        self.config = config
        self.filters: list[BearingFilter | None] = list(filters)
        self.sides: list[int] = list(BIRTH_SIDES)
        """The side each hypothesis took at its last bearing."""
        self.bearings_used: list[float] = [math.nan, math.nan]
        """The true bearing each hypothesis's filter was given at its last bearing."""
        self.sigmas_used: list[float] = [math.nan, math.nan]
        """The sigma it was given with it."""
        self.log_likelihoods = [0.0, 0.0]
        self.resolved = False
        self.winner: int | None = None
        self.resolved_after: int | None = None
        """Bearings the pair had taken when it resolved (None while unresolved)."""
        self.bearings = 0
        self._estimates: list[Estimate | None] = [None, None]
        self._leader = 0
        self._axis_last = math.nan
        self._axis_unwrapped = 0.0
        self._axis_low = 0.0
        self._axis_high = 0.0

    # -- state ----------------------------------------------------------------------------

    @property
    def alive(self) -> list[int]:
        """The hypotheses still run."""
        return [h for h in (0, 1) if self.filters[h] is not None]

    @property
    def log_ratio(self) -> float:
        """``log L_0 - log L_1``, nats (infinite once a filter refused a bearing; frozen
        when the pair resolved)."""
        return self.log_likelihoods[0] - self.log_likelihoods[1]

    @property
    def leader(self) -> int:
        """The published hypothesis: the winner; before a resolution the starboard-born one
        until the axis has turned, then the more likely, changed only when the other leads
        by :data:`LEADER_HYSTERESIS_NATS` (so that the published side does not flip on
        rounding, nor from scan to scan on a ratio near 0); a lone survivor."""
        if self.winner is not None:
            return self.winner
        alive = self.alive
        return alive[0] if len(alive) == 1 else self._leader

    @property
    def turn_rad(self) -> float:
        """The span of the axis's (unwrapped) heading over the bearings so far, radians."""
        return self._axis_high - self._axis_low

    @property
    def _straight(self) -> bool:
        """The axis has not turned ``min_turn_rad`` yet (module doc, *Endfire*)."""
        return self.turn_rad < self.config.min_turn_rad

    @property
    def merged(self) -> bool:
        """Whether the two hypotheses are one contact (:func:`same_contact`)."""
        return same_contact(self.sides, self._estimates)

    @property
    def leading_filter(self) -> BearingFilter:
        """The leader's filter."""
        flt = self.filters[self.leader]
        assert flt is not None
        return flt

    # -- steps ----------------------------------------------------------------------------

    def initialise(
        self,
        cone_rad: float,
        axis_rad: float,
        ownship: FloatArray,
        time_s: float,
        sigma_rad: float,
    ) -> PairEstimate:
        """Start both hypotheses from the first conical bearing, each on its birth side (the
        filters' prior bearing sigma is their configuration's: the caller widens it,
        :func:`ppf_tma.core.tracking.scans.contact_filter_config`).

        :param cone_rad: the cone angle in ``[0, pi]``.
        :param axis_rad: the array axis's true heading.
        :param ownship: the observer's state ``(4,)``.
        :param time_s: the bearing's stamp.
        :param sigma_rad: its broadside sigma (recorded widened, for the outputs).
        :raises ValueError: when both filters refuse it.
        """
        sigma = float(endfire_sigma(cone_rad, sigma_rad))
        for h in self.alive:
            z = float(true_bearing(cone_rad, axis_rad, self.sides[h]))
            flt = self.filters[h]
            assert flt is not None
            try:
                self._estimates[h] = flt.initialise(z, ownship, time_s, with_covariance=True)
            except ValueError:
                self._eliminate(h, failed=True)
                if not self.alive:
                    raise
            self.bearings_used[h], self.sigmas_used[h] = z, sigma
        self._turn(axis_rad)
        self.bearings = 1
        return self._output(False)

    def step(
        self,
        cone_rad: float,
        axis_rad: float,
        ownship: FloatArray,
        time_s: float,
        sigma_rad: float,
    ) -> PairEstimate:
        """Score, then update, each hypothesis with one conical bearing; resolve when the
        module doc's two conditions hold (the loser is dropped at once).

        :param cone_rad: the cone angle in ``[0, pi]``.
        :param axis_rad: the array axis's true heading at its stamp.
        :param ownship: the observer's state ``(4,)`` at its stamp.
        :param time_s: its stamp, after the previous one.
        :param sigma_rad: its broadside sigma (widened here: :func:`read_cone`, with the
            sigma at each hypothesis's predicted cone angle until the axis has turned).
        :raises ValueError: when every live hypothesis's filter refuses it (the pair is then
            unchanged).
        """
        own = np.asarray(ownship, dtype=np.float64)
        readings = {
            h: self._read(h, cone_rad, axis_rad, own, time_s, sigma_rad) for h in self.alive
        }
        updated: dict[int, Estimate] = {}
        error: ValueError | None = None
        for h, reading in readings.items():
            flt = self.filters[h]
            assert flt is not None
            try:
                updated[h] = flt.step(
                    reading.bearing_rad,
                    own,
                    time_s,
                    sigma_rad=reading.sigma_rad,
                    with_covariance=True,
                )
            except ValueError as exc:
                error = error or exc
        if not updated:
            assert error is not None
            raise error
        for h, reading in readings.items():
            if h not in updated:
                self._eliminate(h, failed=True)
                continue
            self._estimates[h] = updated[h]
            self.sides[h], self.bearings_used[h] = reading.side, reading.bearing_rad
            self.sigmas_used[h] = reading.sigma_rad
            self.log_likelihoods[h] += reading.log_likelihood
        self._turn(axis_rad)
        self.bearings += 1
        return self._output(self._maybe_resolve())

    def miss(self, ownship: FloatArray, time_s: float) -> PairEstimate:
        """A scan without a bearing: each hypothesis is predicted across it.

        :param ownship: the observer's state ``(4,)`` at the scan.
        :param time_s: the scan's time.
        """
        for h in self.alive:
            flt = self.filters[h]
            assert flt is not None
            self._estimates[h] = flt.step(
                0.0, ownship, time_s, with_covariance=True, detected=np.zeros(1, dtype=bool)
            )
            self.bearings_used[h] = self.sigmas_used[h] = math.nan
        return self._output(False)

    def initiate(
        self,
        cones_rad: Sequence[float],
        axes_rad: Sequence[float],
        times_s: Sequence[float],
        ownships: Sequence[FloatArray],
        sigmas_rad: Sequence[float],
        init_scans: int,
        detected: Sequence[bool] | None = None,
    ) -> Iterator[tuple[int, PairEstimate, bool]]:
        """Initiate both hypotheses from a window of conical bearings
        (:func:`ppf_tma.core.initiation.initiate`, each on its birth side's true bearings,
        with the widened sigmas): yields ``(w, estimate, rejected)`` after each scan ``w`` of
        the window, ``rejected`` when the leader's consensus rejected the bearing.  A bearing
        a window's step uses (not rejected, nor the one the prior was built on) is scored as
        in :meth:`step`.

        :param cones_rad: the window's cone angles.
        :param axes_rad: the axis's heading at each.
        :param times_s: their stamps, increasing.
        :param ownships: the observer's state at each ``(4,)``.
        :param sigmas_rad: their broadside sigmas.
        :param init_scans: ``init_scans``.
        :param detected: whether each scan has a bearing (None: all; a missed scan's cone
            angle is ignored, the hypotheses are predicted across it).
        :raises ValueError: when both hypotheses' filters refuse a bearing (the ones before
            were yielded).
        """
        seen = [True] * len(cones_rad) if detected is None else [bool(d) for d in detected]
        widened = [
            float(endfire_sigma(c, s)) if d else math.nan
            for c, s, d in zip(cones_rad, sigmas_rad, seen, strict=True)
        ]
        own = [np.asarray(o, dtype=np.float64) for o in ownships]
        windows: dict[int, Iterator[tuple[int, Estimate, InitiationDecision]]] = {}
        for h in self.alive:
            flt = self.filters[h]
            assert flt is not None
            bearings = true_bearing(np.asarray(cones_rad), np.asarray(axes_rad), self.sides[h])
            windows[h] = initiate(
                flt,
                np.where(seen, bearings, np.nan),
                list(times_s),
                own,
                init_scans,
                None if all(seen) else np.array(seen),
                sigmas_rad=[s if d else None for s, d in zip(widened, seen, strict=True)],
                with_covariance=True,
            )
        for w, (cone, axis) in enumerate(zip(cones_rad, axes_rad, strict=True)):
            rejected: dict[int, bool] = {}
            for h in list(windows):
                previous = self._estimates[h]
                flt = self.filters[h]
                assert flt is not None
                prior_own, prior_time = flt.ownship[0].copy(), flt.time_s
                try:
                    _, est, decision = next(windows[h])
                except ValueError:
                    del windows[h]
                    self._eliminate(h, failed=True)
                    if not windows:
                        raise
                    continue
                rejected[h] = bool(decision.rejected[0, w])
                used = seen[w] and not bool(decision.predicted_across[0, w])
                self.bearings_used[h] = (
                    float(true_bearing(cone, axis, self.sides[h])) if seen[w] else math.nan
                )
                self.sigmas_used[h] = widened[w]
                if w > 0 and previous is not None and used:
                    dt = float(times_s[w]) - prior_time
                    self.log_likelihoods[h] += self._cone_log_likelihood(
                        h, previous, prior_own, own[w], dt, cone, axis, widened[w]
                    )
                self._estimates[h] = est
            if seen[w]:
                self._turn(axis)
                self.bearings += 1
            out = self._output(self._maybe_resolve())
            yield w, out, rejected.get(out.leader, False)

    # -- the parts ------------------------------------------------------------------------

    def _read(
        self,
        h: int,
        cone_rad: float,
        axis_rad: float,
        ownship: FloatArray,
        time_s: float,
        sigma_rad: float,
    ) -> ConeReading:
        """Hypothesis *h*'s :func:`read_cone` of a cone angle at *time_s*: the broadside
        *sigma_rad* widened at the measured cone angle for the candidates' likelihoods, and
        until the axis has turned at its predicted one for its filter's update
        (:func:`predicted_sigma`; module doc, *Endfire*)."""
        flt, previous = self.filters[h], self._estimates[h]
        assert flt is not None and previous is not None
        dt = check_interval(time_s - flt.time_s)
        predicted, variance = bearing_prediction(
            previous.state[0],
            self._covariance(previous),
            flt.ownship[0],
            ownship,
            dt,
            flt.config.process_noise,
        )
        return read_cone(
            cone_rad,
            axis_rad,
            float(predicted),
            float(variance),
            float(endfire_sigma(cone_rad, sigma_rad)),
            flt.config.likelihood_model,
            predicted_sigma(float(predicted), axis_rad, sigma_rad) if self._straight else None,
        )

    def _cone_log_likelihood(
        self,
        h: int,
        previous: Estimate,
        ownship_prev: FloatArray,
        ownship_now: FloatArray,
        dt_s: float,
        cone_rad: float,
        axis_rad: float,
        sigma_rad: float,
    ) -> float:
        """The predictive log-likelihood of a cone angle under hypothesis *h* from its
        estimate *previous* (the initiation window's scoring; *sigma_rad* the widened sigma,
        as in :meth:`_read`)."""
        flt = self.filters[h]
        assert flt is not None
        predicted, variance = bearing_prediction(
            previous.state[0],
            self._covariance(previous),
            ownship_prev,
            ownship_now,
            check_interval(dt_s),
            flt.config.process_noise,
        )
        reading = read_cone(
            cone_rad,
            axis_rad,
            float(predicted),
            float(variance),
            sigma_rad,
            flt.config.likelihood_model,
        )
        return reading.log_likelihood

    @staticmethod
    def _covariance(estimate: Estimate) -> FloatArray:
        assert estimate.covariance is not None, "the pair's filters give covariances"
        return np.asarray(estimate.covariance[0], dtype=np.float64)

    def _turn(self, axis_rad: float) -> None:
        """Follow the axis's unwrapped heading and its span."""
        if math.isfinite(self._axis_last):
            self._axis_unwrapped += float(wrap_angle(axis_rad - self._axis_last))
            self._axis_low = min(self._axis_low, self._axis_unwrapped)
            self._axis_high = max(self._axis_high, self._axis_unwrapped)
        self._axis_last = float(axis_rad)

    def _eliminate(self, h: int, failed: bool = False) -> None:
        """Drop hypothesis *h* (and free its filter); one whose filter *failed* has no
        likelihood left."""
        self.filters[h] = None
        self._estimates[h] = None
        if failed:
            self.log_likelihoods[h] = -math.inf

    def _maybe_resolve(self) -> bool:
        """Resolve when :func:`resolves` says so, and drop the loser; else follow the more
        likely side (:func:`next_leader`).  Whether it resolved."""
        if self.resolved:
            return False
        turned = self.turn_rad >= self.config.min_turn_rad
        ratio = self.log_ratio
        self._leader = next_leader(self._leader, ratio, turned)
        if not resolves(ratio, self.turn_rad, self.config, self.merged):
            return False
        self.winner = 0 if ratio > 0.0 else 1
        self.resolved, self.resolved_after = True, self.bearings
        loser = 1 - self.winner
        if self.filters[loser] is not None:
            self._eliminate(loser)
        return True

    def _output(self, just_resolved: bool) -> PairEstimate:
        leader = self.leader
        estimate = self._estimates[leader]
        assert estimate is not None
        return PairEstimate(
            leader=leader,
            estimate=estimate,
            bearing_rad=self.bearings_used[leader],
            sigma_rad=self.sigmas_used[leader],
            side=self.sides[leader],
            mirror=self._estimates[1 - leader],
            resolved=self.resolved,
            log_ratio=self.log_ratio,
            turn_rad=self.turn_rad,
            just_resolved=just_resolved,
            merged=self.merged,
        )

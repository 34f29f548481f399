"""Leg advice: which ownship leg to steer next, scored by the Fisher information of the
bearings each candidate will bring.

A bearings-only solution is as good as the geometry: the range becomes observable only when
the ownship manoeuvres, and some manoeuvres are worth far more than others (the Monte Carlo
of docs/advice/report.md: on the paper's start, the final error of the default tracker ranges
from about 200 m to 3 km over twelve courses steered from 600 s).  The Fisher information of
the bearings a leg will bring is known before the ownship turns, from the current solution
(Le Cadre & Laurent-Michel 1999 optimise the ownship's manoeuvres on it; Oshman & Davidson
1999 on its determinant; Doğançay gives its closed forms for bearings-only geometries).

* **Candidates** (:func:`candidate_legs`): from ``start_s`` the ownship turns at
  ``turn_rate_deg_s`` the shorter way (starboard for a reversal) to each course of a grid of
  ``courses`` courses (``0, 360/n, ...`` degrees), then holds it to the end of the horizon
  ``start_s + horizon_s``; before ``start_s`` it holds its present course, at its present
  speed throughout (:func:`ownship_states`, the exact arcs of a constant-rate turn, as
  :class:`~ppf_tma.core.scenario.Ownship` integrates them).
* **Information** (:func:`leg_information`): the contact moves at constant velocity from its
  solution ``x_c`` (absolute, at the solution's time ``t_c``); a bearing at ``t_k`` of the
  contact's scan interval adds ``I (h_k F_k)^T (h_k F_k)`` to the information about ``x_c``,
  with ``h_k`` the bearing Jacobian ``[y, 0, -x, 0] / r^2`` at the predicted relative state,
  ``F_k = F(t_k - t_c)`` and ``I`` the bearing's Fisher information under the tracker's
  likelihood (:meth:`~ppf_tma.core.noise.NoiseModel.information`).  The current
  information is the inverse of the published covariance (what issue 19 makes honest), so
  ``J = P^-1 + sum_k I (h_k F_k)^T (h_k F_k)``: the recursion of :mod:`ppf_tma.core.crlb`
  without process noise, whose information at the end is ``F^-T J F^-1`` (the tests check
  them against each other).  More than :data:`MAX_PREDICTED_SCANS` scans (a 1-Hz sonar over
  20 minutes) are summed on a coarser grid, each point's information scaled by the scans it
  stands for.
* **Criterion**: ``range_sigma`` (default), the predicted range sigma at the end of the
  horizon, ``sqrt(g^T F J^-1 F^T g)`` with ``g`` the range's gradient at the predicted end;
  ``det_fim``, the predicted ``log det J`` (D-optimality); ``position_error``, the predicted
  final position error, ``sqrt(tr(G J^-1 G^T))`` with ``G`` the position at the end (the
  expected error of an efficient estimator, what the study's final RMS measures); or
  ``rollout``, the same error found by refitting: each hypothesis's noise-free bearings along
  the leg are refitted by the batch estimator's cost and solver
  (:mod:`~ppf_tma.core.filters.mle_cost`, :mod:`~ppf_tma.core.filters.mle_solver`: Gaussian
  loss at the bearings' information, the present solution as its Gaussian prior, started
  from it), and the refit's error at the end squared plus the bearings' share of the bound,
  ``tr(G J^-1 I_leg J^-1 G^T)``, is the predicted squared error (:func:`rollout_bias`; in a
  linear-Gaussian problem, averaged over the cubature points, exactly ``tr(G J^-1 G^T)``:
  the rollout measures what the linearisation leaves out).  Every prediction but the
  rollout's is computed for every candidate; the request's criterion ranks them.
* **Hypotheses**: a solution before the first manoeuvre barely knows its range, and the
  information of a leg depends on it (``1 / r^2``).  With ``hypotheses = 3`` each contact is
  scored on the solution and the solution moved to ``r +- sqrt(3) sigma_r`` along its
  regression on the range (``x + P g (r' - r) / sigma_r^2``), weighted ``2/3, 1/6, 1/6`` (the
  three-point Gauss-Hermite rule); with ``hypotheses = 8`` on the spherical cubature rule's
  points ``x +- 2 L e_i`` of ``N(x, P)`` (``P = L L^T``, weights 1/8; Arasaratnam and Haykin
  2009); a hypothesis is kept at a fifth of the range at least.  ``range_sigma`` and
  ``det_fim`` take the weighted mean of ``log sigma_r^2`` (of ``log det J``),
  ``position_error`` and ``rollout`` of the squared error (an RMS, like the study's).  The
  default, ``hypotheses = 0``, is 1 (the solution alone) but for ``rollout`` 8 (on the
  solution alone a rollout has no bias to find).  Measured (``ppf-tma advise-study``,
  docs/advice/report.md; ``benchmarks/advice_criteria.py``): none of the criteria or
  hypothesis sets ranks the legs as the tracker flies them better than ``range_sigma`` on
  the solution, which stays the default; ``rollout`` costs tens of milliseconds a contact.
* **Several contacts**: a leg is as good as its worst contact: the largest predicted range
  sigma or position error, the smallest ``log det J``.
* **Safety**: a leg that brings the ownship closer than ``min_range_m`` to a contact's
  predicted track is ranked after every other (it is listed, marked ``too_close``).

Everything is vectorised over contacts, hypotheses, candidates and scans: one advice for 12
candidates and 3 contacts is a few milliseconds (``ppf-tma bench --advice``), with
``rollout`` 20-60 ms of CPU (``--criterion rollout``; above the 50-ms goal at 1-Hz scans:
an option, not the default).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ppf_tma.core.arrays import FloatArray
from ppf_tma.core.filters.mle_cost import GaussianPrior, Window
from ppf_tma.core.filters.mle_solver import levenberg_marquardt
from ppf_tma.core.models import KNOT_MPS, wrap_angle
from ppf_tma.core.noise import Gaussian
from ppf_tma.core.scenario import Ownship, Turn

CRITERIA: tuple[str, ...] = ("range_sigma", "det_fim", "position_error", "rollout")
"""The criteria a leg can be ranked by (module doc)."""
DEFAULT_HORIZON_S = 1200.0
"""Horizon of a leg when the request gives none, s (20 minutes: a TMA leg)."""
DEFAULT_TURN_RATE_DEG_S = 0.5
"""Turn rate when the request gives none, deg/s (the paper scenario's)."""
DEFAULT_COURSES = 12
"""Courses of the grid when the request gives none (every 30 degrees)."""
DEFAULT_MIN_RANGE_M = 1000.0
"""Closest a leg may bring the ownship to a contact's predicted track, m."""
MAX_PREDICTED_SCANS = 240
"""Most prediction points per contact; more scans are summed on a coarser grid."""
GAUSS_HERMITE_3 = ((0.0, 2.0 / 3.0), (-math.sqrt(3.0), 1.0 / 6.0), (math.sqrt(3.0), 1.0 / 6.0))
"""Nodes (in range sigmas) and weights of the three-point Gauss-Hermite rule."""
MIN_HYPOTHESIS_RANGE_FRACTION = 0.2
"""A range hypothesis is kept at least this fraction of the solution's range."""
HYPOTHESES: tuple[int, ...] = (1, 3, 8)
"""The hypothesis sets (module doc): the solution, three range hypotheses, the eight
cubature points of the solution's covariance."""
ROLLOUT_HYPOTHESES = 8
"""The hypotheses of a ``rollout`` whose request leaves them at 0 (on the solution alone a
rollout has no bias to find: the cubature points)."""
ROLLOUT_ITERATIONS = 20
"""Most Levenberg-Marquardt iterations of a rollout's refit."""


@dataclass(frozen=True)
class LegRequest:
    """What to advise on (a field's zero means its default where the docs say so).

    :param horizon_s: the legs' horizon from ``start_s``, s.
    :param turn_rate_deg_s: the turn rate, deg/s (> 0; the direction is the shorter way).
    :param courses: courses in the grid (``0, 360/n, ...``).
    :param start_delay_s: the turn starts this long after the present time, s.
    :param criterion: ``range_sigma``, ``det_fim``, ``position_error`` or ``rollout``
        (:data:`CRITERIA`).
    :param hypotheses: 1 (the solution), 3 (its range uncertainty) or 8 (the cubature
        points of its covariance), module doc; 0: the criterion's own
        (:attr:`hypothesis_count`).
    :param min_range_m: closest approach allowed to a contact's predicted track, m.
    """

    horizon_s: float = DEFAULT_HORIZON_S
    turn_rate_deg_s: float = DEFAULT_TURN_RATE_DEG_S
    courses: int = DEFAULT_COURSES
    start_delay_s: float = 0.0
    criterion: str = CRITERIA[0]
    hypotheses: int = 0
    min_range_m: float = DEFAULT_MIN_RANGE_M

    def __post_init__(self) -> None:
        _check(self.horizon_s > 0.0 and math.isfinite(self.horizon_s), "horizon_s", self)
        rate = self.turn_rate_deg_s
        _check(0.0 < rate <= 30.0 and math.isfinite(rate), "turn_rate_deg_s", self)
        _check(isinstance(self.courses, int) and 1 <= self.courses <= 360, "courses", self)
        delay = self.start_delay_s
        _check(delay >= 0.0 and math.isfinite(delay), "start_delay_s", self)
        _check(self.criterion in CRITERIA, "criterion", self)
        _check(self.hypotheses == 0 or self.hypotheses in HYPOTHESES, "hypotheses", self)
        _check(self.min_range_m >= 0.0 and math.isfinite(self.min_range_m), "min_range_m", self)

    @property
    def hypothesis_count(self) -> int:
        """The hypotheses each contact is scored on: the request's, or for 0
        :data:`ROLLOUT_HYPOTHESES` with ``rollout`` and 1 (the solution) otherwise."""
        if self.hypotheses:
            return self.hypotheses
        return ROLLOUT_HYPOTHESES if self.criterion == "rollout" else 1


def _check(ok: bool, name: str, request: LegRequest) -> None:
    if not ok:
        rules = {
            "horizon_s": "finite and > 0",
            "turn_rate_deg_s": "in (0, 30] deg/s",
            "courses": "an integer in [1, 360]",
            "start_delay_s": "finite and >= 0",
            "criterion": f"one of {', '.join(CRITERIA)}",
            "hypotheses": "0 or one of " + ", ".join(map(str, HYPOTHESES)),
            "min_range_m": "finite and >= 0",
        }
        raise ValueError(f"{name} must be {rules[name]}, got {getattr(request, name)!r}")


@dataclass(frozen=True)
class ContactSolution:
    """A contact's present solution, what its legs are scored from.

    :param contact_id: the contact.
    :param time_s: the solution's time (its last bearing), s.
    :param state: absolute target state ``[x, vx, y, vy]`` (ENU metres, m/s), ``(4,)``.
    :param covariance: its covariance ``(4, 4)``.
    :param scan_interval_s: time between its bearings, s.
    :param bearing_information: Fisher information of one of its bearings, rad^-2.
    """

    contact_id: str
    time_s: float
    state: FloatArray
    covariance: FloatArray
    scan_interval_s: float
    bearing_information: float


@dataclass(frozen=True)
class OwnshipNow:
    """The ownship at the present time.

    :param time_s: the present time, s.
    :param state: ``[x, vx, y, vy]`` (ENU metres, m/s).
    """

    time_s: float
    state: FloatArray

    @property
    def course_rad(self) -> float:
        """Course over ground, nautical."""
        return math.atan2(float(self.state[1]), float(self.state[3]))

    @property
    def speed_mps(self) -> float:
        """Speed over ground, m/s."""
        return math.hypot(float(self.state[1]), float(self.state[3]))


@dataclass(frozen=True)
class Leg:
    """A candidate leg: from ``start_s`` turn at ``turn_rate_rad_s`` to ``course_rad``, hold.

    :param course_rad: the leg's course, nautical, in ``[0, 2 pi)``.
    :param turn_rate_rad_s: the signed turn rate, positive to starboard (0: no turn).
    :param start_s: when the turn starts, s.
    :param turn_end_s: when the ownship is on the new course, s.
    """

    course_rad: float
    turn_rate_rad_s: float
    start_s: float
    turn_end_s: float

    @property
    def course_deg(self) -> float:
        """The course in degrees, ``[0, 360)`` (to 1e-9 degree: a grid's 30 is 30)."""
        return round(math.degrees(self.course_rad), 9) % 360.0

    @property
    def turn_rate_deg_s(self) -> float:
        """The signed turn rate, deg/s."""
        return math.degrees(self.turn_rate_rad_s)


@dataclass(frozen=True)
class ScoredLeg:
    """A leg and what it is predicted to bring.

    :param leg: the leg.
    :param range_sigma_m: the worst contact's predicted range sigma at the horizon, m.
    :param log_det_fim: the worst contact's predicted ``log det J``.
    :param position_error_m: the worst contact's predicted final position error (RMS over
        the hypotheses), m: the position bound's, or the rollout's with ``rollout``.
    :param contact_range_sigma_m: each contact's predicted range sigma, m (advice order).
    :param min_range_m: the closest the leg comes to a contact's predicted track, m.
    :param too_close: whether that is below the request's ``min_range_m``.
    """

    leg: Leg
    range_sigma_m: float
    log_det_fim: float
    position_error_m: float
    contact_range_sigma_m: tuple[float, ...]
    min_range_m: float
    too_close: bool


@dataclass(frozen=True)
class Advice:
    """The ranked legs (best first).

    :param time_s: the present time, s.
    :param end_s: the end of the horizon, s.
    :param criterion: what ranked them.
    :param contacts: the contacts scored, in the order of the per-contact sigmas.
    :param candidates: the scored legs, best first.
    :param skipped: ``(contact_id, why)`` of the contacts that could not be scored.
    """

    time_s: float
    end_s: float
    criterion: str
    contacts: tuple[str, ...]
    candidates: tuple[ScoredLeg, ...]
    skipped: tuple[tuple[str, str], ...] = ()

    @property
    def best(self) -> ScoredLeg:
        """The best leg."""
        return self.candidates[0]


def candidate_legs(ownship: OwnshipNow, request: LegRequest) -> list[Leg]:
    """The grid's legs (module doc), in course order.

    :param ownship: the ownship now (its course is where the turns start from).
    :param request: the grid, the rate and the start.
    """
    start = ownship.time_s + request.start_delay_s
    rate = math.radians(request.turn_rate_deg_s)
    legs = []
    for i in range(request.courses):
        course = 2.0 * math.pi * i / request.courses
        delta = float(wrap_angle(course - ownship.course_rad))
        if delta == -math.pi:  # a reversal turns to starboard
            delta = math.pi
        signed = math.copysign(rate, delta) if delta != 0.0 else 0.0
        legs.append(Leg(course, signed, start, start + abs(delta) / rate))
    return legs


def turn_to(ownship: OwnshipNow, course_rad: float, rate_rad_s: float, start_s: float) -> Leg:
    """The leg that turns from *start_s* at the signed *rate_rad_s* (positive to starboard)
    until the ownship is on *course_rad*: the way round the rate's sign says (a leg of the
    advice flown by an ownship whose course is the one the advice started from).

    :param ownship: the ownship now (its course).
    :param course_rad: the leg's course, nautical.
    :param rate_rad_s: the signed turn rate (0: no turn; the course must be the present one).
    :param start_s: when the turn starts, s.
    """
    course = float(np.mod(course_rad, 2.0 * math.pi))
    if rate_rad_s == 0.0:
        return Leg(course, 0.0, start_s, start_s)
    turn = course - ownship.course_rad
    delta = (
        float(np.mod(turn, 2.0 * math.pi))
        if rate_rad_s > 0
        else float(np.mod(-turn, 2.0 * math.pi))
    )
    return Leg(course, rate_rad_s, start_s, start_s + delta / abs(rate_rad_s))


def ownship_states(ownship: OwnshipNow, legs: Sequence[Leg], times_s: npt.ArrayLike) -> FloatArray:
    """The ownship's states along each leg at *times_s* (>= the present time).

    :param ownship: the ownship now (position, speed, course).
    :param legs: the legs ``(C,)`` (one start time or several).
    :param times_s: ``(K,)`` times, s.
    :returns: ``(C, K, 4)`` states ``[x, vx, y, vy]``.
    """
    t = np.asarray(times_s, dtype=np.float64)[None, :]
    c0, speed = ownship.course_rad, ownship.speed_mps
    course = np.array([leg.course_rad for leg in legs])[:, None]
    rate = np.array([leg.turn_rate_rad_s for leg in legs])[:, None]
    start = np.array([leg.start_s for leg in legs])[:, None]
    end = np.array([leg.turn_end_s for leg in legs])[:, None]
    now = ownship.time_s
    before = np.clip(t - now, 0.0, start - now)
    turning = np.clip(t - start, 0.0, end - start)
    after = np.maximum(t - end, 0.0)
    heading = c0 + rate * turning
    turns = rate != 0.0
    safe = np.where(turns, rate, 1.0)
    arc_east = np.where(turns, speed * (math.cos(c0) - np.cos(heading)) / safe, 0.0)
    arc_north = np.where(turns, speed * (np.sin(heading) - math.sin(c0)) / safe, 0.0)
    heading = np.where(t >= end, course, heading)
    east = (
        ownship.state[0]
        + speed * math.sin(c0) * before
        + arc_east
        + speed * np.sin(course) * after
    )
    north = (
        ownship.state[2]
        + speed * math.cos(c0) * before
        + arc_north
        + speed * np.cos(course) * after
    )
    return np.stack([east, speed * np.sin(heading), north, speed * np.cos(heading)], axis=-1)


def prediction_times(
    solution: ContactSolution, now_s: float, end_s: float
) -> tuple[FloatArray, float]:
    """The contact's future scan times in ``(now_s, end_s]`` at its scan interval (phase from
    its last bearing), thinned to at most :data:`MAX_PREDICTED_SCANS`, and the scans each
    stands for.

    :param solution: the contact.
    :param now_s: the present time, s.
    :param end_s: the end of the horizon, s.
    """
    dt = solution.scan_interval_s
    first = math.floor((now_s - solution.time_s) / dt) + 1
    last = math.floor((end_s - solution.time_s) / dt + 1e-9)
    count = max(last - first + 1, 0)
    stride = max(1, math.ceil(count / MAX_PREDICTED_SCANS))
    steps = np.arange(first, last + 1, stride, dtype=np.float64)
    return solution.time_s + dt * steps, float(stride)


def range_hypotheses(
    solution: ContactSolution, ownship: OwnshipNow, count: int
) -> tuple[FloatArray, FloatArray]:
    """The states a contact is scored on and their weights (module doc).

    :param solution: the contact.
    :param ownship: the ownship now (the solution's range is from its position then, the
        solution moved to the present time).
    :param count: 1 (the solution), 3 (range hypotheses) or 8 (cubature points).
    :returns: states ``(H, 4)`` at the solution's time and weights ``(H,)``.
    """
    x = np.asarray(solution.state, dtype=np.float64)
    if count == 1:
        return x[None, :], np.ones(1)
    p = np.asarray(solution.covariance, dtype=np.float64)
    rel = x.copy()  # the relative position at the solution's time
    rel[[0, 2]] -= (
        ownship.state[[0, 2]] - (ownship.time_s - solution.time_s) * ownship.state[[1, 3]]
    )
    r = math.hypot(rel[0], rel[2])
    g = np.array([rel[0] / r, 0.0, rel[2] / r, 0.0])
    variance = float(g @ p @ g)
    if not variance > 0.0:
        return x[None, :], np.ones(1)
    if count == 8:
        return _cubature_points(x, p, g, r)
    sigma = math.sqrt(variance)
    gain = p @ g / variance
    states, weights = [], []
    for node, weight in GAUSS_HERMITE_3:
        shift = max(node * sigma, (MIN_HYPOTHESIS_RANGE_FRACTION - 1.0) * r)
        states.append(x + gain * shift)
        weights.append(weight)
    return np.array(states), np.array(weights)


def _cubature_points(
    x: FloatArray, p: FloatArray, g: FloatArray, r: float
) -> tuple[FloatArray, FloatArray]:
    """The spherical cubature rule's ``2n`` points ``x +- sqrt(n) L e_i`` of ``N(x, P)``
    (``P = L L^T``; Arasaratnam and Haykin 2009), weights ``1 / 2n``; a point whose range
    (to first order, along ``g``) would fall below :data:`MIN_HYPOTHESIS_RANGE_FRACTION` of
    ``r`` is pulled in along its own direction to that range."""
    try:
        factor = np.linalg.cholesky(p)
    except np.linalg.LinAlgError:
        return x[None, :], np.ones(1)
    n = x.size
    offsets = math.sqrt(n) * np.concatenate([factor.T, -factor.T])  # (2n, n)
    along = offsets @ g
    floor = (MIN_HYPOTHESIS_RANGE_FRACTION - 1.0) * r
    scale = np.where(along < floor, floor / np.where(along < floor, along, 1.0), 1.0)
    return x + offsets * scale[:, None], np.full(2 * n, 1.0 / (2 * n))


def leg_information(
    states: FloatArray,
    time_s: float,
    own: FloatArray,
    times_s: FloatArray,
    bearing_information: float,
) -> tuple[FloatArray, FloatArray]:
    """The information the legs' bearings bring about the contact's state at *time_s*
    (module doc), and the ranges along them.

    :param states: the contact's hypotheses ``(H, 4)`` at *time_s*.
    :param time_s: their time, s.
    :param own: the ownship along each leg ``(C, K, 4)`` at *times_s*.
    :param times_s: the scan times ``(K,)``.
    :param bearing_information: the information per scan, rad^-2 (scaled by the scans each
        time stands for).
    :returns: ``(H, C, 4, 4)`` information (without the present information) and ``(H, C, K)``
        ranges, m.
    """
    dt = np.asarray(times_s, dtype=np.float64) - time_s  # (K,)
    east = states[:, None, None, 0] + states[:, None, None, 1] * dt - own[None, :, :, 0]
    north = states[:, None, None, 2] + states[:, None, None, 3] * dt - own[None, :, :, 2]
    r2 = east**2 + north**2
    hx, hy = north / r2, -east / r2  # dh/dx, dh/dy at the predicted relative state
    rows = np.stack([hx, hx * dt, hy, hy * dt], axis=-1)  # h_k F(t_k - t_c), (H, C, K, 4)
    info = bearing_information * np.einsum("hcki,hckj->hcij", rows, rows)
    return info, np.sqrt(r2)


@dataclass(frozen=True)
class ContactScores:
    """One contact's predictions for each leg, per hypothesis (module doc).

    :param weights: the hypotheses' weights ``(H,)``.
    :param range_variance: predicted range variance at the horizon ``(H, C)``, m^2.
    :param end_range_m: predicted range at the horizon ``(H, C)``, m.
    :param log_det: predicted ``log det J`` ``(H, C)``.
    :param position_variance: the predicted position bound's trace at the horizon
        ``(H, C)``, m^2 (with a rollout: the rollout's squared error).
    :param closest_m: the closest approach along each leg to the solution's track ``(C,)``,
        m (inf when no scan falls in the horizon).
    """

    weights: FloatArray
    range_variance: FloatArray
    end_range_m: FloatArray
    log_det: FloatArray
    position_variance: FloatArray
    closest_m: FloatArray

    @property
    def range_sigma_m(self) -> FloatArray:
        """The predicted range sigma ``(C,)``, m: ``exp`` of the weighted mean of
        ``log sigma_r`` over the hypotheses (the geometric mean)."""
        log_sigma = 0.5 * np.log(np.maximum(self.range_variance, 1e-300))
        return np.asarray(np.exp(self.weights @ log_sigma))

    @property
    def mean_log_det(self) -> FloatArray:
        """The expected ``log det J`` ``(C,)``."""
        return np.asarray(self.weights @ self.log_det)

    @property
    def position_error_m(self) -> FloatArray:
        """The predicted final position error ``(C,)``, m: the square root of the weighted
        mean of :attr:`position_variance` (an RMS over the hypotheses)."""
        return np.asarray(np.sqrt(self.weights @ self.position_variance))


def score_contact(
    solution: ContactSolution,
    ownship: OwnshipNow,
    legs: Sequence[Leg],
    end_s: float,
    hypotheses: int = 1,
    rollout: bool = False,
) -> ContactScores:
    """One contact's predicted range variance, ``log det J`` and position error at *end_s*
    for each leg and hypothesis, and the closest approach along each leg (module doc).

    :param solution: the contact.
    :param ownship: the ownship now.
    :param legs: the legs ``(C,)``.
    :param end_s: the end of the horizon, s.
    :param hypotheses: 1, 3 or 8 (:data:`HYPOTHESES`).
    :param rollout: the position error by a refit of each hypothesis's bearings
        (:func:`rollout_bias`) instead of the bound alone.
    :raises ValueError: when the solution's covariance is not positive definite or finite.
    """
    cov = np.asarray(solution.covariance, dtype=np.float64)
    if not np.isfinite(cov).all():
        raise ValueError("the covariance is not finite")
    try:
        factor = np.linalg.inv(np.linalg.cholesky(cov))
    except np.linalg.LinAlgError:
        raise ValueError("the covariance is not positive definite") from None
    present = factor.T @ factor  # P^-1 through its Cholesky factor
    states, weights = range_hypotheses(solution, ownship, hypotheses)
    times, scale = prediction_times(solution, ownship.time_s, end_s)
    own = ownship_states(ownship, legs, np.append(times, end_s))  # (C, K + 1, 4)
    per_scan = scale * solution.bearing_information
    info, ranges = leg_information(states, solution.time_s, own[:, :-1], times, per_scan)
    total = present + info  # (H, C, 4, 4)
    # the range at the end, and its gradient with respect to the state at the solution's time
    span = end_s - solution.time_s
    east = states[:, None, 0] + states[:, None, 1] * span - own[None, :, -1, 0]
    north = states[:, None, 2] + states[:, None, 3] * span - own[None, :, -1, 2]
    r_end = np.hypot(east, north)
    gx, gy = east / r_end, north / r_end
    grad = np.stack([gx, gx * span, gy, gy * span], axis=-1)  # (H, C, 4)
    inverse = np.linalg.inv(total)
    variance = np.einsum("hci,hcij,hcj->hc", grad, inverse, grad)
    to_end = np.array([[1.0, span, 0.0, 0.0], [0.0, 0.0, 1.0, span]])  # position at the end
    if rollout:
        bias = rollout_bias(solution.state, present, states, solution.time_s, own, times, per_scan)
        noise = inverse @ info @ inverse  # the bearings' share of the error's covariance
        position = np.einsum("ij,hcjk,ik->hc", to_end, noise, to_end)
        position = position + np.einsum("ij,hcj->hci", to_end, bias) ** 2 @ np.ones(2)
    else:
        position = np.einsum("ij,hcjk,ik->hc", to_end, inverse, to_end)
    sign, log_det = np.linalg.slogdet(total)
    closest = ranges[0].min(axis=-1) if ranges.shape[-1] else np.full(len(legs), np.inf)
    return ContactScores(
        weights, variance, r_end, np.where(sign > 0, log_det, -np.inf), position, closest
    )


def rollout_bias(
    solution_state: FloatArray,
    present: FloatArray,
    states: FloatArray,
    time_s: float,
    own: FloatArray,
    times_s: FloatArray,
    per_scan: float,
) -> FloatArray:
    """The error, at the solution's time, of refitting each hypothesis's noise-free bearings
    along each leg on top of the present solution (module doc): the minimum over ``s`` of
    ``(s - x)^T P^-1 (s - x) / 2 + sum_k I (z_k - h_k(s))^2 / 2`` (the batch estimator's
    cost, :func:`~ppf_tma.core.filters.mle_cost.evaluate`, with the present solution as its
    Gaussian prior and the Gaussian loss at the bearings' information), started from ``x``
    and solved by :func:`~ppf_tma.core.filters.mle_solver.levenberg_marquardt`, less the
    hypothesis.

    :param solution_state: ``x`` ``(4,)``.
    :param present: ``P^-1`` ``(4, 4)``.
    :param states: the hypotheses ``(H, 4)``.
    :param time_s: their time, s.
    :param own: the ownship along each leg ``(C, K + 1, 4)`` (the scans, then the end).
    :param times_s: the scan times ``(K,)``.
    :param per_scan: the information of one prediction point, rad^-2.
    :returns: ``(H, C, 4)``.
    """
    h, c, k = states.shape[0], own.shape[0], times_s.size
    if k == 0:
        return np.zeros((h, c, 4))
    tau = np.asarray(times_s, dtype=np.float64) - time_s
    own_x = np.broadcast_to(own[None, :, :-1, 0], (h, c, k)).reshape(h * c, k)
    own_y = np.broadcast_to(own[None, :, :-1, 2], (h, c, k)).reshape(h * c, k)
    truth = np.repeat(states, c, axis=0)  # (H C, 4), hypothesis-major
    east = truth[:, 0:1] + truth[:, 1:2] * tau - own_x
    north = truth[:, 2:3] + truth[:, 3:4] * tau - own_y
    bearing = np.arctan2(east, north)
    rows = h * c
    window = Window(
        tau,
        np.full(k, math.sqrt(per_scan)),
        np.sin(bearing),
        np.cos(bearing),
        np.ascontiguousarray(own_x),
        np.ascontiguousarray(own_y),
        np.ones((rows, k)),
        None,
        GaussianPrior(
            np.broadcast_to(solution_state, (rows, 4)).copy(),
            np.broadcast_to(present, (rows, 4, 4)).copy(),
        ),
    )
    start = np.broadcast_to(np.asarray(solution_state, dtype=np.float64), (rows, 4))
    fit = levenberg_marquardt(window, Gaussian(), start, ROLLOUT_ITERATIONS)
    return (fit.states - truth).reshape(h, c, 4)


def advise(
    solutions: Sequence[ContactSolution],
    ownship: OwnshipNow,
    request: LegRequest | None = None,
) -> Advice:
    """Score the request's legs on every contact and rank them (module doc).

    :param solutions: the contacts' solutions (one that cannot be scored is skipped, with why).
    :param ownship: the ownship now.
    :param request: what to advise on (default: :class:`LegRequest`'s defaults).
    :raises ValueError: when no contact can be scored.
    """
    request = request or LegRequest()
    legs = candidate_legs(ownship, request)
    end_s = ownship.time_s + request.start_delay_s + request.horizon_s
    rollout = request.criterion == "rollout"
    sigmas, dets, errors, closest, used, skipped = [], [], [], [], [], []
    for solution in solutions:
        try:
            scores = score_contact(
                solution, ownship, legs, end_s, request.hypothesis_count, rollout=rollout
            )
        except ValueError as exc:
            skipped.append((solution.contact_id, str(exc)))
            continue
        sigmas.append(scores.range_sigma_m)
        dets.append(scores.mean_log_det)
        errors.append(scores.position_error_m)
        closest.append(scores.closest_m)
        used.append(solution.contact_id)
    if not used:
        reasons = "; ".join(f"{cid}: {why}" for cid, why in skipped) or "no contact"
        raise ValueError(f"no contact to advise on ({reasons})")
    sigma = np.array(sigmas)  # (J, C)
    worst_sigma, worst_det = sigma.max(axis=0), np.array(dets).min(axis=0)
    worst_error = np.array(errors).max(axis=0)
    nearest = np.array(closest).min(axis=0)
    too_close = nearest < request.min_range_m
    keys = {"range_sigma": worst_sigma, "det_fim": -worst_det}
    key = keys.get(request.criterion, worst_error)
    order = np.lexsort((key, too_close))
    scored = tuple(
        ScoredLeg(
            legs[i],
            float(worst_sigma[i]),
            float(worst_det[i]),
            float(worst_error[i]),
            tuple(float(v) for v in sigma[:, i]),
            float(nearest[i]),
            bool(too_close[i]),
        )
        for i in order
    )
    return Advice(ownship.time_s, end_s, request.criterion, tuple(used), scored, tuple(skipped))


def leg_ownship(ownship: Ownship, leg: Leg) -> Ownship:
    """The ownship that follows *ownship* until the leg starts, then flies the leg.

    Its turns that end before the leg starts are kept, one in progress is cut at the start
    (a speed change in it stops at the speed it had reached), later ones are dropped.

    :param ownship: the ownship before the leg.
    :param leg: the leg.
    """
    turns = []
    for turn in ownship.turns:
        if turn.start_s >= leg.start_s:
            break
        if turn.end_s > leg.start_s:
            speed = None
            if turn.speed_kn is not None:
                state = ownship.state(np.array([leg.start_s]))[0]
                speed = math.hypot(state[1], state[3]) / KNOT_MPS
            turn = Turn(turn.start_s, leg.start_s, turn.rate_deg_s, speed)
        turns.append(turn)
    if leg.turn_rate_rad_s != 0.0 and leg.turn_end_s > leg.start_s:
        turns.append(Turn(leg.start_s, leg.turn_end_s, leg.turn_rate_deg_s))
    return dataclasses.replace(ownship, turns=tuple(turns))

"""The candidate legs of leg advice (:mod:`ppf_tma.core.advice`) and the ownship along them.

A request (:class:`LegRequest`) names the grid of candidate legs and what ranks them; a
candidate (:class:`Leg`, :func:`candidate_legs`) turns from ``start_s`` at
``turn_rate_deg_s`` the shorter way (starboard for a reversal) to a course of the grid and
holds it; the ownship's states along each leg (:func:`ownship_states`) are the exact arcs of
a constant-rate turn, as :class:`~ppf_tma.core.scenario.Ownship` integrates them, and
:func:`leg_ownship` is the :class:`~ppf_tma.core.scenario.Ownship` that flies a leg.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TypeVar

import numpy as np
import numpy.typing as npt

from ppf_tma.core.arrays import FloatArray
from ppf_tma.core.models import KNOT_MPS, wrap_angle
from ppf_tma.core.scenario import Ownship, Turn

DEFAULT_HORIZON_S = 1200.0
"""Horizon of a leg when the request gives none, s (20 minutes: a TMA leg)."""
DEFAULT_TURN_RATE_DEG_S = 0.5
"""Turn rate when the request gives none, deg/s (the paper scenario's)."""
DEFAULT_COURSES = 12
"""Courses of the grid when the request gives none (every 30 degrees)."""
DEFAULT_MIN_RANGE_M = 1000.0
"""Closest a leg may bring the ownship to a contact's predicted track, m."""
HYPOTHESES: tuple[int, ...] = (1, 3, 8)
"""The hypothesis sets (module doc): the solution, three range hypotheses, the eight
cubature points of the solution's covariance."""
ROLLOUT_HYPOTHESES = 8
"""The hypotheses of a ``rollout`` whose request leaves them at 0 (on the solution alone a
rollout has no bias to find: the cubature points)."""
Prediction = TypeVar("Prediction", float, FloatArray)
"""A leg's predictions: one leg's (floats) or every candidate's (arrays)."""


def _range_sigma(
    range_sigma_m: Prediction, log_det: Prediction, error_m: Prediction
) -> Prediction:
    """``range_sigma``'s key: the predicted range sigma."""
    return range_sigma_m


def _det_fim(range_sigma_m: Prediction, log_det: Prediction, error_m: Prediction) -> Prediction:
    """``det_fim``'s key: minus the predicted ``log det J`` (the largest first)."""
    return -log_det


def _position_error(
    range_sigma_m: Prediction, log_det: Prediction, error_m: Prediction
) -> Prediction:
    """``position_error``'s and ``rollout``'s key: the predicted position error."""
    return error_m


@dataclass(frozen=True)
class Criterion:
    """What ranks the legs (:mod:`ppf_tma.core.advice`'s module doc, *Criterion*).

    :param name: its name (``LegRequest.criterion``).
    :param key: the value a leg is ranked by, lower first, of its predicted range sigma,
        ``log det J`` and position error (the worst contact's).
    :param hypotheses: the hypotheses a request's 0 means (:attr:`LegRequest.hypothesis_count`).
    :param rollout: whether the position error is found by refitting
        (:func:`~ppf_tma.core.advice_scores.rollout_bias`) instead of from the bound alone.
    """

    name: str
    key: Callable[[Prediction, Prediction, Prediction], Prediction]
    hypotheses: int = 1
    rollout: bool = False


CRITERIA_BY_NAME: dict[str, Criterion] = {
    c.name: c
    for c in (
        Criterion("range_sigma", _range_sigma),
        Criterion("det_fim", _det_fim),
        Criterion("position_error", _position_error),
        Criterion("rollout", _position_error, ROLLOUT_HYPOTHESES, rollout=True),
    )
}
"""The criteria by name (module doc of :mod:`ppf_tma.core.advice`)."""
CRITERIA: tuple[str, ...] = tuple(CRITERIA_BY_NAME)
"""The criteria a leg can be ranked by (``--criterion``, the service's ``criterion``)."""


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
        """The hypotheses each contact is scored on: the request's, or for 0 its criterion's
        (:data:`ROLLOUT_HYPOTHESES` with ``rollout``, 1, the solution, otherwise)."""
        return self.hypotheses or self.ranking.hypotheses

    @property
    def ranking(self) -> Criterion:
        """The :class:`Criterion` named by :attr:`criterion`."""
        return CRITERIA_BY_NAME[self.criterion]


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

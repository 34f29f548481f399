"""The one home of a vessel's deterministic motion: constant-rate turns and speed changes.

A :class:`Path` starts at ``(east_m, north_m)`` at ``t = 0`` with ``speed_kn`` on
``course_deg`` and changes course by non-overlapping turns (:class:`Turn`): over
``[start_s, end_s]`` the course changes at ``rate_deg_s`` and the speed changes linearly to
the turn's ``speed_kn`` (unchanged when it has none; a turn of rate 0 with a speed is a pure
speed change).  Between turns the vessel keeps its course and speed (a *leg*).  Before
``t = 0`` the first leg is extrapolated backwards.

The state is exact at any time.  On a segment with course ``c(s) = c_0 + beta s`` and speed
``u(s) = u_0 + a s`` the displacement written as the complex number ``north + i east`` is

    ``int_0^tau (u_0 + a s) e^{i (c_0 + beta s)} ds = e^{i c_0} (u_0 M_0 + a M_1)``

with the moments ``M_m = int_0^tau s^m e^{i beta s} ds`` of :func:`exp_moments`; the
constant-speed part is the classic arc (:func:`_arc`).  The ownship and every target are
paths (:class:`Path`: :class:`~ppf_tma.core.scenario.Ownship`,
:class:`~ppf_tma.core.scenario.Target`), so both move by this one piece of physics.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from ppf_tma.core.arrays import ComplexArray, FloatArray
from ppf_tma.core.models import KNOT_MPS

SERIES_BELOW = 0.5
"""``|beta tau|`` below which :func:`exp_moments` sums the power series instead of the
recursion (whose error grows as ``|beta tau|^-m``)."""
SERIES_TERMS = 24
"""Terms of that series (the last is below ``0.5^24 / 24!``)."""


@dataclass(frozen=True)
class Turn:
    """A constant-rate turn, with an optional linear speed change.

    :param start_s: start time, s (>= 0).
    :param end_s: end time, s (> start).
    :param rate_deg_s: turn rate, degrees per second, positive clockwise (starboard); 0 for
        a pure speed change.
    :param speed_kn: the speed at ``end_s``, knots, reached linearly from the speed at
        ``start_s``; None: the speed does not change.
    """

    start_s: float
    end_s: float
    rate_deg_s: float
    speed_kn: float | None = None

    @property
    def duration_s(self) -> float:
        """``end_s - start_s``."""
        return self.end_s - self.start_s

    def summary(self) -> dict[str, float]:
        """The turn as plain data (``speed_kn`` only when it changes the speed)."""
        out = {"start_s": self.start_s, "end_s": self.end_s, "rate_deg_s": self.rate_deg_s}
        if self.speed_kn is not None:
            out["speed_kn"] = self.speed_kn
        return out


def turn_problem(turns: Sequence[Turn]) -> str | None:
    """What is wrong with a list of turns (None: nothing), naming the entry and the field.

    Turns are in time order, start at or after ``t = 0`` and after the previous one's end,
    last a positive time and have finite values and speeds >= 0.

    :param turns: the turns.
    """
    last_end = 0.0
    for i, turn in enumerate(turns):
        where = f"turns[{i}]"
        for name in ("start_s", "end_s", "rate_deg_s"):
            value = getattr(turn, name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                return f"{where}.{name}: expected a number, got {value!r}"
            if not math.isfinite(value):
                return f"{where}.{name}: must be finite, got {value!r}"
        if turn.start_s < last_end:
            return (
                f"{where}.start_s: must be >= 0 and after the previous turn's end, "
                f"got {turn.start_s!r}"
            )
        if not turn.end_s > turn.start_s:
            return f"{where}.end_s: must be > start_s, got {turn.end_s!r}"
        speed = turn.speed_kn
        if speed is not None and not (math.isfinite(speed) and speed >= 0.0):
            return f"{where}.speed_kn: must be finite and >= 0, got {speed!r}"
        last_end = turn.end_s
    return None


@dataclass(frozen=True)
class Segment:
    """A piece of a path on which course and speed change linearly (or not at all).

    :param start_s: start time (``-inf`` for the first leg).
    :param end_s: end time (``inf`` for the last leg).
    :param course_rad: course at ``start_s`` (at ``t = 0`` for the first leg), nautical.
    :param rate_rad_s: course rate, rad/s (0 on a leg).
    :param speed_mps: speed at ``start_s``, m/s.
    :param accel_mps2: speed rate, m/s^2 (0 on a leg).
    """

    start_s: float
    end_s: float
    course_rad: float
    rate_rad_s: float
    speed_mps: float
    accel_mps2: float

    @property
    def is_leg(self) -> bool:
        """Whether course and speed are constant on the segment."""
        return self.rate_rad_s == 0.0 and self.accel_mps2 == 0.0


@dataclass(frozen=True)
class Path:
    """A deterministic path: constant speed and course between turns (see the module doc).

    :param east_m: east position at t = 0.
    :param north_m: north position at t = 0.
    :param speed_kn: speed at t = 0, knots (>= 0).
    :param course_deg: course at t = 0, degrees clockwise from north.
    :param turns: non-overlapping turns in time order (:class:`Turn`).
    :raises ValueError: for an invalid turn list, naming the entry and the field.
    """

    east_m: float
    north_m: float
    speed_kn: float
    course_deg: float
    turns: tuple[Turn, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "turns", tuple(self.turns))
        problem = turn_problem(self.turns)
        if problem is not None:
            raise ValueError(problem)

    def segments(self) -> tuple[Segment, ...]:
        """The legs and turns in time order, covering ``(-inf, inf)``."""
        out = []
        t, course = -math.inf, math.radians(self.course_deg)
        speed = self.speed_kn * KNOT_MPS
        for turn in self.turns:
            out.append(Segment(t, turn.start_s, course, 0.0, speed, 0.0))
            rate = math.radians(turn.rate_deg_s)
            end_speed = speed if turn.speed_kn is None else turn.speed_kn * KNOT_MPS
            accel = (end_speed - speed) / turn.duration_s if end_speed != speed else 0.0
            out.append(Segment(turn.start_s, turn.end_s, course, rate, speed, accel))
            course += rate * turn.duration_s
            speed = end_speed
            t = turn.end_s
        out.append(Segment(t, math.inf, course, 0.0, speed, 0.0))
        return tuple(out)

    def legs(self) -> tuple[tuple[float, float], ...]:
        """``(course_rad, speed_mps)`` of each leg: before the first turn, after each turn."""
        return tuple((s.course_rad, s.speed_mps) for s in self.segments()[::2])

    def state(self, time_s: npt.ArrayLike) -> FloatArray:
        """The state ``[x, vx, y, vy]`` (east, north; m, m/s) at the given times, exactly.

        :param time_s: times ``(...)`` in seconds.
        :returns: states ``(..., 4)``.
        """
        t = np.asarray(time_s, dtype=np.float64)
        east = np.full(t.shape, self.east_m, dtype=np.float64)
        north = np.full(t.shape, self.north_m, dtype=np.float64)
        course = np.full(t.shape, math.radians(self.course_deg))
        speed = np.full(t.shape, self.speed_kn * KNOT_MPS)
        for seg in self.segments():
            if math.isinf(seg.start_s):  # first leg: from t = 0, extended backwards in time
                elapsed = np.minimum(t, seg.end_s)
            else:
                elapsed = np.clip(t, seg.start_s, seg.end_s) - seg.start_s
                inside = t >= seg.start_s
                course = np.where(inside, seg.course_rad + seg.rate_rad_s * elapsed, course)
                speed = np.where(inside, seg.speed_mps + seg.accel_mps2 * elapsed, speed)
            de, dn = displacement(seg, elapsed)
            east += de
            north += dn
        return np.stack([east, speed * np.sin(course), north, speed * np.cos(course)], axis=-1)

    def summary(self) -> dict[str, Any]:
        """The path as plain data (for JSON output)."""
        return {
            "east_m": self.east_m,
            "north_m": self.north_m,
            "speed_kn": self.speed_kn,
            "course_deg": self.course_deg,
            "turns": [turn.summary() for turn in self.turns],
        }


def displacement(seg: Segment, dt: FloatArray) -> tuple[FloatArray, FloatArray]:
    """East and north displacement ``dt`` after the start of a segment (module doc).

    :param seg: the segment.
    :param dt: elapsed times ``(...)`` (negative only on the first leg).
    """
    de, dn = _arc(seg.speed_mps, seg.course_rad, seg.rate_rad_s, dt)
    if seg.accel_mps2 == 0.0:
        return de, dn
    extra = seg.accel_mps2 * np.exp(1j * seg.course_rad) * exp_moments(seg.rate_rad_s, dt, 1)[1]
    return de + extra.imag, dn + extra.real


def _straight(speed: float, course: float, dt: FloatArray) -> tuple[FloatArray, FloatArray]:
    return speed * math.sin(course) * dt, speed * math.cos(course) * dt


def _arc(
    speed: float, course: float, rate: float, dt: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Displacement after ``dt`` at constant speed on a constant-rate turn from ``course``.

    ``speed (cos c - cos e) / rate`` east and ``speed (sin e - sin c) / rate`` north with
    ``e = c + rate dt``, written with the half angle ``h = rate dt / 2`` as
    ``2 speed sin(c + h) sin(h) / rate`` and ``2 speed cos(c + h) sin(h) / rate``, which do
    not cancel at small rates.
    """
    if rate == 0.0:
        return _straight(speed, course, dt)
    half = 0.5 * rate * dt
    chord = 2.0 * speed * np.sin(half) / rate
    return chord * np.sin(course + half), chord * np.cos(course + half)


def exp_moments(beta: float, tau: npt.ArrayLike, order: int) -> list[ComplexArray]:
    """The moments ``M_m = int_0^tau s^m e^{i beta s} ds`` for ``m = 0 .. order``.

    For ``|beta tau| >= SERIES_BELOW`` by the recursion ``M_m = (tau^m e^{i beta tau} -
    [m = 0] - m M_{m-1}) / (i beta)``, below it by the power series
    ``sum_n (i beta)^n tau^{m+n+1} / (n! (m + n + 1))``; both to a few ulp.

    :param beta: course rate, rad/s.
    :param tau: upper limits ``(...)``, s.
    :param order: highest moment (>= 0).
    :returns: ``order + 1`` complex arrays shaped like *tau*.
    """
    t = np.asarray(tau, dtype=np.float64)
    x = beta * t
    small = np.abs(x) < SERIES_BELOW
    out: list[ComplexArray] = []
    rise = np.exp(1j * x)
    safe_beta = beta if beta != 0.0 else 1.0
    previous: ComplexArray = np.zeros(t.shape, dtype=np.complex128)
    for m in range(order + 1):
        at_zero = 1.0 if m == 0 else 0.0  # s^m at the lower limit
        with np.errstate(over="ignore", invalid="ignore"):  # where it is not used
            recursion = (t**m * rise - at_zero - m * previous) / (1j * safe_beta)
        series: ComplexArray = np.zeros(t.shape, dtype=np.complex128)
        term: ComplexArray = np.ones(t.shape, dtype=np.complex128)  # (i x)^n / n!
        for n in range(SERIES_TERMS):
            series += term / (m + n + 1)
            term = np.asarray(term * (1j * x) / (n + 1), np.complex128)
        series *= t ** (m + 1)
        moment: ComplexArray = np.asarray(np.where(small, series, recursion), np.complex128)
        out.append(moment)
        previous = moment
    return out

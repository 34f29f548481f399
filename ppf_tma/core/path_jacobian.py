"""A manoeuvring path as unknown parameters, and the exact Jacobian of its positions.

The parameters (:func:`parameter_names`) are those of the bound of a manoeuvring truth
(:mod:`ppf_tma.core.crlb_manoeuvre`): the state at ``t = 0``, ``[x, vx, y, vy]`` (the
coordinates of the prior ``P_1``), then for each turn ``j`` its start time ``s_j``, the new
leg's course ``c_j`` and speed ``u_j``.  The turn's duration ``D_j`` is the shape of the
manoeuvre and stays known; over ``[s_j, s_j + D_j]`` course and speed change linearly from the
previous leg's ``(c_{j-1}, u_{j-1})`` to ``(c_j, u_j)``, which for the true values is the
path's turn (rate ``(c_j - c_{j-1}) / D_j``).  A leg change in no time is the limit
``D_j -> 0`` (a piecewise-constant-velocity target with unknown change times).

With the velocity written as the complex number ``w = north + i east = u e^{i c}`` the
position is ``p(t) = p(0) + int_0^t w(s) ds`` and, because ``w`` is continuous in ``s``,

* ``dp(t)/dc_j = int_0^t i u(s) h_j(s) e^{i c(s)} ds`` and ``dp(t)/du_j = int_0^t h_j(s)
  e^{i c(s)} ds`` with the hat ``h_j`` (0 before turn ``j``, rising linearly to 1 over it, 1
  on leg ``j``, falling linearly to 0 over turn ``j + 1``): on every segment a polynomial of
  degree <= 2 times ``e^{i (c_0 + beta s)}``, integrated in closed form by the moments of
  :func:`~ppf_tma.core.paths.exp_moments`;
* ``dp(t)/ds_j = w_{j-1} - w(min(t, s_j + D_j))`` for ``t > s_j`` (0 before): moving the
  turn later by ``ds`` adds ``ds`` of the old leg and removes ``ds`` of what followed;
* ``dp(t)/dp(0)`` is the identity, and ``(vx, vy)`` at ``t = 0`` act through ``(c_0, u_0)``
  by the chain rule.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from ppf_tma.core.arrays import ComplexArray, FloatArray
from ppf_tma.core.models import KNOT_MPS, wrap_angle
from ppf_tma.core.paths import Path, Segment, Turn, exp_moments

INITIAL_STATE = ("x", "vx", "y", "vy")
"""The first parameters: the state at ``t = 0`` (the order of the filters' state)."""
PER_TURN = ("start_s", "course_rad", "speed_mps")
"""The parameters of each turn, after the initial state."""


def parameter_names(path: Path) -> list[str]:
    """The names of the parameters of *path*, in order.

    :param path: the path.
    """
    names = list(INITIAL_STATE)
    for j in range(len(path.turns)):
        names += [f"turns[{j}].{name}" for name in PER_TURN]
    return names


def parameters_of(path: Path) -> FloatArray:
    """The true parameter vector of *path* (see the module doc).

    :param path: the path.
    """
    state = path.state(0.0)
    values = [float(v) for v in state]
    for turn, (course, speed) in zip(path.turns, path.legs()[1:], strict=True):
        values += [turn.start_s, course, speed]
    return np.asarray(values)


def path_of(template: Path, theta: npt.ArrayLike) -> Path:
    """The path of the parameters *theta*, with *template*'s turn durations (the inverse of
    :func:`parameters_of`; the tests' finite-difference oracle).

    :param template: the path whose turn durations the new one keeps.
    :param theta: the parameters.
    """
    p = np.asarray(theta, dtype=np.float64)
    speed = math.hypot(p[1], p[3])
    near = math.radians(template.course_deg)  # the leg courses are unwrapped from it
    course0 = course = near + float(wrap_angle(math.atan2(p[1], p[3]) - near))
    turns = []
    for j, turn in enumerate(template.turns):
        start, new_course, new_speed = (float(v) for v in p[4 + 3 * j : 7 + 3 * j])
        rate = math.degrees((new_course - course) / turn.duration_s)
        turns.append(Turn(start, start + turn.duration_s, rate, new_speed / KNOT_MPS))
        course = new_course
    return Path(float(p[0]), float(p[2]), speed / KNOT_MPS, math.degrees(course0), tuple(turns))


def _velocity(course: float, speed: float) -> complex:
    return complex(speed * math.cos(course), speed * math.sin(course))


def position_jacobian(path: Path, times_s: npt.ArrayLike) -> FloatArray:
    """``d[east, north](t) / d theta`` at the given times (the module doc), exactly.

    :param path: the path (its true parameters are where the Jacobian is taken).
    :param times_s: times ``(K,)`` >= 0.
    :returns: ``(K, 2, 4 + 3 M)`` for ``M`` turns.
    :raises ValueError: for a leg of speed 0 before a turn (its course is no parameter).
    """
    t = np.asarray(times_s, dtype=np.float64)
    segments = path.segments()
    legs = path.legs()
    m_turns = len(path.turns)
    if m_turns and any(speed <= 0.0 for _, speed in legs):
        raise ValueError("the manoeuvring bound needs a speed > 0 on every leg")
    d_course = np.zeros((t.shape[0], m_turns + 1), dtype=np.complex128)
    d_speed = np.zeros((t.shape[0], m_turns + 1), dtype=np.complex128)
    for index, seg in enumerate(segments):
        if index % 2 == 0:
            _add_leg(index // 2, seg, legs[index // 2], t, d_course, d_speed)
        else:
            _add_turn(index // 2 + 1, seg, legs, t, d_course, d_speed)
    out = np.zeros((t.shape[0], 2, 4 + 3 * m_turns))
    out[:, 0, 0] = 1.0
    out[:, 1, 2] = 1.0
    course0, speed0 = legs[0]
    d_vx: ComplexArray
    d_vy: ComplexArray
    if speed0 > 0.0:
        d_vx = math.sin(course0) * d_speed[:, 0] + math.cos(course0) / speed0 * d_course[:, 0]
        d_vy = math.cos(course0) * d_speed[:, 0] - math.sin(course0) / speed0 * d_course[:, 0]
    else:  # a target at rest without turns: dp/dv = t I
        d_vx, d_vy = np.asarray(1j * t, np.complex128), t.astype(np.complex128)
    for column, value in ((1, d_vx), (3, d_vy)):
        out[:, 0, column], out[:, 1, column] = value.imag, value.real
    for j, turn in enumerate(path.turns):
        col = 4 + 3 * j
        before = _velocity(*legs[j])
        during = path.state(np.clip(t, turn.start_s, turn.end_s))
        d_start = np.where(t > turn.start_s, 1.0, 0.0) * (
            before - (during[:, 3] + 1j * during[:, 1])
        )
        for offset, value in enumerate((d_start, d_course[:, j + 1], d_speed[:, j + 1])):
            out[:, 0, col + offset], out[:, 1, col + offset] = value.imag, value.real
    return out


def _add_leg(
    j: int,
    seg: Segment,
    leg: tuple[float, float],
    t: FloatArray,
    d_course: ComplexArray,
    d_speed: ComplexArray,
) -> None:
    """Leg ``j``'s part: ``h_j = 1`` on it, course and speed constant."""
    start = 0.0 if math.isinf(seg.start_s) else seg.start_s
    tau = np.clip(t - start, 0.0, seg.end_s - start)
    course, speed = leg
    rot = np.exp(1j * course)
    d_speed[:, j] += rot * tau
    d_course[:, j] += 1j * speed * rot * tau


def _add_turn(
    j: int,
    seg: Segment,
    legs: tuple[tuple[float, float], ...],
    t: FloatArray,
    d_course: ComplexArray,
    d_speed: ComplexArray,
) -> None:
    """Turn ``j``'s part: ``h_j = lambda``, ``h_{j-1} = 1 - lambda`` with ``lambda = s / D``,
    speed ``u_{j-1} + (u_j - u_{j-1}) lambda``."""
    duration = seg.end_s - seg.start_s
    tau = np.clip(t - seg.start_s, 0.0, duration)
    m0, m1, m2 = exp_moments(seg.rate_rad_s, tau, 2)
    rot = np.exp(1j * seg.course_rad)
    u0 = legs[j - 1][1]
    du = legs[j][1] - u0
    rise = m1 / duration  # int lambda e
    rise2 = m2 / duration**2  # int lambda^2 e
    d_speed[:, j] += rot * rise
    d_speed[:, j - 1] += rot * (m0 - rise)
    d_course[:, j] += 1j * rot * (u0 * rise + du * rise2)
    d_course[:, j - 1] += 1j * rot * (u0 * (m0 - rise) + du * (rise - rise2))

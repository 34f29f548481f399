"""Towed line arrays: conical bearings, their two mirror bearings and their noise.

A line array measures the delay between its elements, i.e. the direction cosine
``u = cos(theta)`` of the cone angle ``theta`` between its forward axis and the contact.  In
the plane that is a *conical* bearing ``theta`` in ``[0, pi]`` (``ppf_tma_msgs/Bearing``
``CONICAL``): ``0`` ahead along the axis, ``pi`` astern, and the same for a contact to port
and its mirror to starboard.  With the axis's true heading ``psi`` (the ownship's heading, or
a sensor mount's axis: :meth:`ppf_tma.core.tracking.mounts.SensorMount.axis_heading`) the two
true bearings it allows are ``psi + s theta``, ``s = +1`` (starboard) or ``-1`` (port)
(:func:`true_bearing`), and a true bearing's cone angle is ``|wrap(beta - psi)|``
(:func:`cone_angle`).  Angles are nautical (clockwise from north) and go through the one
:func:`~ppf_tma.core.models.wrap_angle`.

**Noise and endfire.**  The array's error is in ``u``: ``u = cos(theta) - w`` with ``w`` the
bearing noise's draw (its sigma is the cone angle's at broadside, where
``|du/dtheta| = 1``), and ``theta = arccos(clip(u, -1, 1))`` (:func:`measure_cone_angles`).
To first order the cone angle's sigma is then ``sigma / sin(theta)``: it widens towards
endfire (a line array's beam width grows as ``1 / sin(theta)`` away from broadside: Burdic,
*Underwater Acoustic System Analysis*, 2nd ed., 1991), and at endfire the two sides merge.
The law diverges at ``theta = 0`` and ``pi``, where ``cos theta ~ 1 - theta^2 / 2`` makes an
error ``w`` move the cone angle by ``sqrt(2 |w|)``: :func:`endfire_sigma` is
``sigma / sin(theta)`` clamped to ``sqrt(2 sigma)`` (reached at
``sin(theta) = sqrt(sigma / 2)``, 5.4 deg for sigma = 1 deg, where the widened sigma is 10.7
deg).  The tracker gives its filters
that sigma with each conical bearing; the Fisher information of a bearing measured this way
is ``sin(theta)^2 / sigma^2`` (:func:`information_fraction` is the ``sin(theta)^2``), which
the bound of the towed study uses.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from ppf_tma.core.arrays import FloatArray
from ppf_tma.core.models import BearingNoise, bearing_of, wrap_angle

STARBOARD = 1
"""Side sign of a contact clockwise of the axis (``psi + theta``)."""
PORT = -1
"""Side sign of a contact anticlockwise of the axis (``psi - theta``)."""
MIRROR_SIDES = (STARBOARD, PORT)
"""The sides of :func:`mirror_bearings`' two bearings, in their order."""
CONE_TOLERANCE_RAD = 1e-9
"""A cone angle this far outside ``[0, pi]`` is taken as rounding (and clipped)."""


def cone_angle(bearing_rad: npt.ArrayLike, axis_rad: npt.ArrayLike) -> FloatArray:
    """The cone angle ``|wrap(beta - psi)|`` in ``[0, pi]`` of true bearings.

    :param bearing_rad: true bearings ``beta``, nautical.
    :param axis_rad: the array axis's true heading ``psi`` (broadcast).
    """
    return np.abs(wrap_angle(np.asarray(bearing_rad) - np.asarray(axis_rad)))


def side_of(bearing_rad: npt.ArrayLike, axis_rad: npt.ArrayLike) -> npt.NDArray[np.int64]:
    """The side ``+1`` (starboard, clockwise of the axis, endfire ahead included) or ``-1``
    (port) of true bearings.

    :param bearing_rad: true bearings, nautical.
    :param axis_rad: the array axis's true heading (broadcast).
    """
    offset = wrap_angle(np.asarray(bearing_rad) - np.asarray(axis_rad))
    return np.where(offset >= 0.0, STARBOARD, PORT).astype(np.int64)


def true_bearing(
    cone_rad: npt.ArrayLike, axis_rad: npt.ArrayLike, side: npt.ArrayLike
) -> FloatArray:
    """The true bearing ``wrap(psi + s theta)`` of a cone angle on side ``s``.

    :param cone_rad: cone angles ``theta`` in ``[0, pi]``.
    :param axis_rad: the array axis's true heading ``psi``.
    :param side: ``+1`` (starboard) or ``-1`` (port).
    """
    return wrap_angle(
        np.asarray(axis_rad) + np.asarray(side, dtype=np.float64) * np.asarray(cone_rad)
    )


def mirror_bearings(
    cone_rad: npt.ArrayLike, axis_rad: npt.ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """The two true bearings of a cone angle: ``(starboard, port)`` (:data:`MIRROR_SIDES`).

    :param cone_rad: cone angles in ``[0, pi]``.
    :param axis_rad: the array axis's true heading.
    """
    return true_bearing(cone_rad, axis_rad, STARBOARD), true_bearing(cone_rad, axis_rad, PORT)


def array_axes(ownship_states: npt.ArrayLike) -> FloatArray:
    """The axis heading of an array along the ownship's heading, which in the simulations is
    its course over ground: ``atan2(vx, vy)`` of its states (the sim's odometry heading).

    :param ownship_states: ownship states ``(..., 4)``.
    """
    s = np.asarray(ownship_states, dtype=np.float64)
    return np.asarray(np.arctan2(s[..., 1], s[..., 3]))


def endfire_sigma(cone_rad: npt.ArrayLike, sigma_rad: float | FloatArray) -> FloatArray:
    """The 1-sigma of a cone angle at ``theta``: ``sigma / sin(theta)``, clamped to
    ``sqrt(2 sigma)`` near endfire and never below ``sigma`` (module doc).

    :param cone_rad: cone angles in ``[0, pi]``.
    :param sigma_rad: the broadside sigma, radians (> 0).
    """
    sigma = np.asarray(sigma_rad, dtype=np.float64)
    sine = np.abs(np.sin(np.asarray(cone_rad, dtype=np.float64)))
    endfire = np.sqrt(2.0 * sigma)
    with np.errstate(divide="ignore"):
        widened = np.where(sine > 0.0, sigma / np.where(sine > 0.0, sine, 1.0), np.inf)
    return np.asarray(np.maximum(sigma, np.minimum(widened, endfire)))


def endfire_limit_rad(sigma_rad: float) -> float:
    """The cone angle below which (and above ``pi`` minus which) :func:`endfire_sigma` is
    clamped: ``asin(sqrt(sigma / 2))`` (``pi / 2`` when that exceeds one).

    :param sigma_rad: the broadside sigma, radians (> 0).
    """
    return math.asin(min(1.0, math.sqrt(sigma_rad / 2.0)))


def information_fraction(cone_rad: npt.ArrayLike) -> FloatArray:
    """``sin(theta)^2``: the Fisher information of a bearing measured as a direction cosine,
    relative to a bearing with the broadside sigma.

    :param cone_rad: true cone angles.
    """
    return np.asarray(np.sin(np.asarray(cone_rad, dtype=np.float64)) ** 2)


def measure_cone_angles(
    relative_state: npt.ArrayLike,
    axis_rad: npt.ArrayLike,
    noise: BearingNoise,
    rng: np.random.Generator,
) -> FloatArray:
    """Noisy cone angles ``arccos(clip(cos(theta) - w, -1, 1))`` of true relative states.

    ``w`` is drawn as :func:`~ppf_tma.core.models.measure_bearings` draws its noise (the same
    generator gives the same draws), so a run's conical bearings and its true bearings share
    their noise.  Spurious bearings and missed scans are applied afterwards, as for true
    bearings (:func:`ppf_tma.core.runs.simulate_contacts`).

    :param relative_state: true relative states ``(..., 4)``.
    :param axis_rad: the array axis's true heading at each state (broadcast).
    :param noise: the noise (its sigma is the broadside one).
    :param rng: generator for the noise.
    :returns: cone angles ``(...)`` in ``[0, pi]``.
    """
    theta = cone_angle(bearing_of(relative_state), axis_rad)
    w = noise.sample(rng, theta.shape)
    return np.asarray(np.arccos(np.clip(np.cos(theta) - w, -1.0, 1.0)))


def spurious_cone_angles(
    noise: BearingNoise, rng: np.random.Generator, cone_rad: npt.ArrayLike
) -> FloatArray:
    """Cone angles with spurious ones (:meth:`BearingNoise.outliers`: the cone angle of a
    bearing uniform on the circle, so uniform on ``[0, pi]``).

    :param noise: the noise (its ``outlier_fraction``).
    :param rng: the contamination's generator.
    :param cone_rad: cone angles in ``[0, pi]``.
    """
    return np.abs(noise.outliers(rng, cone_rad))


def cone_problem(cone_rad: float) -> str | None:
    """Why a conical bearing is unusable (outside ``[0, pi]``), or None.

    :param cone_rad: the received cone angle.
    """
    if not -CONE_TOLERANCE_RAD <= cone_rad <= math.pi + CONE_TOLERANCE_RAD:
        return f"a CONICAL bearing is a cone angle in [0, pi] rad, got {cone_rad!r}"
    return None

"""What goes into and comes out of the tracker: odometry, bearings, estimates, rejections.

The node and the bag tools convert messages into :class:`OdometrySample` and
:class:`BearingInput`; the tracker answers each bearing with a :class:`TrackOutput` or a
:class:`Rejection` whose reason names the field and the value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ppf_tma.core.arrays import FloatArray
from ppf_tma.core.conical import cone_problem
from ppf_tma.core.models import BEARING_REFERENCES, CONICAL, TRUE_NORTH

MAX_BEARING_ABS_RAD = 2.0 * math.pi
"""Bearings are accepted in ``[-2 pi, 2 pi]`` (either ``[0, 2 pi)`` or ``[-pi, pi)`` works)."""
MAX_SIGMA_RAD = math.pi
"""Largest accepted per-message sigma, radians."""
ID_PREVIEW_CHARS = 32
"""Characters of an over-long contact id quoted in its rejection (never the whole id)."""


@dataclass(frozen=True)
class OdometrySample:
    """The ownship's state at one stamp, in the world frame.

    :param time_s: stamp, s.
    :param ownship: ``[x, vx, y, vy]`` (ENU metres, m/s).
    :param heading_rad: heading, nautical (clockwise from true north), radians.
    """

    time_s: float
    ownship: tuple[float, float, float, float]
    heading_rad: float


@dataclass(frozen=True)
class BearingInput:
    """One bearing as received (not yet validated).

    :param time_s: stamp (time of the measurement), s.
    :param contact_id: the contact.
    :param bearing_rad: bearing, radians clockwise from north (or from the bow if RELATIVE; a
        towed array's cone angle in ``[0, pi]`` if CONICAL).
    :param sigma_rad: 1-sigma, radians (a cone angle's at broadside); 0 means the tracker's
        ``bearing_sigma_deg``.
    :param reference: :data:`TRUE_NORTH`, :data:`RELATIVE` or :data:`CONICAL`.
    :param sensor: the sensor that measured it (``header.frame_id``): rate limits count per
        contact and sensor.
    """

    time_s: float
    contact_id: str
    bearing_rad: float
    sigma_rad: float = 0.0
    reference: int = TRUE_NORTH
    sensor: str = ""


@dataclass(frozen=True)
class Rejection:
    """Why an input was dropped.

    :param kind: ``invalid``, ``no_odometry``, ``stale``, ``capacity``, ``filter`` or
        ``odometry`` (the drop counters' reason).
    :param reason: a readable sentence naming the field and the value.
    :param contact_id: the contact concerned, if any.
    :param code: which check failed, from a fixed set (e.g. ``bearing_finite``): with the kind,
        the key of throttled logging, which never depends on the message's text.
    """

    kind: str
    reason: str
    contact_id: str = ""
    code: str = ""

    @property
    def throttle_key(self) -> str:
        """``kind:code``: one throttle budget per kind of problem, whatever the values."""
        return f"{self.kind}:{self.code}"


@dataclass(frozen=True)
class TrackOutput:
    """The tracker's output for one contact after one bearing.

    :param time_s: the bearing's stamp.
    :param contact_id: the contact.
    :param filter: the name of the filter that made the estimate.
    :param state: absolute target state ``[x, vx, y, vy]`` (ENU metres, m/s), ``(4,)``.
    :param covariance: its covariance ``(4, 4)``.
    :param range_m: range from the ownship to the estimate, m.
    :param bearing_rad: bearing of the estimate from the ownship, nautical, in ``[0, 2 pi)``.
    :param course_rad: target course over ground, nautical, in ``[0, 2 pi)``.
    :param speed_mps: target speed over ground, m/s.
    :param particles: absolute particles ``(M, 4)`` for display, ``M <=`` the tracker's
        ``output_particles`` (none for a Kalman filter).
    :param particle_weights: their weights ``(M,)``: probabilities for the PF, possibilities
        (max 1) for the PPF.
    :param particle_count: particles in the filter ``N`` (0 for a Kalman filter).
    :param scans: bearings used by this contact's filter.
    :param valid: whether the estimate is finite.
    :param status: ``initialised`` (first bearing: the prior), ``tracking`` or the problem.
    :param ownship: the ownship state used, ``(4,)``.
    :param measured_bearing_rad: the bearing this estimate used, true (a ``RELATIVE`` one
        turned by the ownship heading), nautical, in ``[0, 2 pi)`` (NaN when unknown).
    :param leg: the contact's leg: 0 on its first, one more at each leg change its filter
        accepted.
    :param ambiguity_resolved: False while a towed array's left/right ambiguity is open (True
        for unambiguous bearings).
    :param mirror_state: the mirror side's absolute state ``(4,)`` (None: no mirror).
    :param mirror_covariance: its covariance ``(4, 4)`` (None: no mirror).
    :param quality: the solution's quality state (:mod:`ppf_tma.core.quality`:
        ``QUALITY_UNOBSERVABLE`` 0, ``QUALITY_CONVERGING`` 1, ``QUALITY_SOLID`` 2).
    :param range_sigma_m: 1-sigma of the range, m (delta method from the covariance).
    :param course_sigma_rad: 1-sigma of the course, rad (at most ``pi``).
    :param speed_sigma_mps: 1-sigma of the speed, m/s.
    :param bearing_rate_residual_rad_s: the recent bearings' rate minus the solution's,
        rad/s (NaN with fewer than two bearings in the window).
    """

    time_s: float
    contact_id: str
    filter: str
    state: FloatArray
    covariance: FloatArray
    range_m: float
    bearing_rad: float
    course_rad: float
    speed_mps: float
    particles: FloatArray
    particle_count: int
    scans: int
    valid: bool
    status: str
    ownship: FloatArray = field(default_factory=lambda: np.zeros(4))
    particle_weights: FloatArray = field(default_factory=lambda: np.zeros(0))
    measured_bearing_rad: float = math.nan
    leg: int = 0
    ambiguity_resolved: bool = True
    mirror_state: FloatArray | None = None
    mirror_covariance: FloatArray | None = None
    quality: int = 0
    range_sigma_m: float = math.nan
    course_sigma_rad: float = math.nan
    speed_sigma_mps: float = math.nan
    bearing_rate_residual_rad_s: float = math.nan


TrackResult = TrackOutput | Rejection
"""What the tracker returns for one bearing."""


def contact_id_problem(contact_id: object, max_bytes: int) -> str | None:
    """Why a contact id is unusable (not a non-empty string, or longer than *max_bytes* in
    UTF-8), or None.  The reason quotes at most :data:`ID_PREVIEW_CHARS` characters of it.

    :param contact_id: the received id.
    :param max_bytes: the longest id accepted, bytes.
    """
    if not isinstance(contact_id, str) or not contact_id.strip():
        return f"contact_id must be a non-empty string, got {contact_id!r}"
    return _length_problem("contact_id", contact_id, max_bytes)


def _length_problem(field_name: str, text: str, max_bytes: int) -> str | None:
    size = len(text) if len(text) > max_bytes else len(text.encode())
    if size > max_bytes:
        preview = text[:ID_PREVIEW_CHARS]
        return (
            f"{field_name} must be at most max_contact_id_bytes = {max_bytes} bytes, got "
            f"{size} or more bytes starting {preview!r}"
        )
    return None


def sensor_problem(sensor: object, max_bytes: int) -> str | None:
    """Why a bearing's sensor frame (``header.frame_id``) is unusable (not a string, or
    longer than *max_bytes* in UTF-8), or None.

    :param sensor: the received frame id.
    :param max_bytes: the longest accepted, bytes (``max_contact_id_bytes``).
    """
    if not isinstance(sensor, str):
        return f"header.frame_id must be a string, got {sensor!r}"
    return _length_problem("header.frame_id", sensor, max_bytes)


def bearing_problem(bearing: BearingInput, max_id_bytes: int = 256) -> tuple[str, str] | None:
    """Check the fields of a bearing; return ``(code, reason)`` of the first problem, or None.

    :param bearing: the received bearing.
    :param max_id_bytes: the longest contact id accepted, bytes.
    """
    t = bearing.time_s
    if not isinstance(t, int | float) or not math.isfinite(t) or t <= 0.0:
        return "stamp", f"header.stamp must be a time > 0 (a zero stamp is unset), got {t!r} s"
    id_reason = contact_id_problem(bearing.contact_id, max_id_bytes)
    if id_reason is not None:
        return "contact_id", id_reason
    sensor_reason = sensor_problem(bearing.sensor, max_id_bytes)
    if sensor_reason is not None:
        return "frame_id", sensor_reason
    z = bearing.bearing_rad
    if not isinstance(z, int | float) or not math.isfinite(z):
        return "bearing_finite", f"bearing must be finite, got {z!r}"
    if abs(z) > MAX_BEARING_ABS_RAD:
        return "bearing_range", f"bearing must be in [-2 pi, 2 pi] rad, got {z!r}"
    s = bearing.sigma_rad
    if not isinstance(s, int | float) or not math.isfinite(s):
        return "sigma_finite", f"sigma must be finite, got {s!r}"
    if s < 0.0:
        return "sigma_negative", (
            f"sigma must be >= 0 (0 = the tracker's bearing_sigma_deg), got {s!r}"
        )
    if s > MAX_SIGMA_RAD:
        return "sigma_range", f"sigma must be <= pi rad, got {s!r}"
    if bearing.reference not in BEARING_REFERENCES:
        return "reference", (
            "reference must be TRUE_NORTH (0), RELATIVE (1) or CONICAL (2), got unknown "
            f"{bearing.reference!r}"
        )
    if bearing.reference == CONICAL:
        reason = cone_problem(z)
        if reason is not None:
            return "cone_range", f"bearing: {reason}"
    return None


def validate_bearing(bearing: BearingInput, max_id_bytes: int = 256) -> str | None:
    """Check the fields of a bearing; return the reason it is invalid, or None.

    :param bearing: the received bearing.
    :param max_id_bytes: the longest contact id accepted, bytes.
    """
    problem = bearing_problem(bearing, max_id_bytes)
    return None if problem is None else problem[1]


def odometry_problem(
    sample: OdometrySample, max_position_m: float = math.inf, max_speed_mps: float = math.inf
) -> tuple[str, str] | None:
    """Check an odometry sample; return ``(code, reason)`` of the first problem, or None.

    :param sample: the received odometry.
    :param max_position_m: largest accepted ``|position.x|`` and ``|position.y|``, m.
    :param max_speed_mps: largest accepted speed over ground, m/s.
    """
    t = sample.time_s
    if not isinstance(t, int | float) or not math.isfinite(t) or t <= 0.0:
        return "stamp", f"odometry header.stamp must be a time > 0, got {t!r} s"
    names = ("position.x", "velocity.x", "position.y", "velocity.y")
    for name, value in zip(names, sample.ownship, strict=True):
        if not math.isfinite(value):
            return "finite", f"odometry {name} must be finite, got {value!r}"
    if not math.isfinite(sample.heading_rad):
        return "finite", f"odometry heading must be finite, got {sample.heading_rad!r}"
    x, vx, y, vy = sample.ownship
    for name, value in (("position.x", x), ("position.y", y)):
        if abs(value) > max_position_m:
            return "position", (
                f"odometry {name} must be within +-max_odom_position_m = {max_position_m:g} m, "
                f"got {value!r}"
            )
    speed = math.hypot(vx, vy)
    if speed > max_speed_mps:
        return "speed", (
            f"odometry speed must be <= max_odom_speed_mps = {max_speed_mps:g} m/s, got {speed!r}"
        )
    return None


def validate_odometry(
    sample: OdometrySample, max_position_m: float = math.inf, max_speed_mps: float = math.inf
) -> str | None:
    """Check an odometry sample; return the reason it is invalid, or None.

    :param sample: the received odometry.
    :param max_position_m: largest accepted ``|position.x|`` and ``|position.y|``, m.
    :param max_speed_mps: largest accepted speed over ground, m/s.
    """
    problem = odometry_problem(sample, max_position_m, max_speed_mps)
    return None if problem is None else problem[1]

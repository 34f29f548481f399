"""Messages -> core types, and the one crossing between ROS frames and nautical angles.

ROS frames are ENU (REP 103): x east, y north, yaw counter-clockwise from east.  The core's
angles are nautical: clockwise from true north, ``atan2(east, north)``.  Only this module
converts between them: ``heading_nautical = wrap(pi/2 - yaw_enu)`` and back
(:mod:`ppf_tma.interface.messages` calls these functions for every angle it writes).

Nothing here imports rclpy or a message module.  The readers are duck-typed on the standard
field layout (``msg.header.stamp.sec``, ``msg.pose.pose.position`` ...), so they read rclpy
messages and rosbags-deserialised messages alike.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from ppf_tma.core.arrays import FloatArray
from ppf_tma.core.models import wrap_angle
from ppf_tma.core.tracking import BearingInput, OdometrySample
from ppf_tma.core.tracking.mounts import SensorMount

Fields = dict[str, Any]
Vector = Sequence[float] | FloatArray

NS_PER_S = 1_000_000_000
FRAME_PREVIEW_CHARS = 64
"""Characters of a wrong frame id quoted in a warning (never a whole hostile string)."""


# -- angles and quaternions ------------------------------------------------------------------


def heading_from_yaw(yaw_enu_rad: float) -> float:
    """Nautical heading (clockwise from north) of an ENU yaw (counter-clockwise from east).

    :param yaw_enu_rad: yaw, radians.
    :returns: heading in ``[-pi, pi)``.
    """
    return float(wrap_angle(math.pi / 2.0 - yaw_enu_rad))


def yaw_from_heading(heading_rad: float) -> float:
    """ENU yaw of a nautical heading (the inverse of :func:`heading_from_yaw`).

    :param heading_rad: heading, radians clockwise from north.
    :returns: yaw in ``[-pi, pi)``.
    """
    return float(wrap_angle(math.pi / 2.0 - heading_rad))


def quaternion_from_yaw(yaw_rad: float) -> Fields:
    """Quaternion fields ``{x, y, z, w}`` of a rotation by *yaw_rad* about z.

    :param yaw_rad: yaw, radians (ENU).
    """
    half = 0.5 * yaw_rad
    return {"x": 0.0, "y": 0.0, "z": math.sin(half), "w": math.cos(half)}


def _quaternion(q: Any, where: str) -> tuple[float, float, float, float]:
    """``(w, x, y, z)`` of a quaternion message, normalised; ValueError if unusable."""
    w, x, y, z = (float(q.w), float(q.x), float(q.y), float(q.z))
    norm = math.sqrt(w * w + x * x + y * y + z * z)
    if not math.isfinite(norm) or norm < 1e-9:
        raise ValueError(f"{where} must be a finite non-zero quaternion, got {(x, y, z, w)!r}")
    return w / norm, x / norm, y / norm, z / norm


def yaw_from_quaternion(q: Any) -> float:
    """ENU yaw (rotation about z, counter-clockwise from east) of a quaternion message.

    :param q: an object with ``x, y, z, w``.
    :raises ValueError: for a zero or non-finite quaternion.
    """
    w, x, y, z = _quaternion(q, "orientation")
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def rotate_by_quaternion(q: Any, vector: Vector) -> FloatArray:
    """Rotate a 3-vector from the child frame to the parent frame by quaternion *q*.

    :param q: an object with ``x, y, z, w`` (normalised here).
    :param vector: ``(vx, vy, vz)`` in the child frame.
    :returns: the vector in the parent frame.
    """
    w, x, y, z = _quaternion(q, "orientation")
    rot = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )
    return np.asarray(rot @ np.asarray(vector, dtype=np.float64), dtype=np.float64)


def course_over_ground(east_mps: float, north_mps: float) -> float:
    """Nautical course (clockwise from north, ``atan2(east, north)``) of an ENU velocity.

    :param east_mps: east component, m/s.
    :param north_mps: north component, m/s.
    :returns: the course in ``[-pi, pi)``.
    """
    return float(wrap_angle(math.atan2(east_mps, north_mps)))


def enu_directions_from_bearings(bearing_rad: npt.ArrayLike) -> FloatArray:
    """ENU unit vectors ``(..., 2)`` (east, north) of nautical bearings (clockwise from north):
    ``(sin b, cos b)``.

    :param bearing_rad: bearings, radians.
    """
    b = np.asarray(bearing_rad, dtype=np.float64)
    return np.stack((np.sin(b), np.cos(b)), axis=-1)


def yaws_from_velocities(vx: npt.ArrayLike, vy: npt.ArrayLike) -> FloatArray:
    """ENU yaws of the directions of world velocities (east *vx*, north *vy*).

    :param vx: east components.
    :param vy: north components.
    """
    return np.asarray(np.arctan2(vy, vx), dtype=np.float64)


# -- sensor mounts (REP 103 body frame -> the core's nautical mount) -------------------------

MOUNT_FORM = "FRAME:X:Y:YAW_DEG"
"""The form of a ``sensor_mounts`` entry."""


def sensor_mount(text: str) -> tuple[str, SensorMount]:
    """The sensor frame and mount of a ``sensor_mounts`` entry ``FRAME:X:Y:YAW_DEG``.

    X, Y and YAW_DEG are the sensor frame's pose in the ownship's body frame (odometry's
    ``child_frame_id``) as REP 103 and a static tf give it: metres forward (x) and to port
    (y), yaw degrees counter-clockwise from the bow; the core's mount is forward, starboard
    (``-y``) and its axis clockwise (``-yaw``).  The frame is everything before the last three
    colons.

    :param text: the entry.
    :raises ValueError: naming the entry, the field and the value.
    """
    parts = str(text).rsplit(":", 3)
    if len(parts) != 4 or not parts[0].strip():
        raise ValueError(
            f"sensor_mounts entry {text!r} is not {MOUNT_FORM} (x forward and y to port of "
            "the ownship's reference point, m; yaw counter-clockwise from the bow, degrees)"
        )
    frame = parts[0].strip()
    values = []
    for name, field in zip(("X", "Y", "YAW_DEG"), parts[1:], strict=True):
        try:
            value = float(field)
        except ValueError:
            value = math.nan
        if not math.isfinite(value):
            raise ValueError(
                f"sensor_mounts entry {text!r}: {name} must be a finite number, got {field!r}"
            )
        values.append(value)
    x, y, yaw_deg = values
    if abs(yaw_deg) > 360.0:
        raise ValueError(f"sensor_mounts entry {text!r}: YAW_DEG must be in [-360, 360]")
    try:
        mount = SensorMount(x, 0.0 - y, float(wrap_angle(-math.radians(yaw_deg))))
    except ValueError as exc:
        raise ValueError(f"sensor_mounts entry {text!r}: {exc}") from None
    return frame, mount


def sensor_mounts(entries: Sequence[str]) -> dict[str, SensorMount]:
    """The mounts of ``sensor_mounts`` by sensor frame (blank entries are skipped).

    :param entries: ``FRAME:X:Y:YAW_DEG`` strings.
    :raises ValueError: for a malformed entry or a frame given twice.
    """
    mounts: dict[str, SensorMount] = {}
    for entry in entries:
        if not str(entry).strip():
            continue
        frame, mount = sensor_mount(entry)
        if frame in mounts:
            raise ValueError(f"sensor_mounts: frame {frame!r} is given twice")
        mounts[frame] = mount
    return mounts


# -- time ------------------------------------------------------------------------------------


def stamp_to_seconds(stamp: Any) -> float:
    """Seconds of a ``builtin_interfaces/Time`` (``sec``, ``nanosec``).

    :param stamp: the stamp.
    """
    return float(stamp.sec) + float(stamp.nanosec) * 1e-9


def stamp_fields(time_s: float) -> Fields:
    """``builtin_interfaces/Time`` fields of a time in seconds (rounded to the nanosecond).

    :param time_s: time, s (>= 0).
    :raises ValueError: for a negative or non-finite time.
    """
    if not math.isfinite(time_s) or time_s < 0.0:
        raise ValueError(f"stamp time must be finite and >= 0, got {time_s!r}")
    ns = round(time_s * NS_PER_S)
    sec, nanosec = divmod(ns, NS_PER_S)
    return {"sec": int(sec), "nanosec": int(nanosec)}


def header_fields(time_s: float, frame_id: str) -> Fields:
    """``std_msgs/Header`` fields.

    :param time_s: stamp, s.
    :param frame_id: the frame.
    """
    return {"stamp": stamp_fields(time_s), "frame_id": frame_id}


def clock_fields(time_s: float) -> Fields:
    """``rosgraph_msgs/Clock`` fields.

    :param time_s: the clock time, s.
    """
    return {"clock": stamp_fields(time_s)}


# -- readers (rclpy or rosbags messages) -----------------------------------------------------


def odometry_sample(msg: Any) -> OdometrySample:
    """The ownship sample of a ``nav_msgs/Odometry`` (twist rotated into the world frame).

    :param msg: the odometry message (pose in ``header.frame_id``, twist in
        ``child_frame_id``, REP 105).
    :raises ValueError: for an unusable orientation.
    """
    pose = msg.pose.pose
    linear = msg.twist.twist.linear
    world_velocity = rotate_by_quaternion(
        pose.orientation, (float(linear.x), float(linear.y), float(linear.z))
    )
    return OdometrySample(
        time_s=stamp_to_seconds(msg.header.stamp),
        ownship=(
            float(pose.position.x),
            float(world_velocity[0]),
            float(pose.position.y),
            float(world_velocity[1]),
        ),
        heading_rad=heading_from_yaw(yaw_from_quaternion(pose.orientation)),
    )


def frame_problem(frame_id: str, world_frame: str, adopted: bool = False) -> str | None:
    """Why odometry in *frame_id* is not in the tracker's world frame, or None.

    The tracker has no tf2: the odometry's pose must already be in ``world_frame`` (REP 105:
    ``header.frame_id`` is the frame of the pose, e.g. ``map`` or ``odom``).  The reason quotes
    at most :data:`FRAME_PREVIEW_CHARS` characters of a wrong frame id.

    :param frame_id: the odometry's ``header.frame_id``.
    :param world_frame: the frame it must have.
    :param adopted: *world_frame* was taken from the first odometry (``world_frame`` empty).
    """
    if frame_id == world_frame:
        return None
    shown = repr(frame_id[:FRAME_PREVIEW_CHARS]) + (
        "..." if len(frame_id) > FRAME_PREVIEW_CHARS else ""
    )
    whose = "frame (from the first odometry)" if adopted else "world_frame"
    return (
        f"odometry header.frame_id is {shown}, not the tracker's {whose} "
        f"{world_frame!r} (set world_frame to it, or accept_any_odom_frame to use it as is)"
    )


def odometry_frame_problem(msg: Any, world_frame: str | None) -> str | None:
    """Why an odometry message is not in the tracker's world frame, or None
    (:func:`frame_problem`).

    :param msg: a ``nav_msgs/Odometry``.
    :param world_frame: the frame it must have (None: any frame is accepted).
    """
    if world_frame is None:
        return None
    return frame_problem(str(msg.header.frame_id), world_frame)


NAVSAT_NO_FIX = -1
"""``sensor_msgs/NavSatStatus.STATUS_NO_FIX``."""


@dataclass(frozen=True)
class GeoFix:
    """A ``sensor_msgs/NavSatFix`` as read (not yet checked).

    :param time_s: its stamp, s.
    :param latitude_deg: degrees north.
    :param longitude_deg: degrees east.
    :param altitude_m: metres above the WGS84 ellipsoid (NaN: none).
    :param status: ``status.status`` (-1: no fix).
    """

    time_s: float
    latitude_deg: float
    longitude_deg: float
    altitude_m: float
    status: int


def geo_fix(msg: Any) -> GeoFix:
    """The fields of a ``sensor_msgs/NavSatFix`` the tracker uses.

    :param msg: the message.
    """
    return GeoFix(
        time_s=stamp_to_seconds(msg.header.stamp),
        latitude_deg=float(msg.latitude),
        longitude_deg=float(msg.longitude),
        altitude_m=float(msg.altitude),
        status=int(msg.status.status),
    )


def geo_fix_problem(fix: GeoFix) -> tuple[str, str] | None:
    """``(code, reason)`` of what makes a fix unusable, or None.

    :param fix: the fix as read.
    """
    if not math.isfinite(fix.time_s) or fix.time_s <= 0.0:
        return "stamp", f"fix header.stamp must be a time > 0, got {fix.time_s!r} s"
    if fix.status <= NAVSAT_NO_FIX:
        return "no_fix", f"fix status.status is {fix.status} (STATUS_NO_FIX): no position"
    for name, value, bound in (
        ("latitude", fix.latitude_deg, 90.0),
        ("longitude", fix.longitude_deg, 180.0),
    ):
        if not math.isfinite(value) or abs(value) > bound:
            return "position", f"fix {name} must be finite and within +-{bound:g}, got {value!r}"
    return None


def bearing_input(msg: Any) -> BearingInput:
    """The core bearing of a ``ppf_tma_msgs/Bearing`` (validated later by the tracker).

    :param msg: the bearing message.
    """
    return BearingInput(
        time_s=stamp_to_seconds(msg.header.stamp),
        contact_id=str(msg.contact_id),
        bearing_rad=float(msg.bearing),
        sigma_rad=float(msg.sigma),
        reference=int(msg.reference),
        sensor=str(msg.header.frame_id),
    )


def track_estimate_values(msg: Any) -> Fields:
    """The fields of a ``ppf_tma_msgs/TrackEstimate`` as plain Python values (for probes).

    :param msg: the estimate message.
    """
    return {
        "time_s": stamp_to_seconds(msg.header.stamp),
        "frame_id": str(msg.header.frame_id),
        "contact_id": str(msg.contact_id),
        "filter": str(msg.filter),
        "state": [float(v) for v in msg.state],
        "covariance": [float(v) for v in msg.covariance],
        "range": float(msg.range),
        "bearing": float(msg.bearing),
        "course": float(msg.course),
        "speed": float(msg.speed),
        "particles": int(msg.particles),
        "scans": int(msg.scans),
        "valid": bool(msg.valid),
        "status": str(msg.status),
        "leg": int(msg.leg),
        "latitude": float(msg.latitude),
        "longitude": float(msg.longitude),
        "quality": int(msg.quality),
        "range_sigma": float(msg.range_sigma),
        "course_sigma": float(msg.course_sigma),
        "speed_sigma": float(msg.speed_sigma),
        "bearing_rate_residual": float(msg.bearing_rate_residual),
        "ambiguity_resolved": bool(msg.ambiguity_resolved),
        "mirror_state": [float(v) for v in msg.mirror_state],
        "mirror_covariance": [float(v) for v in msg.mirror_covariance],
    }

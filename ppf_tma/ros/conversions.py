"""Messages <-> core types, and the one crossing between ROS frames and nautical angles.

ROS frames are ENU (REP 103): x east, y north, yaw counter-clockwise from east.  The core's
angles are nautical: clockwise from true north, ``atan2(east, north)``.  Only this module
converts between them: ``heading_nautical = wrap(pi/2 - yaw_enu)`` and back.

Nothing here imports rclpy or a message module.  The readers are duck-typed on the standard
field layout (``msg.header.stamp.sec``, ``msg.pose.pose.position`` ...), so they read rclpy
messages and rosbags-deserialised messages alike.  The writers return plain nested dicts
of field values; :func:`ppf_tma.ros.msgfill.fill` turns one into an rclpy message and the
bag tools build rosbags messages from the same dicts.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from ppf_tma.core.models import wrap_angle
from ppf_tma.core.simulation import BearingEvent, OdometryEvent, TruthEvent
from ppf_tma.core.tracking import BearingInput, OdometrySample, TrackOutput

FloatArray = npt.NDArray[np.float64]
Fields = dict[str, Any]
Vector = Sequence[float] | FloatArray

NS_PER_S = 1_000_000_000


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
    }


# -- writers (plain dicts) -------------------------------------------------------------------


def _pose_fields(x: float, y: float, yaw_rad: float) -> Fields:
    return {
        "position": {"x": float(x), "y": float(y), "z": 0.0},
        "orientation": quaternion_from_yaw(yaw_rad),
    }


def _body_velocity(vx: float, vy: float, yaw_rad: float) -> tuple[float, float]:
    """World ENU velocity expressed in a child frame rotated by *yaw_rad* about z."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return c * vx + s * vy, -s * vx + c * vy


def odometry_fields(
    time_s: float,
    world_frame: str,
    child_frame: str,
    state: Vector,
    heading_rad: float,
    pose_covariance: Sequence[float] | None = None,
    twist_covariance: Sequence[float] | None = None,
) -> Fields:
    """``nav_msgs/Odometry`` fields of a state ``[x, vx, y, vy]`` with a nautical heading.

    The twist is in the child frame (REP 105): the world velocity rotated by ``-yaw``.

    :param time_s: stamp, s.
    :param world_frame: ``header.frame_id`` (ENU).
    :param child_frame: ``child_frame_id``.
    :param state: ``[x, vx, y, vy]`` in the world frame.
    :param heading_rad: heading, nautical.
    :param pose_covariance: 36 values (row-major 6x6), default zeros.
    :param twist_covariance: 36 values, default zeros.
    """
    x, vx, y, vy = (float(v) for v in state)
    yaw = yaw_from_heading(heading_rad)
    bx, by = _body_velocity(vx, vy, yaw)
    return {
        "header": header_fields(time_s, world_frame),
        "child_frame_id": child_frame,
        "pose": {
            "pose": _pose_fields(x, y, yaw),
            "covariance": [float(v) for v in (pose_covariance or [0.0] * 36)],
        },
        "twist": {
            "twist": {
                "linear": {"x": bx, "y": by, "z": 0.0},
                "angular": {"x": 0.0, "y": 0.0, "z": 0.0},
            },
            "covariance": [float(v) for v in (twist_covariance or [0.0] * 36)],
        },
    }


def sim_odometry_fields(event: OdometryEvent, world_frame: str, child_frame: str) -> Fields:
    """``nav_msgs/Odometry`` fields of a simulated ownship sample.

    :param event: the simulator's odometry event.
    :param world_frame: world frame.
    :param child_frame: the ownship's frame.
    """
    return odometry_fields(
        event.time_s, world_frame, child_frame, event.ownship, event.heading_rad
    )


def truth_fields(event: TruthEvent, world_frame: str) -> Fields:
    """``nav_msgs/Odometry`` fields of a contact's true state (child frame = contact id).

    :param event: the simulator's truth event.
    :param world_frame: world frame.
    """
    vx, vy = event.state[1], event.state[3]
    return odometry_fields(
        event.time_s, world_frame, event.contact_id, event.state, math.atan2(vx, vy)
    )


def bearing_fields(event: BearingEvent, frame_id: str) -> Fields:
    """``ppf_tma_msgs/Bearing`` fields of a simulated bearing.

    :param event: the simulator's bearing event.
    :param frame_id: ``header.frame_id`` (the sensor's or ownship's frame).
    """
    return {
        "header": header_fields(event.time_s, frame_id),
        "contact_id": event.contact_id,
        "bearing": float(event.bearing_rad),
        "sigma": float(event.sigma_rad),
        "reference": int(event.reference),
    }


ODOMETRY_TYPE = "nav_msgs/msg/Odometry"
BEARING_TYPE = "ppf_tma_msgs/msg/Bearing"
CLOCK_TYPE = "rosgraph_msgs/msg/Clock"
SIM_ODOM_TOPIC = "ownship/odom"
SIM_BEARING_TOPIC = "bearing"
SIM_TRUTH_TOPIC = "target/truth"
CLOCK_TOPIC = "/clock"
SIM_TOPIC_TYPES = {
    SIM_ODOM_TOPIC: ODOMETRY_TYPE,
    SIM_BEARING_TOPIC: BEARING_TYPE,
    SIM_TRUTH_TOPIC: ODOMETRY_TYPE,
}
"""The ``sim`` node's topics (relative names) and their types, ``/clock`` aside."""


def sim_publications(
    event: OdometryEvent | BearingEvent | TruthEvent,
    world_frame: str,
    ownship_frame: str,
    clock: bool,
) -> list[tuple[str, str, Fields]]:
    """What the ``sim`` node publishes for one event: ``(topic, type, fields)`` in order.

    Odometry (then ``/clock`` at the same time when *clock*), truth, or a bearing.  The node
    and ``bag record-sim`` both publish exactly this.

    :param event: an event of :func:`ppf_tma.core.simulation.sim_events`.
    :param world_frame: world frame.
    :param ownship_frame: the ownship's frame (odometry child frame, bearing frame).
    :param clock: include ``/clock`` with each odometry sample.
    """
    if isinstance(event, OdometryEvent):
        out = [
            (SIM_ODOM_TOPIC, ODOMETRY_TYPE, sim_odometry_fields(event, world_frame, ownship_frame))
        ]
        if clock:
            out.append((CLOCK_TOPIC, CLOCK_TYPE, clock_fields(event.time_s)))
        return out
    if isinstance(event, TruthEvent):
        return [(SIM_TRUTH_TOPIC, ODOMETRY_TYPE, truth_fields(event, world_frame))]
    return [(SIM_BEARING_TOPIC, BEARING_TYPE, bearing_fields(event, ownship_frame))]


def _flat(matrix: FloatArray) -> list[float]:
    return [float(v) for v in np.asarray(matrix, dtype=np.float64).reshape(-1)]


def track_estimate_fields(output: TrackOutput, world_frame: str) -> Fields:
    """``ppf_tma_msgs/TrackEstimate`` fields of a tracker output.

    :param output: the tracker's output.
    :param world_frame: ``header.frame_id``.
    """
    return {
        "header": header_fields(output.time_s, world_frame),
        "contact_id": output.contact_id,
        "filter": output.filter,
        "state": _flat(output.state),
        "covariance": _flat(output.covariance),
        "range": float(output.range_m),
        "bearing": float(output.bearing_rad),
        "course": float(output.course_rad),
        "speed": float(output.speed_mps),
        "particles": int(output.particle_count),
        "scans": int(output.scans),
        "valid": bool(output.valid),
        "status": output.status,
    }


def _odometry_covariances(output: TrackOutput, yaw: float) -> tuple[list[float], list[float]]:
    """6x6 pose and twist covariances (row-major) of a 4x4 ``[x, vx, y, vy]`` covariance.

    Pose: x, y from the position block.  Twist: the velocity block rotated into the
    target's frame (x along its course).  Unknown components get zero.
    """
    cov = np.asarray(output.covariance, dtype=np.float64)
    pose = np.zeros((6, 6))
    pose[np.ix_([0, 1], [0, 1])] = cov[np.ix_([0, 2], [0, 2])]
    c, s = math.cos(yaw), math.sin(yaw)
    rot = np.array([[c, s], [-s, c]])
    twist = np.zeros((6, 6))
    twist[np.ix_([0, 1], [0, 1])] = rot @ cov[np.ix_([1, 3], [1, 3])] @ rot.T
    return _flat(pose), _flat(twist)


def track_odometry_fields(output: TrackOutput, world_frame: str) -> Fields:
    """``nav_msgs/Odometry`` fields of a tracker output (for RViz and Foxglove).

    Orientation = the estimated course; child frame = the contact id.

    :param output: the tracker's output.
    :param world_frame: world frame.
    """
    yaw = yaw_from_heading(output.course_rad)
    pose_cov, twist_cov = _odometry_covariances(output, yaw)
    return odometry_fields(
        output.time_s,
        world_frame,
        output.contact_id,
        output.state,
        output.course_rad,
        pose_covariance=pose_cov,
        twist_covariance=twist_cov,
    )


def particles_fields(output: TrackOutput, world_frame: str) -> Fields:
    """``geometry_msgs/PoseArray`` fields of the output's particles (orientation = course).

    :param output: the tracker's output.
    :param world_frame: world frame.
    """
    p = np.asarray(output.particles, dtype=np.float64)
    yaws = np.arctan2(p[:, 3], p[:, 1]) if p.size else np.zeros(0)
    return {
        "header": header_fields(output.time_s, world_frame),
        "poses": [
            _pose_fields(row[0], row[2], float(yaw)) for row, yaw in zip(p, yaws, strict=True)
        ],
    }

"""Core types -> message fields: the plain nested dicts that become ROS messages.

The writers return plain nested dicts of field values; :func:`ppf_tma.ros.msgfill.fill` turns
one into an rclpy message and the bag tools build rosbags messages from the same dicts, so a
node and a bag hold the same messages.  Every ENU/nautical angle crossing goes through
:mod:`ppf_tma.interface.conversions`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ppf_tma.core.arrays import FloatArray
from ppf_tma.core.simulation import BearingEvent, OdometryEvent, TruthEvent
from ppf_tma.core.tracking import TrackOutput
from ppf_tma.interface import topics
from ppf_tma.interface.conversions import (
    Fields,
    Vector,
    clock_fields,
    header_fields,
    quaternion_from_yaw,
    yaw_from_heading,
    yaws_from_velocities,
)
from ppf_tma.interface.geodesy import LocalFrame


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
    pose_covariance: Sequence[float] | FloatArray | None = None,
    twist_covariance: Sequence[float] | FloatArray | None = None,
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
            "covariance": _covariance36(pose_covariance),
        },
        "twist": {
            "twist": {
                "linear": {"x": bx, "y": by, "z": 0.0},
                "angular": {"x": 0.0, "y": 0.0, "z": 0.0},
            },
            "covariance": _covariance36(twist_covariance),
        },
    }


def _covariance36(values: Sequence[float] | FloatArray | None) -> list[float]:
    """36 floats (row-major 6x6): zeros when None."""
    if values is None:
        return [0.0] * 36
    return _flat(np.asarray(values, dtype=np.float64).reshape(36))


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


def sim_publications(
    event: OdometryEvent | BearingEvent | TruthEvent,
    world_frame: str,
    ownship_frame: str,
    clock: bool,
    *,
    fixes: LocalFrame | None = None,
    odometry: bool = True,
) -> list[tuple[str, str, Fields]]:
    """What the ``sim`` node publishes for one event: ``(topic, type, fields)`` in order.

    Odometry (and/or a fix, then ``/clock`` at the same time when *clock*), truth, or a
    bearing.  The node and ``bag record-sim`` both publish exactly this.

    :param event: an event of :func:`ppf_tma.core.simulation.sim_events`.
    :param world_frame: world frame.
    :param ownship_frame: the ownship's frame (odometry child frame, bearing frame).
    :param clock: include ``/clock`` with each odometry sample.
    :param fixes: the world frame at the sim's datum: publish ``ownship/fix`` with each
        odometry sample (None: no fixes).
    :param odometry: publish ``ownship/odom``.
    """
    if isinstance(event, OdometryEvent):
        out = []
        if odometry:
            fields = sim_odometry_fields(event, world_frame, ownship_frame)
            out.append((topics.OWNSHIP_ODOM_TOPIC, topics.ODOMETRY_TYPE, fields))
        if fixes is not None:
            fix = ownship_fix_fields(event, fixes, ownship_frame)
            out.append((topics.OWNSHIP_FIX_TOPIC, topics.NAVSAT_FIX_TYPE, fix))
        if clock:
            out.append((topics.CLOCK_TOPIC, topics.CLOCK_TYPE, clock_fields(event.time_s)))
        return out
    if isinstance(event, TruthEvent):
        return [(topics.TRUTH_TOPIC, topics.ODOMETRY_TYPE, truth_fields(event, world_frame))]
    return [(topics.BEARING_TOPIC, topics.BEARING_TYPE, bearing_fields(event, ownship_frame))]


def _flat(matrix: FloatArray) -> list[float]:
    """*matrix* flattened row-major, as plain floats."""
    values: list[float] = np.asarray(matrix, dtype=np.float64).reshape(-1).tolist()
    return values


def track_estimate_fields(
    output: TrackOutput, world_frame: str, geo: LocalFrame | None = None
) -> Fields:
    """``ppf_tma_msgs/TrackEstimate`` fields of a tracker output.

    :param output: the tracker's output.
    :param world_frame: ``header.frame_id``.
    :param geo: the local ENU frame at the datum: the latitude and longitude of the estimated
        position (None: NaN, no datum).
    """
    latitude, longitude = _geodetic(output, geo)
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
        "leg": int(output.leg),
        "latitude": latitude,
        "longitude": longitude,
        "quality": int(output.quality),
        "range_sigma": float(output.range_sigma_m),
        "course_sigma": float(output.course_sigma_rad),
        "speed_sigma": float(output.speed_sigma_mps),
        "bearing_rate_residual": float(output.bearing_rate_residual_rad_s),
        "ambiguity_resolved": bool(output.ambiguity_resolved),
        "mirror_state": _flat_or_nan(output.mirror_state, 4),
        "mirror_covariance": _flat_or_nan(output.mirror_covariance, 16),
    }


def _geodetic(output: TrackOutput, geo: LocalFrame | None) -> tuple[float, float]:
    """Latitude and longitude of the output's position, degrees (NaN without a datum or a
    finite estimate)."""
    if geo is None or not output.valid:
        return math.nan, math.nan
    latitude, longitude, _ = geo.geodetic(float(output.state[0]), float(output.state[2]))
    return latitude, longitude


NAVSAT_STATUS_FIX = 0
"""``sensor_msgs/NavSatStatus.STATUS_FIX``."""
NAVSAT_SERVICE_GPS = 1
"""``sensor_msgs/NavSatStatus.SERVICE_GPS``."""
COVARIANCE_TYPE_UNKNOWN = 0
COVARIANCE_TYPE_KNOWN = 3
"""``sensor_msgs/NavSatFix.COVARIANCE_TYPE_*``."""


def track_fix_fields(output: TrackOutput, geo: LocalFrame) -> Fields:
    """``sensor_msgs/NavSatFix`` fields of a tracker output: the contact's position in WGS84,
    its covariance in the ENU axes (east, north, up; up :data:`UNKNOWN_VARIANCE`).

    ``header.frame_id`` is the contact id (a ``NavSatFix`` has no other field to say whose
    position it is, and ``track/odom`` names the contact the same way); the altitude is NaN
    (none: bearings-only TMA gives no depth); ``status`` is ``STATUS_FIX`` with no service
    (the position is an estimate, not a receiver's).

    :param output: the tracker's output (finite).
    :param geo: the local ENU frame at the datum.
    """
    latitude, longitude, _ = geo.geodetic(float(output.state[0]), float(output.state[2]))
    cov = np.asarray(output.covariance, dtype=np.float64)
    enu = np.diag([0.0, 0.0, UNKNOWN_VARIANCE])
    enu[np.ix_([0, 1], [0, 1])] = [[cov[0, 0], cov[0, 2]], [cov[2, 0], cov[2, 2]]]
    return {
        "header": header_fields(output.time_s, output.contact_id),
        "status": {"status": NAVSAT_STATUS_FIX, "service": 0},
        "latitude": latitude,
        "longitude": longitude,
        "altitude": math.nan,
        "position_covariance": _flat(enu),
        "position_covariance_type": COVARIANCE_TYPE_KNOWN,
    }


def ownship_fix_fields(event: OdometryEvent, geo: LocalFrame, frame_id: str) -> Fields:
    """``sensor_msgs/NavSatFix`` fields of a simulated ownship sample (an exact fix).

    :param event: the simulator's odometry event.
    :param geo: the local ENU frame at the sim's datum (its world frame's origin).
    :param frame_id: ``header.frame_id`` (the ownship's frame: the antenna is at its origin).
    """
    latitude, longitude, altitude = geo.geodetic(event.ownship[0], event.ownship[2])
    return {
        "header": header_fields(event.time_s, frame_id),
        "status": {"status": NAVSAT_STATUS_FIX, "service": NAVSAT_SERVICE_GPS},
        "latitude": latitude,
        "longitude": longitude,
        "altitude": altitude,
        "position_covariance": [0.0] * 9,
        "position_covariance_type": COVARIANCE_TYPE_UNKNOWN,
    }


def _flat_or_nan(values: FloatArray | None, size: int) -> list[float]:
    """*values* flattened row-major, or *size* NaNs when None."""
    return [math.nan] * size if values is None else _flat(values)


UNKNOWN_VARIANCE = 1.0e6
"""Variance of a ``track/odom`` component the estimate says nothing about (z, roll, pitch, the
vertical and angular velocities), m² or rad²: large, as ROS drivers mark what they do not
measure (a zero variance would claim certainty; robot_localization and RViz read 1e6 as
"unknown")."""


_UNKNOWN_6X6 = np.diag(np.full(6, UNKNOWN_VARIANCE))
"""A 6x6 covariance that knows nothing (copied, then filled with what the estimate has)."""
_UNKNOWN_6X6.flags.writeable = False


def _odometry_covariances(output: TrackOutput, yaw: float) -> tuple[FloatArray, FloatArray]:
    """6x6 pose and twist covariances (row-major) of a 4x4 ``[x, vx, y, vy]`` covariance.

    Pose: x, y from the position block; yaw (the course) to first order from the velocity
    block, ``J Σv Jᵀ`` with ``J = (-vy, vx) / speed²`` (at most :data:`UNKNOWN_VARIANCE`).
    Twist: the velocity block rotated into the target's frame (x along its course).  The
    components the estimate does not have get :data:`UNKNOWN_VARIANCE`.
    """
    cov = np.asarray(output.covariance, dtype=np.float64)
    velocity = np.ascontiguousarray(cov[1::2, 1::2])  # [[vx vx, vx vy], [vy vx, vy vy]]
    pose = _UNKNOWN_6X6.copy()
    pose[0:2, 0:2] = cov[0::2, 0::2]  # [[x x, x y], [y x, y y]]
    vx, vy = float(output.state[1]), float(output.state[3])
    speed2 = vx * vx + vy * vy
    if speed2 > 0.0:
        # J Σv Jᵀ on scalars, in numpy's order ((J Σv) then its product with J): numpy's
        # ``J @ Σv @ J`` bit for bit (test_ros_conversions), without three small arrays
        jx, jy = -vy / speed2, vx / speed2
        v00, v01, v10, v11 = velocity.ravel().tolist()
        yaw_variance = (jx * v00 + jy * v10) * jx + (jx * v01 + jy * v11) * jy
        if math.isfinite(yaw_variance):
            pose[5, 5] = min(yaw_variance, UNKNOWN_VARIANCE)
    c, s = math.cos(yaw), math.sin(yaw)
    rot = np.array([[c, s], [-s, c]])
    twist = _UNKNOWN_6X6.copy()
    twist[0:2, 0:2] = rot @ velocity @ rot.T
    return pose.reshape(36), twist.reshape(36)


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


POINT_DTYPE = np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("weight", "<f4")])
"""One point of ``track/particles``: little-endian float32 x, y, z (= 0) and weight."""
_FLOAT32 = 7  # sensor_msgs/PointField.FLOAT32
POINT_FIELDS = [
    {"name": name, "offset": 4 * i, "datatype": _FLOAT32, "count": 1}
    for i, name in enumerate(("x", "y", "z", "weight"))
]
"""The ``PointField`` list of :data:`POINT_DTYPE`."""


def particle_points(output: TrackOutput) -> np.ndarray:
    """The output's particles as a structured array of :data:`POINT_DTYPE` (``(M,)``).

    :param output: the tracker's output.
    """
    p = np.asarray(output.particles, dtype=np.float64)
    points = np.zeros(p.shape[0], dtype=POINT_DTYPE)
    points["x"] = p[:, 0]
    points["y"] = p[:, 2]
    points["weight"] = output.particle_weights
    return points


def pointcloud_fields(output: TrackOutput, world_frame: str) -> Fields:
    """``sensor_msgs/PointCloud2`` fields of the output's particles (x, y, z = 0, weight).

    The point data is the structured array's bytes (no per-point Python work).

    :param output: the tracker's output.
    :param world_frame: world frame.
    """
    points = particle_points(output)
    return {
        "header": header_fields(output.time_s, world_frame),
        "height": 1,
        "width": int(points.shape[0]),
        "fields": POINT_FIELDS,
        "is_bigendian": False,
        "point_step": POINT_DTYPE.itemsize,
        "row_step": POINT_DTYPE.itemsize * int(points.shape[0]),
        "data": points.tobytes(),
        "is_dense": True,
    }


def particles_fields(output: TrackOutput, world_frame: str) -> Fields:
    """``geometry_msgs/PoseArray`` fields of the output's particles (orientation = course).

    :param output: the tracker's output.
    :param world_frame: world frame.
    """
    p = np.asarray(output.particles, dtype=np.float64)
    yaws = yaws_from_velocities(p[:, 1], p[:, 3]) if p.size else np.zeros(0)
    return {
        "header": header_fields(output.time_s, world_frame),
        "poses": [
            _pose_fields(row[0], row[2], float(yaw)) for row, yaw in zip(p, yaws, strict=True)
        ],
    }

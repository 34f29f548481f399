"""Read a serialized ``nav_msgs/Odometry`` (CDR) without building the message.

The ``tracker`` takes its odometry raw: rclpy's deserialization builds about twenty Python
objects per message (the header, the poses, two numpy covariances) and took about 100 us of
the node's CPU per message at 1 kHz; reading the fields the tracker uses with
:mod:`struct` takes a few.  :func:`odometry_view` returns an object with the message's
attribute paths (``header.stamp.sec``, ``header.frame_id``, ``child_frame_id``,
``pose.pose.position``/``orientation``, ``twist.twist.linear``/``angular``), so every
reader of :mod:`ppf_tma.interface.conversions` takes it as it takes a message.

Encodings: plain CDR (XCDR1: 8-byte values aligned to 8) and plain CDR2 (XCDR2: aligned to
4), big- or little-endian, after the 4-byte encapsulation header.  Anything else (a
parameter list, another type) gives None, and the caller deserializes it the usual way.
"""

from __future__ import annotations

import struct

ENCAPSULATIONS = {
    b"\x00\x00": (">", 8),  # CDR_BE
    b"\x00\x01": ("<", 8),  # CDR_LE
    b"\x00\x06": (">", 4),  # CDR2_BE
    b"\x00\x07": ("<", 4),  # CDR2_LE
}
"""Encapsulation id -> (byte order, alignment of 8-byte values)."""
_COVARIANCE_BYTES = 36 * 8


class CdrError(ValueError):
    """A serialized message too short or malformed for its type."""


def _string(data: bytes, offset: int, order: str) -> tuple[str, int]:
    offset += -offset % 4
    (size,) = struct.unpack_from(order + "I", data, offset)
    start = offset + 4
    end = start + size
    if size == 0 or end > len(data) or data[end - 1] != 0:
        raise CdrError(f"bad string of {size} bytes at offset {offset}")
    return data[start : end - 1].decode("utf-8"), end


class _Xyz:
    __slots__ = ("x", "y", "z")

    def __init__(self, x: float, y: float, z: float) -> None:
        self.x, self.y, self.z = x, y, z


class _Quaternion:
    __slots__ = ("w", "x", "y", "z")

    def __init__(self, x: float, y: float, z: float, w: float) -> None:
        self.x, self.y, self.z, self.w = x, y, z, w


class _Stamp:
    __slots__ = ("nanosec", "sec")

    def __init__(self, sec: int, nanosec: int) -> None:
        self.sec, self.nanosec = sec, nanosec


class _Header:
    __slots__ = ("frame_id", "stamp")

    def __init__(self, stamp: _Stamp, frame_id: str) -> None:
        self.stamp, self.frame_id = stamp, frame_id


class _Pose:
    __slots__ = ("orientation", "position")

    def __init__(self, position: _Xyz, orientation: _Quaternion) -> None:
        self.position, self.orientation = position, orientation


class _Twist:
    __slots__ = ("angular", "linear")

    def __init__(self, linear: _Xyz, angular: _Xyz) -> None:
        self.linear, self.angular = linear, angular


class _WithCovariance:
    """``PoseWithCovariance`` / ``TwistWithCovariance`` without the covariance."""

    __slots__ = ("pose", "twist")

    def __init__(self, pose: _Pose | None = None, twist: _Twist | None = None) -> None:
        self.pose, self.twist = pose, twist


class OdometryView:
    """The fields of a ``nav_msgs/Odometry`` the tracker reads, at the message's paths."""

    __slots__ = ("child_frame_id", "header", "pose", "twist")

    def __init__(
        self, header: _Header, child_frame_id: str, pose: _WithCovariance, twist: _WithCovariance
    ) -> None:
        self.header, self.child_frame_id = header, child_frame_id
        self.pose, self.twist = pose, twist


_STAMP = {order: struct.Struct(order + "iI") for order in "<>"}
_POSE = {order: struct.Struct(order + "7d") for order in "<>"}
_TWIST = {order: struct.Struct(order + "6d") for order in "<>"}


def odometry_view(data: bytes) -> OdometryView | None:
    """The fields of a serialized ``nav_msgs/Odometry`` the tracker reads, or None for an
    encoding this reader does not know.

    :param data: the serialized message, with its encapsulation header.
    :raises CdrError: for a message too short or malformed (also a non-UTF-8 string).
    """
    encoding = ENCAPSULATIONS.get(bytes(data[:2]))
    if encoding is None:
        return None
    order, align = encoding
    body = bytes(data[4:])
    try:
        sec, nanosec = _STAMP[order].unpack_from(body, 0)
        frame_id, offset = _string(body, 8, order)
        child_frame_id, offset = _string(body, offset, order)
        offset += -offset % align
        x, y, z, qx, qy, qz, qw = _POSE[order].unpack_from(body, offset)
        offset += 7 * 8 + _COVARIANCE_BYTES
        vx, vy, vz, wx, wy, wz = _TWIST[order].unpack_from(body, offset)
    except (struct.error, UnicodeDecodeError) as exc:
        raise CdrError(f"unreadable nav_msgs/Odometry: {exc}") from None
    return OdometryView(
        _Header(_Stamp(sec, nanosec), frame_id),
        child_frame_id,
        _WithCovariance(pose=_Pose(_Xyz(x, y, z), _Quaternion(qx, qy, qz, qw))),
        _WithCovariance(twist=_Twist(_Xyz(vx, vy, vz), _Xyz(wx, wy, wz))),
    )

"""The tracker's raw odometry reader against rclpy's own serialization."""

from __future__ import annotations

import struct
from typing import Any

import numpy as np
import pytest

from ppf_tma.core.tracking import Tracker, TrackerConfig
from ppf_tma.interface import conversions as conv
from ppf_tma.interface.feed import TrackerFeed
from ppf_tma.interface.feed_inputs import WorldFrame
from ppf_tma.interface.odometry_cdr import CdrError, odometry_view

pytestmark = pytest.mark.ros

FRAMES = ["", "m", "map", "odom", "base_link", "ñ", "船の座標系", "x" * 37, "é" * 5]


def _message(rng: np.random.Generator, frame: str, child: str) -> Any:
    from nav_msgs.msg import Odometry

    msg = Odometry()
    msg.header.stamp.sec = int(rng.integers(0, 2**31 - 1))
    msg.header.stamp.nanosec = int(rng.integers(0, 10**9))
    msg.header.frame_id = frame
    msg.child_frame_id = child
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    p.x, p.y, p.z = (float(v) for v in rng.normal(0.0, 1e4, 3))
    q.x, q.y, q.z, q.w = (float(v) for v in rng.normal(size=4))
    msg.pose.covariance = rng.normal(size=36)
    lin, ang = msg.twist.twist.linear, msg.twist.twist.angular
    lin.x, lin.y, lin.z = (float(v) for v in rng.normal(0.0, 5.0, 3))
    ang.x, ang.y, ang.z = (float(v) for v in rng.normal(size=3))
    msg.twist.covariance = rng.normal(size=36)
    return msg


def _encode(msg: Any, order: str, align: int) -> bytes:
    """A plain CDR (align 8) or CDR2 (align 4) encoder of the fields the reader reads."""
    header = {("<", 8): b"\x00\x01", (">", 8): b"\x00\x00", ("<", 4): b"\x00\x07"}
    header[(">", 4)] = b"\x00\x06"
    body = bytearray(struct.pack(order + "iI", msg.header.stamp.sec, msg.header.stamp.nanosec))

    def string(text: str) -> None:
        body.extend(b"\x00" * (-len(body) % 4))
        raw = text.encode() + b"\x00"
        body.extend(struct.pack(order + "I", len(raw)) + raw)

    string(msg.header.frame_id)
    string(msg.child_frame_id)
    body.extend(b"\x00" * (-len(body) % align))
    pose, twist = msg.pose, msg.twist
    p, q = pose.pose.position, pose.pose.orientation
    body.extend(struct.pack(order + "7d", p.x, p.y, p.z, q.x, q.y, q.z, q.w))
    body.extend(struct.pack(order + "36d", *pose.covariance))
    lin, ang = twist.twist.linear, twist.twist.angular
    body.extend(struct.pack(order + "6d", lin.x, lin.y, lin.z, ang.x, ang.y, ang.z))
    body.extend(struct.pack(order + "36d", *twist.covariance))
    return header[(order, align)] + b"\x00\x00" + bytes(body)


def _fields(msg: Any) -> tuple[object, ...]:
    m = msg
    return (
        m.header.stamp.sec,
        m.header.stamp.nanosec,
        m.header.frame_id,
        m.child_frame_id,
        *(getattr(m.pose.pose.position, a) for a in "xyz"),
        *(getattr(m.pose.pose.orientation, a) for a in "xyzw"),
        *(getattr(m.twist.twist.linear, a) for a in "xyz"),
        *(getattr(m.twist.twist.angular, a) for a in "xyz"),
    )


def test_the_reader_reads_what_rclpy_serialized() -> None:
    from rclpy.serialization import serialize_message

    rng = np.random.default_rng(7)
    for frame in FRAMES:
        for child in FRAMES:
            msg = _message(rng, frame, child)
            data = serialize_message(msg)
            view = odometry_view(data)
            assert view is not None and _fields(view) == _fields(msg)
            assert conv.odometry_sample(view) == conv.odometry_sample(msg)
            for order, align in (("<", 8), (">", 8), ("<", 4), (">", 4)):
                other = odometry_view(_encode(msg, order, align))
                assert other is not None and _fields(other) == _fields(msg), (order, align)


def test_the_frame_rule_reads_the_raw_view_as_the_message() -> None:
    """The node's odometry is the raw view: ``odometry_frame_problem`` and the feed's
    ``frame_mismatch`` see its ``header.frame_id`` as they see the message's."""
    from rclpy.serialization import serialize_message

    rng = np.random.default_rng(3)
    for frame in FRAMES:
        msg = _message(rng, frame, "base_link")
        view = odometry_view(serialize_message(msg))
        for world in ("map", "odom", frame, None):
            assert conv.odometry_frame_problem(view, world) == conv.odometry_frame_problem(
                msg, world
            )
    drops: list[str] = []
    feed = TrackerFeed(Tracker(TrackerConfig()), print, lambda k, key, t: drops.append(k))
    feed.frame = WorldFrame("map")  # world_frame set: odometry in another frame drops
    for frame in ("odom", "map"):
        msg = _message(rng, frame, "base_link")
        msg.pose.pose.orientation.w = 1.0
        feed.odometry(odometry_view(serialize_message(msg)))
    assert drops == ["frame_mismatch"] and feed.stats.drops["frame_mismatch"] == 1
    assert len(feed.tracker.odometry) == 1


def test_unknown_or_broken_messages() -> None:
    from rclpy.serialization import serialize_message

    data = serialize_message(_message(np.random.default_rng(1), "map", "b"))
    assert odometry_view(b"\x00\x02\x00\x00" + data[4:]) is None  # a parameter list: rclpy's
    for cut in (3, 8, 12, 20, 60, 400):
        with pytest.raises(CdrError):
            odometry_view(data[:cut])
    broken = bytearray(data)
    broken[12:16] = struct.pack("<I", 10**6)  # a frame_id longer than the message
    with pytest.raises(CdrError):
        odometry_view(bytes(broken))
    bad_utf8 = bytearray(data)
    bad_utf8[12] = 0xFF
    with pytest.raises(CdrError):
        odometry_view(bytes(bad_utf8))


class _Timer:
    def __init__(self) -> None:
        self.running = True

    def cancel(self) -> None:
        self.running = False

    def reset(self) -> None:
        self.running = True


def test_fast_odometry_is_polled_and_slow_odometry_wakes_the_executor() -> None:
    from rclpy.subscription import Subscription

    from ppf_tma.ros.polled import PolledGroup, RateSwitch

    group, timer = PolledGroup(), _Timer()
    switch = RateSwitch(group, timer, event_polls=4)  # type: ignore[arg-type]
    sub, event = object.__new__(Subscription), object()
    assert not timer.running and group.can_execute(sub) and group.can_execute(event)
    for k in range(11):  # 10 Hz: the executor wakes on each message
        switch.count(1, 0.1 * k)
    assert not group.polling and not timer.running
    for k in range(1, 1001):  # 1 kHz for a second: polled from the next window on
        switch.count(1, 1.0 + 1e-3 * k)
    assert group.polling and timer.running
    assert not group.can_execute(sub) and not group.can_execute(event)
    served = []
    for k in range(1, 9):
        switch.polled(10, 2.0 + 0.01 * k)
        served.append(group.can_execute(event))
    assert served == [False, False, False, True] * 2 and not group.can_execute(sub)
    switch.polled(0, 3.5)  # nothing for a while: wake on each message again
    assert not group.polling and not timer.running and group.can_execute(sub)

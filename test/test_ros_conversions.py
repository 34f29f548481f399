"""Messages <-> core types, ENU <-> nautical, throttled logging (no DDS, no node)."""

from __future__ import annotations

import dataclasses
import importlib.util
import math
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from ppf_tma.core.simulation import BearingEvent, OdometryEvent, TruthEvent
from ppf_tma.core.tracking import TrackOutput
from ppf_tma.interface import conversions as conv
from ppf_tma.interface import messages
from ppf_tma.interface.throttle import KindThrottle

ROOT = Path(__file__).parents[1]


def _ns(fields: Any) -> Any:
    if isinstance(fields, dict):
        return SimpleNamespace(**{k: _ns(v) for k, v in fields.items()})
    return fields


# -- angles -----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("heading_deg", "yaw_deg"),
    [(0.0, 90.0), (90.0, 0.0), (180.0, -90.0), (270.0, -180.0), (45.0, 45.0), (-90.0, -180.0)],
)
def test_heading_and_enu_yaw(heading_deg: float, yaw_deg: float) -> None:
    yaw = conv.yaw_from_heading(math.radians(heading_deg))
    assert math.degrees(yaw) == pytest.approx(yaw_deg) or abs(math.degrees(yaw)) == 180.0
    back = conv.heading_from_yaw(yaw)
    diff = math.remainder(back - math.radians(heading_deg), 2 * math.pi)
    assert abs(diff) < 1e-12
    assert -math.pi <= back < math.pi


def test_quaternion_yaw_round_trip_and_scaling() -> None:
    for yaw in np.linspace(-3.1, 3.1, 13):
        q = _ns(conv.quaternion_from_yaw(float(yaw)))
        assert conv.yaw_from_quaternion(q) == pytest.approx(float(yaw))
    scaled = SimpleNamespace(x=0.0, y=0.0, z=2 * math.sin(0.3), w=2 * math.cos(0.3))
    assert conv.yaw_from_quaternion(scaled) == pytest.approx(0.6)
    with pytest.raises(ValueError, match="orientation must be a finite non-zero quaternion"):
        conv.yaw_from_quaternion(SimpleNamespace(x=0.0, y=0.0, z=0.0, w=0.0))


def test_twist_is_rotated_from_the_child_frame() -> None:
    # heading north = ENU yaw 90 deg: body x (forward) is world north.
    q = _ns(conv.quaternion_from_yaw(math.pi / 2))
    np.testing.assert_allclose(
        conv.rotate_by_quaternion(q, (2.0, 0.0, 0.0)), [0, 2, 0], atol=1e-12
    )
    np.testing.assert_allclose(
        conv.rotate_by_quaternion(q, (0.0, 1.0, 0.0)), [-1, 0, 0], atol=1e-12
    )


def test_odometry_round_trip_with_crab_angle() -> None:
    state = (100.0, 1.5, -200.0, -2.0)  # course != heading (current, drift)
    heading = math.radians(120.0)
    fields = messages.odometry_fields(1234.5, "map", "base_link", state, heading)
    assert fields["header"]["frame_id"] == "map" and fields["child_frame_id"] == "base_link"
    sample = conv.odometry_sample(_ns(fields))
    np.testing.assert_allclose(sample.ownship, state, atol=1e-12)
    assert sample.heading_rad == pytest.approx(heading)
    assert sample.time_s == pytest.approx(1234.5)
    body = fields["twist"]["twist"]["linear"]
    assert math.hypot(body["x"], body["y"]) == pytest.approx(math.hypot(1.5, -2.0))


def test_sim_event_writers() -> None:
    odom = OdometryEvent(10.0, (1.0, 0.0, 2.0, 2.0), 0.0)
    f = messages.sim_odometry_fields(odom, "map", "base_link")
    assert f["twist"]["twist"]["linear"]["x"] == pytest.approx(2.0)  # forward = north
    assert f["pose"]["pose"]["position"] == {"x": 1.0, "y": 2.0, "z": 0.0}
    truth = messages.truth_fields(TruthEvent(10.0, "c1", (5.0, 1.0, 6.0, 0.0)), "map")
    assert truth["child_frame_id"] == "c1"
    sample = conv.odometry_sample(_ns(truth))
    np.testing.assert_allclose(sample.ownship, [5.0, 1.0, 6.0, 0.0], atol=1e-12)
    assert sample.heading_rad == pytest.approx(math.pi / 2)  # moving east
    b = messages.bearing_fields(BearingEvent(10.25, "c1", 0.3, 0.01, 1), "sonar")
    back = conv.bearing_input(_ns(b))
    assert (back.time_s, back.contact_id, back.bearing_rad, back.sigma_rad, back.reference) == (
        10.25,
        "c1",
        0.3,
        0.01,
        1,
    )
    assert conv.clock_fields(3.5) == {"clock": {"sec": 3, "nanosec": 500_000_000}}


def test_stamps() -> None:
    assert conv.stamp_fields(1.999999999) == {"sec": 1, "nanosec": 999_999_999}
    assert conv.stamp_fields(1.9999999999) == {"sec": 2, "nanosec": 0}
    assert conv.stamp_to_seconds(SimpleNamespace(sec=5, nanosec=250_000_000)) == 5.25
    with pytest.raises(ValueError, match="stamp time must be finite and >= 0"):
        conv.stamp_fields(-1.0)


def _output() -> TrackOutput:
    cov = np.diag([4.0, 0.01, 9.0, 0.04])
    cov[0, 2] = cov[2, 0] = 1.0
    return TrackOutput(
        time_s=100.0,
        contact_id="c",
        filter="ppf",
        state=np.array([10.0, 0.0, 20.0, 1.0]),
        covariance=cov,
        range_m=5.0,
        bearing_rad=0.2,
        course_rad=0.0,
        speed_mps=1.0,
        particles=np.array([[1.0, 1.0, 2.0, 0.0], [3.0, 0.0, 4.0, 1.0]]),
        particle_count=2000,
        scans=7,
        valid=True,
        status="tracking",
        ownship=np.zeros(4),
    )


def test_track_writers() -> None:
    out = _output()
    est = messages.track_estimate_fields(out, "map")
    assert len(est["state"]) == 4 and len(est["covariance"]) == 16
    assert est["covariance"][2] == 1.0 and est["particles"] == 2000 and est["scans"] == 7
    odom = messages.track_odometry_fields(out, "map")
    pose_cov = np.array(odom["pose"]["covariance"]).reshape(6, 6)
    np.testing.assert_allclose(pose_cov[:2, :2], [[4.0, 1.0], [1.0, 9.0]])
    twist_cov = np.array(odom["twist"]["covariance"])
    # course north: body x = north, so the along-track variance is vy's (0.04)
    assert twist_cov.reshape(6, 6)[0, 0] == pytest.approx(0.04)
    assert twist_cov.reshape(6, 6)[1, 1] == pytest.approx(0.01)
    # what the estimate does not have is "unknown" (large), never a certain zero
    for cov in (pose_cov, twist_cov.reshape(6, 6)):
        assert (np.diag(cov)[2:5] == messages.UNKNOWN_VARIANCE).all()
        assert (np.diag(cov) > 0).all()
    assert twist_cov.reshape(6, 6)[5, 5] == messages.UNKNOWN_VARIANCE  # the turn rate
    # the course (ENU yaw atan2(vy, vx)) at speed 1 m/s north: var = var(vx) / 1 = 0.01
    assert pose_cov[5, 5] == pytest.approx(0.01)
    assert odom["twist"]["twist"]["linear"]["x"] == pytest.approx(1.0)
    poses = messages.particles_fields(out, "map")["poses"]
    assert len(poses) == 2 and poses[1]["position"] == {"x": 3.0, "y": 4.0, "z": 0.0}
    yaw = conv.yaw_from_quaternion(_ns(poses[0]["orientation"]))
    assert yaw == pytest.approx(0.0)  # particle 0 moves east: ENU yaw 0


@pytest.mark.distro
@pytest.mark.skipif(importlib.util.find_spec("nav_msgs") is None, reason="no ROS messages")
def test_fill_rclpy_messages() -> None:
    from geometry_msgs.msg import PoseArray
    from nav_msgs.msg import Odometry
    from ppf_tma_msgs.msg import TrackEstimate

    from ppf_tma.ros.msgfill import build

    out = _output()
    odom = build(Odometry, messages.track_odometry_fields(out, "map"))
    assert odom.child_frame_id == "c" and odom.pose.pose.position.y == 20.0
    sample = conv.odometry_sample(odom)
    np.testing.assert_allclose(sample.ownship, out.state, atol=1e-12)
    pa = build(PoseArray, messages.particles_fields(out, "map"))
    assert len(pa.poses) == 2 and pa.header.frame_id == "map"
    est = build(TrackEstimate, messages.track_estimate_fields(out, "map"))
    assert conv.track_estimate_values(est)["state"] == [10.0, 0.0, 20.0, 1.0]
    with pytest.raises(AttributeError, match="no field 'nope'"):
        build(Odometry, {"nope": 1})
    with pytest.raises(AttributeError, match="no field 'QUALITY_SOLID'"):
        build(TrackEstimate, {"QUALITY_SOLID": 2})  # a constant is not a field


@pytest.mark.distro
@pytest.mark.skipif(importlib.util.find_spec("nav_msgs") is None, reason="no ROS messages")
def test_a_refilled_message_serialises_as_one_built_anew() -> None:
    """The node's reused messages (``Refill``, the fields looked up in the message's field
    set) give the bytes of a message built from scratch, also after another contact's."""
    from nav_msgs.msg import Odometry
    from ppf_tma_msgs.msg import TrackEstimate
    from rclpy.serialization import serialize_message

    from ppf_tma.ros.msgfill import Refill, build

    first = _output()
    second = dataclasses.replace(first, contact_id="d", state=first.state * 2, leg=3)
    estimate, odom = Refill(TrackEstimate), Refill(Odometry)
    for out in (first, second):
        fields = messages.track_estimate_fields(out, "map")
        assert serialize_message(estimate(fields)) == serialize_message(
            build(TrackEstimate, fields)
        )
        odom_fields = messages.track_odometry_fields(out, "map")
        assert serialize_message(odom(odom_fields)) == serialize_message(
            build(Odometry, odom_fields)
        )


@pytest.mark.distro
@pytest.mark.skipif(importlib.util.find_spec("visualization_msgs") is None, reason="no ROS")
def test_fill_rclpy_marker_array_equals_the_rosbags_one() -> None:
    """The node's MarkerArray (rclpy, msgfill's fast path for flat elements) and bag track's
    (rosbags) hold the same values."""
    from visualization_msgs.msg import MarkerArray

    from ppf_tma.bag.build import build_message, message_to_dict
    from ppf_tma.interface import topics
    from ppf_tma.interface.markers import TacticalPicture
    from ppf_tma.ros.msgfill import build

    out = _output()
    picture = TacticalPicture("map")
    for _ in range(3):
        picture.record(out)
    fields = picture.markers(out)
    live = message_to_dict(build(MarkerArray, fields))
    offline = message_to_dict(build_message(topics.MARKER_ARRAY_TYPE, fields))
    assert live == offline
    assert [m["ns"] for m in live["markers"]] == [
        "position",
        "ellipse",
        "velocity",
        "bearing",
        "trail",
        "label",
    ]
    assert len(live["markers"][1]["points"]) == 49
    with pytest.raises(AttributeError, match="no field 'w'"):
        build(MarkerArray, {"markers": [{"points": [{"x": 1.0, "w": 2.0}]}]})


def test_throttle_counts_suppressed_messages() -> None:
    now = [0.0]
    throttle = KindThrottle(2.0, clock=lambda: now[0])
    assert throttle("invalid", "m1") == "m1"
    assert throttle("invalid", "m2") is None
    assert throttle("stale", "s1") == "s1"  # another kind has its own budget
    now[0] = 2.5
    assert throttle("invalid", "m3") == "m3 (+1 similar suppressed)"


def test_throttle_state_is_bounded() -> None:
    now = [0.0]
    throttle = KindThrottle(2.0, clock=lambda: now[0], max_kinds=8)
    for i in range(1000):
        throttle(f"kind{i}", "text")
    assert len(throttle) == 8


def _old_odometry_covariances(output: TrackOutput, yaw: float) -> tuple[np.ndarray, np.ndarray]:
    """``messages._odometry_covariances`` as it was before the template and the slices."""
    unknown = messages.UNKNOWN_VARIANCE
    cov = np.asarray(output.covariance, dtype=np.float64)
    velocity = np.array([[cov[1, 1], cov[1, 3]], [cov[3, 1], cov[3, 3]]])
    pose = np.diag(np.full(6, unknown))
    pose[np.ix_([0, 1], [0, 1])] = [[cov[0, 0], cov[0, 2]], [cov[2, 0], cov[2, 2]]]
    vx, vy = float(output.state[1]), float(output.state[3])
    speed2 = vx * vx + vy * vy
    if speed2 > 0.0:
        jacobian = np.array([-vy, vx]) / speed2
        yaw_variance = float(jacobian @ velocity @ jacobian)
        if math.isfinite(yaw_variance):
            pose[5, 5] = min(yaw_variance, unknown)
    c, s = math.cos(yaw), math.sin(yaw)
    rot = np.array([[c, s], [-s, c]])
    twist = np.diag(np.full(6, unknown))
    twist[np.ix_([0, 1], [0, 1])] = rot @ velocity @ rot.T
    return pose.reshape(36), twist.reshape(36)


def test_the_odometry_covariances_are_the_old_ones_bit_for_bit() -> None:
    """The node's ``track/odom`` covariances (a template copied, the blocks sliced) are the
    element-wise construction's, bit for bit, on random covariances, at rest and with NaN."""
    rng = np.random.default_rng(5)
    base = _output()
    for k in range(300):
        root = rng.normal(size=(4, 4)) * [100.0, 0.5, 100.0, 0.5]
        state = rng.normal(0.0, [5000.0, 5.0, 5000.0, 5.0]) * (k % 50 != 0)  # some at rest
        cov = root @ root.T
        if k % 97 == 0:
            cov[1, 1] = math.nan
        out = dataclasses.replace(base, state=state, covariance=cov)
        yaw = float(rng.uniform(-math.pi, math.pi))
        new = messages._odometry_covariances(out, yaw)
        old = _old_odometry_covariances(out, yaw)
        for a, b in zip(new, old, strict=True):
            assert a.tobytes() == b.tobytes()

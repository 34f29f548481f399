"""``track/markers`` built ROS-free, and the feed's frame check and "contacts gone" report.

The ellipse is checked against the closed-form eigen-decomposition of a 2x2 covariance (not
numpy's ``eigh``, which the code uses), the bearing line against the bearing the tracker used
(nautical -> ENU), through the real :class:`~ppf_tma.core.tracking.Tracker`.
"""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ppf_tma.core.models import RELATIVE, TRUE_NORTH
from ppf_tma.core.simulation import OdometryEvent
from ppf_tma.core.tracking import BearingInput, Tracker, TrackerConfig, TrackOutput
from ppf_tma.interface import conversions as conv
from ppf_tma.interface import messages
from ppf_tma.interface.feed import TrackerFeed
from ppf_tma.interface.feed_inputs import WorldFrame
from ppf_tma.interface.markers import (
    ARROW,
    DELETE,
    DELETEALL,
    ELLIPSE_SEGMENTS,
    LINE_STRIP,
    NAMESPACES,
    SPHERE,
    TEXT_VIEW_FACING,
    MarkerStyle,
    TacticalPicture,
    ellipse_points,
    marker_id,
)
from ppf_tma.interface.params import TrackerNodeOptions
from ppf_tma.interface.shards import contact_hash


def _ns(fields: Any) -> Any:
    if isinstance(fields, dict):
        return SimpleNamespace(**{k: _ns(v) for k, v in fields.items()})
    return fields


def closed_form(cov: np.ndarray) -> tuple[float, float, float]:
    """Semi-axes variances (major, minor) and the major axis' angle from +x of a 2x2
    covariance ``[[a, b], [b, c]]``: ``(a + c)/2 +- sqrt(((a - c)/2)^2 + b^2)``, angle
    ``atan2(2b, a - c) / 2``."""
    a, b, c = float(cov[0, 0]), float(cov[0, 1]), float(cov[1, 1])
    mid, half = 0.5 * (a + c), math.hypot(0.5 * (a - c), b)
    return mid + half, mid - half, 0.5 * math.atan2(2.0 * b, a - c)


def _output(cov4: np.ndarray, **kw: Any) -> TrackOutput:
    values: dict[str, Any] = {
        "time_s": 1000.5,
        "contact_id": "c1",
        "filter": "ekf",
        "state": np.array([3000.0, 1.5, -2000.0, -0.5]),
        "covariance": cov4,
        "range_m": 4000.0,
        "bearing_rad": 2.0,
        "course_rad": math.atan2(1.5, -0.5) % (2 * math.pi),
        "speed_mps": math.hypot(1.5, -0.5),
        "particles": np.zeros((0, 4)),
        "particle_count": 0,
        "scans": 5,
        "valid": True,
        "status": "tracking",
        "ownship": np.array([100.0, 2.0, 50.0, 0.0]),
        "measured_bearing_rad": math.radians(30.0),
    }
    values.update(kw)
    return TrackOutput(**values)


def _cov4(pos: np.ndarray) -> np.ndarray:
    cov = np.diag([0.0, 0.01, 0.0, 0.04])
    cov[np.ix_([0, 2], [0, 2])] = pos
    return cov


def _by_ns(fields: dict[str, Any]) -> dict[str, dict[str, Any]]:
    return {m["ns"]: m for m in fields["markers"]}


def _xy(marker: dict[str, Any]) -> np.ndarray:
    return np.array([(p["x"], p["y"]) for p in marker["points"]])


# -- the ellipse --------------------------------------------------------------------------


@pytest.mark.parametrize(
    "pos",
    [
        np.array([[400.0**2, 0.0], [0.0, 100.0**2]]),  # major along east
        np.array([[100.0**2, 0.0], [0.0, 400.0**2]]),  # major along north
        np.array([[250_000.0, 180_000.0], [180_000.0, 160_000.0]]),  # tilted
        np.array([[9.0e6, -2.0e6], [-2.0e6, 1.0e6]]),  # tilted the other way
    ],
)
def test_ellipse_axes_are_two_sigma_along_the_eigenvectors(pos: np.ndarray) -> None:
    picture = TacticalPicture("map")
    out = _output(_cov4(pos))
    marker = _by_ns(picture.markers(out))["ellipse"]
    assert marker["type"] == LINE_STRIP and marker["action"] == 0
    pts = _xy(marker)
    assert pts.shape == (ELLIPSE_SEGMENTS + 1, 2)
    np.testing.assert_array_equal(pts[0], pts[-1])  # closed
    rel = pts - np.array([out.state[0], out.state[2]])
    radius = np.hypot(rel[:, 0], rel[:, 1])
    major, minor, angle = closed_form(pos)
    # 48 segments include both axes' ends: the extreme radii are the semi-axes, 2 sqrt(lambda)
    assert radius.max() == pytest.approx(2.0 * math.sqrt(major), rel=1e-9)
    assert radius.min() == pytest.approx(2.0 * math.sqrt(minor), rel=1e-9)
    far = rel[np.argmax(radius)]
    direction = math.atan2(far[1], far[0])  # ENU angle from east, counter-clockwise
    off = (direction - angle + math.pi / 2) % math.pi - math.pi / 2  # an axis: modulo pi
    assert abs(off) < 1e-9, (math.degrees(direction), math.degrees(angle))
    # every point is on the 2-sigma contour: Mahalanobis distance 2
    d2 = np.einsum("ki,ij,kj->k", rel, np.linalg.inv(pos), rel)
    np.testing.assert_allclose(d2, 4.0, rtol=1e-9)


@settings(max_examples=200, deadline=None)
@given(
    st.floats(1.0, 1e4),
    st.floats(1.0, 1e4),
    st.floats(-0.99, 0.99),
    st.floats(-1e5, 1e5),
    st.floats(-1e5, 1e5),
)
def test_ellipse_is_the_mahalanobis_contour(
    sx: float, sy: float, rho: float, mx: float, my: float
) -> None:
    cov = np.array([[sx * sx, rho * sx * sy], [rho * sx * sy, sy * sy]])
    pts = ellipse_points(np.array([[mx, my]]), cov[None], sigmas=2.0, segments=16)[0]
    rel = pts - (mx, my)
    d2 = np.einsum("ki,ij,kj->k", rel, np.linalg.inv(cov), rel)
    np.testing.assert_allclose(d2, 4.0, rtol=1e-6)
    major, minor, _ = closed_form(cov)
    area = 0.5 * abs(np.sum(rel[:-1, 0] * rel[1:, 1] - rel[1:, 0] * rel[:-1, 1]))
    exact = math.pi * 4.0 * math.sqrt(max(major, 0.0) * max(minor, 0.0))
    assert area == pytest.approx(exact * 16 / (2 * math.pi) * math.sin(2 * math.pi / 16), 1e-6)


def test_a_degenerate_covariance_gives_a_segment_not_nan() -> None:
    pts = ellipse_points(np.zeros((1, 2)), np.array([[[4.0, 0.0], [0.0, -1e-12]]]))[0]
    assert np.isfinite(pts).all()
    np.testing.assert_allclose(pts[:, 1], 0.0, atol=1e-5)
    assert np.abs(pts[:, 0]).max() == pytest.approx(4.0)


# -- the bearing line, through the tracker ---------------------------------------------------


def _track_one(bearing_deg: float, heading_deg: float, reference: int) -> TrackOutput:
    tracker = Tracker(TrackerConfig(filter="ekf"))
    heading = math.radians(heading_deg)
    yaw = conv.yaw_from_heading(heading)
    for t in (4.0, 6.0):  # ownship at (100, 50) + t (1 m/s east)
        event = OdometryEvent(1000.0 + t, (100.0 + t, 1.0, 50.0, 0.0), heading)
        sample = conv.odometry_sample(_ns(messages.sim_odometry_fields(event, "map", "b")))
        assert sample.heading_rad == pytest.approx(conv.heading_from_yaw(yaw))
        tracker.add_odometry(sample)
    [out] = tracker.process_bearing(
        BearingInput(1005.0, "c", math.radians(bearing_deg), 0.0, reference)
    )
    assert isinstance(out, TrackOutput)
    return out


@pytest.mark.parametrize(
    ("bearing_deg", "heading_deg", "reference", "true_deg"),
    [
        (30.0, 0.0, TRUE_NORTH, 30.0),
        (0.0, 77.0, TRUE_NORTH, 0.0),
        (90.0, 0.0, TRUE_NORTH, 90.0),
        (200.0, 0.0, TRUE_NORTH, 200.0),
        (-45.0, 0.0, TRUE_NORTH, 315.0),
        (30.0, 100.0, RELATIVE, 130.0),  # relative to the bow: turned by the heading
        (300.0, 120.0, RELATIVE, 60.0),
    ],
)
def test_bearing_line_points_along_the_bearing_used(
    bearing_deg: float, heading_deg: float, reference: int, true_deg: float
) -> None:
    out = _track_one(bearing_deg, heading_deg, reference)
    assert math.degrees(out.measured_bearing_rad) == pytest.approx(true_deg)
    for length, expected_length in ((0.0, out.range_m), (2500.0, 2500.0)):
        picture = TacticalPicture("map", MarkerStyle(bearing_length_m=length))
        line = _by_ns(picture.markers(out))["bearing"]
        (x0, y0), (x1, y1) = _xy(line)
        assert (x0, y0) == pytest.approx((105.0, 50.0))  # the ownship at the bearing's stamp
        nautical = math.degrees(math.atan2(x1 - x0, y1 - y0)) % 360.0  # clockwise from north
        assert nautical == pytest.approx(true_deg % 360.0, abs=1e-9)
        enu = math.degrees(math.atan2(y1 - y0, x1 - x0))  # counter-clockwise from east
        assert (enu - (90.0 - true_deg) + 180.0) % 360.0 - 180.0 == pytest.approx(0.0, abs=1e-9)
        assert math.hypot(x1 - x0, y1 - y0) == pytest.approx(expected_length)


def test_enu_directions_from_bearings() -> None:
    d = conv.enu_directions_from_bearings(np.radians([0.0, 90.0, 180.0, 270.0]))
    np.testing.assert_allclose(d, [[0, 1], [1, 0], [0, -1], [-1, 0]], atol=1e-12)


# -- the other markers --------------------------------------------------------------------


def test_every_marker_of_a_contact() -> None:
    style = MarkerStyle(velocity_horizon_s=300.0, trail_length=3, scale_m=100.0)
    picture = TacticalPicture("odom_world", style)
    pos = np.array([[250_000.0, 0.0], [0.0, 90_000.0]])
    outs = [
        _output(_cov4(pos), time_s=1000.0 + k, state=np.array([k, 1.5, 0, -0.5])) for k in range(5)
    ]
    for out in outs:
        picture.record(out)
    fields = picture.markers(outs[-1])
    by_ns = _by_ns(fields)
    assert list(by_ns) == list(NAMESPACES)
    mid = contact_hash("c1") & 0x7FFF_FFFF
    for m in fields["markers"]:
        assert m["id"] == mid == marker_id("c1")
        assert m["header"] == {"stamp": {"sec": 1004, "nanosec": 0}, "frame_id": "odom_world"}
        assert m["action"] == 0 and m["color"]["a"] > 0.0
        assert m["pose"]["orientation"] == {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}
    sphere = by_ns["position"]
    assert sphere["type"] == SPHERE and sphere["scale"]["x"] == 100.0
    assert sphere["pose"]["position"] == {"x": 4.0, "y": 0.0, "z": 0.0}
    arrow = by_ns["velocity"]
    assert arrow["type"] == ARROW
    np.testing.assert_allclose(_xy(arrow), [[4.0, 0.0], [4.0 + 300 * 1.5, -300 * 0.5]])
    trail = by_ns["trail"]
    np.testing.assert_allclose(_xy(trail), [[2.0, 0.0], [3.0, 0.0], [4.0, 0.0]])  # the last 3
    label = by_ns["label"]
    assert label["type"] == TEXT_VIEW_FACING
    text = label["text"]
    course = math.degrees(outs[-1].course_rad)
    assert text.startswith("c1 (ekf, 5 scans)\n") and "R 4.00 km" in text, text
    assert f"C {course:03.0f}\u00b0" in text and "S 1.6 m/s (3.1 kn)" in text, text


def test_switched_off_kinds_are_deleted_and_invalid_estimates_draw_nothing() -> None:
    picture = TacticalPicture("map", MarkerStyle(velocity_horizon_s=0.0, trail_length=0))
    out = _output(_cov4(np.eye(2)))
    picture.record(out)
    by_ns = _by_ns(picture.markers(out))
    assert by_ns["velocity"]["action"] == DELETE and by_ns["trail"]["action"] == DELETE
    assert picture.contacts == ()  # no trail kept
    bad = _output(_cov4(np.eye(2)), valid=False, state=np.full(4, np.nan))
    picture.record(bad)
    assert picture.markers(bad) == {"markers": []}


def test_trail_is_bounded_and_restyle_cuts_it() -> None:
    picture = TacticalPicture("map", MarkerStyle(trail_length=5))
    for k in range(20):
        picture.record(_output(_cov4(np.eye(2)), state=np.array([k, 0.0, 0.0, 0.0])))
    assert [x for x, _ in picture.trail("c1")] == [15, 16, 17, 18, 19]
    picture.restyle("map", MarkerStyle(trail_length=2))
    assert [x for x, _ in picture.trail("c1")] == [18, 19]


def test_deleted_removes_every_namespace_and_forgets_the_trail() -> None:
    picture = TacticalPicture("map")
    for cid in ("a", "b"):
        for k in range(3):
            picture.record(_output(_cov4(np.eye(2)), contact_id=cid, time_s=10.0 + k))
    fields = picture.deleted(["a", "b"], 12.5)
    assert [(m["ns"], m["id"], m["action"]) for m in fields["markers"]] == [
        (ns, marker_id(cid), DELETE) for cid in ("a", "b") for ns in NAMESPACES
    ]
    assert all(
        m["header"]["stamp"] == {"sec": 12, "nanosec": 500_000_000} for m in fields["markers"]
    )
    assert picture.contacts == ()


def test_cleared_is_one_deleteall_and_keeps_the_trails() -> None:
    picture = TacticalPicture("odom")
    for k in range(3):
        picture.record(_output(_cov4(np.eye(2)), contact_id="a", time_s=10.0 + k))
    (marker,) = picture.cleared(12.5)["markers"]
    assert (marker["action"], marker["ns"], marker["header"]["frame_id"]) == (
        DELETEALL,
        "",
        "odom",
    )
    assert len(picture.trail("a")) == 3  # the next estimate draws the whole trail again


def test_options_give_the_style_and_the_odometry_frame() -> None:
    opts = TrackerNodeOptions(world_frame="odom", marker_trail_length=7, marker_scale_m=50.0)
    assert opts.marker_style() == MarkerStyle(600.0, 0.0, 7, 50.0)
    rule = opts.frame_rule()
    assert (rule.name, rule.accept_any) == ("odom", False)
    rule = TrackerNodeOptions(accept_any_odom_frame=True).frame_rule()
    assert (rule.name, rule.accept_any) == ("", True)  # empty: the first odometry's


# -- the feed: frames and contacts gone -----------------------------------------------------


def _odom(t: float, frame: str = "map") -> Any:
    event = OdometryEvent(1000.0 + t, (float(t), 1.0, 0.0, 0.0), math.pi / 2)
    return _ns(messages.sim_odometry_fields(event, frame, "base_link"))


def _bearing(cid: str, t: float) -> Any:
    stamp = conv.stamp_fields(1000.0 + t)
    return _ns(
        {
            "header": {"stamp": stamp, "frame_id": "sonar"},
            "contact_id": cid,
            "bearing": 1.0,
            "sigma": 0.0,
            "reference": 0,
        }
    )


class _Recorder:
    def __init__(self) -> None:
        self.outputs: list[TrackOutput] = []
        self.drops: list[tuple[str, str, str]] = []
        self.gone: list[list[tuple[str, str]]] = []

    def feed(self, config: TrackerConfig, world_frame: str | None) -> TrackerFeed:
        """A feed whose world frame is *world_frame* ("": adopted; None: any frame)."""
        return TrackerFeed(
            Tracker(config),
            self.outputs.append,
            lambda *a: self.drops.append(a),
            gone=self.gone.append,
            frame=None if world_frame is None else WorldFrame(world_frame),
        )


def test_odometry_in_another_frame_is_dropped_and_counted() -> None:
    rec = _Recorder()
    feed = rec.feed(TrackerConfig(filter="ekf"), "map")
    for t in range(3):
        assert feed.odometry(_odom(t, "odom")) is None
    feed.bearing(_bearing("c", 1.5), 0.0)
    feed.flush(None)
    assert rec.outputs == []
    assert feed.stats.drops["frame_mismatch"] == 3 and feed.stats.received["odometry"] == 3
    kind, key, text = rec.drops[0]
    assert (kind, key) == ("frame_mismatch", "frame_mismatch:frame")
    assert text.startswith("odometry dropped: odometry header.frame_id is 'odom', not the ")
    assert "world_frame 'map'" in text and "accept_any_odom_frame" in text
    assert len(feed.tracker.odometry) == 0
    feed.odometry(_odom(3, "map"))  # the right frame is used
    assert len(feed.tracker.odometry) == 1


def test_any_frame_is_accepted_without_a_frame_rule() -> None:
    rec = _Recorder()
    feed = rec.feed(TrackerConfig(filter="ekf"), None)
    for t in range(3):
        assert feed.odometry(_odom(t, "odom")) is not None
    feed.bearing(_bearing("c", 1.5), 0.0)
    assert len(rec.outputs) == 1 and "frame_mismatch" not in feed.stats.drops


def test_an_empty_world_frame_adopts_the_first_odometrys() -> None:
    """A robot's odometry in ``odom``, no parameter set: tracked in ``odom``, and odometry in
    another frame is dropped from then on, as if world_frame had been set."""
    rec = _Recorder()
    notices: list[tuple[str, str]] = []
    feed = rec.feed(TrackerConfig(filter="ekf"), "")
    feed.report.notice = lambda kind, text: notices.append((kind, text))
    assert feed.world_frame == ""
    assert feed.odometry(_odom(0, "")) is None  # nothing to adopt from an empty frame id
    assert "odometry header.frame_id is empty" in rec.drops[-1][2]
    for t in (1, 2, 3):
        assert feed.odometry(_odom(t, "odom")) is not None
    assert feed.world_frame == "odom"
    assert [k for k, _ in notices] == ["frame"] and "'odom' adopted" in notices[0][1]
    feed.bearing(_bearing("c", 2.5), 0.0)
    assert len(rec.outputs) == 1
    assert (
        messages.track_estimate_fields(rec.outputs[0], feed.world_frame)["header"]["frame_id"]
        == "odom"
    )
    assert feed.odometry(_odom(4, "map")) is None
    kind, _, text = rec.drops[-1]
    assert kind == "frame_mismatch"
    assert "'map', not the tracker's frame (from the first odometry) 'odom'" in text
    feed.reset(queues=True)  # the same robot: the frame stays
    assert feed.world_frame == "odom" and feed.odometry(_odom(5, "map")) is None
    feed.frame.configure("map", False)  # world_frame set at run time
    assert feed.world_frame == "map" and feed.odometry(_odom(6, "map")) is not None
    feed.frame.configure("", False)  # back to empty: adopt again
    assert feed.odometry(_odom(7, "odom")) is not None and feed.world_frame == "odom"


def test_accept_any_frame_still_names_the_outputs_by_the_first() -> None:
    rec = _Recorder()
    feed = TrackerFeed(
        Tracker(TrackerConfig(filter="ekf")),
        rec.outputs.append,
        lambda *a: None,
        frame=WorldFrame("", accept_any=True),
    )
    assert feed.odometry(_odom(0, "odom")) is not None
    assert feed.odometry(_odom(1, "map")) is not None
    assert feed.world_frame == "odom"


def test_a_hostile_frame_id_is_quoted_short() -> None:
    msg = _odom(0, "x" * 100_000)
    problem = conv.odometry_frame_problem(msg, "map")
    assert problem is not None and len(problem) < 300 and "'xxxx" in problem and "..." in problem


def test_the_feed_reports_contacts_that_expire_are_evicted_or_reset() -> None:
    rec = _Recorder()
    config = TrackerConfig(filter="ekf", contact_timeout=5.0, max_contacts=2, confirm_scans=3)
    feed = rec.feed(config, "map")
    for t in range(4):
        feed.odometry(_odom(t))
    feed.bearing(_bearing("a", 1.0), 0.0)
    feed.bearing(_bearing("b", 2.0), 0.0)
    feed.bearing(_bearing("c", 3.0), 0.0)  # full: the stalest unconfirmed (a) is evicted
    assert rec.gone == [[("a", "evicted")]]
    for t in range(4, 9):
        feed.odometry(_odom(t))  # t = 8: b's last bearing (2) is > 5 s old
    assert rec.gone[1:] == [[("b", "expired")]]
    assert feed.reset() == 1
    assert rec.gone[2:] == [[("c", "reset")]]
    assert feed.tracker.dropped == []


def test_a_time_jump_reports_its_contacts_as_reset() -> None:
    rec = _Recorder()
    feed = rec.feed(TrackerConfig(filter="ekf"), "map")
    for t in range(3):
        feed.odometry(_odom(t))
    feed.bearing(_bearing("a", 1.5), 0.0)
    feed.bearing(_bearing("b", 1.6), 0.0)
    for t in range(TrackerConfig().time_jump_confirm):  # the stamps jump back: reset
        feed.odometry(_odom(t - 100.0))
    assert feed.stats.time_jumps == 1
    assert rec.gone == [[("a", "reset"), ("b", "reset")]]
    picture = TacticalPicture("map")
    fields = picture.deleted([cid for cid, _ in rec.gone[0]], 900.0)
    assert len(fields["markers"]) == 2 * len(NAMESPACES)

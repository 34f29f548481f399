"""Geographic input and output without ROS: datums, the local ENU frame (pymap3d), fixes as
the ownship, latitude and longitude of the estimates, and the feed's ``ownship_source``."""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ppf_tma.core.datum import GeoPoint
from ppf_tma.core.sim_config import SimConfig
from ppf_tma.core.simulation import OdometryEvent, sim_events
from ppf_tma.core.tracking import OdometrySample, Tracker, TrackerConfig, TrackOutput
from ppf_tma.interface import conversions as conv
from ppf_tma.interface import messages
from ppf_tma.interface.feed import TrackerFeed
from ppf_tma.interface.feed_fixes import OwnshipFromFixes
from ppf_tma.interface.feed_inputs import FIX_FRAME, WorldFrame, read_fix
from ppf_tma.interface.geodesy import LocalFrame
from ppf_tma.interface.params import TrackerNodeOptions, sim_settings

DATUM = GeoPoint(43.0, 5.9, 0.0)
LOCAL = LocalFrame(DATUM)


def _ns(fields: Any) -> Any:
    if isinstance(fields, dict):
        return SimpleNamespace(**{k: _ns(v) for k, v in fields.items()})
    return fields


def _fix_msg(t: float, east: float, north: float, status: int = 0) -> Any:
    event = OdometryEvent(t, (east, 0.0, north, 0.0), 0.0)
    fields = messages.ownship_fix_fields(event, LOCAL, "gps")
    fields["status"]["status"] = status
    return _ns(fields)


def test_datum_spellings() -> None:
    assert GeoPoint.parse("") is None and GeoPoint.parse("  ") is None
    assert GeoPoint.parse("43.5, -5.25") == GeoPoint(43.5, -5.25, 0.0)
    assert GeoPoint.parse("43.5 -5.25 12") == GeoPoint(43.5, -5.25, 12.0)
    point = GeoPoint(-33.856784, 151.215297, 3.5)
    assert GeoPoint.parse(point.spelled()) == point
    with pytest.raises(ValueError, match=r"datum '43\.5' is not LAT, LON"):
        GeoPoint.parse("43.5")
    with pytest.raises(ValueError, match="latitude must be within"):
        GeoPoint.parse("95, 0")
    with pytest.raises(ValueError, match="datum"):
        TrackerNodeOptions(datum="north")
    with pytest.raises(ValueError, match="no ownship at all"):
        sim_settings({"publish_odometry": False})


def test_one_degree_of_latitude_is_111_km() -> None:
    """pymap3d's WGS84 ENU: a degree of latitude at 43.5 N is 111.10 km of meridian arc, whose
    chord's north component is 4 m less."""
    east, north, up = LOCAL.enu(44.0, 5.9, 0.0)
    assert east == pytest.approx(0.0, abs=1e-6)
    assert north == pytest.approx(111_098.0, abs=10.0)
    assert up < 0.0  # the earth curves away below the tangent plane


@settings(max_examples=60, deadline=None)
@given(st.floats(-100_000.0, 100_000.0), st.floats(-100_000.0, 100_000.0))
def test_estimates_go_back_to_where_the_fixes_came_from(east: float, north: float) -> None:
    """A point at sea level (the datum's altitude) -> local (east, north), up dropped -> its
    latitude and longitude again: within a millimetre within 100 km of the datum."""
    lat, lon, alt = LOCAL.geodetic(east, north)
    assert alt == pytest.approx(DATUM.altitude_m, abs=1e-4)
    e, n, _ = LOCAL.enu(lat, lon, 0.0)
    assert math.hypot(e - east, n - north) < 1e-3
    lat2, lon2, _ = LOCAL.geodetic(e, n)
    assert (lat2, lon2) == pytest.approx((lat, lon), abs=1e-9)


def test_fixes_give_the_ownship_its_velocity_and_course() -> None:
    fixes = OwnshipFromFixes(max_odom_age_s=2.0)
    first = fixes.sample(conv.geo_fix(_fix_msg(100.0, 0.0, 0.0)), LOCAL)
    assert isinstance(first, OdometrySample) and first.ownship[1] == first.ownship[3] == 0.0
    second = fixes.sample(conv.geo_fix(_fix_msg(101.0, 3.0, 4.0)), LOCAL)
    assert isinstance(second, OdometrySample)
    np.testing.assert_allclose(second.ownship, [3.0, 3.0, 4.0, 4.0], atol=1e-6)
    assert second.heading_rad == pytest.approx(math.atan2(3.0, 4.0))  # course over ground
    stale = fixes.sample(conv.geo_fix(_fix_msg(101.0, 3.0, 4.0)), LOCAL)
    assert not isinstance(stale, OdometrySample) and stale.kind == "fix"
    # odometry given too: its velocity and heading, not the fixes'
    fixes.motion(OdometrySample(101.5, (0.0, -1.0, 0.0, 0.5), 2.0))
    third = fixes.sample(conv.geo_fix(_fix_msg(102.0, 6.0, 8.0)), LOCAL)
    assert isinstance(third, OdometrySample)
    assert (third.ownship[1], third.ownship[3], third.heading_rad) == (-1.0, 0.5, 2.0)
    far = fixes.sample(conv.geo_fix(_fix_msg(110.0, 30.0, 8.0)), LOCAL)  # odometry too old
    assert isinstance(far, OdometrySample) and far.ownship[1] == pytest.approx(3.0)


def test_a_receiver_without_a_fix_is_dropped_with_its_reason() -> None:
    dropped = read_fix(_fix_msg(100.0, 0.0, 0.0, status=-1))
    assert not isinstance(dropped, conv.GeoFix) and dropped.kind == "no_fix"
    msg = _fix_msg(100.0, 0.0, 0.0)
    msg.latitude = math.nan
    bad = read_fix(msg)
    assert not isinstance(bad, conv.GeoFix) and "latitude must be finite" in bad.reason


class _Run:
    def __init__(self, **kwargs: Any) -> None:
        self.outputs: list[TrackOutput] = []
        self.notices: list[tuple[str, str]] = []
        self.feed = TrackerFeed(
            Tracker(TrackerConfig(filter="ekf", likelihood="gaussian", gate_sigma=0.0)),
            self.outputs.append,
            lambda *a: None,
            notice=lambda kind, text: self.notices.append((kind, text)),
            frame=WorldFrame(),
            **kwargs,
        )

    def sim(self, config: SimConfig) -> None:
        """Feed the sim's messages as the node gets them."""
        from ppf_tma.bag.simbag import sim_messages

        for topic, _, stamp_s, fields in sim_messages(config, clock=False):
            msg = _ns(fields)
            if topic == "/ownship/odom":
                self.feed.odometry(msg)
            elif topic == "/ownship/fix":
                self.feed.fix(msg)
            elif topic == "/bearing":
                self.feed.bearing(msg, stamp_s)
        self.feed.flush(None)


def _states(outputs: list[TrackOutput]) -> np.ndarray:
    return np.array([o.state for o in outputs])


def test_fixes_only_track_as_the_odometry_does() -> None:
    """The same scenario with odometry and with fixes only (exact fixes, WGS84 at a datum):
    the same estimates within a millimetre, and every estimate has a latitude and longitude
    that lie where its ENU position is."""
    odometry, fixes = _Run(), _Run()
    odometry.sim(SimConfig(seed=0))
    fixes.sim(SimConfig(seed=0, datum="43.0, 5.9", publish_odometry=False))
    assert len(fixes.outputs) == len(odometry.outputs) == 49
    np.testing.assert_allclose(_states(fixes.outputs), _states(odometry.outputs), atol=1e-3)
    assert fixes.feed.world_frame == FIX_FRAME and fixes.feed.geo is not None
    datum = fixes.feed.geo.datum  # the first fix's point: the sim's datum, the ownship at 0, 0
    assert (datum.latitude_deg, datum.longitude_deg) == pytest.approx((43.0, 5.9), abs=1e-9)
    kinds = [k for k, _ in fixes.notices]
    assert kinds[:2] == ["datum", "ownship"]  # the first fix: the datum, then the switch
    est = messages.track_estimate_fields(fixes.outputs[-1], FIX_FRAME, fixes.feed.geo)
    lat, lon, _ = fixes.feed.geo.geodetic(est["state"][0], est["state"][2])
    assert (est["latitude"], est["longitude"]) == (lat, lon)
    nan = messages.track_estimate_fields(odometry.outputs[-1], "map", odometry.feed.geo)
    assert math.isnan(nan["latitude"]) and math.isnan(nan["longitude"])  # no datum


def test_auto_switches_to_the_fixes_and_resets_once() -> None:
    """Odometry and fixes (the odometry first at every instant): the tracker starts on the
    odometry, the first fix switches the positions to the fixes (a reset: nothing was tracked
    yet) and the velocity and heading stay the odometry's."""
    run = _Run()
    run.sim(SimConfig(seed=0, datum="43.0, 5.9"))
    assert run.feed.from_fixes and len(run.outputs) == 49
    (switch,) = [t for k, t in run.notices if k == "ownship"]
    assert "tracker reset (0 contact(s) dropped)" in switch
    assert run.feed.stats.time_jumps == 0


def test_ownship_source_odometry_ignores_the_fixes_but_a_datum_gives_latitudes() -> None:
    run = _Run(ownship_source="odometry", datum=DATUM)
    run.sim(SimConfig(seed=0, datum="43.0, 5.9"))
    assert not run.feed.from_fixes and run.feed.world_frame == "map"
    assert run.feed.stats.received["fix"] == 1921 and len(run.outputs) == 49
    est = messages.track_estimate_fields(run.outputs[-1], "map", run.feed.geo)
    assert math.isfinite(est["latitude"]) and 42.9 < est["latitude"] < 43.2


def test_track_fix_carries_the_position_and_its_covariance() -> None:
    run = _Run()
    run.sim(SimConfig(seed=0, datum="43.0, 5.9", publish_odometry=False))
    out = run.outputs[-1]
    fix = messages.track_fix_fields(out, LOCAL)
    assert fix["header"]["frame_id"] == out.contact_id
    assert (fix["latitude"], fix["longitude"]) == LOCAL.geodetic(out.state[0], out.state[2])[:2]
    cov = np.array(fix["position_covariance"]).reshape(3, 3)
    np.testing.assert_allclose(cov[:2, :2], out.covariance[np.ix_([0, 2], [0, 2])])
    assert cov[2, 2] == messages.UNKNOWN_VARIANCE
    assert fix["position_covariance_type"] == messages.COVARIANCE_TYPE_KNOWN
    assert math.isnan(fix["altitude"])


def test_the_sims_fixes_are_its_odometry_in_wgs84() -> None:
    config = SimConfig(seed=0, datum="43.0, 5.9")
    odom = [e for e in sim_events(config) if isinstance(e, OdometryEvent)]
    for event in odom[::200]:
        fix = messages.ownship_fix_fields(event, LOCAL, "base_link")
        east, north, _ = LOCAL.enu(fix["latitude"], fix["longitude"], fix["altitude"])
        assert (east, north) == pytest.approx((event.ownship[0], event.ownship[2]), abs=1e-6)

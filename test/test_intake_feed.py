"""The node's ROS-free machinery: fair intake, drop counting, time jumps, diagnostics."""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Any

import numpy as np
from helpers.configs import PPF

from ppf_tma.core.tracking import BearingInput, Tracker, TrackerConfig, TrackOutput
from ppf_tma.interface import messages
from ppf_tma.interface.diagnostics import (
    ERROR,
    OK,
    WARN,
    DiagnosticLimits,
    DiagnosticsReport,
    status_prefix,
)
from ppf_tma.interface.feed import TrackerFeed
from ppf_tma.interface.intake import RATE_BURST_S, BearingIntake, RateLimiter
from ppf_tma.interface.shards import Shard

T0 = 1_000.0


def _b(cid: str, t: float) -> BearingInput:
    return BearingInput(T0 + t, cid, 1.0)


def _ns(fields: Any) -> Any:
    if isinstance(fields, dict):
        return SimpleNamespace(**{k: _ns(v) for k, v in fields.items()})
    return fields


def _bearing_msg(cid: str, t: float) -> Any:
    stamp = {"sec": int(T0 + t), "nanosec": round((T0 + t) % 1 * 1e9)}
    return _ns(
        {
            "header": {"stamp": stamp, "frame_id": "b"},
            "contact_id": cid,
            "bearing": 1.0,
            "sigma": 0.0,
            "reference": 0,
        }
    )


def _odom_msg(t: float) -> Any:
    from ppf_tma.core.simulation import OdometryEvent

    event = OdometryEvent(T0 + t, (0.0, 1.0, 0.0, 0.0), 0.0)
    return _ns(messages.sim_odometry_fields(event, "m", "b"))


def test_round_robin_serves_every_contact_once_per_round() -> None:
    tracked = {"a", "b"}
    intake = BearingIntake(10, 10, 0.0, tracked.__contains__)
    for k in range(5):
        intake.push(_b("a", k), 0.0)
    intake.push(_b("b", 0.5), 0.0)
    order = []
    while (b := intake.pop()) is not None:
        order.append(b.contact_id)
    assert order == ["a", "b", "a", "a", "a", "a"] and len(intake) == 0


def test_full_queues_keep_the_newest_and_say_what_they_dropped() -> None:
    intake = BearingIntake(3, 2, 0.0, lambda cid: cid == "a")
    drops = [d for k in range(5) for d in intake.push(_b("a", k), 0.0)]
    assert [(why, b.time_s - T0) for why, b in drops] == [
        ("queue_full", 0.0),
        ("queue_full", 1.0),
    ]
    new_drops = [d for k in range(3) for d in intake.push(_b(f"n{k}", k), 0.0)]
    assert [(why, b.contact_id) for why, b in new_drops] == [("new_contact_queue_full", "n0")]
    assert len(intake) == 5


def test_rate_limit_per_contact_with_bounded_state() -> None:
    limiter = RateLimiter(2.0, max_keys=10)
    allowed = [limiter.allow("storm", 0.001 * i) for i in range(100)]
    burst = int(2.0 * RATE_BURST_S)
    assert sum(allowed) == burst  # a burst of RATE_BURST_S seconds' worth, then 2 per second
    assert limiter.allow("storm", 0.6) is True  # a token back after 0.5 s
    assert limiter.allow("storm", 0.6) is False
    assert all(limiter.allow(f"id{i}", 0.0) for i in range(1000))
    assert len(limiter) == 10
    assert all(RateLimiter(0.0).allow("x", 0.0) for _ in range(100))


def test_a_newly_tracked_contact_moves_its_bearings_out_of_the_shared_queue() -> None:
    tracked: set[str] = set()
    intake = BearingIntake(2, 100, 0.0, tracked.__contains__)
    for k in range(4):
        intake.push(_b("s", k), 0.0)
    intake.push(_b("v", 0.5), 0.0)
    first = intake.pop()
    assert first is not None and first.contact_id == "s"
    tracked.add("s")
    drops = intake.push(_b("s", 4), 0.0)
    assert [b.time_s - T0 for _, b in drops] == [1.0, 2.0]  # own queue keeps the newest two
    rest = []
    while (b := intake.pop()) is not None:
        rest.append((b.contact_id, b.time_s - T0))
    assert sorted(rest) == [("s", 3.0), ("s", 4.0), ("v", 0.5)]


def test_take_newer_than_splits_the_timelines() -> None:
    intake = BearingIntake(10, 10, 0.0, lambda cid: True)
    for t in (100.0, 5.0, 101.0, 6.0):
        intake.push(_b("a" if t > 50 else "b", t), 0.0)
    old = intake.take_newer_than(T0 + 50.0)
    assert [b.time_s - T0 for b in old] == [100.0, 101.0] and len(intake) == 2


def _feed(**config: Any) -> tuple[TrackerFeed, list[TrackOutput], list[tuple[str, str]]]:
    tracker = Tracker(TrackerConfig(**PPF, particles=50, **config))
    outputs: list[TrackOutput] = []
    notices: list[tuple[str, str]] = []

    def notice(kind: str, text: str) -> None:
        if kind != "frame":  # the world frame adopted from the first odometry: not counted here
            notices.append((kind, text))

    intake = BearingIntake(10, 100, 0.0, lambda cid: tracker.scans_of(cid) > 0)
    feed = TrackerFeed(
        tracker, outputs.append, lambda kind, key, text: None, notice=notice, intake=intake
    )
    return feed, outputs, notices


def test_odometry_jumping_back_resets_after_the_old_timeline_bearings() -> None:
    feed, outputs, notices = _feed()
    for k in range(100, 111):
        feed.odometry(_odom_msg(float(k)))
    feed.enqueue(_bearing_msg("a", 109.0), 0.0)  # old timeline, still queued
    feed.odometry(_odom_msg(0.0))  # the replay starts again
    feed.enqueue(_bearing_msg("a", 0.0), 0.0)
    feed.odometry(_odom_msg(1.0))
    assert feed.work(math.inf) is False  # the bearing waits for the jump's agreement
    assert [o.time_s - T0 for o in outputs] == [109.0] and feed.stats.time_jumps == 0
    feed.odometry(_odom_msg(2.0))  # time_jump_confirm = 3 samples agree: reset
    assert [(o.time_s - T0, o.scans) for o in outputs] == [(109.0, 1), (0.0, 1)]
    assert feed.stats.time_jumps == 1 and notices[0][0] == "time_jump"
    assert "jumped back by 110.000 s" in notices[0][1]
    small, _, _ = _feed()
    small.odometry(_odom_msg(10.0))
    small.odometry(_odom_msg(9.5))  # out of order by less than the threshold: dropped
    assert small.stats.time_jumps == 0 and small.stats.drops["odometry"] == 1


def test_drops_are_counted_by_reason_and_contact() -> None:
    feed, outputs, _ = _feed(max_contact_id_bytes=8)
    for k in range(3):
        feed.odometry(_odom_msg(float(k)))
    feed.enqueue(_bearing_msg("x" * 100, 1.0), 0.0)
    feed.enqueue(_bearing_msg("a", 1.0), 0.0)
    feed.work(math.inf)
    feed.enqueue(_bearing_msg("a", 0.5), 0.0)  # stale
    feed.work(math.inf)
    assert feed.stats.drops == {"invalid": 1, "stale": 1}
    assert feed.stats.contacts["a"].drops == {"stale": 1} and len(outputs) == 1
    feed.reset()
    assert feed.stats.contacts == {}


def _report(stats_feed: TrackerFeed, now: float, backlog: int = 0) -> list[dict[str, Any]]:
    report = DiagnosticsReport("tracker", DiagnosticLimits())
    scans = {c: stats_feed.tracker.scans_of(c) for c in stats_feed.tracker.contacts}
    statuses: list[dict[str, Any]] = report(stats_feed.stats, scans, backlog, now, 1.0)["status"]
    return statuses


def test_status_names_carry_the_namespace() -> None:
    """Two trackers in two namespaces publish distinct status names on /diagnostics."""
    assert status_prefix("/tracker") == "tracker"  # the root namespace: as before
    assert status_prefix("/a/tracker") == "a/tracker"
    feed, _, _ = _feed()
    feed.enqueue(_bearing_msg("c", 0.5), 0.0)
    scans = {"c": 1}
    names = []
    for fqn in ("/a/tracker", "/b/tracker"):
        report = DiagnosticsReport(status_prefix(fqn), DiagnosticLimits())
        statuses = report(feed.stats, scans, 0, 1.0, 1.0)["status"]
        names += [s["name"] for s in statuses]
        assert {s["hardware_id"] for s in statuses} == {fqn[1:]}
    assert names == [
        "a/tracker: node",
        "a/tracker: contact c",
        "b/tracker: node",
        "b/tracker: contact c",
    ]


def test_diagnostics_levels_follow_the_thresholds() -> None:
    feed, _, _ = _feed()
    [node] = _report(feed, 0.0)
    assert node["level"] == bytes([WARN]) and "no odometry" in node["message"]
    feed.clock = lambda: 100.0
    feed.odometry(_odom_msg(0.0))
    feed.odometry(_odom_msg(1.0))
    feed.enqueue(_bearing_msg("a", 0.5), 100.0)
    feed.work(math.inf)
    node, contact = _report(feed, 101.0)
    assert node["level"] == bytes([OK]) and contact["level"] == bytes([OK])
    assert contact["name"] == "tracker: contact a"
    values = {kv["key"]: kv["value"] for kv in contact["values"]}
    assert values["scans"] == "1" and float(values["position sigma m"]) > 0
    node, contact = _report(feed, 100.0 + 11.0, backlog=500)
    assert node["level"] == bytes([ERROR]) and "odometry 11.0 s old" in node["message"]
    assert "500 bearings queued" in node["message"]
    node, contact = _report(feed, 100.0 + 200.0)
    assert contact["level"] == bytes([WARN]) and "last estimate" in contact["message"]


def test_report_counts_drops_of_the_last_period_only() -> None:
    feed, _, _ = _feed()
    report = DiagnosticsReport("tracker", DiagnosticLimits())
    feed.stats.last_odometry_s = 0.0
    feed.stats.drop("rate_limited", count=5)
    report(feed.stats, {}, 0, 0.5, 1.0)
    feed.stats.drop("rate_limited", count=3)
    [node] = report(feed.stats, {}, 0, 1.5, 2.0)["status"]
    assert node["level"] == bytes([WARN]) and "rate_limited=3" in node["message"]
    values = {kv["key"]: kv["value"] for kv in node["values"]}
    assert values["dropped rate_limited"] == "8"
    feed.stats.last_odometry_s = 2.0
    [calm] = report(feed.stats, {}, 0, 2.5, 3.0)["status"]
    assert calm["level"] == bytes([OK])


def test_pointcloud_is_the_structured_array_bytes() -> None:
    out = TrackOutput(
        time_s=5.0,
        contact_id="c",
        filter="ppf",
        state=np.zeros(4),
        covariance=np.eye(4),
        range_m=1.0,
        bearing_rad=0.0,
        course_rad=0.0,
        speed_mps=0.0,
        particles=np.array([[1.0, 0.0, 2.0, 0.0], [3.0, 0.0, 4.0, 0.0]]),
        particle_count=2,
        scans=1,
        valid=True,
        status="tracking",
        particle_weights=np.array([0.25, 1.0]),
    )
    fields = messages.pointcloud_fields(out, "map")
    assert (fields["width"], fields["point_step"], fields["row_step"]) == (2, 16, 32)
    points = np.frombuffer(fields["data"], dtype=messages.POINT_DTYPE)
    np.testing.assert_array_equal(points["x"], [1.0, 3.0])
    np.testing.assert_array_equal(points["y"], [2.0, 4.0])
    np.testing.assert_array_equal(points["weight"], [0.25, 1.0])
    assert [f["name"] for f in fields["fields"]] == ["x", "y", "z", "weight"]


def test_statistics_of_dropped_contacts_are_forgotten() -> None:
    feed, _, _ = _feed(contact_timeout=5.0, odom_buffer_s=1000.0)
    for k in range(30):
        feed.odometry(_odom_msg(float(k)))
    for k in range(20):  # each new id expires the ones 5 s older (on the bearing path too)
        feed.enqueue(_bearing_msg(f"junk{k}", float(k)), 0.0)
        feed.work(math.inf)
    assert len(feed.stats.contacts) <= 7 and set(feed.stats.contacts) <= set(feed.tracker.contacts)


def test_diagnostics_list_at_most_max_contacts_worst_first() -> None:
    feed, _, _ = _feed()
    feed.clock = lambda: 0.0
    for k in range(3):
        feed.odometry(_odom_msg(float(k)))
    for cid in ("a", "b", "c"):
        feed.enqueue(_bearing_msg(cid, 1.0), 0.0)
    feed.work(math.inf)
    feed.stats.contacts["c"].valid = False
    report = DiagnosticsReport("tracker", DiagnosticLimits(max_contacts=2))
    scans = {c: 1 for c in feed.tracker.contacts}
    node, *contacts = report(feed.stats, scans, 0, 1.0, 1.0)["status"]
    assert [s["name"] for s in contacts] == ["tracker: contact c", "tracker: contact a"]
    assert {kv["key"]: kv["value"] for kv in node["values"]}["contacts not listed"] == "1"


def test_a_clock_jump_resets_at_the_first_input_of_the_new_timeline() -> None:
    """The last messages of the old timeline may come after the clock's jump: they are
    tracked as usual, and the reset waits for the first input stamped near the new time."""
    feed, outputs, notices = _feed()
    for k in range(100, 111):
        feed.odometry(_odom_msg(float(k)))
    feed.clock_jumped(T0 + 0.0, "the ROS clock jumped back by 110.000 s")
    feed.odometry(_odom_msg(111.0))  # still the old timeline
    feed.enqueue(_bearing_msg("a", 110.5), 0.0)
    feed.work(math.inf)
    assert [o.scans for o in outputs] == [1] and feed.stats.time_jumps == 0
    feed.enqueue(_bearing_msg("a", 0.0), 0.0)  # the new timeline: its bearing came first
    feed.work(math.inf)
    assert feed.stats.time_jumps == 1 and "jumped back by 110.000 s" in notices[0][1]
    feed.odometry(_odom_msg(0.0))  # releases the held bearing
    assert [(o.time_s - T0, o.scans) for o in outputs] == [(110.5, 1), (0.0, 1)]


def test_a_clock_jump_heard_after_the_odometry_jumped_resets_once() -> None:
    """DDS may deliver the new timeline's odometry before its /clock: the odometry's stamps
    reset the tracker, and the clock's jump that follows is the same jump (a second reset
    dropped the new pass's contact after one estimate in a looping replay)."""
    feed, outputs, notices = _feed()
    for k in range(100, 111):
        feed.odometry(_odom_msg(float(k)))
    for t in (0.0, 0.2, 0.4):  # the new timeline's odometry first: reset (3 samples agree)
        feed.odometry(_odom_msg(t))
    assert feed.stats.time_jumps == 1
    feed.clock_jumped(T0 + 0.5, "the ROS clock jumped back by 110.000 s")
    for k in range(1, 4):
        feed.odometry(_odom_msg(float(k)))
        feed.enqueue(_bearing_msg("a", float(k) - 0.5), 0.0)
        feed.work(math.inf)
    assert feed.stats.time_jumps == 1, notices
    assert [o.scans for o in outputs] == [1, 2, 3]


def test_bearings_of_other_shards_are_ignored_and_reported() -> None:
    tracker = Tracker(TrackerConfig(**PPF, particles=50))
    outputs: list[TrackOutput] = []
    shard = Shard(0, 2)
    intake = BearingIntake(10, 100, 0.0, lambda cid: tracker.scans_of(cid) > 0)
    feed = TrackerFeed(
        tracker, outputs.append, lambda kind, key, text: None, intake=intake, shard=shard
    )
    for k in range(3):
        feed.odometry(_odom_msg(float(k)))
    ids = [f"c{i}" for i in range(20)]
    for cid in ids:
        feed.enqueue(_bearing_msg(cid, 1.0), 0.0)
    feed.work(math.inf)
    mine = sorted(cid for cid in ids if shard.owns(cid))
    assert 0 < len(mine) < len(ids)
    assert sorted(tracker.contacts) == mine and len(outputs) == len(mine)
    (node,) = [s for s in _report(feed, 1.0) if s["name"] == "tracker: node"]
    values = {v["key"]: v["value"] for v in node["values"]}
    assert values["bearings of other shards"] == str(len(ids) - len(mine))


def test_a_backlog_taken_in_one_burst_is_not_rate_limited_but_a_flood_is() -> None:
    """A sensor at 10 Hz whose bearings a busy node takes out of DDS in one burst after 2.5 s
    (25 at once) is within its 20 Hz: none dropped (before: the bucket held one second's
    rate, 20, and 5 were dropped as rate_limited); a sustained flood still gets 20 Hz."""
    limiter = RateLimiter(20.0)
    assert limiter.allow("a", 0.0)
    assert all(limiter.allow("a", 2.5) for _ in range(25))
    flood = RateLimiter(20.0)
    allowed = sum(flood.allow("f", k / 2000.0) for k in range(20_000))  # 2 kHz for 10 s
    assert 20 * 10 <= allowed <= 20 * 10 + 20 * RATE_BURST_S + 1

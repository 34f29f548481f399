"""Reliability, ROS-free: the memory budget and each filter's memory estimate, the reorder
window of several sensors, the rate limit per sensor, odometry timelines that need
agreement, the bounded odometry buffer."""

from __future__ import annotations

import math
import tracemalloc
from dataclasses import replace
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
from helpers.configs import PPF

from ppf_tma.core.filters import FILTERS, BearingFilter, make_filter
from ppf_tma.core.filters.config import MLEOptions
from ppf_tma.core.tracking import (
    BearingInput,
    OdometryBuffer,
    OdometrySample,
    Rejection,
    Tracker,
    TrackerConfig,
    TrackOutput,
)
from ppf_tma.core.tracking.memory import MB, contact_bytes, filters_room_bytes, megabytes
from ppf_tma.core.tracking.timeline import BACK, CONTINUE, HELD, TimelineGuard
from ppf_tma.interface import messages
from ppf_tma.interface.feed import TrackerFeed
from ppf_tma.interface.intake import BearingIntake
from ppf_tma.interface.params import ConfigError, tracker_settings
from ppf_tma.interface.reorder import ReorderBuffer

T0 = 1_000.0


def _odom(t: float, x: float = 0.0) -> OdometrySample:
    return OdometrySample(T0 + t, (x, 1.0, 0.0, 0.0), 0.0)


def _b(cid: str, t: float, sensor: str = "bow", z: float = 1.0) -> BearingInput:
    return BearingInput(T0 + t, cid, z, 0.0, 0, sensor)


# -- memory ------------------------------------------------------------------------------------


def _peak_bytes(name: str, particles: int, runs: int, **options: Any) -> tuple[int, int]:
    config = TrackerConfig(filter=name, particles=particles, **options).filter_config()
    rngs = [np.random.default_rng(i) for i in range(runs)]
    own = np.array([0.0, 2.0, 0.0, 0.0])
    warm = make_filter(name, config, rngs)  # first calls allocate numpy's own caches
    warm.initialise(0.5, own, 0.0, with_covariance=True)
    warm.step(0.5, own, 1.0, with_covariance=True)
    del warm
    tracemalloc.start()
    try:
        flt = make_filter(name, config, rngs)
        flt.initialise(0.5, own, 0.0, with_covariance=True)
        for k in range(1, 4):
            flt.step(
                0.5 + 1e-3 * k, own + np.array([2.0 * k, 0, 0, 0]), float(k), with_covariance=True
            )
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    return peak, FILTERS[name].memory_bytes(config, runs)


@pytest.mark.parametrize("name", sorted(FILTERS))
@pytest.mark.parametrize(("particles", "runs"), [(1000, 1), (4096, 3), (30_000, 1), (30_000, 3)])
def test_every_filter_states_an_upper_bound_of_its_memory(
    name: str, particles: int, runs: int
) -> None:
    """``memory_bytes`` bounds the peak that tracemalloc sees over an initialisation and
    three steps (every option that allocates more: transition weighting, max-entropy
    sampling), and is not wildly above it for the particle filters."""
    options = (
        {"transition_weighting": True, "init_sampling": "max_entropy"} if name == "ppf" else {}
    )
    peak, estimate = _peak_bytes(name, particles, runs, **options)
    assert peak <= estimate, (peak, estimate)
    if (
        FILTERS[name].memory_bytes(replace(TrackerConfig().filter_config(), particles=2))
        > (FILTERS[name].memory_bytes(replace(TrackerConfig().filter_config(), particles=1)))
        and particles * runs >= 30_000
    ):
        assert estimate <= 1.5 * peak, (peak, estimate)


@pytest.mark.parametrize(("window", "restarts", "runs"), [(120, 2, 1), (120, 0, 3), (300, 6, 1)])
def test_the_batch_estimators_memory_bounds_its_peak_over_a_full_window(
    window: int, restarts: int, runs: int
) -> None:
    """``mle`` grows with its window: the estimate bounds the peak over a window filled and
    folded (``window + window // 8`` scans), and is within twice it (without leg-change
    detection, whose searches test_core_mle_legs bounds)."""
    config = replace(
        TrackerConfig(filter="mle", leg_threshold=0.0).filter_config(),
        mle=MLEOptions(window_scans=window, restarts=restarts),
    )
    rngs = [np.random.default_rng(i) for i in range(runs)]

    def track(scans: int) -> None:
        flt = make_filter("mle", config, rngs)
        own = np.array([0.0, 2.0, 0.0, 0.0])
        flt.initialise(0.5, own, 0.0, with_covariance=True)
        for k in range(1, scans):
            own = np.array([2.0 * k, 2.0, 100.0 * math.sin(k / 50.0), 0.0])
            z = math.atan2(5000.0 - own[0], 8000.0 - own[2]) + 0.01 * math.sin(k)
            flt.step(z, own, float(k), with_covariance=True)

    track(5)  # numpy's caches
    tracemalloc.start()
    try:
        track(window + window // 8 + 5)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    estimate = FILTERS["mle"].memory_bytes(config, runs)
    assert peak <= estimate <= 2 * peak, (peak, estimate)


def test_every_filter_class_states_its_memory() -> None:
    for cls in FILTERS.values():
        assert cls.memory_bytes is not BearingFilter.memory_bytes
        assert cls.memory_bytes(TrackerConfig().filter_config()) > 0
    with pytest.raises(NotImplementedError, match="memory_bytes"):
        BearingFilter.memory_bytes(TrackerConfig().filter_config())


def test_a_configuration_past_the_budget_is_refused_with_the_arithmetic() -> None:
    with pytest.raises(ConfigError) as err:
        tracker_settings({"filter": "ppf", "particles": 10_000_000})
    text = str(err.value)
    assert "memory_budget_mb = 2048 MB is too small" in text
    assert "max_contacts = 64 contacts (ppf, particles = 10000000): 64 x 2441.7 MB" in text
    hint = int(text.split("particles <= ")[1].split()[0])
    tracker_settings({"filter": "ppf", "particles": hint})  # the hint fits ...
    with pytest.raises(ConfigError):
        tracker_settings(
            {"filter": "ppf", "particles": hint + 1}
        )  # ... and is the largest that does
    contacts = tracker_settings({"filter": "ppf", "particles": 1_000_000, "max_contacts": 4})[0]
    assert contacts.max_contacts == 4
    with pytest.raises(ConfigError, match="max_contacts <= 1 fits"):
        tracker_settings(
            {"filter": "ppf", "particles": 1_000_000, "max_contacts": 4, "memory_budget_mb": 400}
        )
    with pytest.raises(ConfigError, match="odometry"):
        tracker_settings({"odom_buffer_s": 86_400.0})  # 1 kHz for a day: 24 GB
    assert tracker_settings({"odom_buffer_s": 86_400.0, "memory_budget_mb": 30_000})


def test_a_new_contact_past_the_budget_evicts_unconfirmed_ones_then_is_refused() -> None:
    config = TrackerConfig(**PPF, particles=20_000, memory_budget_mb=30, odom_buffer_s=10.0)
    tracker = Tracker(config)
    room = filters_room_bytes(config, 0)
    each = contact_bytes("ppf", config.filter_config())
    fits = room // each
    assert 2 <= fits < 8, fits
    for k in range(5):
        tracker.add_odometry(_odom(float(k)))
    for i in range(fits):  # confirmed contacts (3 bearings each)
        for k in range(3):
            assert isinstance(tracker.process_bearing(_b(f"c{i}", k + 0.5))[0], TrackOutput)
    assert tracker.memory_used == fits * each
    refused = tracker.process_bearing(_b("late", 3.5))[0]
    assert isinstance(refused, Rejection) and refused.kind == "memory_budget", refused
    assert f"needs {megabytes(each)}" in refused.reason
    assert "memory_budget_mb = 30 MB" in refused.reason
    tracker.reconfigure(replace(config, particles=5_000))  # smaller filters fit again
    assert isinstance(tracker.process_bearing(_b("small", 3.5))[0], TrackOutput)
    tracker.reconfigure(config)
    tracker.expire(T0 + 1e6)  # every contact expires: its memory is given back
    assert tracker.contacts == () and tracker.memory_used == 0
    one = Tracker(replace(config, memory_budget_mb=16, particles=60_000))
    one.add_odometry(_odom(0.0))
    assert isinstance(one.process_bearing(_b("a", 0.0))[0], Rejection)


def test_an_unconfirmed_contact_gives_its_memory_to_a_new_one() -> None:
    config = TrackerConfig(**PPF, particles=20_000, memory_budget_mb=30, odom_buffer_s=10.0)
    tracker = Tracker(config)
    fits = filters_room_bytes(config, 0) // contact_bytes("ppf", config.filter_config())
    for k in range(3):
        tracker.add_odometry(_odom(float(k)))
    for i in range(fits):
        tracker.process_bearing(_b(f"junk{i}", 0.0))
    out = tracker.process_bearing(_b("real", 0.5))[0]
    assert isinstance(out, TrackOutput)
    assert tracker.dropped == [("junk0", "evicted")] and len(tracker.contacts) == fits


def test_a_tentative_contact_counts_its_filter_when_initiation_makes_it() -> None:
    """``init_scans = 3``: a tentative contact holds bearings, not a filter; its filter is
    counted at initiation; a contact that could not fit even after evictions is refused at its
    first bearing; one admitted while there was room, whose initiation finds the budget full
    of confirmed contacts, is dropped with its held bearings (each ``memory_budget``), and at
    initiation an unconfirmed contact holding a filter is evicted for it (a tentative one
    holds no filter and is kept)."""
    config = TrackerConfig(**PPF, particles=20_000, memory_budget_mb=30, odom_buffer_s=10.0)
    config = replace(config, init_scans=3, confirm_scans=4)
    tracker = Tracker(config)
    each = contact_bytes("ppf", config.filter_config())
    fits = filters_room_bytes(config, 0) // each
    assert 2 <= fits < 8, fits
    for k in range(8):
        tracker.add_odometry(_odom(float(k)))

    def feed(cid: str, times: list[float]) -> list[Any]:
        return [r for t in times for r in tracker.process_bearing(_b(cid, t))]

    assert feed("c0", [0.1, 0.2]) == [] and tracker.memory_used == 0  # tentative
    assert [type(r) for r in feed("c0", [0.3])] == [TrackOutput] * 3
    assert tracker.memory_used == each
    for i in range(1, fits - 1):  # confirmed (4 bearings)
        assert len(feed(f"c{i}", [0.1, 0.2, 0.3, 0.4])) == 3 + 1
    assert [type(r) for r in feed("c0", [0.4])] == [TrackOutput]  # c0 confirmed too
    assert feed("x", [1.0]) == [] and feed("y", [1.0]) == []  # one filter fits: both admitted
    assert len(feed("x", [1.1, 1.2, 1.3])) == 3 + 1  # x initiated (and confirmed): full now
    assert tracker.memory_used == fits * each
    refused = feed("y", [1.1, 1.2])
    assert [r.kind for r in refused] == ["memory_budget"] * 3, refused
    assert "y" not in tracker.contacts and tracker.memory_used == fits * each
    first = feed("z", [1.5])  # no room even after evictions: refused at its first bearing
    assert [r.kind for r in first] == ["memory_budget"] and "z" not in tracker.contacts
    # an unconfirmed contact with a filter (3 bearings of 4) gives way at an initiation
    tracker.expire(T0 + 1e6)
    assert tracker.memory_used == 0
    for k in range(8):
        tracker.add_odometry(_odom(1e6 + k))
    for i in range(fits):
        assert len(feed(f"u{i}", [1e6 + 0.1 * (i + 1), 1e6 + 1.0, 1e6 + 2.0])) == 3
    tracker.dropped.clear()
    assert feed("t", [1e6 + 3.0]) == [] and feed("new", [1e6 + 3.0, 1e6 + 3.1]) == []
    assert [type(r) for r in feed("new", [1e6 + 3.2])] == [TrackOutput] * 3
    assert tracker.dropped == [("u0", "evicted")], tracker.dropped  # "t" holds no filter
    assert "t" in tracker.contacts and tracker.memory_used == fits * each


def test_the_odometry_buffer_keeps_at_most_max_samples() -> None:
    buf = OdometryBuffer(2.0, 1e6, max_samples=100)
    for k in range(10_000):
        assert buf.add(_odom(k * 1e-3)) is None
    assert len(buf) == 100 and buf._times.shape[0] <= 4 * 100
    assert buf.at(T0 + 9.9995) is not None


# -- the reorder window ------------------------------------------------------------------------


def test_one_sensor_goes_through_and_a_second_one_starts_the_window() -> None:
    window = ReorderBuffer(0.5, 100, sensor_memory_s=60.0)
    assert window.push(_b("a", 1.0), 0.0) == [(_b("a", 1.0), 0.0)]  # one sensor: at once
    assert window.push(_b("a", 2.0), 1.0) == [(_b("a", 2.0), 1.0)]
    late = window.push(_b("a", 1.5, "flank"), 1.2)  # a second sensor, bow past it: at once
    assert late == [(_b("a", 1.5, "flank"), 1.2)]  # (the tracker finds it stale)
    assert window.push(_b("a", 3.0), 2.0) == []  # two sensors report a: held for flank
    out = window.push(_b("a", 3.2, "flank"), 2.1)  # flank past 3.0: no need to wait more
    assert [b.time_s for b, _ in out] == [T0 + 3.0] and len(window) == 1
    assert [b.time_s for b, _ in window.due(2.6)] == [T0 + 3.2]
    assert window.push(_b("b", 3.0), 2.7) == [(_b("b", 3.0), 2.7)]  # another contact: one
    # flank silent for more than sensor_memory_s (stamp time): bow alone again, at once
    assert window.push(_b("a", 62.0), 3.0) == []  # 3.2 is within 60 s of 62.0
    assert [b.time_s for b, _ in window.due(3.5)] == [T0 + 62.0]
    assert window.push(_b("a", 63.3), 4.0) == [(_b("a", 63.3), 4.0)]
    window.sensors.forget("a")
    assert len(window.sensors) == 1 and window.clear() == 0 and len(window.sensors) == 0


def test_the_window_releases_in_stamp_order_on_the_clock_and_on_the_stamps() -> None:
    window = ReorderBuffer(0.5, 100)
    for cid in ("a", "b"):  # two sensors report each contact
        assert len(window.push(_b(cid, 0.0, "flank"), 0.0)) == 1
    assert window.push(_b("a", 10.0), 0.0) == []
    assert window.push(_b("a", 10.3), 0.1) == []
    late = window.push(_b("a", 9.8, "flank"), 0.2)  # late, within the window: before 10.0
    assert [(b.time_s, since) for b, since in late] == [(T0 + 9.8, 0.2)]
    assert window.push(_b("b", 10.2), 0.35) == []
    assert window.due(0.49) == []
    released = window.due(0.5)  # a's 10.0 waited the window (10.3 came at 0.1: not yet)
    assert [(b.contact_id, b.time_s, since) for b, since in released] == [("a", T0 + 10.0, 0.0)]
    assert [b.time_s for b, _ in window.due(0.61)] == [T0 + 10.3]
    stamps = window.push(_b("b", 10.8), 0.4)  # 0.6 s of stamps later: 10.2 goes at once
    assert [b.time_s for b, _ in stamps] == [T0 + 10.2] and len(window) == 1
    assert [b.time_s for b, _ in window.due(None)] == [T0 + 10.8] and len(window) == 0


def test_the_window_is_bounded_and_zero_is_no_window() -> None:
    assert ReorderBuffer(0.0, 10).push(_b("a", 1.0), 5.0) == [(_b("a", 1.0), 5.0)]
    window = ReorderBuffer(10.0, 3)
    for k in range(3):
        assert len(window.push(_b(f"c{k}", -1.0, "flank"), -1.0)) == 1
        assert window.push(_b(f"c{k}", float(k)), float(k)) == []
    window.push(_b("c9", -1.0, "flank"), 8.0)
    out = window.push(_b("c9", 9.0), 9.0)  # the one held longest goes early
    assert [b.contact_id for b, _ in out] == ["c0"] and len(window) == 3
    assert [b.contact_id for b, _ in window.take_newer_than(T0 + 1.5)] == ["c2", "c9"]
    log = ReorderBuffer(1.0, 10, sensor_contacts=4).sensors
    for k in range(10):  # the sensor log is bounded too (least recently seen forgotten)
        for sensor in ("s1", "s2", "s3", "s4", "s5", "s6"):
            log.seen(_b(f"c{k}", float(k), sensor))
    assert len(log) == 4 and len(log.seen(_b("c9", 10.0, "s7"))) == 4


def _msg(b: BearingInput) -> Any:
    fields = {
        "header": {
            "stamp": {"sec": int(b.time_s), "nanosec": round(b.time_s % 1 * 1e9)},
            "frame_id": b.sensor,
        },
        "contact_id": b.contact_id,
        "bearing": b.bearing_rad,
        "sigma": 0.0,
        "reference": 0,
    }
    return _ns(fields)


def _ns(fields: Any) -> Any:
    if isinstance(fields, dict):
        return SimpleNamespace(**{k: _ns(v) for k, v in fields.items()})
    return fields


def _odom_msg(t: float, x: float = 0.0) -> Any:
    from ppf_tma.core.simulation import OdometryEvent

    event = OdometryEvent(T0 + t, (x, 1.0, 0.0, 0.0), 0.0)
    return _ns(messages.sim_odometry_fields(event, "m", "b"))


def _feed(
    window: float = 0.0, rate_hz: float = 0.0, **config: Any
) -> tuple[TrackerFeed, list[TrackOutput]]:
    tracker = Tracker(TrackerConfig(**{**PPF, "particles": 200, **config}))
    outputs: list[TrackOutput] = []
    intake = BearingIntake(10, 100, rate_hz, lambda cid: tracker.scans_of(cid) > 0)
    feed = TrackerFeed(
        tracker, outputs.append, lambda k, key, text: None, intake=intake, reorder_window_s=window
    )
    return feed, outputs


def test_two_sensors_late_by_less_than_the_window_give_the_in_order_estimates() -> None:
    """Sensor flank's bearings arrive 0.3 s after bow's next one (stamped later): with a
    0.5 s window every bearing but flank's first is used (it arrives while bow alone reports
    the contact, after bow's next one went through: stale) and the estimates are those of
    the sorted stream of the others; with none, every flank bearing is stale."""
    bow = [_b("t", 10.0 * k, "bow", 1.0 + 1e-3 * k) for k in range(8)]
    flank = [_b("t", 10.0 * k + 5.0, "flank", 1.0 + 1e-3 * k + 5e-4) for k in range(7)]
    arrivals = [(b, 1.0 * k) for k, b in enumerate(bow)]
    arrivals += [(b, 1.0 * (k + 1) + 0.3) for k, b in enumerate(flank)]
    arrivals.sort(key=lambda item: item[1])

    def run(window: float) -> tuple[TrackerFeed, list[TrackOutput]]:
        feed, outputs = _feed(window)
        for k in range(80):
            feed.odometry(_odom_msg(float(k), float(k)))
        for b, at in arrivals:
            feed.flush(at)
            feed.bearing(_msg(b), at)
        feed.flush(None)
        return feed, outputs

    windowed, outputs = run(0.5)
    assert windowed.stats.drops == {"stale": 1}
    reference, expected = _feed(0.0)
    for k in range(80):
        reference.odometry(_odom_msg(float(k), float(k)))
    for b in sorted(bow + flank[1:], key=lambda b: b.time_s):
        reference.bearing(_msg(b), 0.0)
    assert [o.time_s for o in outputs] == [o.time_s for o in expected] and len(outputs) == 14
    np.testing.assert_array_equal([o.state for o in outputs], [o.state for o in expected])
    none, few = run(0.0)
    assert len(few) == 8 and none.stats.drops["stale"] == 7


def test_the_rate_limit_counts_per_sensor() -> None:
    intake = BearingIntake(100, 100, 2.0, lambda cid: True)
    drops = []
    for k in range(4):  # two sensors at 2 Hz each: 4 per second on one contact
        drops += intake.push(_b("t", 0.5 * k, "bow"), 0.5 * k)
        drops += intake.push(_b("t", 0.5 * k + 0.1, "flank"), 0.5 * k + 0.1)
    assert drops == [] and len(intake) == 8
    # one sensor past its rate (and its bucket's RATE_BURST_S of saved rate) is limited ...
    more = [intake.push(_b("t", 2.0 + 0.01 * k, "bow"), 2.0 + 0.01 * k) for k in range(20)]
    assert sum(len(d) for d in more) >= 2
    assert intake.push(_b("t", 2.3, "flank"), 2.3) == []  # ... the other sensor is not


def test_an_over_long_sensor_frame_is_refused_before_it_is_stored() -> None:
    feed, _ = _feed(max_contact_id_bytes=8)
    feed.enqueue(_msg(_b("t", 1.0, "x" * 9)), 0.0)
    assert feed.stats.drops["invalid"] == 1 and feed.intake is not None
    assert len(feed.intake) == 0


# -- odometry that queued bearings need --------------------------------------------------------


def _lagging_feed(
    odom_buffer_s: float, **config: Any
) -> tuple[TrackerFeed, list[TrackOutput], list[float]]:
    """Bearings queued (a tracker that lags), then 55 s of odometry before ``work()``."""
    feed, outputs = _feed(filter="ekf", odom_buffer_s=odom_buffer_s, **config)
    for k in range(5):
        feed.odometry(_odom_msg(float(k), float(k)))
    stamps = [1.0 + 0.5 * k for k in range(6)]
    for t in stamps:
        feed.enqueue(_msg(_b("t", t, z=1.0 + 0.01 * t)), 0.0)
    for k in range(5, 60):
        feed.odometry(_odom_msg(float(k), float(k)))
    feed.work(math.inf)
    return feed, outputs, stamps


def test_queued_bearings_keep_the_odometry_they_need() -> None:
    """The odometry buffer is trimmed to odom_buffer_s of the newest odometry, but not past
    what queued bearings need: those that waited while 55 s of odometry came (odom_buffer_s
    10 s) are aligned as if processed on arrival (before: all 6 dropped, 'older than the
    oldest odometry'), and their contact is not expired by that odometry (contact_timeout
    20 s; before: expired after each bearing, so every estimate had 1 scan); once they are
    processed the buffer is trimmed again."""
    feed, outputs, stamps = _lagging_feed(10.0, contact_timeout=20.0)
    assert feed.stats.drops == {} and [o.time_s for o in outputs] == [T0 + t for t in stamps]
    assert [o.scans for o in outputs] == [1, 2, 3, 4, 5, 6]
    reference, expected = _feed(filter="ekf", odom_buffer_s=10.0, contact_timeout=20.0)
    for k in range(5):
        reference.odometry(_odom_msg(float(k), float(k)))
    for t in stamps:
        reference.enqueue(_msg(_b("t", t, z=1.0 + 0.01 * t)), 0.0)
        reference.work(math.inf)
    np.testing.assert_array_equal([o.state for o in outputs], [o.state for o in expected])
    np.testing.assert_array_equal([o.ownship for o in outputs], [o.ownship for o in expected])
    assert feed.tracker.odometry.keep_from_s == math.inf
    feed.odometry(_odom_msg(60.0, 60.0))
    assert len(feed.tracker.odometry) == 11  # 50 .. 60: odom_buffer_s again
    assert feed.tracker.contacts == ()  # and the odometry expires the contact again


def test_what_queued_bearings_keep_is_bounded_by_the_sample_cap() -> None:
    """odom_buffer_s 0.01 s keeps at most 0.01 x 1000 + 2 = 12 samples, however old the
    queued bearings: those older are dropped and counted (no_odometry), memory bounded."""
    feed, outputs, _ = _lagging_feed(0.01)
    assert len(feed.tracker.odometry) <= 12 and feed.tracker.odometry.max_samples == 12
    assert outputs == [] and feed.stats.drops == {"no_odometry": 6}


# -- odometry timelines ------------------------------------------------------------------------


def test_the_guard_needs_agreement_on_a_jump_back() -> None:
    guard = TimelineGuard(3, 1.0, 2.0)
    assert guard.observe(_odom(0.0), None).action == CONTINUE
    assert guard.observe(_odom(-100.0), T0).action == HELD  # one stray, back
    verdict = guard.observe(_odom(0.1), T0)  # the old timeline goes on
    assert verdict.action == CONTINUE and [s.time_s for s in verdict.strays] == [T0 - 100.0]
    assert guard.observe(_odom(500.0), T0 + 0.1).action == CONTINUE  # ahead: taken as it comes
    assert guard.observe(_odom(-50.0), T0 + 0.2).action == HELD
    assert guard.pending() == T0 - 50.0
    assert guard.observe(_odom(-49.9), T0 + 0.2).action == HELD
    restart = guard.observe(_odom(-49.8), T0 + 0.2)  # three agree: a jump back
    assert restart.action == BACK and len(restart.samples) == 3
    assert restart.back_s == pytest.approx(50.2) and guard.pending() is None
    guard.observe(_odom(-100.0), T0)
    other = guard.observe(_odom(-300.0), T0)  # a candidate of another timeline
    assert other.action == HELD and other.strays[0].time_s == T0 - 100.0
    assert guard.observe(_odom(-290.0), T0).strays[0].time_s == T0 - 300.0  # 10 s: too far
    assert TimelineGuard(1, 1.0, 2.0).observe(_odom(-5.0), T0).action == BACK


def test_one_stray_stamp_in_the_future_is_outvoted() -> None:
    """A sample stamped 100 s ahead makes every later one look like a jump back: once they
    agree, the single newest sample loses (it is dropped), and nothing is reset."""
    feed, outputs = _feed()
    for k in range(10):
        feed.odometry(_odom_msg(float(k), float(k)))
    feed.bearing(_msg(_b("a", 8.5)), 0.0)
    feed.odometry(_odom_msg(109.0))  # a single sample 100 s ahead
    for k in range(10, 13):
        feed.odometry(_odom_msg(float(k), float(k)))
        feed.bearing(_msg(_b("a", k - 0.5)), 0.0)
    assert feed.stats.time_jumps == 0 and feed.stats.drops["stray_stamp"] == 1
    assert [o.scans for o in outputs] == [1, 2, 3, 4]
    assert feed.tracker.odometry.newest_time == T0 + 12.0
    restarted, _ = _feed()  # a real restart (more than 3 samples behind it) still resets
    for k in range(10):
        restarted.odometry(_odom_msg(float(k), float(k)))
    for k in range(3):
        restarted.odometry(_odom_msg(-100.0 + k))
    assert restarted.stats.time_jumps == 1 and restarted.stats.drops["stray_stamp"] == 0


def test_the_odometry_buffer_drops_its_newest_samples() -> None:
    buf = OdometryBuffer(2.0, 100.0)
    for k in range(5):
        buf.add(_odom(float(k), float(k)))
    assert buf.count_after(T0 + 2.5) == 2 and buf.count_after(T0 + 4.0) == 0
    dropped = buf.drop_after(T0 + 2.5)
    assert [s.time_s for s in dropped] == [T0 + 3.0, T0 + 4.0] and dropped[0].ownship[0] == 3.0
    assert buf.newest_time == T0 + 2.0 and buf.add(_odom(2.5)) is None


def test_one_stray_stamp_is_dropped_and_a_restart_resets_once() -> None:
    feed, outputs = _feed()
    for k in range(10):
        feed.odometry(_odom_msg(float(k), float(k)))
    feed.bearing(_msg(_b("a", 8.5)), 0.0)
    feed.odometry(_odom_msg(-91.0))  # a single sample 100 s in the past
    feed.bearing(_msg(_b("a", 9.5)), 0.0)
    for k in range(10, 13):
        feed.odometry(_odom_msg(float(k), float(k)))
    assert [o.scans for o in outputs] == [1, 2] and feed.stats.time_jumps == 0
    assert feed.stats.drops["stray_stamp"] == 1
    for k in range(3):  # the replay starts again: three samples agree
        if k == 1:
            feed.bearing(_msg(_b("a", 0.5)), 0.0)  # parked until the jump is confirmed
            assert [o.scans for o in outputs] == [1, 2]
        feed.odometry(_odom_msg(float(k), float(k)))
    assert feed.stats.time_jumps == 1 and feed.stats.drops["stray_stamp"] == 1
    assert [(o.time_s - T0, o.scans) for o in outputs][-1] == (0.5, 1)
    assert len(feed.tracker.odometry) == 3  # the candidates are the new timeline's odometry


def test_a_refuted_timeline_releases_its_parked_bearings() -> None:
    feed, outputs = _feed()
    for k in range(10):
        feed.odometry(_odom_msg(float(k), float(k)))
    feed.bearing(_msg(_b("a", 8.5)), 0.0)
    feed.odometry(_odom_msg(-91.0))
    feed.bearing(_msg(_b("a", -91.0)), 0.0)  # a bearing on the stray's timeline: parked
    assert feed.held == 1
    feed.odometry(_odom_msg(10.0))  # refuted: the parked bearing is stale now
    assert feed.held == 0 and feed.stats.drops["stale"] == 1
    assert [o.scans for o in outputs] == [1]


def test_without_reset_on_time_jump_a_step_back_is_only_out_of_order() -> None:
    feed, _ = _feed(reset_on_time_jump=False)
    for k in range(5):
        feed.odometry(_odom_msg(float(k)))
    for k in range(3):
        feed.odometry(_odom_msg(-100.0 + k))
    assert feed.stats.time_jumps == 0 and feed.stats.drops["odometry"] == 3
    assert feed.stats.drops["stray_stamp"] == 0


def test_reset_with_queues_frees_the_intake_and_the_windows() -> None:
    feed, _ = _feed(0.5, rate_hz=20.0)
    assert feed.intake is not None
    for k in range(50):
        feed.enqueue(_msg(_b(f"id{k}", 1.0)), 0.0)
    feed.odometry(_odom_msg(0.0))
    feed.work(math.inf)
    assert feed.held > 0 and len(feed.intake.limiter) == 50
    feed.reset(queues=True)
    assert feed.held == 0 and len(feed.intake) == 0 and len(feed.intake.limiter) == 0


def test_the_feed_holds_what_the_budget_counts() -> None:
    config, options = tracker_settings({})
    assert options.reorder_window_s == 0.5 and config.time_jump_confirm == 3
    assert config.memory_budget_mb == 2048
    assert filters_room_bytes(config, 0) > 1900 * MB


def test_a_bad_bearing_is_refused_at_once_not_after_the_window() -> None:
    feed, outputs = _feed(0.5)
    feed.odometry(_odom_msg(0.0))
    feed.bearing(_msg(_b("a", -0.5, "flank")), 0.0)  # two sensors report a: a window
    feed.bearing(_msg(_b("a", 0.0, z=float("nan"))), 0.0)
    assert feed.stats.drops["invalid"] == 1 and feed.held == 0
    feed.bearing(_msg(_b("a", 0.0)), 0.0)
    assert feed.held == 1 and [o.scans for o in outputs] == [1]
    feed.flush(0.5)
    assert [o.scans for o in outputs] == [1, 2] and feed.held == 0

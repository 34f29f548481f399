"""The rclpy side of ``ppf-tma bag play``: publish raw CDR bytes at the recorded pace.

This module knows nothing about bag files (``ppf_tma.bag`` reads them with rosbags):
:func:`play` publishes ``(topic, stamp_ns, cdr_bytes)`` tuples.  It refuses to start unless
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` (DDS stays on loopback).
"""

from __future__ import annotations

import contextlib
import signal
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import Any

from rclpy.duration import Duration

from ppf_tma.interface import topics
from ppf_tma.interface.dds_io import IoStats, Log, PlayOptions, RawMessage, RosIoError, TopicSpec
from ppf_tma.interface.stop_signal import StopSignal
from ppf_tma.ros.dds import clock_publisher_qos, message_class, qos_of, ros_node


def _interrupted(stop: StopSignal) -> None:
    """Raise ``KeyboardInterrupt`` if Ctrl-C came: Ctrl-C is recorded while playing and
    raised here, at the loop's own points (between messages, in its sleeps), never inside
    rclpy or an output lock (raised there, it left the player hung in its clean-up under load);
    the caller still sees ``KeyboardInterrupt`` and closes as before."""
    if stop.requested:
        raise KeyboardInterrupt


def _sleep(stop: StopSignal, seconds: float) -> None:
    """Sleep *seconds*; raise ``KeyboardInterrupt`` when Ctrl-C came meanwhile."""
    stop.sleep(seconds)
    _interrupted(stop)


def _publishers(node: Any, topics: Sequence[TopicSpec], log: Log) -> dict[str, Any]:
    pubs: dict[str, Any] = {}
    for spec in topics:
        try:
            cls = message_class(spec.msgtype)
        except RosIoError as exc:
            log(f"warning: skipping topic {spec.name}: {exc}")
            continue
        pubs[spec.name] = node.create_publisher(cls, spec.name, qos_of(spec))
    return pubs


#: How long the subscriber condition must hold before playing (the graph catches up).
SETTLE_S = 0.3


def _wait_for_subscribers(
    node: Any, pubs: dict[str, Any], timeout_s: float, log: Log, stop: StopSignal
) -> None:
    """Wait until some topic has a matched subscriber and every topic that has subscribers in
    the graph is matched, for :data:`SETTLE_S` in a row (topics nobody subscribes to are not
    waited for)."""
    deadline = time.monotonic() + timeout_s
    ok_since: float | None = None
    while time.monotonic() < deadline:
        matched = {t: p.get_subscription_count() for t, p in pubs.items()}
        ok = any(matched.values()) and all(matched[t] >= node.count_subscribers(t) for t in pubs)
        now = time.monotonic()
        if not ok:
            ok_since = None
        elif ok_since is None:
            ok_since = now
        elif now - ok_since >= SETTLE_S:
            return
        _sleep(stop, 0.02)
    if ok_since is None:
        log(f"warning: no subscriber after {timeout_s:g} s; playing anyway")


class _Clock:
    """Publishes ``/clock`` with the bag time, at most every 1/hz s of wall time, never
    backwards."""

    def __init__(self, node: Any, hz: float | None) -> None:
        self.pub = None
        self.period = 1.0 / hz if hz else 0.0
        self.last_wall = -1e18
        self.last_ns = -1
        if hz:
            self.pub = node.create_publisher(
                message_class(topics.CLOCK_TYPE), topics.CLOCK_TOPIC, clock_publisher_qos()
            )

    def tick(self, bag_ns: int, force: bool = False) -> None:
        """Publish the clock at *bag_ns* if due (or *force*)."""
        if self.pub is None:
            return
        now = time.monotonic()
        if bag_ns < self.last_ns or (not force and now - self.last_wall < self.period):
            return
        self.last_wall, self.last_ns = now, int(bag_ns)
        msg = message_class(topics.CLOCK_TYPE)()
        msg.clock.sec, msg.clock.nanosec = divmod(int(bag_ns), 1_000_000_000)
        self.pub.publish(msg)


def _sleep_until(
    wall: float,
    target_ns: int,
    bag_at: Callable[[float], int],
    clock: _Clock,
    stop: StopSignal,
) -> None:
    """Sleep until wall time *wall*, ticking the clock (at most up to *target_ns*)."""
    while True:
        left = wall - time.monotonic()
        if left <= 0:
            return
        _sleep(stop, min(left, clock.period) if clock.pub is not None else left)
        clock.tick(min(bag_at(time.monotonic()), target_ns))


def _play_once(
    messages: Iterable[RawMessage],
    pubs: dict[str, Any],
    opts: PlayOptions,
    clock: _Clock,
    stats: IoStats,
    stop: StopSignal,
) -> None:
    t0_wall = 0.0
    t0_bag: int | None = None

    def bag_at(wall: float) -> int:
        return int((t0_bag or 0) + (wall - t0_wall) * opts.rate * 1e9)

    for topic, stamp, data in messages:
        pub = pubs.get(topic)
        if pub is None:
            continue
        if t0_bag is None:
            t0_wall, t0_bag = time.monotonic(), stamp
        wall = t0_wall + (stamp - t0_bag) / (opts.rate * 1e9)
        _sleep_until(wall, stamp, bag_at, clock, stop)
        _interrupted(stop)
        clock.tick(stamp, force=True)
        pub.publish(data)
        stats.add(topic)


def play(
    topics: Sequence[TopicSpec],
    messages: Callable[[], Iterable[RawMessage]],
    options: PlayOptions,
    log: Log = print,
) -> IoStats:
    """Publish recorded messages at their recorded pace (scaled by ``options.rate``).

    :param topics: the topics to publish (one publisher each, with the recorded type and QoS).
    :param messages: returns a fresh iterator of ``(topic, stamp_ns, cdr)`` in stamp order
        (called again for every loop).
    :param options: pacing and clock.
    :param log: where warnings go.
    :returns: the number of messages published per topic.
    :raises RosIoError: DDS not on loopback, or nothing to publish.
    """
    if options.rate <= 0:
        raise RosIoError(f"--rate must be > 0, got {options.rate:g}")
    stats = IoStats()
    stop = StopSignal()
    with ros_node(options.node_name) as node, _recording_sigint(stop):
        pubs = _publishers(node, topics, log)
        stats.skipped = [t.name for t in topics if t.name not in pubs]
        if not pubs:
            raise RosIoError("no topic of the bag can be published")
        clock = _Clock(node, options.clock_hz)
        if options.wait_subscribers_s > 0:
            _wait_for_subscribers(node, pubs, options.wait_subscribers_s, log, stop)
        if options.delay_s > 0:
            _sleep(stop, options.delay_s)
        while True:
            clock.last_ns = -1  # a new pass: bag time starts again
            before = stats.total
            _play_once(messages(), pubs, options, clock, stats, stop)
            if not options.loop:
                break
            if stats.total == before:
                log("warning: nothing to play (after --start-offset); not looping")
                break
        for pub in pubs.values():
            pub.wait_for_all_acked(_duration(options.ack_timeout_s))
        _sleep(stop, options.linger_s)
    return stats


@contextlib.contextmanager
def _recording_sigint(stop: StopSignal) -> Iterator[None]:
    """SIGINT recorded by *stop* while playing (from the main thread), its previous handler
    back on the way out, before the node is destroyed."""
    if threading.current_thread() is threading.main_thread():
        stop.install((signal.SIGINT,))
    try:
        yield
    finally:
        stop.restore()


def _duration(seconds: float) -> Duration:
    return Duration(nanoseconds=int(seconds * 1e9))

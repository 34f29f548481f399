"""The rclpy side of ``ppf-tma bag play`` and ``bag record``: raw CDR bytes in and out of DDS.

This module knows nothing about bag files (``ppf_tma.bag`` reads and writes them with rosbags):
:func:`play` publishes ``(topic, stamp_ns, cdr_bytes)`` tuples at the recorded pace, and
:func:`record` hands every received message to a callback as raw bytes.  rclpy is imported only
inside the functions, so importing this module is cheap.

Both refuse to start unless ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` (DDS stays on loopback).
"""

from __future__ import annotations

import importlib
import os
import signal
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from types import FrameType
from typing import Any

#: A message to publish or a received one: topic, timestamp (ns), serialised CDR.
RawMessage = tuple[str, int, bytes]
Log = Callable[[str], None]
CLOCK_TOPIC = "/clock"
CLOCK_TYPE = "rosgraph_msgs/msg/Clock"


class RosIoError(Exception):
    """A problem that stops play or record (printed as one line)."""


@dataclass(frozen=True)
class TopicSpec:
    """A topic to publish or record, with the QoS of its publishers.

    :param name: absolute topic name.
    :param msgtype: type name, ``pkg/msg/Name``.
    :param reliable: reliable (True) or best effort.
    :param transient_local: transient-local (True) or volatile durability.
    :param depth: history depth.
    :param type_hash: RIHS01 hash reported by the publishers ('' if unknown).
    """

    name: str
    msgtype: str
    reliable: bool = True
    transient_local: bool = False
    depth: int = 100
    type_hash: str = ""


@dataclass(frozen=True)
class PlayOptions:
    """How :func:`play` paces and publishes.

    :param rate: playback speed factor (2 = twice as fast as recorded).
    :param loop: start again at the end, until interrupted.
    :param clock_hz: publish ``/clock`` (bag time) at this rate; None = no clock.
    :param wait_subscribers_s: before playing, wait up to this long for subscribers: until one
        topic has one and every topic with subscribers in the graph is matched (0 = no wait).
    :param delay_s: sleep this long after creating the publishers (discovery).
    :param ack_timeout_s: at the end, wait up to this long for reliable subscribers to
        acknowledge everything.
    :param linger_s: then keep the node up this long: best-effort subscribers (the tracker's
        sensor-data QoS) send no acknowledgement, and a writer destroyed right after its last
        ``publish`` can lose the last samples still queued for sending.
    :param node_name: name of the player node.
    """

    rate: float = 1.0
    loop: bool = False
    clock_hz: float | None = None
    wait_subscribers_s: float = 0.0
    delay_s: float = 0.0
    ack_timeout_s: float = 5.0
    linger_s: float = 0.5
    node_name: str = "ppf_tma_bag_player"


@dataclass
class IoStats:
    """Counts of :func:`play` (published) or :func:`record` (received) per topic."""

    counts: dict[str, int] = field(default_factory=dict)
    skipped: list[str] = field(default_factory=list)

    def add(self, topic: str) -> None:
        """Count one message on *topic*."""
        self.counts[topic] = self.counts.get(topic, 0) + 1

    @property
    def total(self) -> int:
        """All messages."""
        return sum(self.counts.values())


def require_loopback() -> None:
    """Refuse to use DDS unless discovery is limited to this machine.

    :raises RosIoError: when ``ROS_AUTOMATIC_DISCOVERY_RANGE`` is not ``LOCALHOST``.
    """
    value = os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "")
    if value != "LOCALHOST":
        raise RosIoError(
            f"ROS_AUTOMATIC_DISCOVERY_RANGE is {value or 'unset'!r}, must be LOCALHOST "
            "(DDS must stay on loopback): export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST"
        )


def message_class(msgtype: str) -> Any:
    """The rclpy (rosidl-generated) class of a type name.

    :param msgtype: ``pkg/msg/Name``.
    :returns: the class.
    :raises RosIoError: when its Python package is not installed.
    """
    try:
        from rosidl_runtime_py.utilities import get_message  # type: ignore[import-not-found]
    except ImportError:
        get_message = None
    try:
        if get_message is not None:
            return get_message(msgtype)
        pkg, kind, name = msgtype.split("/")
        return getattr(importlib.import_module(f"{pkg}.{kind}"), name)
    except (ValueError, ImportError, AttributeError) as exc:
        raise RosIoError(f"message type {msgtype} is not installed ({exc})") from None


def _qos(spec: TopicSpec) -> Any:
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=max(1, spec.depth),
        reliability=ReliabilityPolicy.RELIABLE if spec.reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=(
            DurabilityPolicy.TRANSIENT_LOCAL if spec.transient_local else DurabilityPolicy.VOLATILE
        ),
    )


@contextmanager
def ros_node(name: str, *, use_sim_time: bool = False) -> Iterator[Any]:
    """An initialised rclpy context with one node, shut down on exit (also on Ctrl-C).

    rclpy installs no signal handlers here: Ctrl-C stays a Python ``KeyboardInterrupt`` (play) or
    the callers' own handler (record), so the caller can always close its bag.

    :param name: node name.
    :param use_sim_time: the node's clock follows ``/clock``.
    """
    require_loopback()
    import rclpy
    from rclpy.parameter import Parameter
    from rclpy.signals import SignalHandlerOptions

    context = rclpy.Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    try:
        overrides = [Parameter("use_sim_time", Parameter.Type.BOOL, True)] if use_sim_time else []
        node = rclpy.create_node(name, context=context, parameter_overrides=overrides)
        yield node
    finally:
        if node is not None:
            node.destroy_node()
        if context.ok():
            rclpy.shutdown(context=context)


def _publishers(node: Any, topics: Sequence[TopicSpec], log: Log) -> dict[str, Any]:
    pubs: dict[str, Any] = {}
    for spec in topics:
        try:
            cls = message_class(spec.msgtype)
        except RosIoError as exc:
            log(f"warning: skipping topic {spec.name}: {exc}")
            continue
        pubs[spec.name] = node.create_publisher(cls, spec.name, _qos(spec))
    return pubs


#: How long the subscriber condition must hold before playing (the graph catches up).
SETTLE_S = 0.3


def _wait_for_subscribers(node: Any, pubs: dict[str, Any], timeout_s: float, log: Log) -> None:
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
        time.sleep(0.02)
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
            from rclpy.qos import QoSProfile

            self.pub = node.create_publisher(
                message_class(CLOCK_TYPE), CLOCK_TOPIC, QoSProfile(depth=10)
            )

    def tick(self, bag_ns: int, force: bool = False) -> None:
        """Publish the clock at *bag_ns* if due (or *force*)."""
        if self.pub is None:
            return
        now = time.monotonic()
        if bag_ns < self.last_ns or (not force and now - self.last_wall < self.period):
            return
        self.last_wall, self.last_ns = now, int(bag_ns)
        msg = message_class(CLOCK_TYPE)()
        msg.clock.sec, msg.clock.nanosec = divmod(int(bag_ns), 1_000_000_000)
        self.pub.publish(msg)


def _sleep_until(
    wall: float, target_ns: int, bag_at: Callable[[float], int], clock: _Clock
) -> None:
    """Sleep until wall time *wall*, ticking the clock (at most up to *target_ns*)."""
    while True:
        left = wall - time.monotonic()
        if left <= 0:
            return
        time.sleep(min(left, clock.period) if clock.pub is not None else left)
        clock.tick(min(bag_at(time.monotonic()), target_ns))


def _play_once(
    messages: Iterable[RawMessage],
    pubs: dict[str, Any],
    opts: PlayOptions,
    clock: _Clock,
    stats: IoStats,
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
        _sleep_until(t0_wall + (stamp - t0_bag) / (opts.rate * 1e9), stamp, bag_at, clock)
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
    with ros_node(options.node_name) as node:
        pubs = _publishers(node, topics, log)
        stats.skipped = [t.name for t in topics if t.name not in pubs]
        if not pubs:
            raise RosIoError("no topic of the bag can be published")
        clock = _Clock(node, options.clock_hz)
        if options.wait_subscribers_s > 0:
            _wait_for_subscribers(node, pubs, options.wait_subscribers_s, log)
        if options.delay_s > 0:
            time.sleep(options.delay_s)
        while True:
            clock.last_ns = -1  # a new pass: bag time starts again
            before = stats.total
            _play_once(messages(), pubs, options, clock, stats)
            if not options.loop:
                break
            if stats.total == before:
                log("warning: nothing to play (after --start-offset); not looping")
                break
        for pub in pubs.values():
            pub.wait_for_all_acked(_duration(options.ack_timeout_s))
        time.sleep(options.linger_s)
    return stats


def _duration(seconds: float) -> Any:
    from rclpy.duration import Duration

    return Duration(nanoseconds=int(seconds * 1e9))


def absolute_topic(name: str) -> str:
    """``bearing`` -> ``/bearing`` (topics on the command line may omit the slash)."""
    return name if name.startswith("/") else "/" + name


@dataclass(frozen=True)
class RecordOptions:
    """What :func:`record` subscribes to and when it stops.

    :param topics: absolute topic names to record; None = every topic with a publisher.
    :param duration_s: stop after this many seconds (None = until SIGINT / SIGTERM).
    :param use_sim_time: stamp messages with ``/clock`` time instead of the system time.
    :param discovery_period_s: how often to look for new topics.
    :param depth: history depth of the subscriptions.
    :param node_name: name of the recorder node.
    """

    topics: tuple[str, ...] | None = None
    duration_s: float | None = None
    use_sim_time: bool = False
    discovery_period_s: float = 0.2
    depth: int = 1000
    node_name: str = "ppf_tma_bag_recorder"


@contextmanager
def stop_on_signals() -> Iterator[threading.Event]:
    """An event set by SIGINT or SIGTERM while the block runs (handlers restored after).

    Outside the main thread no handler can be installed: the event is then only set by the
    caller.
    """
    stop = threading.Event()
    if threading.current_thread() is not threading.main_thread():
        yield stop
        return

    def handler(signum: int, frame: FrameType | None) -> None:
        stop.set()

    old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield stop
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def _publisher_spec(node: Any, topic: str, msgtype: str, depth: int) -> TopicSpec | None:
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

    infos = node.get_publishers_info_by_topic(topic)
    if not infos:
        return None
    reliable = all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos)
    latched = all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos)
    return TopicSpec(topic, msgtype, reliable, latched, depth, str(infos[0].topic_type_hash))


class _Subscriber:
    """Subscribes (raw) to the wanted topics as their publishers appear."""

    def __init__(
        self,
        node: Any,
        options: RecordOptions,
        on_topic: Callable[[TopicSpec], bool],
        on_message: Callable[[str, int, bytes], None],
        log: Log,
    ) -> None:
        self.node, self.options, self.log = node, options, log
        self.on_topic, self.on_message = on_topic, on_message
        self.subs: dict[str, Any] = {}
        self.ignored: set[str] = set()
        self.stats = IoStats()
        self.stopped = False

    def discover(self) -> None:
        """Subscribe to wanted topics that now have a publisher."""
        wanted = self.options.topics
        for topic, types in self.node.get_topic_names_and_types():
            if topic in self.subs or topic in self.ignored:
                continue
            if wanted is not None and topic not in wanted:
                continue
            if len(types) != 1:
                self._ignore(topic, f"it has {len(types)} types ({', '.join(types)})")
                continue
            spec = _publisher_spec(self.node, topic, types[0], self.options.depth)
            if spec is not None:
                self._subscribe(spec)

    def _ignore(self, topic: str, why: str) -> None:
        self.ignored.add(topic)
        self.stats.skipped.append(topic)
        self.log(f"warning: not recording {topic}: {why}")

    def _subscribe(self, spec: TopicSpec) -> None:
        try:
            cls = message_class(spec.msgtype)
        except RosIoError as exc:
            self._ignore(spec.name, str(exc))
            return
        if not self.on_topic(spec):
            self._ignore(spec.name, f"unknown message type {spec.msgtype}")
            return

        def callback(data: bytes, topic: str = spec.name) -> None:
            if not self.stopped:
                self.on_message(topic, self.node.get_clock().now().nanoseconds, data)
                self.stats.add(topic)

        self.subs[spec.name] = self.node.create_subscription(
            cls, spec.name, callback, _qos(spec), raw=True
        )
        qos = "reliable" if spec.reliable else "best effort"
        self.log(f"recording {spec.name} ({spec.msgtype}, {qos})")


def record(
    options: RecordOptions,
    on_topic: Callable[[TopicSpec], bool],
    on_message: Callable[[str, int, bytes], None],
    log: Log = print,
) -> IoStats:
    """Record topics until SIGINT / SIGTERM or ``options.duration_s``.

    :param options: topics, duration and clock.
    :param on_topic: called once per new topic before subscribing; False = do not record it.
    :param on_message: called with ``(topic, receive_stamp_ns, cdr)`` for every message, from
        this thread (the caller writes its bag there).
    :param log: where progress lines and warnings go.
    :returns: the number of messages received per topic.
    """
    from rclpy.executors import SingleThreadedExecutor

    with ros_node(options.node_name, use_sim_time=options.use_sim_time) as node:
        sub = _Subscriber(node, options, on_topic, on_message, log)
        executor = SingleThreadedExecutor(context=node.context)
        executor.add_node(node)
        start = time.monotonic()
        next_discovery = start
        with stop_on_signals() as stop:
            while not stop.is_set():
                now = time.monotonic()
                if options.duration_s is not None and now - start >= options.duration_s:
                    break
                if now >= next_discovery:
                    sub.discover()
                    next_discovery = now + options.discovery_period_s
                executor.spin_once(timeout_sec=0.05)
            sub.stopped = True
        executor.shutdown(timeout_sec=1.0)
    return sub.stats

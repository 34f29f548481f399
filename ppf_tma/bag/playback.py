"""``bag play``: read a bag's raw CDR messages and hand them to the rclpy player."""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from pathlib import Path

from rosbags.interfaces import QosDurability, QosReliability

from ppf_tma.bag.errors import BagError
from ppf_tma.bag.reader import BagReader, TopicInfo
from ppf_tma.interface.dds_io import IoStats, Log, PlayOptions, RawMessage, TopicSpec
from ppf_tma.interface.topics import CLOCK_DEPTH, CLOCK_TOPIC, absolute
from ppf_tma.ros.bag_player import play

#: Publisher history depth of the player: deep enough that a burst of reliable messages is
#: never overwritten before it is acknowledged (``/clock``: :data:`CLOCK_DEPTH`).
PLAY_DEPTH = 1000


def topic_spec(info: TopicInfo) -> TopicSpec:
    """The publisher of a recorded topic: its type and the recorded QoS (default reliable).

    :param info: the bag's topic.
    """
    reliable, latched = True, False
    if info.qos:
        qos = info.qos[0]
        reliable = qos.reliability != QosReliability.BEST_EFFORT
        latched = qos.durability == QosDurability.TRANSIENT_LOCAL
    depth = CLOCK_DEPTH if info.name == CLOCK_TOPIC else PLAY_DEPTH  # the newest time only
    return TopicSpec(info.name, info.msgtype, reliable, latched, depth, info.type_hash)


def select_topics(
    bag: BagReader, wanted: Sequence[str] | None, own_clock: bool, log: Log
) -> list[TopicInfo]:
    """The bag's topics to publish.

    :param bag: the open bag.
    :param wanted: ``--topics`` (None = all).
    :param own_clock: the player publishes ``/clock`` itself (the recorded one is skipped).
    :param log: where warnings go.
    :raises BagError: a wanted topic is not in the bag, or nothing is left.
    """
    topics = bag.topics()
    if wanted is not None:
        names = [absolute(t) for t in wanted]
        missing = [n for n in names if n not in topics]
        if missing:
            raise BagError(
                f"{bag.path}: no topic {', '.join(missing)} (has {', '.join(topics) or 'none'})"
            )
        chosen = [topics[n] for n in dict.fromkeys(names)]
    else:
        chosen = list(topics.values())
    if own_clock and any(t.name == CLOCK_TOPIC for t in chosen):
        log(f"warning: not playing the recorded {CLOCK_TOPIC}: --clock publishes it")
        chosen = [t for t in chosen if t.name != CLOCK_TOPIC]
    if not any(t.count for t in chosen):
        raise BagError(f"{bag.path}: no messages to play")
    return chosen


def play_bag(
    path: str | Path,
    options: PlayOptions,
    topics: Sequence[str] | None = None,
    start_offset_s: float = 0.0,
    log: Log = print,
) -> IoStats:
    """Publish a bag with rclpy at the recorded pace (raw CDR pass-through).

    :param path: the bag.
    :param options: rate, loop, clock, waits.
    :param topics: only these topics (None = all).
    :param start_offset_s: skip the first seconds of the bag.
    :param log: where warnings go.
    :returns: messages published per topic.
    :raises BagError: also for a damaged bag, found before anything is published.
    """
    with BagReader(path, verify=True) as bag:
        chosen = select_topics(bag, topics, options.clock_hz is not None, log)
        names = {t.name for t in chosen}
        start = bag.start_ns + round(start_offset_s * 1e9)

        def messages() -> Iterator[RawMessage]:
            for topic, _, stamp, data in bag.raw_messages(names, start):
                yield topic, stamp, data

        return play([topic_spec(t) for t in chosen], messages, options, log)

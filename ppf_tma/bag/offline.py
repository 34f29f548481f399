"""``bag track``: the tracker run offline over a bag's odometry and bearings.

Each message goes through the same conversion (:mod:`ppf_tma.ros.conversions`) and the same
:class:`ppf_tma.core.tracking.Tracker` calls as in the ``tracker`` node's callbacks, in the
bag's order, so a bag played to the live node gives the same estimates.  The bag timestamps
play the node's wall clock: a bearing that comes before the odometry of its stamp is held
until that odometry, or until ``odom_wait_s`` of bag time have passed (the node's flush timer;
the two differ only when odometry is late by between ``odom_wait_s / rate`` and
``odom_wait_s`` while the bag is played at ``rate``).  The estimates are
written as ``/track/estimate`` and ``/track/odom`` (the node's topics and conversions) into an
output bag and/or CSV and JSON; with ``/target/truth`` in the bag, each estimate gets its
position error and ``--plot`` draws truth vs estimate.
"""

from __future__ import annotations

import argparse
import bisect
import math
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ppf_tma.bag.build import build_message
from ppf_tma.bag.errors import BagError
from ppf_tma.bag.reader import BagReader, TopicInfo
from ppf_tma.bag.simbag import BEARING, ODOMETRY
from ppf_tma.bag.writer import BagWriter, check_storage, qos_profile
from ppf_tma.core.tracking import Tracker, TrackerConfig, TrackOutput
from ppf_tma.ros import conversions as conv
from ppf_tma.ros.feed import TrackerFeed
from ppf_tma.ros.params import load_params_file, tracker_config

Log = Callable[[str], None]
ESTIMATE_TOPIC = "/track/estimate"
TRACK_ODOM_TOPIC = "/track/odom"
TRACK_ESTIMATE = "ppf_tma_msgs/msg/TrackEstimate"
#: Topics ``track`` knows and does not need (no warning when it skips them).
KNOWN_UNUSED = (
    "/clock",
    "/rosout",
    "/parameter_events",
    ESTIMATE_TOPIC,
    TRACK_ODOM_TOPIC,
    "/track/particles",
)
WARNINGS_PER_KIND = 3


@dataclass(frozen=True)
class TrackTopics:
    """The input topics.

    :param odometry: ``nav_msgs/Odometry`` of the ownship.
    :param bearing: ``ppf_tma_msgs/Bearing``.
    :param truth: ``nav_msgs/Odometry`` of the contacts (child frame = contact id); optional.
    """

    odometry: str = "/ownship/odom"
    bearing: str = "/bearing"
    truth: str = "/target/truth"


@dataclass(frozen=True)
class Scan:
    """One estimate, with the truth at its stamp when the bag has it.

    :param output: the tracker's output.
    :param truth: true ``[x, vx, y, vy]`` of the contact at the stamp, or None.
    """

    output: TrackOutput
    truth: tuple[float, float, float, float] | None

    @property
    def error_m(self) -> float | None:
        """Position error of the estimate, m (None without truth)."""
        if self.truth is None:
            return None
        s = self.output.state
        return float(math.hypot(s[0] - self.truth[0], s[2] - self.truth[2]))


@dataclass
class OfflineRun:
    """Everything ``track`` computed.

    :param scans: the estimates in bag order.
    :param config: the tracker's configuration.
    :param rejections: dropped inputs, by kind.
    :param odometry: odometry messages read.
    :param bearings: bearing messages read.
    :param elapsed_s: wall time of the run (reading, converting, filtering).
    :param ownship: ``(time_s, x, y)`` of every odometry sample (for the plot).
    :param truth: contact -> ``(time_s, state)`` samples.
    """

    scans: list[Scan]
    config: TrackerConfig
    rejections: Counter[str] = field(default_factory=Counter)
    odometry: int = 0
    bearings: int = 0
    elapsed_s: float = 0.0
    ownship: list[tuple[float, float, float]] = field(default_factory=list)
    truth: dict[str, list[tuple[float, tuple[float, float, float, float]]]] = field(
        default_factory=dict
    )

    @property
    def scans_per_s(self) -> float:
        """Bearings processed per second of wall time."""
        return self.bearings / self.elapsed_s if self.elapsed_s > 0 else math.inf


def tracker_config_from(
    params: Path | None,
    filter_name: str | None = None,
    particles: int | None = None,
    seed: int | None = None,
) -> TrackerConfig:
    """The tracker's configuration: the params file's ``tracker`` section, then the options.

    :param params: a ROS 2 params file (e.g. ``config/tracker.yaml``), or None.
    :param filter_name: ``--filter``.
    :param particles: ``--particles``.
    :param seed: ``--seed``.
    :raises ValueError: for an invalid value, naming the parameter.
    """
    values: dict[str, Any] = load_params_file(params, "tracker") if params is not None else {}
    for name, value in (("filter", filter_name), ("particles", particles), ("seed", seed)):
        if value is not None:
            values[name] = value
    return tracker_config(values)


def check_topics(bag: BagReader, topics: TrackTopics, log: Log) -> list[str]:
    """The input topics present in the bag; warn about the ones ``track`` does not use.

    :raises BagError: no odometry or no bearing topic, or one of the wrong type.
    """
    have = bag.topics()
    need = {topics.odometry: ODOMETRY, topics.bearing: BEARING}
    for name, msgtype in need.items():
        if name not in have:
            listing = ", ".join(f"{t.name} ({t.msgtype})" for t in have.values()) or "none"
            raise BagError(f"{bag.path}: no {name} topic ({msgtype}) in the bag; it has {listing}")
        _check_type(bag, have[name], msgtype)
    used = list(need)
    if topics.truth in have:
        _check_type(bag, have[topics.truth], ODOMETRY)
        used.append(topics.truth)
    for t in have.values():
        if t.name not in used and t.name not in KNOWN_UNUSED:
            log(f"warning: skipping topic {t.name} ({t.msgtype}): not used by track")
    return used


def _check_type(bag: BagReader, info: TopicInfo, msgtype: str) -> None:
    if info.msgtype != msgtype:
        raise BagError(
            f"{bag.path}: topic {info.name} has type {info.msgtype}, expected {msgtype}"
        )
    if not bag.decodable(info):
        raise BagError(f"{bag.path}: topic {info.name} has unknown type {info.msgtype}")


class _Feeder:
    """Feeds decoded messages to a :class:`Tracker` through the node's :class:`TrackerFeed`."""

    def __init__(self, config: TrackerConfig, log: Log) -> None:
        self.result = OfflineRun([], config)
        self.outputs: list[TrackOutput] = []
        self.log = log
        self.feed = TrackerFeed(Tracker(config), self.outputs.append, self._drop)

    def _drop(self, kind: str, key: str, text: str) -> None:
        self.result.rejections[kind] += 1
        if self.result.rejections[kind] <= WARNINGS_PER_KIND:
            self.log(f"warning: {text}")

    def odometry(self, msg: Any, now_s: float) -> None:
        """``TrackerNode.on_odometry``."""
        self.result.odometry += 1
        sample = self.feed.odometry(msg)
        if sample is not None:
            self.result.ownship.append((sample.time_s, sample.ownship[0], sample.ownship[2]))

    def bearing(self, msg: Any, now_s: float) -> None:
        """``TrackerNode.on_bearing``; the hold's clock *now_s* is the bag time."""
        self.result.bearings += 1
        self.feed.bearing(msg, now_s)

    def flush(self, now_s: float | None) -> None:
        """``TrackerNode.on_flush_timer`` at bag time *now_s* (None: the end of the bag)."""
        self.feed.flush(now_s)

    def truth(self, msg: Any, now_s: float) -> None:
        """Keep a contact's true state (child frame = contact id)."""
        sample = conv.odometry_sample(msg)
        cid = str(msg.child_frame_id)
        self.result.truth.setdefault(cid, []).append((sample.time_s, sample.ownship))


def truth_at(
    samples: list[tuple[float, tuple[float, float, float, float]]], time_s: float
) -> tuple[float, float, float, float] | None:
    """The true state at *time_s*: the sample at that stamp, or linear interpolation between
    the two around it (None outside the samples).

    :param samples: ``(time_s, state)`` in time order.
    :param time_s: the query stamp.
    """
    times = [t for t, _ in samples]
    i = bisect.bisect_left(times, time_s)
    if i < len(times) and abs(times[i] - time_s) < 1e-9:
        return samples[i][1]
    if i == 0 or i == len(times):
        return None
    (t0, s0), (t1, s1) = samples[i - 1], samples[i]
    a = (time_s - t0) / (t1 - t0)
    mix = (1.0 - a) * np.asarray(s0) + a * np.asarray(s1)
    return (float(mix[0]), float(mix[1]), float(mix[2]), float(mix[3]))


def run_tracker(
    path: str | Path, config: TrackerConfig, topics: TrackTopics = TrackTopics(), log: Log = print
) -> OfflineRun:
    """Run the tracker over a bag.

    :param path: the bag.
    :param config: the tracker's configuration.
    :param topics: the input topics.
    :param log: where warnings go.
    """
    with BagReader(path) as bag:
        used = check_topics(bag, topics, log)
        feeder = _Feeder(config, log)
        handlers = {
            topics.odometry: feeder.odometry,
            topics.bearing: feeder.bearing,
            topics.truth: feeder.truth,
        }
        start = time.perf_counter()
        for topic, stamp, msg in bag.messages(used):
            now_s = stamp * 1e-9  # the bag time plays the node's wall clock
            feeder.flush(now_s)
            handlers[topic](msg, now_s)
        feeder.flush(None)
        feeder.result.elapsed_s = time.perf_counter() - start
    result = feeder.result
    for out in feeder.outputs:
        samples = result.truth.get(out.contact_id, [])
        result.scans.append(Scan(out, truth_at(samples, out.time_s) if samples else None))
    return result


def write_track_bag(result: OfflineRun, out: Path, storage: str, source: Path) -> None:
    """Write the estimates as ``/track/estimate`` and ``/track/odom`` (the node's messages).

    :param result: the run.
    :param out: bag directory to create.
    :param storage: ``mcap`` or ``sqlite3``.
    :param source: the input bag (named in ``custom_data``).
    """
    cfg = result.config
    custom = {
        "ppf_tma.generator": "ppf-tma bag track",
        "ppf_tma.source": str(source),
        "ppf_tma.tracker_config": repr(cfg),
    }
    qos = [qos_profile(depth=cfg.publish_queue_depth)]
    with BagWriter(out, storage, custom, discard_on_error=True) as writer:
        writer.add_topic(ESTIMATE_TOPIC, TRACK_ESTIMATE, qos)
        writer.add_topic(TRACK_ODOM_TOPIC, ODOMETRY, qos)
        for scan in result.scans:
            o = scan.output
            stamp = conv.stamp_fields(o.time_s)
            ns = stamp["sec"] * 1_000_000_000 + stamp["nanosec"]
            fields = conv.track_estimate_fields(o, cfg.world_frame)
            writer.write_message(ESTIMATE_TOPIC, ns, build_message(TRACK_ESTIMATE, fields))
            fields = conv.track_odometry_fields(o, cfg.world_frame)
            writer.write_message(TRACK_ODOM_TOPIC, ns, build_message(ODOMETRY, fields))


def run_track_command(args: argparse.Namespace, log: Log) -> int:
    """``ppf-tma bag track`` (see :mod:`ppf_tma.bag.commands`)."""
    from ppf_tma.bag import report
    from ppf_tma.bag.reader import storage_of

    config = tracker_config_from(args.params, args.filter, args.particles, args.seed)
    in_storage = storage_of(args.bag)
    out_storage = check_storage(args.storage or in_storage)
    if args.out is not None and args.out.exists():
        raise BagError(f"{args.out}: already exists, not overwriting")
    topics = TrackTopics(args.odom_topic, args.bearing_topic, args.truth_topic)
    result = run_tracker(args.bag, config, topics, log)
    if not args.quiet:
        print(report.table(result))
    print(report.summary(result))
    if args.out is not None:
        write_track_bag(result, args.out, out_storage, args.bag)
        print(f"wrote {2 * len(result.scans)} messages to {args.out} ({out_storage})")
    if args.csv is not None:
        report.write_csv(result, args.csv)
    if args.json is not None:
        report.write_json(result, args.json, args.bag)
    if args.plot is not None:
        report.plot(result, args.plot)
    return 0

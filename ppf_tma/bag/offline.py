"""``bag track``: the tracker run offline over a bag's odometry and bearings.

Each message goes through the same conversion (:mod:`ppf_tma.interface.conversions`) and the
same :class:`~ppf_tma.interface.feed.TrackerFeed` as in the ``tracker`` node's callbacks, in
the bag's order, so a bag played to the live node gives the same estimates.  The bag timestamps
play the node's wall clock: a bearing that comes before the odometry of its stamp is held
until that odometry, or until ``odom_wait_s`` of bag time have passed (the node's flush timer;
the two differ only when odometry is late by between ``odom_wait_s / rate`` and
``odom_wait_s`` while the bag is played at ``rate``).  The estimates are written as
``/track/estimate``, ``/track/odom`` and ``/track/markers`` (the node's topics and conversions;
a ``DELETEALL`` first, the markers' ``DELETE`` when a contact goes away, at the bag time it
went) into an output bag (:mod:`ppf_tma.bag.track_bag`) and/or CSV and JSON; with
``/target/truth`` in the bag, each estimate gets its position error and ``--plot`` draws
truth vs estimate.
"""

from __future__ import annotations

import math
import time
from collections import Counter
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ppf_tma.bag.errors import BagError
from ppf_tma.bag.reader import BagReader, TopicInfo
from ppf_tma.core.spelling import SPELLED_FIELDS, parse_spelling
from ppf_tma.core.tracking import Tracker, TrackerConfig, TrackOutput
from ppf_tma.interface import conversions as conv
from ppf_tma.interface import topics
from ppf_tma.interface.feed import TrackerFeed
from ppf_tma.interface.geodesy import LocalFrame
from ppf_tma.interface.memory_plan import reserved_bytes
from ppf_tma.interface.params import TrackerNodeOptions, load_params_file, tracker_settings
from ppf_tma.interface.track_summary import State, TrackRow, row_from_output, truth_at

Log = Callable[[str], None]
ESTIMATE_TOPIC = topics.absolute(topics.ESTIMATE_TOPIC)
TRACK_ODOM_TOPIC = topics.absolute(topics.TRACK_ODOM_TOPIC)
TRACK_FIX_TOPIC = topics.absolute(topics.TRACK_FIX_TOPIC)
MARKERS_TOPIC = topics.absolute(topics.MARKERS_TOPIC)
#: Topics ``track`` knows and does not need (no warning when it skips them).
KNOWN_UNUSED = (
    topics.CLOCK_TOPIC,
    *topics.ROS_INFRASTRUCTURE_TOPICS,
    ESTIMATE_TOPIC,
    TRACK_ODOM_TOPIC,
    TRACK_FIX_TOPIC,
    MARKERS_TOPIC,
    topics.absolute(topics.PARTICLES_TOPIC),
    topics.absolute(topics.PARTICLE_POSES_TOPIC),
    topics.DIAGNOSTICS_TOPIC,
)
WARNINGS_PER_KIND = 3


@dataclass(frozen=True)
class TrackTopics:
    """The input topics.

    :param odometry: ``nav_msgs/Odometry`` of the ownship.
    :param bearing: ``ppf_tma_msgs/Bearing``.
    :param truth: ``nav_msgs/Odometry`` of the contacts (child frame = contact id); optional.
    :param fix: ``sensor_msgs/NavSatFix`` of the ownship; optional (the ownship is given by
        the odometry, the fixes or both, as the tracker's ``ownship_source`` says).
    """

    odometry: str = topics.absolute(topics.OWNSHIP_ODOM_TOPIC)
    bearing: str = topics.absolute(topics.BEARING_TOPIC)
    truth: str = topics.absolute(topics.TRUTH_TOPIC)
    fix: str = topics.absolute(topics.OWNSHIP_FIX_TOPIC)


@dataclass(frozen=True)
class Scan:
    """One estimate, with the truth at its stamp when the bag has it.

    :param output: the tracker's output.
    :param truth: true ``[x, vx, y, vy]`` of the contact at the stamp, or None.
    :param geo: the local ENU frame at the datum when it was made (None: no datum yet).
    """

    output: TrackOutput
    truth: State | None
    geo: LocalFrame | None = None

    @property
    def row(self) -> TrackRow:
        """The estimate against the truth (:mod:`ppf_tma.interface.track_summary`)."""
        return row_from_output(self.output, self.truth)

    @property
    def error_m(self) -> float | None:
        """Position error of the estimate, m (None without truth)."""
        return self.row.error_m


@dataclass(frozen=True)
class Gone:
    """Contacts the tracker dropped (timeout, eviction, reset) during a run.

    :param index: how many estimates came before (the event sits between scans ``index - 1``
        and ``index``).
    :param time_s: the bag time of the message that dropped them, s.
    :param contact_ids: the contacts.
    """

    index: int
    time_s: float
    contact_ids: tuple[str, ...]


@dataclass
class OfflineRun:
    """Everything ``track`` computed.

    :param scans: the estimates in bag order.
    :param config: the tracker's configuration.
    :param options: the node options (frame, queue depths of the output bag).
    :param rejections: dropped inputs, by kind.
    :param odometry: odometry messages read.
    :param bearings: bearing messages read.
    :param elapsed_s: wall time of the run (reading, converting, filtering).
    :param ownship: ``(time_s, x, y)`` of every odometry sample (for the plot).
    :param truth: contact -> ``(time_s, state)`` samples.
    :param gone: the contacts dropped, in order.
    :param tentative_bearings: bearings still held at the end by tentative contacts (fewer
        than ``init_scans`` bearings): never published.
    :param world_frame: the frame of the outputs: ``world_frame``, or the first odometry's
        when that is empty (:class:`~ppf_tma.interface.feed_inputs.WorldFrame`), or with
        positions from fixes their local frame.
    :param fixes: fix messages read.
    :param geo: the local ENU frame at the datum (None: none: no latitude and longitude).
    :param tracker: the tracker as the run left it (its contacts' solutions, its odometry:
        what leg advice starts from).
    """

    scans: list[Scan]
    config: TrackerConfig
    options: TrackerNodeOptions = field(default_factory=TrackerNodeOptions)
    rejections: Counter[str] = field(default_factory=Counter)
    odometry: int = 0
    bearings: int = 0
    elapsed_s: float = 0.0
    ownship: list[tuple[float, float, float]] = field(default_factory=list)
    truth: dict[str, list[tuple[float, State]]] = field(default_factory=dict)
    gone: list[Gone] = field(default_factory=list)
    tentative_bearings: int = 0
    world_frame: str = ""
    tracker: Tracker | None = None
    fixes: int = 0
    geo: LocalFrame | None = None

    @property
    def scans_per_s(self) -> float:
        """Bearings processed per second of wall time."""
        return self.bearings / self.elapsed_s if self.elapsed_s > 0 else math.inf


def tracker_settings_from(
    params: Path | None,
    filter_name: str | None = None,
    particles: int | None = None,
    seed: int | None = None,
    init_scans: int | None = None,
    **overrides: Any,
) -> tuple[TrackerConfig, TrackerNodeOptions]:
    """The tracker's settings: the params file's ``tracker`` section, then the options.

    :param params: a ROS 2 params file (e.g. ``config/tracker.yaml``), or None.
    :param filter_name: ``--filter``: a filter spelling (:mod:`ppf_tma.core.spelling`),
        ``ekf+huber``, ``ukf+student-t:gate=4:init=5``: the configuration it names in every
        command (a study's cell): its filter, its likelihood (Gaussian when it spells none)
        and every option a spelling sets (the gate, the guard, initiation, ...), at the
        spelled value, else the option given (``--gate-sigma``, ``--init-scans``), else the
        spelling's default (no gate, one bearing): so ``ekf`` is the textbook EKF here as in
        ``montecarlo``, whatever the params file says.  The params file sets the rest.
    :param particles: ``--particles``.
    :param seed: ``--seed``.
    :param init_scans: ``--init-scans``.
    :param overrides: other tracker parameters given as options (None: not given), e.g.
        ``gate_sigma``, ``likelihood_nu``.
    :raises ValueError: for an invalid value, naming the parameter.
    """
    values: dict[str, Any] = load_params_file(params, "tracker") if params is not None else {}
    given: dict[str, Any] = {"particles": particles, "init_scans": init_scans}
    options = {
        name: value
        for name, value in {**given, "seed": seed, **overrides}.items()
        if value is not None
    }
    values.update(options)
    if filter_name is not None:
        values.update(spelled_settings(filter_name, options))
    return tracker_settings(values)


def spelled_settings(filter_name: str, options: Mapping[str, Any]) -> dict[str, Any]:
    """The tracker parameters a spelling sets (see :func:`tracker_settings_from`).

    :param filter_name: the spelling.
    :param options: the parameters given as command options (they fill what it leaves).
    :raises ValueError: for a bad spelling, or one naming a PPF variant.
    """
    spelling = parse_spelling(filter_name)
    if "ppf_variant" in spelling.fields:
        raise ValueError(
            f"--filter {filter_name!r}: a PPF variant is set by the tracker's PPF "
            "parameters (transition_weighting, init_sampling, ...) in --params"
        )
    cell = spelling.cell(1)  # the spelled values, and the spelling's defaults for the rest
    out: dict[str, Any] = {"filter": spelling.filter, "likelihood": spelling.likelihood}
    for name in SPELLED_FIELDS:
        if name in spelling.fields or name not in options:
            out[name] = getattr(cell, name)
    return out


def check_topics(bag: BagReader, inputs: TrackTopics, log: Log) -> list[str]:
    """The input topics present in the bag; warn about the ones ``track`` does not use.

    :raises BagError: no odometry or no bearing topic, or one of the wrong type.
    """
    have = bag.topics()
    listing = ", ".join(f"{t.name} ({t.msgtype})" for t in have.values()) or "none"
    ownship = {inputs.odometry: topics.ODOMETRY_TYPE, inputs.fix: topics.NAVSAT_FIX_TYPE}
    need = {inputs.bearing: topics.BEARING_TYPE}
    if not any(name in have for name in ownship):
        raise BagError(
            f"{bag.path}: no ownship in the bag: no {inputs.odometry} ({topics.ODOMETRY_TYPE}) "
            f"and no {inputs.fix} ({topics.NAVSAT_FIX_TYPE}) topic; it has {listing}"
        )
    need.update({name: msgtype for name, msgtype in ownship.items() if name in have})
    for name, msgtype in need.items():
        if name not in have:
            raise BagError(f"{bag.path}: no {name} topic ({msgtype}) in the bag; it has {listing}")
        _check_type(bag, have[name], msgtype)
    used = list(need)
    if inputs.truth in have:
        _check_type(bag, have[inputs.truth], topics.ODOMETRY_TYPE)
        used.append(inputs.truth)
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


def truth_sample(msg: Any) -> tuple[str, float, State]:
    """``(contact id, time_s, state)`` of a ``target/truth`` odometry message.

    :param msg: the message (child frame = contact id).
    :raises ValueError: naming the field, for an unusable orientation or a non-finite state.
    """
    sample = conv.odometry_sample(msg)
    for name, value in zip(("x", "vx", "y", "vy"), sample.ownship, strict=True):
        if not math.isfinite(value):
            raise ValueError(f"state {name} must be finite, got {value!r}")
    return str(msg.child_frame_id), sample.time_s, sample.ownship


class _Feeder:
    """Feeds decoded messages to a :class:`Tracker` through the node's :class:`TrackerFeed`."""

    def __init__(
        self, config: TrackerConfig, options: TrackerNodeOptions, log: Log, truth_topic: str
    ) -> None:
        self.result = OfflineRun([], config, options)
        self.outputs: list[TrackOutput] = []
        self.geos: list[LocalFrame | None] = []
        self.log = log
        self.truth_topic = truth_topic
        self.now_s = 0.0
        tracker = Tracker(config, reserved_bytes=reserved_bytes(config, options))
        tracker.mounts = options.mounts()
        self.feed = TrackerFeed(
            tracker,
            self._output,
            self._drop,
            gone=self._gone,
            frame=options.frame_rule(),
            reorder_window_s=options.reorder_window_s,
            ownship_source=options.ownship_source,
            datum=options.datum_point,
        )

    def _output(self, output: TrackOutput) -> None:
        """``TrackerRuntime._publish``: the estimate, with the datum known then."""
        self.outputs.append(output)
        self.geos.append(self.feed.geo)

    def _gone(self, dropped: list[tuple[str, str]]) -> None:
        ids = tuple(cid for cid, _ in dropped)
        self.result.gone.append(Gone(len(self.outputs), self.now_s, ids))

    def _drop(self, kind: str, key: str, text: str) -> None:
        self.result.rejections[kind] += 1
        if self.result.rejections[kind] <= WARNINGS_PER_KIND:
            self.log(f"warning: {text}")

    def odometry(self, msg: Any, now_s: float) -> None:
        """``TrackerRuntime.on_odometry``."""
        self.result.odometry += 1
        sample = self.feed.odometry(msg)
        if sample is not None:
            self.result.ownship.append((sample.time_s, sample.ownship[0], sample.ownship[2]))

    def fix(self, msg: Any, now_s: float) -> None:
        """``TrackerRuntime.on_fix``."""
        self.result.fixes += 1
        sample = self.feed.fix(msg)
        if sample is not None:
            self.result.ownship.append((sample.time_s, sample.ownship[0], sample.ownship[2]))

    def bearing(self, msg: Any, now_s: float) -> None:
        """``TrackerRuntime.on_bearing``; the hold's clock *now_s* is the bag time."""
        self.result.bearings += 1
        self.feed.bearing(msg, now_s)

    def flush(self, now_s: float | None) -> None:
        """``TrackerRuntime.on_flush_timer`` at bag time *now_s* (None: the end of the bag)."""
        self.feed.flush(now_s)

    def truth(self, msg: Any, now_s: float) -> None:
        """Keep a contact's true state (child frame = contact id); the truth is optional, so
        a bad message (zero quaternion, NaN position) is skipped with a warning."""
        try:
            cid, time_s, state = truth_sample(msg)
        except ValueError as exc:
            stamp = msg.header.stamp
            self.result.rejections["bad truth"] += 1
            if self.result.rejections["bad truth"] <= WARNINGS_PER_KIND:
                self.log(
                    f"warning: skipping the {self.truth_topic} message stamped "
                    f"{int(stamp.sec)}.{int(stamp.nanosec):09d}: {exc}"
                )
            return
        self.result.truth.setdefault(cid, []).append((time_s, state))


def run_tracker(
    path: str | Path,
    config: TrackerConfig,
    inputs: TrackTopics = TrackTopics(),
    log: Log = print,
    options: TrackerNodeOptions | None = None,
    until_s: float | None = None,
) -> OfflineRun:
    """Run the tracker over a bag.

    :param path: the bag.
    :param config: the tracker's configuration.
    :param inputs: the input topics.
    :param log: where warnings go.
    :param options: the node options (default: the defaults).
    :param until_s: stop after the messages of this bag time, s (None: the whole bag).
    :raises BagError: also for a damaged bag (every storage file is verified first).
    """
    with BagReader(path, verify=True) as bag:
        used = check_topics(bag, inputs, log)
        feeder = _Feeder(config, options or TrackerNodeOptions(), log, inputs.truth)
        handlers = {
            inputs.odometry: feeder.odometry,
            inputs.bearing: feeder.bearing,
            inputs.truth: feeder.truth,
            inputs.fix: feeder.fix,
        }
        start = time.perf_counter()
        for topic, stamp, msg in bag.messages(used):
            now_s = stamp * 1e-9  # the bag time plays the node's wall clock
            if until_s is not None and now_s > until_s:
                break
            feeder.now_s = now_s
            feeder.flush(now_s)
            handlers[topic](msg, now_s)
        feeder.flush(None)
        feeder.result.elapsed_s = time.perf_counter() - start
        feeder.result.tentative_bearings = feeder.feed.tracker.tentative_bearings
        feeder.result.world_frame = feeder.feed.world_frame
        feeder.result.tracker = feeder.feed.tracker
        feeder.result.geo = feeder.feed.geo
    result = feeder.result
    for out, geo in zip(feeder.outputs, feeder.geos, strict=True):
        samples = result.truth.get(out.contact_id, [])
        result.scans.append(Scan(out, truth_at(samples, out.time_s) if samples else None, geo))
    return result

"""The inputs of the reliability tests (ROS-free): the paper scenario as a live schedule.

:func:`schedule` lists what ``ros_reliab.py`` publishes and when (scenario seconds; the
helper divides by its time scale), and :func:`reference` runs the same messages through the
ROS-free tracker feed in stamp order, which is what the node must reproduce.  Messages are
built with the node's own field functions and read back with its conversions, so the
reference sees the stamps and headings the node sees (rounded to the nanosecond).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any

import numpy as np

from ppf_tma.core.models import bearing_of, wrap_angle
from ppf_tma.core.sim_config import SimConfig
from ppf_tma.core.simulation import BearingEvent, OdometryEvent, Simulation
from ppf_tma.core.tracking import Tracker, TrackerConfig, TrackOutput
from ppf_tma.interface import messages
from ppf_tma.interface.feed import TrackerFeed

STAMP0 = 1.7e9
"""Stamp of scenario time 0."""
CONTACT = "target"
SENSOR_LAG_S = 2.0
"""Scenario seconds between a bearing's stamp and its publication (the sonar's processing)."""
ODOM_PERIOD_S = 1.0
"""Odometry period, scenario seconds (the sim's default 1 Hz)."""


@dataclass(frozen=True)
class Item:
    """One publication: at scenario time ``at_s`` (after the wall offset ``extra_wall_s``)."""

    at_s: float
    extra_wall_s: float
    kind: str  # "odom" or "bearing"
    event: OdometryEvent | BearingEvent
    frame_id: str = "bow"


def ns(fields: Any) -> Any:
    """Message fields as attribute objects (what the conversions read)."""
    if isinstance(fields, dict):
        return SimpleNamespace(**{k: ns(v) for k, v in fields.items()})
    return fields


def _sim(seed: int) -> Simulation:
    return Simulation(SimConfig(seed=seed, start_time_s=STAMP0))


def truth_of(seed: int = 1) -> dict[float, np.ndarray]:
    """The contact's true state at each scan stamp."""
    sim = _sim(seed)
    states, _ = sim.contact_truth_and_bearings(0, 0)
    return {
        STAMP0 + float(t): np.asarray(s)
        for t, s in zip(sim.scenario.scan_times, states, strict=True)
    }


def odometry_events(seed: int = 1, end_s: float = 1980.0) -> list[OdometryEvent]:
    """The ownship at 1 Hz from scenario time 0 to *end_s*."""
    own = _sim(seed).scenario.ownship
    events = []
    for t in np.arange(0.0, end_s + 1e-9, ODOM_PERIOD_S):
        row = own.state(float(t))
        heading = float(wrap_angle(math.atan2(row[1], row[3])))
        events.append(OdometryEvent(STAMP0 + float(t), tuple(float(v) for v in row), heading))
    return events


def bearing_events(seed: int = 1) -> list[BearingEvent]:
    """The sim's 49 noisy bearings of the paper contact."""
    sim = _sim(seed)
    return [ev for ev in sim.events() if isinstance(ev, BearingEvent)]


def second_sensor_events(seed: int = 1, offset_s: float = 20.0) -> list[BearingEvent]:
    """A second array's bearings of the same contact, *offset_s* after each scan of the
    first (the truth moved on at its velocity; Gaussian noise of the same sigma)."""
    sim = _sim(seed)
    states, _ = sim.contact_truth_and_bearings(0, 0)
    rng = np.random.default_rng(seed + 1000)
    sigma = sim.noise.sigma_rad
    events = []
    for t, s in zip(sim.scenario.scan_times, states, strict=True):
        at = float(t) + offset_s
        target = np.array([s[0] + offset_s * s[1], s[1], s[2] + offset_s * s[3], s[3]])
        rel = target - sim.scenario.ownship.state(at)
        z = float(wrap_angle(bearing_of(rel) + sigma * rng.standard_normal()))
        events.append(BearingEvent(STAMP0 + at, CONTACT, z, sigma, 0))
    return events


def schedule(seed: int = 1, second_sensor: bool = False, late_wall_s: float = 0.3) -> list[Item]:
    """What to publish: odometry on time, the first array's bearings ``SENSOR_LAG_S`` after
    their stamps and, with *second_sensor*, the second array's bearing of each interval
    *late_wall_s* wall seconds after the first array's next bearing (so it arrives after a
    bearing stamped later than itself)."""
    items = [Item(ev.time_s - STAMP0, 0.0, "odom", ev) for ev in odometry_events(seed)]
    first = bearing_events(seed)
    items += [Item(ev.time_s - STAMP0 + SENSOR_LAG_S, 0.0, "bearing", ev, "bow") for ev in first]
    if second_sensor:
        for k, ev in enumerate(second_sensor_events(seed)):
            if k + 1 < len(first):
                at = first[k + 1].time_s - STAMP0 + SENSOR_LAG_S
                items.append(Item(at, late_wall_s, "bearing", ev, "flank"))
    items.sort(key=lambda item: (item.at_s, item.extra_wall_s, item.kind != "odom"))
    return items


def odometry_message_fields(event: OdometryEvent) -> dict[str, Any]:
    """The fields the helper publishes for an odometry event."""
    return messages.sim_odometry_fields(event, "map", "base_link")


def bearing_message_fields(event: BearingEvent, frame_id: str) -> dict[str, Any]:
    """The fields the helper publishes for a bearing event."""
    return messages.bearing_fields(event, frame_id)


def reference(items: list[Item], config: TrackerConfig) -> list[TrackOutput]:
    """The estimates of one in-order stream: every message in stamp order (odometry first
    at equal stamps), through the ROS-free feed (no hold, no window)."""
    outputs: list[TrackOutput] = []
    feed = TrackerFeed(Tracker(config), outputs.append, lambda kind, key, text: None)
    for item in sorted(items, key=lambda item: (item.event.time_s, item.kind != "odom")):
        if isinstance(item.event, OdometryEvent):
            feed.odometry(ns(odometry_message_fields(item.event)))
        else:
            feed.bearing(ns(bearing_message_fields(item.event, item.frame_id)), 0.0)
    feed.flush(None)
    return outputs

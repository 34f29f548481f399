"""The inputs of the leg-advice ROS test (ROS-free): two contacts of the paper's start (the
ownship holding 140 degrees) up to 600 s, and the advice the ROS-free feed gives on them,
which the tracker node's ``~/advise_leg`` must reproduce."""

from __future__ import annotations

from dataclasses import replace
from types import SimpleNamespace
from typing import Any

from ppf_tma.core.advice import Advice
from ppf_tma.core.presets import load_scenario
from ppf_tma.core.sim_config import SimConfig
from ppf_tma.core.simulation import BearingEvent, OdometryEvent, Simulation
from ppf_tma.core.tracking import Tracker, TrackerConfig
from ppf_tma.core.tracking.advice_inputs import advise_tracker
from ppf_tma.interface import messages
from ppf_tma.interface.advice_fields import leg_request
from ppf_tma.interface.feed import TrackerFeed

STAMP0 = 1.7e9
"""Stamp of scenario time 0."""
AT_S = 600.0
"""The advice's time, scenario s."""
HORIZON_S = 1320.0
"""The request's horizon: to the paper's last scan."""


def simulation() -> Simulation:
    """Two contacts (``target``, ``b``: the paper's target rotated 40 degrees) seen from the
    paper's ownship without its turn."""
    sim = Simulation(SimConfig(contacts=("target", "b"), seed=3, start_time_s=STAMP0))
    paper = load_scenario("paper")
    return sim.with_ownship(replace(paper.ownship, turns=()))


def items() -> list[tuple[float, OdometryEvent | BearingEvent]]:
    """``(scenario time, event)`` of the odometry and bearings up to :data:`AT_S`."""
    return [
        (e.time_s - STAMP0, e)
        for e in simulation().events(after_s=-1.0)
        if isinstance(e, OdometryEvent | BearingEvent) and e.time_s - STAMP0 <= AT_S
    ]


def odometry_fields(event: OdometryEvent) -> dict[str, Any]:
    """What the helper publishes for an odometry event."""
    return messages.sim_odometry_fields(event, "map", "base_link")


def bearing_fields(event: BearingEvent) -> dict[str, Any]:
    """What the helper publishes for a bearing."""
    return messages.bearing_fields(event, "sonar")


def _ns(fields: Any) -> Any:
    if isinstance(fields, dict):
        return SimpleNamespace(**{k: _ns(v) for k, v in fields.items()})
    return fields


def reference(config: TrackerConfig) -> Advice:
    """The advice of the ROS-free feed on the same messages (the node's conversions)."""
    feed = TrackerFeed(Tracker(config), lambda out: None, lambda kind, key, text: None)
    for _, event in items():
        if isinstance(event, OdometryEvent):
            feed.odometry(_ns(odometry_fields(event)))
        else:
            feed.bearing(_ns(bearing_fields(event)), 0.0)
    feed.flush(None)
    return advise_tracker(feed.tracker, leg_request(horizon_s=HORIZON_S))

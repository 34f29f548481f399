"""The shipped tracker node follows a turning contact over real (loopback-only) DDS: the sim
replays ``manoeuvre60`` (the target turns 60 degrees at 2400 s) to a tracker with its
default parameters, and the estimates' ``leg`` grows from 0 to 1 after the turn, the status
saying when; the node's numbers are the offline tracker's on the bearings it answered."""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import pytest
from helpers.best_effort import enough, stamp_key

from ppf_tma.core.sim_config import SimConfig
from ppf_tma.core.simulation import BearingEvent, OdometryEvent, sim_events
from ppf_tma.core.tracking import Tracker, TrackerConfig, TrackOutput
from ppf_tma.interface import conversions as conv
from ppf_tma.interface import messages
from ppf_tma.launch.nodes import RunRecords, run_scenario
from ppf_tma.launch.procs import ros_env

pytestmark = pytest.mark.ros

START_S = 1_700_000_000.0
TURN_S = 2400.0
SIM: dict[str, Any] = {
    "preset": "manoeuvre60",
    "time_scale": 400.0,
    "contacts": ["target"],
    "seed": 2,
    "start_time_s": START_S,
    "queue_depth": 4000,
}
SIM_CONFIG = SimConfig(preset="manoeuvre60", contacts=("target",), seed=2, start_time_s=START_S)
TRACKERS = {"tracker": {"publish_queue_depth": 1000}}  # the shipped defaults otherwise


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory, ros_domain: int) -> RunRecords:
    tmp = tmp_path_factory.mktemp("ros_legs")
    env = ros_env(ros_domain, log_dir=tmp / "ros_log")
    return run_scenario(env, SIM, TRACKERS, timeout_s=120.0)


def _offline(received: set[int]) -> list[TrackOutput]:
    """The sim's events through the conversions into the core tracker (shipped defaults),
    the bearings the node answered only."""
    tracker = Tracker(TrackerConfig())
    outputs: list[TrackOutput] = []
    for ev in sim_events(SIM_CONFIG):
        if isinstance(ev, OdometryEvent):
            fields = messages.sim_odometry_fields(ev, "map", "base_link")
            tracker.add_odometry(conv.odometry_sample(_message(fields)))
        elif isinstance(ev, BearingEvent) and stamp_key(ev.time_s) in received:
            msg = _message(messages.bearing_fields(ev, "base_link"))
            for r in tracker.process_bearing(conv.bearing_input(msg)):
                assert isinstance(r, TrackOutput), r
                outputs.append(r)
    return outputs


def _message(fields: Any) -> Any:
    """A message-like namespace from conversions' field dicts (duck-typed readers)."""
    if isinstance(fields, dict):
        return SimpleNamespace(**{k: _message(v) for k, v in fields.items()})
    return fields


@pytest.mark.timeout(200)
def test_the_leg_grows_after_the_turn_and_the_status_says_when(run: RunRecords) -> None:
    estimates = sorted(
        (e for e in run.estimates if e["contact_id"] == "target"), key=lambda e: e["time_s"]
    )
    assert enough(len(estimates), 120), len(estimates)
    legs = [e["leg"] for e in estimates]
    assert legs[0] == 0 and legs == sorted(legs) and legs[-1] >= 1, legs
    first = next(e for e in estimates if e["leg"] >= 1)
    assert first["time_s"] - START_S > TURN_S
    assert first["status"].startswith("leg change: leg 1 from "), first["status"]
    before = [e for e in estimates if e["time_s"] - START_S < TURN_S]
    assert {e["leg"] for e in before} == {0}
    offline = {
        stamp_key(o.time_s): o for o in _offline({stamp_key(e["time_s"]) for e in estimates})
    }
    for e in estimates:
        o = offline[stamp_key(e["time_s"])]
        assert (e["leg"], e["status"]) == (o.leg, o.status)
        assert e["state"] == pytest.approx(list(o.state), rel=1e-9, abs=1e-6)

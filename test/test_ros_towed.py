"""A towed array on real (loopback-only) DDS: the sim node publishes cone angles
(``bearing_reference: conical``), the tracker node (its shipped filter) publishes the more
likely side with the mirror while the left/right ambiguity is open, and resolves it after the
ownship's turn; its estimates are the offline tracker's on the same bearings.  The probe takes
bearings (and so lets the sim start) only once it hears the tracker's estimates: else, on a
loaded machine, it missed the tracker's first estimates and the offline tracker, fed the
bearings the probe saw answered, started two scans late."""

from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from helpers.best_effort import answered, consecutive_scans, enough, stamp_key

from ppf_tma.core.models import CONICAL
from ppf_tma.core.sim_config import SimConfig
from ppf_tma.core.simulation import BearingEvent, OdometryEvent, sim_events
from ppf_tma.core.tracking import Tracker, TrackerConfig, TrackOutput
from ppf_tma.interface import conversions as conv
from ppf_tma.interface import messages
from ppf_tma.launch.launch_files import node_launch_command
from ppf_tma.launch.nodes import RunRecords, run_scenario
from ppf_tma.launch.procs import python_cmd, ros_env, start_node, stop_all

pytestmark = pytest.mark.ros

START_S = 1_700_000_000.0
TURN_START_S = START_S + 720.0  # the paper preset's ownship turn: 720-960 s
SIM = {
    "time_scale": 200.0,
    "contacts": ["target", "b"],
    "seed": 2,
    "start_time_s": START_S,
    "queue_depth": 4000,
    "bearing_reference": "conical",
}
SIM_CONFIG = SimConfig(
    contacts=("target", "b"), seed=2, start_time_s=START_S, bearing_reference="conical"
)
TRACKERS = {"tracker": {"publish_queue_depth": 1000}}


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory, ros_domain: int) -> RunRecords:
    tmp = tmp_path_factory.mktemp("ros_towed")
    env = ros_env(ros_domain, log_dir=tmp / "ros_log")
    return run_scenario(env, SIM, TRACKERS, timeout_s=120.0)


def offline(contact: str, received: set[int]) -> list[TrackOutput]:
    """The offline tracker (shipped configuration) over the same messages of one contact."""
    tracker = Tracker(TrackerConfig())
    out: list[TrackOutput] = []
    for ev in sim_events(SIM_CONFIG):
        if isinstance(ev, OdometryEvent):
            fields = messages.sim_odometry_fields(ev, "map", "base_link")
            tracker.add_odometry(conv.odometry_sample(_ns(fields)))
        elif isinstance(ev, BearingEvent) and ev.contact_id == contact:
            if stamp_key(ev.time_s) not in received:
                continue
            msg = _ns(messages.bearing_fields(ev, "base_link"))
            out += [
                r
                for r in tracker.process_bearing(conv.bearing_input(msg))
                if isinstance(r, TrackOutput)
            ]
    return out


def _ns(fields: object) -> object:
    """A message-like namespace of a field dict (the conversions are duck-typed)."""
    if isinstance(fields, dict):
        return SimpleNamespace(**{k: _ns(v) for k, v in fields.items()})
    return fields


def test_the_sim_publishes_cone_angles(run: RunRecords) -> None:
    assert run.codes.get("sim") == 0, run.outputs.get("sim")
    assert run.bearings and all(b["reference"] == CONICAL for b in run.bearings)
    assert all(0.0 <= b["bearing"] <= math.pi for b in run.bearings)


@pytest.mark.parametrize("contact", ["target", "b"])
def test_the_tracker_resolves_the_side_after_the_turn(run: RunRecords, contact: str) -> None:
    mine = sorted(
        (e for e in run.estimates if e["contact_id"] == contact), key=lambda e: e["time_s"]
    )
    assert enough(len(mine), 49), (len(mine), run.outputs.get("tracker"))
    before = [e for e in mine if e["time_s"] < TURN_START_S]
    assert before and not any(e["ambiguity_resolved"] for e in before)
    assert all(np.isfinite(e["mirror_state"]).all() for e in before)
    assert all("left/right ambiguous" in e["status"] for e in before)
    resolved = [e for e in mine if e["ambiguity_resolved"]]
    assert resolved, [e["status"] for e in mine]
    assert resolved[0]["time_s"] > TURN_START_S
    assert all(np.isnan(e["mirror_state"]).all() for e in resolved)
    truth = {(t["contact_id"], stamp_key(t["time_s"])): t["state"] for t in run.truths}
    final = mine[-1]
    error = math.hypot(
        *(np.array(final["state"]) - truth[(contact, stamp_key(final["time_s"]))])[[0, 2]]
    )
    assert error < 1000.0
    # the node's numbers are the offline tracker's on the bearings it answered: the probe
    # heard every estimate the tracker made (its scans count 1, 2, 3, ...), so the answered
    # bearings are the ones the tracker took
    assert consecutive_scans(mine), [(e["time_s"], e["scans"]) for e in mine[:5]]
    received = answered(mine)[contact]
    expected = offline(contact, received)
    assert len(expected) == len(mine)
    for got, want in zip(mine, expected, strict=True):
        assert got["ambiguity_resolved"] == want.ambiguity_resolved
        assert got["state"] == pytest.approx(list(want.state), rel=1e-9, abs=1e-6)


@pytest.mark.timeout(120)
def test_the_probe_takes_bearings_only_once_it_hears_the_tracker(
    tmp_path: Path, ros_domain: int
) -> None:
    """``--wait-publishers 1``: no ``READY`` (no bearing subscription) until a tracker's
    estimate publisher is matched (``run_scenario`` passes its trackers' count)."""
    env = ros_env(ros_domain, log_dir=tmp_path / "ros_log")
    probe = start_node(
        python_cmd("-m", "ppf_tma.ros.probe", "--wait-publishers", "1"), env, name="probe"
    )
    nodes = [probe]
    try:
        assert probe.wait_for(r"^READY$", 5.0) is None, probe.output()
        tracker_cmd = node_launch_command(env, "tracker", {}, tmp_path)
        nodes.append(start_node(tracker_cmd, env, name="tracker"))
        assert probe.wait_for(r"^READY$", 30.0) is not None, probe.output()
        assert "listening anyway" not in probe.output()
    finally:
        stop_all(nodes)

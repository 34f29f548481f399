"""The sim node's ``target_turns`` parameter, as a real process on real (loopback-only) DDS:
the published truth turns as the triples say, and a bad value stops the node at start-up with
the parameter named."""

from __future__ import annotations

import json
import math
import subprocess
import time
from pathlib import Path
from typing import Any

import pytest
from helpers.best_effort import enough

from ppf_tma.core.sim_config import SimConfig
from ppf_tma.core.simulation import TruthEvent, sim_events
from ppf_tma.interface.probe_lines import parse_line
from ppf_tma.launch.launch_files import node_launch_command
from ppf_tma.launch.procs import python_cmd, ros_env, start_node, stop_all

pytestmark = pytest.mark.ros

START_S = 1_700_000_000.0
TURNS = [600.0, 720.0, 0.5, 1200.0, 1260.0, -1.0]  # +60 deg, then -60 deg
PARAMS: dict[str, Any] = {
    "contacts": ["target", "b"],
    "seed": 3,
    "start_time_s": START_S,
    "time_scale": 2000.0,
    "wait_for_subscribers": 1,
    "queue_depth": 4000,
    "target_turns": TURNS,
}
CONFIG = SimConfig(
    contacts=("target", "b"), seed=3, start_time_s=START_S, target_turns=tuple(TURNS)
)


def _course_deg(state: list[float]) -> float:
    return math.degrees(math.atan2(state[1], state[3])) % 360.0


@pytest.mark.timeout(120)
def test_sim_publishes_the_turning_truth(tmp_path: Path, ros_domain: int) -> None:
    env = ros_env(ros_domain, log_dir=tmp_path / "ros_log")
    probe = start_node(python_cmd("-m", "ppf_tma.ros.probe"), env, name="probe")
    nodes = [probe]
    try:
        assert probe.wait_for(r"^READY$", 30.0) is not None, probe.output()
        sim = start_node(node_launch_command(env, "sim", PARAMS, tmp_path), env, name="sim")
        nodes.append(sim)
        assert sim.wait(60.0) == 0, sim.output()
        time.sleep(1.0)  # the last messages reach the probe
    finally:
        codes = stop_all(nodes)
    assert codes["probe"] == 0, probe.output()
    records = (parse_line(line) for line in probe.lines())
    truths = [r[1] for r in records if r is not None and r[0] == "TRUTH"]
    assert len(truths) == 2 * 49, len(truths)
    expected = {
        (ev.contact_id, round(ev.time_s * 1e3)): ev.state
        for ev in sim_events(CONFIG)
        if isinstance(ev, TruthEvent)
    }
    for truth in truths:
        key = (truth["contact_id"], round(truth["time_s"] * 1e3))
        assert truth["state"] == pytest.approx(list(expected[key]), abs=1e-6), key
    courses = {
        (t["contact_id"], round(t["time_s"] - START_S)): _course_deg(t["state"]) for t in truths
    }
    # the paper target holds 220 deg, turns to 280 deg by 720 s and back to 220 deg by 1260 s;
    # contact b, rotated by 40 deg, turns the same way from 260 deg
    for contact, course in (("target", 220.0), ("b", 260.0)):
        assert courses[(contact, 560)] == pytest.approx(course, abs=1e-6)
        assert courses[(contact, 640)] == pytest.approx(course + 20.0, abs=1e-6)
        assert courses[(contact, 1000)] == pytest.approx(course + 60.0, abs=1e-6)
        assert courses[(contact, 1920)] == pytest.approx(course, abs=1e-6)


@pytest.mark.timeout(90)
def test_bad_target_turns_stop_the_sim_at_start_up(tmp_path: Path, ros_domain: int) -> None:
    env = ros_env(ros_domain, log_dir=tmp_path / "ros_log")
    cases = {
        "length": ([600.0, 720.0], "not a multiple of 3"),
        "order": ([600.0, 500.0, 0.5], "target_turns triple 0, end_s: must be > start_s"),
        "text": (["600", "720", "1"], "target_turns: wrong type"),  # integers are taken
    }
    nodes = {
        name: start_node(
            node_launch_command(env, "sim", {"target_turns": value}, tmp_path / name),
            env,
            name=name,
        )
        for name, (value, _) in cases.items()
    }
    try:
        codes = {name: node.wait(30.0) for name, node in nodes.items()}
    finally:
        stop_all(nodes.values())
    for name, (_, reason) in cases.items():
        out = nodes[name].output()
        assert codes[name] == 2, (name, codes[name], out)
        assert "invalid parameters" in out and reason in out, (name, out)


@pytest.mark.timeout(200)
def test_demo_runs_a_turning_preset(tmp_path: Path, ros_domain: int) -> None:
    """``ppf-tma demo --preset manoeuvre60``: the sim replays the turning contact (120
    bearings), the tracker answers, and the summary holds it against that preset's threshold
    (whether the shipped tracker follows the turn is issue 19's question, not this test's)."""
    out = tmp_path / "demo"
    env = ros_env(ros_domain, log_dir=tmp_path / "ros_log")
    cmd = [
        *python_cmd("-m", "ppf_tma.cli"),
        "demo",
        "--preset",
        "manoeuvre60",
        "--filter",
        "ekf",
        "--time-scale",
        "600",
        "--out",
        str(out),
        "--domain-id",
        str(ros_domain),
    ]
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=180)
    assert proc.returncode in (0, 1), proc.stdout + proc.stderr  # 1: the contact diverged
    data = json.loads((out / "demo.json").read_text())
    assert set(data["codes"].values()) == {0}, proc.stdout
    assert data["bearings"] == {"target": 120}
    assert enough(data["summary"]["ekf"]["target"]["estimates"], 120), proc.stdout
    assert "preset 'manoeuvre60'" in (out / "launch" / "sim-1.log").read_text()

"""Presets whose target turns, through every command that takes a preset (no ROS here; the
``demo`` and the sim node's ``target_turns`` are in test_ros_sim_turns.py): ``run``,
``montecarlo``, ``paper --runs``, ``bag record-sim`` (and its ``--target-turns``)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from ppf_tma.bag.reader import BagReader
from ppf_tma.cli import main
from ppf_tma.core.crlb import scenario_bound
from ppf_tma.core.presets import load_scenario
from ppf_tma.interface.conversions import odometry_sample

TURN60 = load_scenario("manoeuvre60")
FINAL_BOUND = float(scenario_bound(TURN60)[-1])


def test_run_on_a_turning_target(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "run.json"
    args = ["run", "--preset", "manoeuvre60", "--filter", "ekf", "--runs", "2", "--seed", "3"]
    assert main([*args, "--workers", "1", "--json", str(path)]) == 0
    out = capsys.readouterr().out
    assert f"CRLB of the noise {FINAL_BOUND:.1f} m" in out
    data = json.loads(path.read_text())
    assert data["scenario"]["target"]["turns"] == [
        {"start_s": 2400.0, "end_s": 2520.0, "rate_deg_s": 0.5}
    ]
    assert len(data["crlb_m"]) == 120 and data["crlb_m"][-1] == pytest.approx(FINAL_BOUND)


def test_montecarlo_on_a_turning_target(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "mc.json"
    args = ["montecarlo", "--preset", "manoeuvre30", "--filters", "ekf", "--nu", "inf"]
    assert main([*args, "--runs", "2", "--workers", "1", "--json", str(path)]) == 0
    data = json.loads(path.read_text())
    bound = float(scenario_bound(load_scenario("manoeuvre30"))[-1])
    assert data["cells"][0]["final_crlb_m"] == pytest.approx(bound)
    assert data["scenario"]["target"]["turns"][0]["rate_deg_s"] == 0.5


def test_paper_runs_on_a_turning_target(tmp_path: Path) -> None:
    out = tmp_path / "paper"
    args = ["paper", "--preset", "manoeuvre60", "--runs", "2", "--workers", "1"]
    assert main([*args, "--no-ablation", "--no-baselines", "--out", str(out)]) == 0
    results = json.loads((out / "results.json").read_text())
    assert results["crlb_m"][-1] == pytest.approx(FINAL_BOUND)
    report = (out / "report.md").read_text()
    assert "turns: +0.5 deg/s from 2400 to 2520 s" in report


def _truth_courses(bag: Path) -> dict[float, float]:
    """Scenario time -> course of the contact's truth, degrees."""
    courses = {}
    with BagReader(bag) as reader:
        for topic, stamp, msg in reader.messages():
            if topic != "/target/truth":
                continue
            state = odometry_sample(msg).ownship  # the same reading as the tracker's
            course = math.degrees(math.atan2(state[1], state[3])) % 360.0
            courses[round(stamp / 1e9 - 1e9, 3)] = course
    return courses


def test_record_sim_writes_the_turning_truth(tmp_path: Path) -> None:
    out = ["--out", str(tmp_path / "m60")]
    assert main(["bag", "record-sim", *out, "--preset", "manoeuvre60"]) == 0
    courses = _truth_courses(tmp_path / "m60")
    assert len(courses) == 120
    assert courses[2360.0] == pytest.approx(110.0, abs=1e-6)
    assert courses[2480.0] == pytest.approx(150.0, abs=1e-6)
    assert courses[4760.0] == pytest.approx(170.0, abs=1e-6)


def test_record_sim_takes_target_turns(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bag = tmp_path / "paper_turns"
    args = ["bag", "record-sim", "--out", str(bag), "--target-turns", "600", "720", "0.5"]
    assert main(args) == 0
    courses = _truth_courses(bag)
    assert courses[560.0] == pytest.approx(220.0, abs=1e-6)
    assert courses[1920.0] == pytest.approx(280.0, abs=1e-6)
    bad = ["bag", "record-sim", "--out", str(tmp_path / "bad"), "--target-turns", "600", "720"]
    assert main(bad) == 2
    assert "target_turns must hold start_s, end_s, rate_deg_s triples" in capsys.readouterr().err

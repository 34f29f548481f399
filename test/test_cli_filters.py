"""The CLI shows its choices: every filter and likelihood in the help, ``+likelihood`` for
every filter, the gate options, ``--version``, and one Kalman cell per noise condition."""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
from importlib.metadata import version
from pathlib import Path
from xml.etree import ElementTree

import pytest

import ppf_tma
from ppf_tma.cli import build_parser, main
from ppf_tma.core.cells import PARTICLE_FILTERS
from ppf_tma.core.filters import FILTERS
from ppf_tma.core.filters.config import LIKELIHOODS
from ppf_tma.interface.default_tracker import DEFAULT_FILTER, default_tracker_config
from ppf_tma.interface.params import TRACKER_SCHEMA
from ppf_tma.launch import rosbench
from ppf_tma.studies.robust_grid import parse_filter

ROOT = Path(__file__).resolve().parents[1]


def _help(*command: str) -> str:
    parser = build_parser()
    with pytest.raises(SystemExit):
        parser.parse_args([*command, "--help"])
    return ""


@pytest.mark.parametrize(
    ("command", "option"),
    [
        (["run"], "--filter"),
        (["montecarlo"], "--filters"),
        (["study"], "--filters"),
        (["bag", "track"], "--filter"),
    ],
)
def test_filter_help_lists_every_filter_and_likelihood(
    command: list[str], option: str, capsys: pytest.CaptureFixture[str]
) -> None:
    _help(*command)
    text = " ".join(capsys.readouterr().out.split())
    section = text[text.index(option + " ") :]
    for name in [*FILTERS, *LIKELIHOODS]:
        assert name in section, (command, name)
    assert "+LIKELIHOOD" in section


@pytest.mark.parametrize("command", [["run"], ["montecarlo"], ["study"], ["bag", "track"]])
def test_gate_and_likelihood_nu_options(
    command: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    _help(*command)
    text = capsys.readouterr().out
    assert "--gate-sigma" in text and "--likelihood-nu" in text


def test_bag_track_help_gives_the_shipped_defaults() -> None:
    """Each ``else`` in ``bag track --help`` is the tracker schema's default (gate 4, ...)."""
    parser = build_parser()
    bag = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    track_parser = next(
        a for a in bag.choices["bag"]._actions if isinstance(a, argparse._SubParsersAction)
    ).choices["track"]
    helps = {a.dest: a.help or "" for a in track_parser._actions}
    for name in ("gate_sigma", "likelihood_nu", "particles", "seed", "init_scans"):
        assert helps[name].endswith(f"else {TRACKER_SCHEMA.spec(name).default})"), helps[name]
    assert TRACKER_SCHEMA.spec("gate_sigma").default > 0  # the gate is on as shipped


def test_ros_bench_runs_the_shipped_tracker_by_default() -> None:
    """``ros-bench``'s default filter is ``default``: no ``filter`` parameter set, and the
    particles only for a particle filter."""
    args = build_parser().parse_args(["ros-bench"])
    assert args.filters == [DEFAULT_FILTER]
    shipped = default_tracker_config()
    params = rosbench._tracker_params(DEFAULT_FILTER, 2000)
    assert "filter" not in params
    assert ("particles" in params) == (shipped.filter in PARTICLE_FILTERS)
    assert rosbench._label(DEFAULT_FILTER) == f"default ({shipped.filter}+{shipped.likelihood})"
    assert rosbench._tracker_params("ppf", 2000) == {"filter": "ppf", "particles": 2000}
    assert rosbench._tracker_params("ekf", 2000) == {"filter": "ekf"}
    with pytest.raises(SystemExit):
        build_parser().parse_args(["ros-bench", "--filters", "default,nope"])


def test_demo_takes_the_gate_and_the_likelihood(capsys: pytest.CaptureFixture[str]) -> None:
    _help("demo")
    text = capsys.readouterr().out
    assert "--gate-sigma" in text and "--likelihood-nu" in text and "--likelihood " in text


def test_version_is_the_package_version(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as stop:
        build_parser().parse_args(["--version"])
    assert stop.value.code == 0
    assert capsys.readouterr().out.strip() == f"ppf-tma {ppf_tma.__version__}"
    package = ElementTree.parse(ROOT / "package.xml").getroot().findtext("version")
    assert package == ppf_tma.__version__ == version("ppf_tma")


@pytest.mark.parametrize("name", sorted(FILTERS))
@pytest.mark.parametrize("likelihood", LIKELIHOODS)
def test_every_filter_takes_every_likelihood(name: str, likelihood: str) -> None:
    assert parse_filter(f"{name}+{likelihood}") == (name, likelihood)
    assert parse_filter(name) == (name, "gaussian")


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["run", "--filter", "ekf+cauchy"], "likelihood must be one of gaussian, student-t"),
        (["run", "--filter", "ekf+"], "name a likelihood after '+'"),
        (["montecarlo", "--filters", "ekf,kalman"], "filter must be one of ppf, pf, ekf"),
        (["run", "--gate-sigma", "-1"], "must be a finite number >= 0"),
        (["run", "--gate-guard", "reset"], "invalid choice: 'reset'"),
        (["bag", "track", "x.mcap", "--gate-sigma", "-2"], "must be a finite number >= 0"),
    ],
)
def test_unknown_choices_answer_with_the_list(args: list[str], message: str) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "ppf_tma.cli", *args], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 2
    assert message in proc.stderr, proc.stderr
    assert "Traceback" not in proc.stderr


def test_montecarlo_runs_each_kalman_cell_once_per_condition(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Two particle counts, two nu, two gates: 2 x 2 particle cells, 4 x 2 x 2 Kalman cells;
    the gated cells report their gated bearings."""
    path = tmp_path / "mc.json"
    args = [
        "montecarlo",
        "--filters",
        "ekf,mpekf+student-t,rpekf+huber,ukf,pf",
        "--particles",
        "50,60",
        "--nu",
        "3,inf",
        "--gate-sigma",
        "0,4",
        "--runs",
        "6",
        "--workers",
        "1",
        "--json",
        str(path),
    ]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "20 cells x 6 runs" in out and "gated bearings (%)" in out
    cells = json.loads(path.read_text())["cells"]
    labels = [(c["filter"], c["particles"], c["nu"]) for c in cells]
    assert len(labels) == len(set(labels)) == 20
    gated = [c for c in cells if c["gate_sigma"]]
    assert {c["filter"] for c in gated} == {
        "ekf gate=4",
        "mpekf+student-t gate=4",
        "rpekf+huber gate=4",
        "ukf gate=4",
    }
    assert all(c["gate_guard"] == "restart" and c["gate_max_consecutive"] == 3 for c in gated)
    assert all(c["gated_scans"] == 0 for c in cells if not c["gate_sigma"])
    assert sum(c["gated_scans"] for c in gated if c["nu"] == 3.0) > 0


def test_run_takes_the_likelihood_through_its_filter(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "run.json"
    args = ["run", "--filter", "ukf+student-t", "--likelihood-nu", "4", "--gate-sigma", "5"]
    args += ["--noise", "contaminated", "--runs", "4", "--workers", "1", "--json", str(path)]
    assert main(args) == 0
    assert "ukf+student-t gate=5 noise=contaminated_5%" in capsys.readouterr().out
    (cell,) = json.loads(path.read_text())["cells"]
    assert cell["likelihood"] == "student-t" and cell["gate_sigma"] == 5.0


def test_ros_bench_counts_the_trackers_cpu_per_bearing() -> None:
    """A capacity rung reports the trackers' CPU per answered bearing (the process's utime
    and stime between its start-up and the probe's result): a figure the machine's load does
    not inflate the way it does the latency."""
    import os
    import time

    before = rosbench.process_cpu_s(os.getpid())
    assert before is not None
    deadline = time.process_time() + 0.05
    while time.process_time() < deadline:
        pass
    after = rosbench.process_cpu_s(os.getpid())
    assert after is not None and after > before
    assert rosbench.process_cpu_s(2**31 - 1) is None  # no such process
    rung = {"tracker_cpu_s": 3.0, "warmup_answered": 1000, "received": 500}
    assert rosbench.cpu_ms_per_bearing(rung) == 2.0
    assert math.isnan(rosbench.cpu_ms_per_bearing({"received": 10}))

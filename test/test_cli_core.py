"""The core subcommands of ``ppf-tma`` end to end (no ROS)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from ppf_tma.cli import main


def test_scenario_prints_and_plots(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["scenario", "--plot", str(tmp_path / "s.png")]) == 0
    out = capsys.readouterr().out
    assert "scenario paper" in out and "49 every 40 s" in out and "CRLB" in out
    assert (tmp_path / "s.png").read_bytes()[:4] == b"\x89PNG"


def test_run_writes_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "run.json"
    args = [
        "run",
        "--filter",
        "pf",
        "--particles",
        "400",
        "--noise",
        "student-t",
        "--nu",
        "5",
        "--runs",
        "3",
        "--seed",
        "4",
        "--workers",
        "1",
        "--json",
        str(path),
    ]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "pf N=400 noise=student-t nu=5 runs=3 seed=4" in out
    data = json.loads(path.read_text())
    (cell,) = data["cells"]
    assert cell["filter"] == "pf" and cell["nu"] == 5.0 and cell["runs"] == 3
    assert len(cell["rms_m"]) == len(data["crlb_m"]) == 49


def test_montecarlo_json_schema_and_table(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "mc.json"
    plot = tmp_path / "mc.png"
    args = [
        "montecarlo",
        "--filters",
        "ppf,pf,mle",
        "--particles",
        "300",
        "--nu",
        "3,inf",
        "--runs",
        "4",
        "--seed",
        "2",
        "--workers",
        "2",
        "--json",
        str(path),
        "--plot",
        str(plot),
    ]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "| possibility PF |" in out and "| standard PF |" in out and "ν=∞" in out
    assert "| NEES mean / median | N | ν=3 | ν=∞ |" in out
    data = json.loads(path.read_text())
    assert set(data) >= {"cells", "crlb_m", "scenario", "seed"}
    assert data["seed"] == 2 and data["scenario"]["name"] == "paper"
    assert {c["nu"] for c in data["cells"]} == {3.0, "inf"}
    for cell in data["cells"]:
        assert set(cell) >= {
            "filter",
            "particles",
            "nu",
            "runs",
            "divergence_pct",
            "final_rms_m",
            "rms_m",
        }
        assert cell["runs"] == 4 and len(cell["rms_m"]) == 49
        assert cell["nees_mean"] > 0 and cell["nees_median"] > 0  # every filter's NEES
    assert plot.exists()


def test_paper_writes_report_figures_and_json(tmp_path: Path) -> None:
    assert (
        main(["paper", "--runs", "2", "--no-ablation", "--out", str(tmp_path), "--workers", "2"])
        == 0
    )
    for name in ("report.md", "results.json", "fig2a_scenario.png", "fig2b_rms.png"):
        assert (tmp_path / name).exists(), name
    report = (tmp_path / "report.md").read_text()
    assert "paper 45.2" in report and "CRLB" in report
    assert "Table 1 with the baselines" in report and "| ukf | – |" in report
    results = json.loads((tmp_path / "results.json").read_text())
    cells = results["cells"]
    # 16 of Table 1 + PF and PPF at N = 20000 + 40 baselines (4 Kalman x 4 nu, 2 Student-t
    # particle filters x 2 N x 4 nu, mle and mle+student-t x 4 nu) + 13 tuned baselines (the
    # two IMMs included) and default x 4 nu
    assert "| mle+student-t | – |" in report
    assert "| ukf+student-t gate=4 init=5 | – |" in report and "| default | " in report
    assert "| imm+huber gate=4 init=5 | – |" in report
    assert len(cells) == 18 + 40 + 52
    assert "## The robust default on the paper scenario" in report
    assert len(results["robust_default"]["cells"]) == 7 * 4


def test_bench_prints_ratios(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "bench.json"
    assert main(["bench", "--particles", "300", "--repeats", "1", "--json", str(path)]) == 0
    assert "PPF / ref" in capsys.readouterr().out
    (row,) = json.loads(path.read_text())["rows"]
    assert row["particles"] == 300 and row["ppf_ms"] > 0 and row["reference_ms"] > 0


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["run", "--particles", "0"], "must be >= 1"),
        (["run", "--nu", "-3"], "must be > 0 or 'inf'"),
        (["run", "--filter", "kalman"], "filter must be one of"),
        (["montecarlo", "--nu", "3,x"], "not a number"),
        (["run", "--preset", "nope"], "unknown scenario preset 'nope'"),
        (
            ["run", "--filter", "ppf", "--ppf-variant", "nope", "--particles", "10"],
            "unknown PPF variant 'nope'",
        ),
    ],
)
def test_bad_arguments_give_one_line_and_exit_2(args: list[str], message: str) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "ppf_tma.cli", *args], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 2
    assert message in proc.stderr
    assert "Traceback" not in proc.stderr

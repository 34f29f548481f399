"""The operator's subcommands of ``ppf-tma`` end to end (no ROS): ``quality-study``."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from ppf_tma.cli import main


def test_quality_study_writes_results_and_report(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "quality"
    assert main(["quality-study", "--runs", "3", "--geometries", "1", "--out", str(out)]) == 0
    assert "2 geometries x 3 runs" in capsys.readouterr().out
    results = json.loads((out / "results.json").read_text())
    states = results["pooled"]["states"]
    assert set(states) == {"unobservable", "converging", "solid"}
    total = sum(s["estimates"] for s in states.values())
    assert total == 2 * 2 * 3 * 49  # noises x geometries x runs x scans
    assert results["thresholds"]["solid"] == 0.1
    report = (out / "report.md").read_text()
    assert "# Solution quality" in report and "| solid |" in report

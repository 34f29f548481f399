"""``ppf-tma towed-study`` end to end at a tiny size: its geometries, its results and the
report rewritten from them."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from ppf_tma.cli import main
from ppf_tma.core.conical import array_axes
from ppf_tma.studies.robust import run_robust_study
from ppf_tma.studies.robust_grid import NOISES, OPTIONAL_NOISES
from ppf_tma.studies.towed_report import _misses
from ppf_tma.studies.towed_study import LEG_SCANS, SCANS, towed_geometry, turn_scans


def test_the_geometries_share_targets_and_first_legs_across_turn_sizes() -> None:
    straight, turned = towed_geometry(0.0, 3, 7), towed_geometry(60.0, 3, 7)
    assert straight.target == turned.target and straight.scans == SCANS
    times = turned.scan_times
    axes = np.degrees(np.unwrap(array_axes(turned.ownship.state(times))))
    assert np.ptp(axes[: LEG_SCANS + 1]) == pytest.approx(0.0, abs=1e-9)
    assert abs(axes[-1] - axes[0]) == pytest.approx(60.0, abs=1e-6)
    start, end = turn_scans(turned)
    assert (start, end) == (LEG_SCANS, LEG_SCANS + 3)  # 120 s of turn: scan 23 is after it
    assert towed_geometry(60.0, 4, 7).target != turned.target


@pytest.mark.timeout(600)
def test_a_tiny_study_writes_its_results_and_report(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "towed"
    args = ["towed-study", "--geometries", "1", "--runs", "2", "--turns", "0,60"]
    assert main([*args, "--noises", "gaussian", "--out", str(out)]) == 0
    assert "2 cells (noises x turn sizes) x 1 geometries x 2 runs" in capsys.readouterr().out
    results = json.loads((out / "results.json").read_text())
    cells = {c["turn_deg"]: c for c in results["cells"]}
    assert set(cells) == {0.0, 60.0}
    straight, turned = cells[0.0]["shipped"], cells[60.0]["shipped"]
    assert straight["resolved"]["count"] == 0 and straight["resolved_before_turn"] == 0
    assert turned["resolved_before_turn"] == 0 and turned["contacts"] == 2
    assert turned["correct_within"]["count"] == 2 and turned["misses"] == []
    assert math.isfinite(turned["final_rms_over_bound"]["value"])
    assert "9" in cells[60.0]["sweep"] and results["rule"]["threshold_nats"] == 9.0
    report = (out / "report.md").read_text()
    assert "| 60° | 2 | 0 | 100.0 %" in report and "## The goals" in report
    assert "## The misses" not in report
    (out / "report.md").unlink()
    assert main(["towed-study", "--report-only", "--out", str(out)]) == 0
    assert (out / "report.md").read_text() == report
    # a second run (its times aside) is the same study to `ppf-tma compare`
    again = tmp_path / "again"
    again.mkdir()
    moved = json.loads((out / "results.json").read_text())
    moved["seconds"] += 5.0
    moved["cells"][0]["cpu_seconds"] += 1.0
    (again / "results.json").write_text(json.dumps(moved))
    assert main(["towed-study", "--report-only", "--out", str(again)]) == 0
    capsys.readouterr()
    assert main(["compare", str(out), str(again)]) == 0, capsys.readouterr().out
    moved["cells"][0]["shipped"]["contacts"] += 1
    (again / "results.json").write_text(json.dumps(moved))
    assert main(["compare", str(out / "results.json"), str(again / "results.json")]) == 1


def test_the_robust_study_takes_a_conical_condition_but_does_not_run_it_by_default() -> None:
    assert "conical" in OPTIONAL_NOISES and "conical" not in NOISES
    assert all("bearings" not in n.record() for n in NOISES.values())
    results = run_robust_study(
        runs=1,
        geometries=0,
        filters=["ekf+student-t:gate=4"],
        noises=["gaussian", "conical"],
        workers=1,
    )
    assert results["noises"]["conical"]["bearings"] == "conical"
    assert "bearings" not in results["noises"]["gaussian"]
    kinds = {c["noise_condition"]: c["noise"] for c in results["cells"]}
    assert kinds["conical"].endswith(" conical") and kinds["gaussian"] == "gaussian"


def test_the_report_lists_each_miss_with_its_geometry() -> None:
    cell = {
        "turn_deg": 30.0,
        "shipped": {
            "misses": [
                {"geometry": 3, "run": 1, "resolved_scan": -1, "wrong": False},
                {"geometry": 3, "run": 4, "resolved_scan": 23, "wrong": True},
            ]
        },
        "miss_descriptions": {"3": "towed-study geometry 3: a target astern"},
    }
    text = "\n".join(_misses([cell, {"turn_deg": 0.0, "shipped": {"misses": []}}], "x", 10))
    assert "## The misses: x" in text
    assert (
        "- 30°: g3 (run 1): never resolved; g3 (run 4): the wrong hypothesis at scan 23." in text
    )
    assert text.endswith("- g3: towed-study geometry 3: a target astern")

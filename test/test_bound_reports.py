"""The reports hold every RMS / CRLB ratio against the bound of the cell's noise (the Gaussian
one in its own column), and still read results written before the cells carried it."""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Any

import pytest

from ppf_tma.core.presets import load_scenario
from ppf_tma.studies import robust_aggregate as agg
from ppf_tma.studies.compare import compare_outputs
from ppf_tma.studies.paper_report import report_markdown
from ppf_tma.studies.robust import run_robust_study, write_study_outputs
from ppf_tma.studies.robust_report import study_markdown

REPO = Path(__file__).resolve().parents[1]
NEW_FIELDS = (
    "crlb_m",
    "final_gaussian_crlb_m",
    "final_rms_over_gaussian_crlb",
    "final_rms_over_gaussian_crlb_ci",
    "converged_final_rms_over_gaussian_crlb",
    "converged_final_rms_over_gaussian_crlb_ci",
    "init_scans",
)


@pytest.fixture(scope="module")
def study() -> dict[str, Any]:
    return run_robust_study(
        runs=4,
        geometries=0,
        seed=3,
        filters=["ekf", "default"],
        noises=["gaussian", "t3", "contaminated5"],
        particles=[100],
        workers=1,
        init_scans=[1, 3],
    )


def _old(results: dict[str, Any]) -> dict[str, Any]:
    """*results* as written before the cells carried their own bound: every ratio over the
    Gaussian bound under the plain names."""
    old = copy.deepcopy(results)
    for cell in old["cells"]:
        for name in ("final_rms_over_crlb", "converged_final_rms_over_crlb"):
            cell[name] = cell[name.replace("_crlb", "_gaussian_crlb")]
            cell[f"{name}_ci"] = cell[f"{name.replace('_crlb', '_gaussian_crlb')}_ci"]
        cell["final_crlb_m"] = cell["final_gaussian_crlb_m"]
        for name in NEW_FIELDS:
            cell.pop(name, None)
    return old


def test_the_study_report_holds_both_bounds(study: dict[str, Any]) -> None:
    report = study_markdown(study)
    assert "| paper | 168 | 203 | 173 |" in report  # the bound of each noise condition
    assert "… / Gaussian CRLB (paper)" in report
    assert "`default` is the tracker node's default configuration" in report
    t3 = next(c for c in study["cells"] if c["noise_condition"] == "t3" and c["filter"] == "ekf")
    assert agg.bound_ratio(t3) == (
        t3["converged_final_rms_over_crlb"],
        t3["converged_final_rms_over_crlb_ci"],
    )
    ratio, _ = agg.bound_ratio(t3, gaussian=True)
    assert ratio == pytest.approx(t3["converged_final_rms_over_crlb"] * 203.07 / 168.23, rel=1e-3)
    labels = {c["filter"] for c in study["cells"]}
    assert labels == {"ekf", "ekf init=3", "default"}


def test_old_results_still_make_reports_and_compare(study: dict[str, Any], tmp_path: Path) -> None:
    old = _old(study)
    report = study_markdown(old)
    assert "Final RMS position CRLB (m) of the noise" not in report  # no bound per noise
    t3 = next(c for c in old["cells"] if c["noise_condition"] == "t3")
    assert agg.bound_ratio(t3) == (None, None)  # not known from old results
    assert agg.bound_ratio(t3, gaussian=True)[0] == t3["converged_final_rms_over_crlb"]
    write_study_outputs(study, tmp_path / "new")
    (tmp_path / "old").mkdir()
    (tmp_path / "old" / "results.json").write_text(json.dumps(old))
    problems = compare_outputs(tmp_path / "old", tmp_path / "new")
    assert problems and "results differ at" in problems[0]
    assert compare_outputs(tmp_path / "new", tmp_path / "new") == []


def test_the_committed_paper_and_study_results_still_make_their_reports() -> None:
    paper = json.loads((REPO / "docs" / "paper" / "results.json").read_text())
    assert (
        report_markdown(load_scenario("paper"), paper)
        == (REPO / "docs" / "paper" / "report.md").read_text()
    )  # Gaussian cells: the same ratios
    committed = json.loads((REPO / "docs" / "study" / "results.json").read_text())
    assert "## Ranking per noise condition" in study_markdown(committed)

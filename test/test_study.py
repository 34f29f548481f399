"""The robust-TMA study: noise models, random geometries, the grid, its figures and report."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ppf_tma.cli import main
from ppf_tma.core.cell_results import CellResult
from ppf_tma.core.cells import CellSpec
from ppf_tma.core.crlb import scenario_bound
from ppf_tma.core.geometries import draw_geometries, load_distribution
from ppf_tma.core.models import BearingNoise, wrap_angle
from ppf_tma.core.montecarlo import simulate_batch
from ppf_tma.core.presets import ScenarioError, load_scenario
from ppf_tma.core.statistics import bootstrap_interval, chi2_band, nees, wilson_interval
from ppf_tma.studies import robust_aggregate as agg
from ppf_tma.studies.robust import finite_json, run_robust_study, write_study_outputs
from ppf_tma.studies.robust_grid import NOISES, parse_filter, specs_for

PAPER = load_scenario("paper")
TIMINGS = {"seconds", "filter_seconds", "ms_per_step", "seconds_per_500_runs", "workers"}


# -- noise ------------------------------------------------------------------------------------


def test_contamination_keeps_the_gaussian_part_and_hits_its_rate() -> None:
    gaussian = simulate_batch(PAPER, CellSpec("ekf", 0), 3, range(200))
    dirty = simulate_batch(PAPER, CellSpec("ekf", 0, outlier_fraction=0.1), 3, range(200))
    same = gaussian.bearings == dirty.bearings
    rate = 1.0 - same.mean()  # an outlier equal to the clean bearing has probability 0
    assert 0.08 < rate < 0.12, rate  # 9800 bearings: 3 sigma is 0.009
    residual = wrap_angle(dirty.bearings[~same] - gaussian.bearings[~same])
    assert np.abs(residual).max() > 3.0  # spurious bearings are anywhere on the circle
    assert gaussian.detected.all() and dirty.detected.all()


def test_missed_scans_hit_their_rate_and_never_the_first() -> None:
    batch = simulate_batch(PAPER, CellSpec("ekf", 0, detection_probability=0.8), 4, range(300))
    assert batch.detected[:, 0].all()
    rate = batch.detected[:, 1:].mean()
    assert 0.78 < rate < 0.82, rate  # 14400 scans: 3 sigma is 0.01
    plain = simulate_batch(PAPER, CellSpec("ekf", 0), 4, range(300))
    np.testing.assert_array_equal(batch.bearings, plain.bearings)  # common random numbers


def test_noise_validation_names_the_field() -> None:
    with pytest.raises(ValueError, match="outlier_fraction must be in"):
        BearingNoise(0.01, outlier_fraction=1.5)
    with pytest.raises(ValueError, match="detection_probability must be in"):
        BearingNoise(0.01, detection_probability=0.0)
    assert BearingNoise(0.01, 3.0, 0.05).kind == "contaminated"
    assert CellSpec("pf", 10, 3.0, outlier_fraction=0.05).noise_label == "contaminated 5% (t ν=3)"


def test_filter_labels_and_parsing() -> None:
    assert parse_filter("pf+student-t") == ("pf", "student-t")
    assert CellSpec("ppf", 5, likelihood="student-t").label == "ppf+student-t"
    assert parse_filter("ekf+student-t") == ("ekf", "student-t")  # the robust update
    assert CellSpec("rpekf", 0, likelihood="huber", gate_sigma=4.0).label == "rpekf+huber gate=4"
    assert parse_filter("mle+student-t") == ("mle", "student-t")
    assert CellSpec("mle", 0, likelihood="huber").label == "mle+huber"
    assert CellSpec("mle", 0, likelihood="huber", gate_sigma=4.0).label == "mle+huber"
    with pytest.raises(ValueError, match="likelihood must be one of"):
        parse_filter("pf+cauchy")
    specs = specs_for(["ekf", "ppf+student-t"], [100, 200], NOISES["t3"], 7)
    assert [(s.label, s.particles, s.nu, s.run_offset) for s in specs] == [
        ("ekf", 0, 3.0, 7),
        ("ppf+student-t", 100, 3.0, 7),
        ("ppf+student-t", 200, 3.0, 7),
    ]
    gated = specs_for(["ukf+student-t", "pf"], [100], NOISES["t3"], 0, (0.0, 4.0))
    assert [s.label for s in gated] == ["ukf+student-t", "ukf+student-t gate=4", "pf"]


# -- statistics -------------------------------------------------------------------------------


def test_wilson_interval_and_bootstrap() -> None:
    lo, hi = wilson_interval(0, 200)
    assert lo == 0.0 and hi == pytest.approx(0.0188, abs=1e-4)
    lo, hi = wilson_interval(100, 200)
    assert lo == pytest.approx(1 - hi) and lo < 0.5 < hi
    rng = np.random.default_rng(1)
    values = rng.normal(3.0, 1.0, 400)
    lo, hi = bootstrap_interval(values, np.mean, np.random.default_rng(2))
    assert lo < 3.0 < hi and hi - lo == pytest.approx(2 * 1.96 / 20, rel=0.2)
    assert bootstrap_interval(values, np.mean, np.random.default_rng(2)) == (lo, hi)
    band = chi2_band(100)
    assert band[0] < 4.0 < band[1] and band[1] - band[0] < 1.2


def _wilson_closed_form(k: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """The interval as core/statistics.py computed it before scipy did (Wilson 1927)."""
    p = k / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    low = 0.0 if k == 0 else max(0.0, centre - half)
    high = 1.0 if k == n else min(1.0, centre + half)
    return low, high


def test_wilson_interval_from_scipy_equals_the_closed_form() -> None:
    worst = 0.0
    for n in [*range(1, 61), 100, 199, 200, 500, 1000, 5000]:
        for k in range(n + 1):
            got = np.array(wilson_interval(k, n))
            want = np.array(_wilson_closed_form(k, n))
            worst = max(worst, float(np.abs(got - want).max()))
            assert 0.0 <= got[0] <= k / n <= got[1] <= 1.0, (k, n, got)
    # both subtract nearly equal numbers near 0 and 1: they agree to one machine epsilon
    assert worst <= np.finfo(np.float64).eps, worst
    assert wilson_interval(0, 10)[0] == 0.0
    assert wilson_interval(10, 10)[1] == 1.0
    lo90, hi90 = wilson_interval(30, 100, level=0.90)
    lo95, hi95 = wilson_interval(30, 100)
    assert lo95 < lo90 < 0.3 < hi90 < hi95
    for bad in ((-1, 10), (11, 10), (0, 0)):
        with pytest.raises(ValueError, match="need 0 <= successes <= trials"):
            wilson_interval(*bad)


def test_nees_of_a_consistent_gaussian_is_chi2_4() -> None:
    rng = np.random.default_rng(3)
    cov = np.array([[4.0, 1.0, 0.0, 0.0], [1.0, 2.0, 0.0, 0.0], [0, 0, 9.0, 0], [0, 0, 0, 1.0]])
    errors = rng.multivariate_normal(np.zeros(4), cov, 4000)
    values = nees(errors, np.broadcast_to(cov, (4000, 4, 4)), np.zeros((4000, 4)))
    assert values.mean() == pytest.approx(4.0, rel=0.05)
    one = nees(errors[:5], np.broadcast_to(cov, (5, 4, 4)), np.zeros((5, 4)))
    np.testing.assert_array_equal(one, values[:5])  # a row does not depend on the batch


def test_a_cells_nees_mean_and_median_summarise_each_runs_last_third() -> None:
    spec = CellSpec("ekf", 0)
    result = CellResult.empty(spec, 5, PAPER)
    result.errors_m[:] = 10.0
    nees_values = np.full((5, PAPER.scans), 4.0)
    third = PAPER.scans // 3
    nees_values[:, : PAPER.scans - third] = 1e9  # before the last third: not counted
    nees_values[0, -third:] = 1e12  # one run whose covariance collapsed
    nees_values[1, -third:] = 2.0
    nees_values[2, -1] = 4.0 + third  # its mean over the last third: 5
    result.nees = nees_values
    figures = result.summary(detail=True)
    assert figures["nees_scans"] == third
    assert figures["nees_mean"] == pytest.approx((1e12 + 2.0 + 5.0 + 4.0 + 4.0) / 5)
    assert figures["nees_median"] == 4.0 == result.nees_summary()["nees_median"]
    assert figures["nees_converged_median"] == 4.0
    lo, hi = figures["nees_median_ci"]
    assert 2.0 <= lo <= 4.0 <= hi <= 1e12
    result.nees = np.full((5, PAPER.scans), np.nan)  # a cell run without the NEES
    assert result.nees_summary() == {"nees_mean": None, "nees_median": None}
    assert result.summary(detail=True)["nees_median_ci"] is None


# -- geometries -------------------------------------------------------------------------------


def test_geometries_are_seeded_stable_and_have_their_thresholds() -> None:
    three, five = draw_geometries(3), draw_geometries(5)
    assert [g.name for g in five] == [f"geometry-{k}" for k in range(1, 6)]
    assert three == five[:3]  # geometry k does not change when more are drawn
    assert draw_geometries(2, seed=9) != three[:2]
    dist = load_distribution()
    for g in five:
        final_crlb = float(scenario_bound(g)[-1])
        assert g.divergence_threshold_m == max(1000.0, 5.0 * final_crlb)
        rel = g.target.state(g.scan_times) - g.ownship.state(g.scan_times)
        assert np.hypot(rel[:, 0], rel[:, 2]).min() >= 1000.0 * dist.min_range_km
        scans = dist.turn_scans if g.target_motion == "turn" else 49
        assert (g.prior, g.process_noise, g.scans) == (PAPER.prior, PAPER.process_noise, scans)


def test_geometry_table_errors(tmp_path: Path) -> None:
    text = Path(__file__).parents[1].joinpath("ppf_tma/core/presets.toml").read_text()
    path = tmp_path / "p.toml"
    path.write_text(text.replace("range_km = [4.0, 12.0]", "range_km = [12.0, 4.0]"))
    with pytest.raises(ScenarioError, match=r"geometries.range_km: expected \[low, high\]"):
        draw_geometries(1, path=path)
    path.write_text(text.split("[geometries]")[0])
    with pytest.raises(ScenarioError, match=r"no \[geometries\] table"):
        draw_geometries(1, path=path)


# -- the study --------------------------------------------------------------------------------

SMALL = {
    "runs": 6,
    "geometries": 1,
    "seed": 5,
    "filters": ["ekf", "ppf", "pf+student-t"],
    "noises": ["gaussian", "contaminated10", "pd0.8"],
    "particles": [150],
}


def _numbers(results: Any) -> Any:
    """The results without wall times."""
    if isinstance(results, dict):
        return {k: _numbers(v) for k, v in results.items() if k not in TIMINGS}
    if isinstance(results, list):
        return [_numbers(v) for v in results]
    return results


@pytest.fixture(scope="module")
def small_study() -> dict[str, Any]:
    return run_robust_study(**SMALL, workers=1)  # type: ignore[arg-type]


def test_study_is_the_same_whatever_the_workers_and_chunks(small_study: dict[str, Any]) -> None:
    other = run_robust_study(**SMALL, workers=2, chunk_runs=1)  # type: ignore[arg-type]
    assert _numbers(finite_json(other)) == _numbers(finite_json(small_study))
    cells = small_study["cells"]
    assert len(cells) == 2 * 3 * 3  # geometries x noises x filters
    assert {c["geometry"] for c in cells} == {"paper", "geometry-1"}
    offsets = {g["name"]: g for g in small_study["geometries"]}
    assert offsets["geometry-1"]["run_offset"] == 1_000_000


def test_study_cells_carry_their_figures(small_study: dict[str, Any]) -> None:
    for cell in small_study["cells"]:
        lo, hi = cell["divergence_ci_pct"]
        assert lo <= cell["divergence_pct"] <= hi
        assert len(cell["diverged_runs"]) == round(cell["divergence_pct"] * cell["runs"] / 100)
        assert cell["nees_mean"] is not None and cell["ms_per_step"] > 0
        assert cell["nees_median"] is not None
        lo, hi = cell["nees_median_ci"]
        assert lo <= cell["nees_median"] <= hi
        third, third_ci = cell["last_third_rms_m"], cell["last_third_rms_ci_m"]
        if third is not None:
            assert third_ci[0] <= third <= third_ci[1], cell
        if cell["filter"] == "ekf" and cell["noise_condition"] == "gaussian":
            assert 0.5 < cell["converged_final_rms_over_crlb"] < 3.0


def test_report_reads_its_numbers_from_the_results(
    small_study: dict[str, Any], tmp_path: Path
) -> None:
    report = write_study_outputs(small_study, tmp_path).read_text()
    for name in ("fig_divergence.png", "fig_rms_paper.png", "results.json"):
        assert (tmp_path / name).stat().st_size > 1000, name
    assert "## Where the PPF wins and where it loses" in report
    for noise in SMALL["noises"]:
        assert f"### {noise}" in report
    geos = agg.geometry_names(small_study)
    for key in agg.filter_keys(small_study):
        rate = agg.divergence(small_study, "contaminated10", key, geos)
        assert f"| {agg.filter_name(key)} | {rate.text()} |" in report
    again = json.loads((tmp_path / "results.json").read_text())
    assert main(["study", "--report-only", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "report.md").read_text() == report
    assert again["runs"] == SMALL["runs"]


def test_paired_comparison_counts_the_discordant_runs() -> None:
    results = {
        "geometries": [{"name": "g"}],
        "cells": [
            {
                "geometry": "g",
                "noise_condition": "n",
                "filter": "a",
                "particles": 0,
                "runs": 20,
                "diverged_runs": [1, 2],
            },
            {
                "geometry": "g",
                "noise_condition": "n",
                "filter": "b",
                "particles": 0,
                "runs": 20,
                "diverged_runs": [2, 3, 4, 5, 6, 7, 8, 9, 10, 11],
            },
        ],
    }
    test = agg.paired(results, "n", ("a", 0), ("b", 0), ["g"])
    assert (test.only_a, test.only_b) == (1, 9)
    assert test.p_value == pytest.approx(2 * 11 / 1024, rel=1e-9)  # exact: 2 P(X <= 1)
    assert test.verdict == "fewer"
    assert agg.ranking(results, "n", ["g"]) == [("a", 0), ("b", 0)]
    assert math.isclose(agg.divergence(results, "n", ("b", 0), ["g"]).pct, 50.0)

"""The study's best all-rounder from ``results.json`` alone (worst-case pooled divergence,
then worst-case RMS over the bound of the noise at two decimals, then cost), what the report
says about it and about ``default``, and the paper's "robust default" section and grid."""

from __future__ import annotations

import math
from typing import Any

import pytest

from ppf_tma.core.spelling import parse_spelling, spelling_of
from ppf_tma.interface.default_tracker import default_cell
from ppf_tma.studies import robust_aggregate as agg
from ppf_tma.studies import robust_select as sel
from ppf_tma.studies.paper_grid import (
    DEFAULT_GOALS_PCT,
    PAPER_NUS,
    ROBUST_DEFAULT_FILTERS,
    ROBUST_DEFAULT_NOISES,
    TUNED_BASELINES,
    baseline_labels,
    paper_cells,
    robust_default_cells,
)
from ppf_tma.studies.paper_robust import robust_default_lines
from ppf_tma.studies.robust import run_robust_study
from ppf_tma.studies.robust_choice import default_tests, selection_table, which_filter
from ppf_tma.studies.robust_grid import FILTER_NAMES, PARTICLES
from ppf_tma.studies.robust_report import study_markdown

GEOS = ("g1", "g2")
NOISES = ("n1", "n2")
RUNS = 10


def _options(text: str, particles: int = 0) -> dict[str, Any]:
    return parse_spelling(text).cell(particles).filter_options()


def _config(
    label: str,
    spelling: str,
    diverged: dict[tuple[str, str], list[int]],
    ratios: dict[str, float],
    ms: float,
) -> list[dict[str, Any]]:
    """The cells of one configuration: runs diverged per (geometry, noise), the converged
    RMS ratio per noise (the same on every geometry), its cost."""
    cells = []
    for g in GEOS:
        for n in NOISES:
            runs = diverged.get((g, n), [])
            cells.append(
                {
                    "geometry": g,
                    "noise_condition": n,
                    "filter": label,
                    "particles": 0,
                    "runs": RUNS,
                    "diverged_runs": runs,
                    "divergence_pct": 100.0 * len(runs) / RUNS,
                    "final_rms_converged_m": 100.0,
                    "final_gaussian_crlb_m": 90.0,
                    "converged_final_rms_over_crlb": ratios[n],
                    "converged_final_rms_over_crlb_ci": [ratios[n] - 0.1, ratios[n] + 0.1],
                    "ms_per_step": ms,
                    "filter_options": _options(spelling),
                }
            )
    return cells


def _results(default_as: str) -> dict[str, Any]:
    """Six configurations and ``default``, which runs the configuration *default_as*."""
    configs = {
        # worst RMS 1.20: loses the RMS tie-break against b and c
        "ekf+huber gate=4": ("ekf+huber:gate=4", {}, {"n1": 1.0, "n2": 1.2}, 0.01),
        # worst 1.104 -> 1.10; ties c at two decimals and costs more
        "ukf+huber gate=4": ("ukf+huber:gate=4", {}, {"n1": 1.1, "n2": 1.104}, 0.5),
        # worst 1.101 -> 1.10, cheaper: the winner
        "mle+student-t": ("mle+student-t", {}, {"n1": 1.101, "n2": 1.1}, 0.1),
        # best RMS, but 1 of 20 pooled runs diverged under n1: 5 %
        "ukf+student-t gate=4": (
            "ukf+student-t:gate=4",
            {("g1", "n1"): [3]},
            {"n1": 1.0, "n2": 1.0},
            0.01,
        ),
        # one divergence under each noise (5 % worst) beats two under one (10 %)
        "ekf": ("ekf", {("g1", "n1"): [1], ("g2", "n2"): [4]}, {"n1": 1.0, "n2": 1.0}, 0.0),
        "mpekf": ("mpekf", {("g1", "n1"): [1, 2]}, {"n1": 1.0, "n2": 1.0}, 0.0),
    }
    cells = []
    for label, (spelling, diverged, ratios, ms) in configs.items():
        cells += _config(label, spelling, diverged, ratios, ms)
    spelling, diverged, ratios, ms = configs[default_as]
    cells += _config("default", spelling, diverged, ratios, ms)
    return {
        "noises": {n: {} for n in NOISES},
        "geometries": [{"name": g} for g in GEOS],
        "cells": cells,
    }


def test_the_rule_ranks_by_worst_divergence_then_rms_at_two_decimals_then_cost() -> None:
    results = _results("ukf+huber gate=4")
    order = [s.key[0] for s in sel.standings(results)]
    assert order == [
        "mle+student-t",
        "ukf+huber gate=4",
        "default",  # ties its twin, after it (a stable sort)
        "ekf+huber gate=4",
        "ekf",
        "ukf+student-t gate=4",
        "mpekf",
    ]
    winner = sel.best_all_rounder(results)
    assert winner.key == ("mle+student-t", 0)
    assert (winner.worst.pct, winner.worst_ratio, winner.ms_per_step) == (0.0, 1.101, 0.1)
    assert winner.worst_ratio_noise == "n1" and winner.mean_ratio == pytest.approx(1.1005)
    assert [s.key[0] for s in sel.tied_with(results, winner)] == ["ukf+huber gate=4"]
    ekf = sel.standing(results, ("ekf", 0))
    assert (ekf.worst.diverged, ekf.worst.runs, ekf.worst_noise) == (1, 20, "n1")
    assert sel.standing(results, ("mpekf", 0)).worst.pct == 10.0


def test_rms_of_a_geometry_without_converged_runs_is_infinite_and_old_ratios_unknown() -> None:
    results = _results("ekf")
    cell = next(c for c in results["cells"] if c["filter"] == "ekf")
    cell["final_rms_converged_m"] = None
    assert sel.standing(results, ("ekf", 0)).ratios["n1"] == math.inf
    for c in results["cells"]:
        del c["final_gaussian_crlb_m"]  # written before the cells carried their bound
        c["nu"] = 3.0
    assert sel.standing(results, ("mle+student-t", 0)).ratios == {}  # not Gaussian noise


def test_which_filter_says_what_the_tracker_default_should_become() -> None:
    results = _results("ukf+huber gate=4")
    assert not sel.same_configuration(results, ("default", 0), ("mle+student-t", 0))
    text = "\n".join(which_filter(results))
    assert "**The study's best all-rounder is `mle+student-t`**" in text
    assert "worst-case divergence 0.0 [0.0, 16.1] (every condition)" in text
    assert "worst-case converged final RMS 1.10× the CRLB of the noise (n1" in text
    assert "Equal to it on divergence and RMS, more costly: `ukf+huber gate=4` (0.500 ms)" in text
    assert "**`default` is not the best all-rounder.**" in text
    assert "```yaml\nfilter: mle\nlikelihood: student-t\nlikelihood_nu: 3\ninit_scans: 1\n```" in (
        text
    )
    assert "goal for the tracker's default over the study (worst case ≤ 2 % and no " in text
    assert "**met**" in text  # default's worst case is 0 % and no configuration is better
    tests = "\n".join(default_tests(results))
    assert "the best all-rounder, `mle+student-t`" in tests
    assert "the best robust EKF, `ekf+huber gate=4`" in tests
    ranked = "\n".join(selection_table(results))
    assert "| 1 | `mle+student-t` | 0.0 [0.0, 16.1] (every condition) | 0.0 | 0.0 |" in ranked


def test_which_filter_when_default_is_the_winner() -> None:
    results = _results("mle+student-t")
    assert sel.same_configuration(results, ("default", 0), ("mle+student-t", 0))
    text = "\n".join(which_filter(results))
    assert "**`default` is the best all-rounder**" in text and "```yaml" not in text
    tests = "\n".join(default_tests(results))
    assert "`default` runs the same configuration as the best all-rounder" in tests


def test_a_default_that_diverges_more_misses_the_goal() -> None:
    results = _results("mpekf")
    text = "\n".join(which_filter(results))
    assert "worst-case divergence 10.0 [2.8, 30.1] (n1)" in text
    assert "**not met** (5 configuration(s) have a lower worst case)." in text


def test_configuration_from_old_results_reads_the_label() -> None:
    results = _results("ekf")
    for c in results["cells"]:
        del c["filter_options"]
        c["likelihood"] = "huber" if "huber" in c["filter"] else "gaussian"
    assert sel.configuration(results, ("ekf+huber gate=4", 0)) == {
        "filter": "ekf",
        "likelihood": "huber",
        "gate_sigma": 4.0,
        "gate_max_consecutive": 3,
        "gate_guard": "restart",
        "init_scans": 1,
    }
    assert sel.untuned(results, ("ekf", 0)) and not sel.untuned(results, ("ekf+huber gate=4", 0))


@pytest.fixture(scope="module")
def study() -> dict[str, Any]:
    return run_robust_study(
        runs=4,
        geometries=0,
        seed=3,
        filters=[
            "ekf",
            "ppf",
            "ekf+huber:gate=4:init=5",
            "ppf+student-t",
            "ppf+student-t:init=5",
            "mle+student-t",
            "default",
        ],
        noises=["gaussian", "contaminated10"],
        particles=[5000],
        workers=1,
    )


def test_the_study_report_states_the_choice_computed_from_the_results(
    study: dict[str, Any],
) -> None:
    report = study_markdown(study)
    for section in (
        "## Which filter",
        "## The selection rule: every configuration ranked",
        "## `default` against the alternatives, run by run",
        "## Where the PPF wins and where it loses",
        "## Ranking per noise condition",
    ):
        assert section in report, section
    winner = sel.best_all_rounder(study)
    assert f"**The study's best all-rounder is `{agg.filter_name(winner.key)}`**" in report
    assert f"worst-case divergence {winner.worst.text()}" in report
    key = sel.default_key(study)
    assert key == ("default", default_cell().particles)
    for noise in study["noises"]:
        test = agg.paired(study, noise, key, winner.key, ["paper"])
        assert f"| {noise} | {test.only_a} vs {test.only_b}, p = {test.p_value:.2g}" in report
    spelled = {c["filter"]: c["spelling"] for c in study["cells"]}
    assert spelled["ekf+huber gate=4 init=5"] == "ekf+huber:gate=4:init=5"
    assert spelled["default"] == spelling_of(default_cell())  # what the tracker resolved to


def test_the_default_grid() -> None:
    assert PARTICLES == (5000,)
    assert FILTER_NAMES[-1] == "default" and len(FILTER_NAMES) == len(set(FILTER_NAMES))
    for text in (
        "ekf",
        "ppf",
        "ppf+student-t",
        "mle",
        "mle+student-t",
        "mle+huber",
        "ppf+student-t:init=5",
        "pf+student-t:init=5",
        "ukf+student-t:gate=4:init=5",
    ):
        assert text in FILTER_NAMES, text


def test_the_paper_grid_keeps_table_1_and_adds_the_tuned_baselines() -> None:
    cells = paper_cells(ablation=False, baselines=True)
    table1 = [(c.label, c.particles, c.nu) for c in cells[:18]]
    assert table1[:16] == [
        (f, n, nu) for f in ("pf", "ppf") for n in (2000, 5000) for nu in PAPER_NUS
    ]
    assert table1[16:] == [("pf", 20000, math.inf), ("ppf", 20000, math.inf)]
    labels = {(c.label, c.particles) for c in cells}
    for label in baseline_labels():
        assert any(lab == label for lab, _ in labels), label
    assert ("ppf+student-t init=5", 5000) in labels and "default" in {lab for lab, _ in labels}
    assert len(TUNED_BASELINES) + 10 == len(baseline_labels())
    robust = robust_default_cells()
    assert len(robust) == len(ROBUST_DEFAULT_FILTERS) * len(ROBUST_DEFAULT_NOISES)
    noises = {(n, c.nu, c.outlier_fraction) for n, c in robust}
    assert noises == {
        ("gaussian", math.inf, 0.0),
        ("t3", 3.0, 0.0),
        ("contaminated5", math.inf, 0.05),
        ("contaminated10", math.inf, 0.1),
    }
    assert {c.label for _, c in robust} >= {"default", "ppf+student-t init=5", "ppf"}
    assert set(DEFAULT_GOALS_PCT) == set(ROBUST_DEFAULT_NOISES)
    assert not paper_cells(ablation=False, baselines=False)[18:]


def _robust_section(default_diverged: dict[str, int]) -> dict[str, Any]:
    cells = []
    for label in ("default", "ppf+student-t init=5"):
        for noise in ROBUST_DEFAULT_NOISES:
            k = default_diverged[noise] if label == "default" else 0
            cells.append(
                {
                    "filter": label,
                    "particles": 5000,
                    "noise_condition": noise,
                    "runs": 500,
                    "diverged_runs": list(range(k)),
                    "final_crlb_m": 170.0,
                    "final_gaussian_crlb_m": 168.2,
                    "converged_final_rms_over_crlb": 1.5,
                    "converged_final_rms_over_crlb_ci": [1.4, 1.6],
                    "converged_final_rms_over_gaussian_crlb": 1.52,
                    "converged_final_rms_over_gaussian_crlb_ci": [1.42, 1.62],
                    **({"resolved": {"filter": "ppf"}} if label == "default" else {}),
                }
            )
    return {
        "runs": 500,
        "robust_default": {
            "filters": ["default", "ppf+student-t:init=5"],
            "noises": list(ROBUST_DEFAULT_NOISES),
            "cells": cells,
        },
    }


def test_the_paper_robust_section_states_the_goals_from_the_numbers() -> None:
    text = "\n".join(
        robust_default_lines(
            _robust_section({"gaussian": 0, "t3": 2, "contaminated5": 2, "contaminated10": 10})
        )
    )
    assert "## The robust default on the paper scenario" in text
    assert "(filter = ppf)" in text
    row = (
        "| `default` N=5000 | 0.0 [0.0, 0.8] | 0.4 [0.1, 1.4] | 0.4 [0.1, 1.4] | 2.0 [1.1, 3.6] |"
    )
    assert row in text
    assert "| `default` N=5000 | 1.50 [1.40, 1.60] / 1.52 [1.42, 1.62] |" in text
    assert "| t3 | 2 vs 0, p = 0.5: same |" in text
    assert "| contaminated10 | 10 vs 0, p = 0.002: more |" in text
    assert "- contaminated10: divergence ≤ 2 %: 2.0 [1.1, 3.6] — **met** (by the measured" in text
    assert "All of them: **met**" in text
    missed = "\n".join(
        robust_default_lines(
            _robust_section({"gaussian": 0, "t3": 3, "contaminated5": 0, "contaminated10": 0})
        )
    )
    assert "- t3: divergence ≤ 0.5 %: 0.6 [0.2, 1.7] — **not met**." in missed
    assert "All of them: **not met**" in missed
    assert robust_default_lines({"runs": 5}) == []  # results before the section


def test_a_study_of_default_alone_has_nothing_to_choose() -> None:
    results = _results("ekf")
    results["cells"] = [c for c in results["cells"] if c["filter"] == "default"]
    assert which_filter(results)[2] == "The study ran `default` alone: nothing to choose."
    assert default_tests(results) == []
    assert [s.key for s in sel.standings(results)] == [("default", 0)]
    with pytest.raises(ValueError, match="no configuration besides default"):
        sel.best_all_rounder(results)

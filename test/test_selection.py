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
from ppf_tma.studies import robust_config as rcfg
from ppf_tma.studies import robust_report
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
from ppf_tma.studies.robust_goals import goals_section
from ppf_tma.studies.robust_grid import FILTER_NAMES, PARTICLES, specs_for
from ppf_tma.studies.robust_grid import NOISES as STUDY_NOISES
from ppf_tma.studies.robust_motion import motion_section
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
    assert winner.worst_ratio_condition == "n1" and winner.mean_ratio == pytest.approx(1.1005)
    assert [s.key[0] for s in sel.tied_with(results, winner)] == ["ukf+huber gate=4"]
    ekf = sel.standing(results, ("ekf", 0))
    assert (ekf.worst.diverged, ekf.worst.runs, ekf.worst_condition) == (1, 20, "n1")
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
    assert not rcfg.same_configuration(results, ("default", 0), ("mle+student-t", 0))
    text = "\n".join(which_filter(results))
    assert "**The study's best all-rounder is `mle+student-t`**" in text
    assert "worst-case divergence 0.0 [0.0, 16.1] (every condition)" in text
    assert "worst-case converged final RMS 1.10× the CRLB of the noise (n1" in text
    assert "Equal to it on divergence and RMS, more costly: `ukf+huber gate=4` (0.500 ms)" in text
    assert "**`default` is not the best all-rounder.**" in text
    assert "```yaml\nfilter: mle\nlikelihood: student-t\nlikelihood_nu: 3\ninit_scans: 1\n" in text
    assert "\nleg_threshold: 0\n" in text  # the batch estimator's options too
    assert "goal for the tracker's default over the study (worst case ≤ 2 % and no " in text
    assert "**met**" in text  # default's worst case is 0 % and no configuration is better
    tests = "\n".join(default_tests(results))
    assert "the best all-rounder, `mle+student-t`" in tests
    assert "the best robust EKF, `ekf+huber gate=4`" in tests
    ranked = "\n".join(selection_table(results))
    assert "| 1 | `mle+student-t` | 0.0 [0.0, 16.1] (every condition) | 0.0 | 0.0 |" in ranked


def test_the_batch_estimators_options_are_part_of_its_configuration() -> None:
    results = _results("ekf")
    results["cells"] += _config(
        "mle+student-t legs=16", "mle+student-t:legs=16", {}, {"n1": 1.0, "n2": 1.0}, 0.2
    )
    one_leg, legs = ("mle+student-t", 0), ("mle+student-t legs=16", 0)
    assert not rcfg.same_configuration(results, one_leg, legs)
    options = rcfg.configuration(results, legs)
    assert options["leg_threshold"] == 16.0 and "leg_threshold: 16" in rcfg.tracker_yaml(options)
    for cell in results["cells"]:  # results before issue 19 recorded no mle options
        cell["filter_options"] = {
            k: v for k, v in cell["filter_options"].items() if k not in rcfg.MLE_PARAMETERS
        }
    assert rcfg.configuration(results, one_leg) == {
        "filter": "mle",
        "likelihood": "student-t",
        "likelihood_nu": 3.0,
        "init_scans": 1,
    }


def test_which_filter_when_default_is_the_winner() -> None:
    results = _results("mle+student-t")
    assert rcfg.same_configuration(results, ("default", 0), ("mle+student-t", 0))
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
    assert rcfg.configuration(results, ("ekf+huber gate=4", 0)) == {
        "filter": "ekf",
        "likelihood": "huber",
        "gate_sigma": 4.0,
        "gate_max_consecutive": 3,
        "gate_guard": "restart",
        "init_scans": 1,
    }
    assert rcfg.untuned(results, ("ekf", 0)) and not rcfg.untuned(results, ("ekf+huber gate=4", 0))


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
    key = rcfg.default_key(study)
    assert key == ("default", default_cell().particles)
    for condition in agg.conditions(study):  # each noise on the paper's scenario: cv
        assert condition.name == f"{condition.noise} · cv"
        test = agg.paired(study, condition.noise, key, winner.key, condition.geometries)
        row = f"| {condition.name} | {test.only_a} vs {test.only_b}, p = {test.p_value:.2g}"
        assert row in report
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
        "ppf+student-t:init=5:reg=on",
        "pf+student-t:init=5:reg=on",
        "mle+student-t:legs=16",
        "ukf+student-t:gate=4:init=5",
    ):
        assert text in FILTER_NAMES, text
    # the shipped tracker is one of the grid's configurations (its cells are that one's
    # twins), so the rule can choose what the tracker ships
    shipped = default_cell().computed()
    spelled = specs_for(FILTER_NAMES[:-1], PARTICLES, STUDY_NOISES["gaussian"], 0)
    assert shipped in [spec.computed() for spec in spelled]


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


# -- issue 19: target motions and NEES consistency ----------------------------------------------

MOTION_GEOS = {
    "paper": "cv",
    "geometry-1": "cv",
    "geometry-2": "turn",
    "geometry-3": "ncv",
    "geometry-5": "turn",
}
MOTION_NOISES = ("gaussian", "t3")


def _motion_config(
    label: str,
    spelling: str,
    lost: dict[tuple[str, str], int] | None = None,
    ratio: dict[str, float] | None = None,
    nees: dict[str, float] | None = None,
    ms: float = 0.1,
) -> list[dict[str, Any]]:
    """One configuration's cells on :data:`MOTION_GEOS`: runs lost per (geometry, noise),
    the converged RMS ratio and the median NEES per target motion (1.0 and 4.0 if not
    given), its cost."""
    cells = []
    for g, motion in MOTION_GEOS.items():
        for n in MOTION_NOISES:
            k = (lost or {}).get((g, n), 0)
            r = (ratio or {}).get(motion, 1.0)
            cells.append(
                {
                    "geometry": g,
                    "target_motion": motion,
                    "noise_condition": n,
                    "filter": label,
                    "particles": 0,
                    "runs": RUNS * 2,
                    "diverged_runs": list(range(k)),
                    "final_rms_converged_m": 100.0,
                    "final_gaussian_crlb_m": 90.0,
                    "converged_final_rms_over_crlb": r,
                    "converged_final_rms_over_crlb_ci": [r - 0.1, r + 0.2],
                    "nees_mean": (nees or {}).get(motion, 4.0) * 1.5,
                    "nees_median": (nees or {}).get(motion, 4.0),
                    "nees_median_ci": [3.0, 5.0],
                    "ms_per_step": ms,
                    "filter_options": _options(spelling),
                }
            )
    return cells


def _motion_results(*configs: list[dict[str, Any]]) -> dict[str, Any]:
    return {
        "runs": RUNS * 2,
        "workers": 1,
        "noises": {n: {} for n in MOTION_NOISES},
        "geometries": [
            {
                "name": g,
                "target_motion": m,
                "final_crlb_m": 200.0,
                "scenario": {"target": {"turns": []}},
            }
            for g, m in MOTION_GEOS.items()
        ],
        "cells": [c for config in configs for c in config],
    }


def _without_motion(results: dict[str, Any]) -> dict[str, Any]:
    """*results* as written before the geometries carried their target motion."""
    return {
        **results,
        "geometries": [{"name": g["name"]} for g in results["geometries"]],
    }


def test_a_filter_whose_nees_is_50_cannot_win() -> None:
    results = _motion_results(
        # perfect and cheapest, but overconfident on turns
        _motion_config("mle+student-t", "mle+student-t", nees={"turn": 50.0}, ms=0.01),
        # honest, further from the bound, costly
        _motion_config("ukf+huber gate=4", "ukf+huber:gate=4", ratio={"turn": 1.3}, ms=0.5),
        # honest, but loses a run in 40 of t3 on turns
        _motion_config("ekf+huber gate=4", "ekf+huber:gate=4", lost={("geometry-2", "t3"): 1}),
        _motion_config("default", "mle+student-t", nees={"turn": 50.0}, ms=0.01),
    )
    order = [s.key[0] for s in sel.standings(results)]
    assert order == ["ukf+huber gate=4", "ekf+huber gate=4", "mle+student-t", "default"]
    overconfident = sel.standing(results, ("mle+student-t", 0))
    assert overconfident.nees == {"cv": 4.0, "turn": 50.0, "ncv": 4.0}
    assert overconfident.nees_moving == 50.0  # 4 turning cells at 50, 2 ncv at 4
    assert not overconfident.consistent
    assert [m.text() for m in overconfident.nees_misses] == ["turn 50 > 8"]
    assert sel.best_all_rounder(results).key == ("ukf+huber gate=4", 0)
    text = "\n".join(which_filter(results))
    dropped = (
        "Not candidates (1 of 3; median NEES not at most 8 on every target motion and at "
        "least 2 over the turn and ncv cells pooled): `mle+student-t` (turn 50 > 8)."
    )
    assert dropped in text
    assert "**The study's best all-rounder is `ukf+huber gate=4`**" in text
    assert "`default` is not a candidate: its median NEES is turn 50 > 8" in text
    assert "**`default` is not the best all-rounder.**" in text
    ranked = "\n".join(selection_table(results))
    assert "| 3 | `mle+student-t` | **no** (cv 4, turn 50, ncv 4; turn+ncv 50) |" in ranked
    assert "| 1 | `ukf+huber gate=4` | yes (cv 4, turn 4, ncv 4; turn+ncv 4) |" in ranked


def test_the_nees_of_a_motion_is_the_median_of_its_cells() -> None:
    one_bad = _motion_config("ekf", "ekf")
    for cell in one_bad:
        if (cell["geometry"], cell["noise_condition"]) == ("geometry-2", "t3"):
            cell["nees_median"] = 50.0  # one turning cell of four: a typical cell is fine
    three_bad = _motion_config("ukf", "ukf")
    for cell in three_bad:
        if cell["target_motion"] == "turn" and cell["noise_condition"] != "gaussian":
            cell["nees_median"] = None  # singular: counts as outside
        elif (cell["geometry"], cell["target_motion"]) == ("geometry-2", "turn"):
            cell["nees_median"] = 9.0
    results = _motion_results(one_bad, three_bad)
    assert sel.standing(results, ("ekf", 0)).nees == {"cv": 4.0, "turn": 4.0, "ncv": 4.0}
    ukf = sel.standing(results, ("ukf", 0))
    assert ukf.nees is not None and ukf.nees["turn"] == math.inf and not ukf.consistent
    band = _motion_results(
        _motion_config("ekf", "ekf", nees={"turn": 2.0, "ncv": 8.0}),  # the edges are inside
        _motion_config("ukf", "ukf", nees={"turn": 1.99, "ncv": 1.99}),
        _motion_config("mpekf", "mpekf", nees={"turn": 8.01}),
    )
    assert sel.standing(band, ("ekf", 0)).consistent
    assert [m.text() for m in sel.standing(band, ("ukf", 0)).nees_misses] == ["turn+ncv 1.99 < 2"]
    assert [m.text() for m in sel.standing(band, ("mpekf", 0)).nees_misses] == ["turn 8.01 > 8"]


def test_the_lower_edge_holds_where_the_truth_moves_the_upper_everywhere() -> None:
    # q > 0 against a truth with q = 0 (cv) or a fifth of it (ncv): a Kalman filter's
    # covariance is larger than its error there, conservative by design (NEES < 2); pooled
    # with the turns it must not be; above 8 it lies, on cv as anywhere
    results = _motion_results(
        _motion_config("ekf", "ekf", nees={"cv": 0.4, "ncv": 1.5}),
        _motion_config("ukf", "ukf", nees={"cv": 8.5}),
        _motion_config("mpekf", "mpekf", nees={"cv": 0.4, "turn": 1.5, "ncv": 1.5}),
    )
    ekf = sel.standing(results, ("ekf", 0))
    assert ekf.consistent and ekf.nees_moving == 4.0  # 4 turning cells at 4, 2 ncv at 1.5
    assert [m.text() for m in sel.standing(results, ("ukf", 0)).nees_misses] == ["cv 8.5 > 8"]
    assert [m.text() for m in sel.standing(results, ("mpekf", 0)).nees_misses] == [
        "turn+ncv 1.5 < 2"
    ]
    assert sel.best_all_rounder(results).key == ("ekf", 0)
    text = "\n".join(which_filter(results))
    assert "`ukf` (cv 8.5 > 8); `mpekf` (turn+ncv 1.5 < 2)." in text
    # without moving truths (every geometry cv) both edges hold on each motion
    straight = _motion_results(_motion_config("ekf", "ekf"))
    straight["geometries"] = [{**g, "target_motion": "cv"} for g in straight["geometries"]]
    for cell in straight["cells"]:
        cell["target_motion"], cell["nees_median"] = "cv", 1.5
    only = sel.standing(straight, ("ekf", 0))
    assert only.nees_moving is None and [m.text() for m in only.nees_misses] == ["cv 1.5 < 2"]


def test_a_filter_lost_on_turns_cannot_win_even_if_perfect_on_constant_velocity() -> None:
    results = _motion_results(
        # perfect on cv and ncv; 3 of the 40 turning runs under t3 lost (7.5 %), 3 % pooled
        # over all five geometries
        _motion_config("mle+student-t", "mle+student-t", lost={("geometry-2", "t3"): 3}),
        # one run lost under t3 on four geometries: 5 % at worst per motion, 4 % pooled
        _motion_config(
            "ukf+huber gate=4",
            "ukf+huber:gate=4",
            lost={(g, "t3"): 1 for g in ("paper", "geometry-1", "geometry-2", "geometry-3")},
        ),
    )
    turning = sel.standing(results, ("mle+student-t", 0))
    assert (turning.worst_condition, turning.worst.diverged, turning.worst.runs) == (
        "t3 · turn",
        3,
        40,
    )
    steady = sel.standing(results, ("ukf+huber gate=4", 0))
    assert steady.worst.pct == 5.0 and steady.worst_condition == "t3 · cv"
    assert sel.best_all_rounder(results).key == ("ukf+huber gate=4", 0)
    # pooled over every geometry (results without target motions: issue 14's rule) the
    # turning filter would have won
    assert sel.best_all_rounder(_without_motion(results)).key == ("mle+student-t", 0)
    # the same with accuracy: 1.6x the bound on turns loses to 1.25x everywhere, although
    # its mean over the five geometries (1.24x) is lower
    accurate = _motion_results(
        _motion_config("mle+student-t", "mle+student-t", ratio={"turn": 1.6}),
        _motion_config(
            "ukf+huber gate=4", "ukf+huber:gate=4", ratio={m: 1.25 for m in ("cv", "turn", "ncv")}
        ),
    )
    assert sel.best_all_rounder(accurate).key == ("ukf+huber gate=4", 0)
    assert sel.best_all_rounder(_without_motion(accurate)).key == ("mle+student-t", 0)
    assert sel.standing(accurate, ("mle+student-t", 0)).worst_ratio_condition == "gaussian · turn"


def test_ties_on_candidacy_divergence_and_rms_go_to_the_cheaper() -> None:
    results = _motion_results(
        _motion_config("ukf+huber gate=4", "ukf+huber:gate=4", ratio={"turn": 1.104}, ms=0.5),
        _motion_config("mle+student-t", "mle+student-t", ratio={"turn": 1.101}, ms=0.1),
        # cheapest and as good, but under-confident where the truth moves: after both
        _motion_config(
            "ekf+huber gate=4", "ekf+huber:gate=4", nees={"turn": 1.5, "ncv": 1.5}, ms=0.001
        ),
        _motion_config("default", "mle+student-t", ratio={"turn": 1.101}, ms=0.1),
    )
    order = [s.key[0] for s in sel.standings(results)]
    assert order == ["mle+student-t", "default", "ukf+huber gate=4", "ekf+huber gate=4"]
    winner = sel.best_all_rounder(results)
    assert [s.key[0] for s in sel.tied_with(results, winner)] == ["ukf+huber gate=4"]
    text = "\n".join(which_filter(results))
    assert "Equal to it on divergence and RMS, more costly: `ukf+huber gate=4` (0.500 ms)" in text
    assert "**`default` is the best all-rounder**" in text
    assert "the tracker's default needs no change." in text


def test_without_a_candidate_the_least_bad_wins_and_the_report_says_so() -> None:
    results = _motion_results(
        _motion_config("mle+student-t", "mle+student-t", nees={"turn": 1e3}),
        _motion_config("ekf", "ekf", nees={"turn": 20.0}, lost={("geometry-5", "t3"): 8}),
        _motion_config("default", "mle+student-t", nees={"turn": 1e3}),
    )
    assert sel.best_all_rounder(results).key == ("mle+student-t", 0)
    text = "\n".join(which_filter(results))
    assert "**No configuration is a candidate**" in text
    assert "the default is no candidate: its covariance needs fixing" in text


def test_the_ratio_of_a_condition_is_the_mean_with_the_cells_intervals_combined() -> None:
    cells = [
        {"final_rms_converged_m": 1.0, "final_gaussian_crlb_m": 1.0,
         "converged_final_rms_over_crlb": 1.0, "converged_final_rms_over_crlb_ci": [0.9, 1.2]},
        {"final_rms_converged_m": 1.0, "final_gaussian_crlb_m": 1.0,
         "converged_final_rms_over_crlb": 2.0, "converged_final_rms_over_crlb_ci": [1.8, 2.4]},
    ]  # fmt: skip
    mean, ci = agg.mean_ratio(cells)
    assert mean == 1.5 and ci is not None
    assert ci[0] == pytest.approx(1.5 - math.sqrt(0.1**2 + 0.2**2) / 2)
    assert ci[1] == pytest.approx(1.5 + math.sqrt(0.2**2 + 0.4**2) / 2)
    assert agg.mean_ratio(cells[:1]) == (1.0, pytest.approx((0.9, 1.2)))
    assert agg.mean_ratio([*cells, {"final_rms_converged_m": None}]) == (math.inf, None)


def test_the_goals_section_checks_each_goal_from_the_results() -> None:
    results = _motion_results(
        _motion_config(
            "mle+student-t",
            "mle+student-t",
            ratio={"turn": 1.4, "cv": 1.05},
            lost={("geometry-5", "t3"): 1},  # 1 of 20: 5 %
            ms=0.15,
        ),
        _motion_config("ukf+huber gate=4", "ukf+huber:gate=4", ms=0.01),
        _motion_config(
            "default",
            "mle+student-t",
            ratio={"turn": 1.4, "cv": 1.05},
            lost={("geometry-5", "t3"): 1},
            ms=0.15,
        ),
    )
    results["geometries"][2]["scenario"]["target"]["turns"] = [
        {"start_s": 1800.0, "end_s": 2000.0, "rate_deg_s": -0.5}
    ]
    results["geometries"][4]["scenario"]["target"]["turns"] = [
        {"start_s": 1500.0, "end_s": 1600.0, "rate_deg_s": 0.5}
    ]
    text = "\n".join(goals_section(results))
    assert "turn the target by -100°, +50° (50–100°; 1 to port, 1 to starboard)" in text
    assert (
        "| manoeuvring cells: lost ≤ 2 % in every cell | worst cell 5.0 [0.9, 23.6] % "
        "(geometry-5, t3); 3 of 4 cells ≤ 2 % | **not met** |"
    ) in text
    assert "| worst cell 1.40 [1.30, 1.60]× (geometry-2, gaussian); 4 of 4 cells ≤ 1.5× | " in text
    assert "**met** (its interval reaches 1.60) |" in text
    assert "4 of 4 cells in [2, 8] | **met** |" in text
    assert "| paper scenario, gaussian: 0 % diverged | 0.0 [0.0, 16.1] % (0 of 20 runs) |" in text
    assert "| paper scenario, contaminated5: 0 % diverged | not in these results | – |" in text
    assert "| paper scenario, t3: converged final RMS ≤ 1.1× the CRLB of the noise | 1.05 " in text
    assert (
        "| cost ≤ 0.2 ms per run-step | 0.150 ms, the mean over 10 cells (cv 0.150, turn " in text
    )
    # the winner, not default's configuration, gets its own columns
    columns = "| goal | `default` | verdict | the best all-rounder, `ukf+huber gate=4` | verdict |"
    assert columns in text
    missed = "`default`: 7 of 8 goals met; not met: manoeuvring cells: lost ≤ 2 % in every cell."
    assert missed in text
    assert goals_section(_without_motion(results)) == []  # results before issue 19


def test_a_study_with_target_motions_reports_them_from_its_results() -> None:
    results = _motion_results(
        _motion_config("mle+student-t", "mle+student-t", nees={"turn": 30.0}),
        _motion_config("ukf+huber gate=4", "ukf+huber:gate=4"),
        _motion_config("default", "mle+student-t", nees={"turn": 30.0}),
    )
    lines = motion_section(results)
    text = "\n".join(lines)
    assert "### turn: one target turn, then an ownship leg" in text
    assert "2 geometries, 40 runs per noise condition: geometry-2 (no target turn;" in text
    assert "| ukf+huber gate=4 | 0.0 [0.0, 8.8] | 0.0 [0.0, 8.8] |" in text
    assert "| mle+student-t | 1.00 [0.93, 1.14] | 1.00 [0.93, 1.14] |" in text
    assert "| mle+student-t | 45 / 30 | 45 / 30 |" in text
    overview = "| mle+student-t | 0.0 [0.0, 4.6]; 1.00×; NEES 4 | 0.0 [0.0, 4.6]; 1.00×; NEES 30 |"
    assert overview in text


def test_a_study_with_fewer_runs_than_the_default_says_what_it_gives_up() -> None:
    results = _motion_results(_motion_config("ekf", "ekf"))
    results.update(seed=2026, seconds=1.0, runs=50)
    header = "\n".join(robust_report._header(results))
    assert "50 runs per cell, fewer than the default study's 100" in header
    assert "up to 7.1 % (at 100 runs: 3.7 %)" in header
    results["runs"] = 100
    assert "fewer than the default" not in "\n".join(robust_report._header(results))

"""``ppf-tma advise-study``: is the advised leg a good one?  Measured by flying every
candidate.

The starts are the paper's (its ownship holding 140 degrees, the advice at 600 s: the
issue's motivating experiment) and the study's random geometries (each with its ownship
holding its first leg, the advice when its own turn would have begun).  On each start
:func:`ppf_tma.studies.advice_trials.run_trial` runs the shipped tracker to the advice's
time, asks every run's solution for advice (each variant of
:data:`~ppf_tma.studies.advice_trials.VARIANTS`, and the oracle on the true state), and flies
every candidate leg to the end.  The figures per start: the final RMS position error of each
candidate over the runs, of the best and the median candidate, and of the advised leg (each
run flies the leg its own advice picked).

Goals (issue 22): the advised final RMS at most 1.1 x the best candidate's and at most
0.5 x the median candidate's, on the paper's start and on at least 90 % of the geometries.
A geometry on which even the best candidate is above 0.5 x the median cannot meet the second
goal whatever the advice: the report counts those (``attainable``) and says so.  Geometry
``g`` (0: the paper's start) uses runs ``g * 10^6 + r`` of the seed.  The starts are
independent: ``--workers`` spreads them over processes (the numbers do not depend on it).

Two conditions besides the geometry (:mod:`ppf_tma.studies.advice_conditions`): each run's
prior range is drawn (``prior="drawn"``, the default: the truth a draw from the prior the
tracker states) or the scenario's one prior on every run (``"fixed"``, the study before the
draw); and, unless ``late_turn`` is off, every start whose target does not turn is flown
again with the target turning once after the advice (the same runs, the default variant and
the oracle only), against the same starts without the turn.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from scipy.stats import spearmanr

from ppf_tma.core.advice import LegRequest
from ppf_tma.core.cells import CellSpec
from ppf_tma.core.geometries import draw_geometries
from ppf_tma.core.presets import load_scenario
from ppf_tma.core.scenario import Scenario
from ppf_tma.core.spelling import spelling_of
from ppf_tma.core.statistics import wilson_interval
from ppf_tma.interface.default_tracker import default_cell
from ppf_tma.studies.advice_conditions import (
    PRIOR_MODES,
    draw_priors,
    initial_range_m,
    late_turn_start,
)
from ppf_tma.studies.advice_trials import ORACLE, VARIANTS, Variant, run_trial
from ppf_tma.studies.results_file import write_finite_json
from ppf_tma.studies.robust_grid import RUNS_PER_GEOMETRY

DEFAULT_RUNS = 100
"""Runs per start."""
DEFAULT_GEOMETRIES = 30
"""Random geometries besides the paper's start."""
DEFAULT_SEED = 2023
"""The study's seed."""
PAPER_AT_S = 600.0
"""The advice's time on the paper's start (the issue's experiment)."""
BEST_FACTOR = 1.1
"""Goal: advised RMS <= this x the best candidate's."""
MEDIAN_FACTOR = 0.5
"""Goal: advised RMS <= this x the median candidate's."""
GEOMETRY_GOAL = 0.9
"""Goal: the fraction of geometries meeting both."""
BOOTSTRAP = 2000
"""Resamples of the runs for the paper start's intervals."""


def study_starts(geometries: int, seed: int | None = None) -> list[tuple[Scenario, float]]:
    """``(start, advice time)``: the paper's start at 600 s, then each geometry holding its
    first leg, advised when its first ownship turn would have begun (600 s without one).

    :param geometries: random geometries.
    :param seed: their seed (default: the preset file's).
    """
    paper = load_scenario("paper")
    starts = [(replace(paper, ownship=replace(paper.ownship, turns=())), PAPER_AT_S)]
    for geometry in draw_geometries(geometries, seed):
        turns = geometry.ownship.turns
        at = turns[0].start_s if turns else PAPER_AT_S
        starts.append((replace(geometry, ownship=replace(geometry.ownship, turns=())), at))
    return starts


def _rms(errors: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(errors))))


def start_record(
    index: int,
    start: Scenario,
    at_s: float,
    spec: CellSpec,
    seed: int,
    runs: int,
    prior: str = PRIOR_MODES[0],
    variants: Sequence[Variant] = VARIANTS,
) -> dict[str, Any]:
    """One start's trial as plain data (module doc).

    :param index: the start's index (0: the paper's).
    :param start: the start.
    :param at_s: the advice's time, s.
    :param spec: the tracker's cell.
    :param seed: the study's seed.
    :param runs: runs.
    :param prior: :data:`~ppf_tma.studies.advice_conditions.PRIOR_MODES`.
    :param variants: the advice variants (the oracle is always advised).
    """
    if prior not in PRIOR_MODES:
        raise ValueError(f"prior must be one of {PRIOR_MODES}, got {prior!r}")
    cell = replace(spec, run_offset=index * RUNS_PER_GEOMETRY)
    tick = time.perf_counter()
    priors = draw_priors(start, seed, cell.run_offset, runs) if prior == "drawn" else None
    trial = run_trial(start, cell, at_s, LegRequest(), seed, runs, priors, variants)
    prior_ranges = np.array(
        [start.prior.range_m] * runs if priors is None else [p.range_m for p in priors]
    )
    rms = [_rms(trial.final_errors_m[:, c]) for c in range(len(trial.legs))]
    best, median = min(rms), float(np.median(rms))
    # each run on the leg it flew best: what a per-run choice could do knowing the future
    clairvoyant = _rms(trial.final_errors_m.min(axis=1))
    rows = np.arange(runs)
    advised = {}
    for name, chosen in trial.chosen.items():
        value = _rms(trial.final_errors_m[rows, chosen])
        counts = np.bincount(chosen, minlength=len(trial.legs))
        advised[name] = {
            "rms_m": value,
            "over_best": value / best,
            "over_median": value / median,
            "meets_best": value <= BEST_FACTOR * best,
            "meets_median": value <= MEDIAN_FACTOR * median,
            "legs_chosen": {
                f"{trial.legs[c].course_deg:.0f}": int(n) for c, n in enumerate(counts) if n
            },
        }
    return {
        "index": index,
        "name": start.name,
        "description": start.description,
        "at_s": at_s,
        "end_s": float(start.scan_times[-1]),
        "target_motion": start.target_motion,
        "truth_process_noise": start.truth_process_noise,
        "legs": [
            {
                "course_deg": leg.course_deg,
                "turn_rate_deg_s": leg.turn_rate_deg_s,
                "final_rms_m": rms[c],
                "final_median_m": float(np.median(trial.final_errors_m[:, c])),
                "predicted_range_sigma_m_median": float(
                    np.median(trial.predicted_sigma_m[VARIANTS[0].name][:, c])
                ),
                "predicted_score_median": {
                    name: float(np.median(score[:, c]))
                    for name, score in trial.predicted_score.items()
                },
            }
            for c, leg in enumerate(trial.legs)
        ],
        "best_rms_m": best,
        "best_course_deg": trial.legs[int(np.argmin(rms))].course_deg,
        "median_rms_m": median,
        "worst_rms_m": max(rms),
        "attainable": best <= MEDIAN_FACTOR * median,
        "clairvoyant_rms_m": clairvoyant,
        "clairvoyant_meets_both": clairvoyant <= BEST_FACTOR * best
        and clairvoyant <= MEDIAN_FACTOR * median,
        "error_at_advice_m_median": float(np.median(trial.at_errors_m)),
        "prior": _prior_record(prior, prior_ranges, initial_range_m(start)),
        "advised": advised,
        "advice_ms_median": 1e3 * trial.advice_s,
        "seconds": time.perf_counter() - tick,
        "_finals": trial.final_errors_m.tolist(),
        "_chosen": {k: v.tolist() for k, v in trial.chosen.items()},
    }


def _prior_record(mode: str, ranges_m: np.ndarray, truth_m: float) -> dict[str, Any]:
    """A start's priors: the mode, the true initial range and the prior range over it."""
    ratio = ranges_m / truth_m
    return {
        "mode": mode,
        "true_range_m": truth_m,
        "range_over_truth_quantiles": [float(v) for v in np.quantile(ratio, [0.05, 0.5, 0.95])],
        "within_10_percent": float(np.mean(np.abs(np.log(ratio)) <= math.log(1.1))),
    }


def _bootstrap(record: dict[str, Any], name: str, seed: int) -> dict[str, list[float]]:
    """Percentile intervals of a start's advised/best and advised/median ratios, resampling
    its runs (the candidates and the advice of a run stay together: common random numbers)."""
    finals = np.asarray(record["_finals"])
    chosen = np.asarray(record["_chosen"][name])
    runs = finals.shape[0]
    rng = np.random.default_rng(seed)
    over_best, over_median = [], []
    for _ in range(BOOTSTRAP):
        rows = rng.integers(0, runs, runs)
        rms = np.sqrt(np.mean(np.square(finals[rows]), axis=0))
        advised = math.sqrt(float(np.mean(np.square(finals[rows, chosen[rows]]))))
        over_best.append(advised / rms.min())
        over_median.append(advised / float(np.median(rms)))
    return {
        "over_best_ci": [float(v) for v in np.percentile(over_best, [2.5, 97.5])],
        "over_median_ci": [float(v) for v in np.percentile(over_median, [2.5, 97.5])],
    }


def _fractions(records: Sequence[dict[str, Any]], name: str) -> dict[str, Any]:
    """Over the geometries: how many meet each goal (with Wilson intervals)."""
    n = len(records)
    out: dict[str, Any] = {"geometries": n}
    tests = {
        "meets_best": lambda r: r["advised"][name]["meets_best"],
        "meets_median": lambda r: r["advised"][name]["meets_median"],
        "meets_both": lambda r: (
            r["advised"][name]["meets_best"] and r["advised"][name]["meets_median"]
        ),
    }
    for key, test in tests.items():
        k = sum(1 for r in records if test(r))
        out[key] = {"count": k, "fraction": k / n if n else math.nan}
        if n:
            out[key]["wilson_95"] = list(wilson_interval(k, n))
    attainable = [r for r in records if r["attainable"]]
    k = sum(1 for r in attainable if tests["meets_both"](r))
    out["attainable"] = len(attainable)
    out["clairvoyant_meets_both"] = sum(1 for r in records if r.get("clairvoyant_meets_both"))
    out["meets_both_of_attainable"] = {
        "count": k,
        "fraction": k / len(attainable) if attainable else math.nan,
    }
    ratios = [r["advised"][name]["over_best"] for r in records]
    out["over_best_median"] = float(np.median(ratios)) if ratios else math.nan
    out["over_best_geometric_mean"] = (
        float(np.exp(np.mean(np.log(ratios)))) if ratios else math.nan
    )
    return out


def run_advice_study(
    runs: int = DEFAULT_RUNS,
    geometries: int = DEFAULT_GEOMETRIES,
    seed: int = DEFAULT_SEED,
    workers: int = 1,
    geometry_seed: int | None = None,
    prior: str = PRIOR_MODES[0],
    late_turn: bool = True,
) -> dict[str, Any]:
    """Run the study; return ``results.json``'s content.

    :param runs: runs per start.
    :param geometries: random geometries besides the paper's start.
    :param seed: the study's seed.
    :param workers: processes (1: this one).
    :param geometry_seed: the geometries' seed (default: the preset file's).
    :param prior: :data:`~ppf_tma.studies.advice_conditions.PRIOR_MODES` (module doc).
    :param late_turn: also fly the starts whose target does not turn with a late turn.
    """
    if prior not in PRIOR_MODES:
        raise ValueError(f"prior must be one of {PRIOR_MODES}, got {prior!r}")
    started = time.perf_counter()
    spec = default_cell()
    starts = study_starts(geometries, geometry_seed)
    args: list[_StartArgs] = [
        (i, s, at, spec, seed, runs, prior, VARIANTS) for i, (s, at) in enumerate(starts)
    ]
    if late_turn:
        args += [
            (i, late_turn_start(s, at, seed, i), at, spec, seed, runs, prior, VARIANTS[:1])
            for i, (s, at) in enumerate(starts)
            if not s.target.turns
        ]
    if workers > 1:
        with ProcessPoolExecutor(workers) as pool:
            records = list(pool.map(_start_record, args))
    else:
        records = [_start_record(a) for a in args]
    for record in records:  # every start's intervals (the paper's and the geometries')
        for name in record["advised"]:
            record["advised"][name].update(_bootstrap(record, name, seed))
    for record in records:
        record.pop("_finals")
        record.pop("_chosen")
    main, late = records[: len(starts)], records[len(starts) :]
    paper, others = main[0], main[1:]
    names = [v.name for v in VARIANTS] + [ORACLE]
    results: dict[str, Any] = {
        "seed": seed,
        "runs": runs,
        "geometries": len(others),
        "workers": workers,
        "prior": prior,
        "filter": spelling_of(spec),
        "variants": {
            v.name: {
                "criterion": v.criterion,
                "hypotheses": v.hypotheses,
                "horizon_s": v.horizon_s,
            }
            for v in VARIANTS
        },
        "default_variant": VARIANTS[0].name,
        "goals": {
            "best_factor": BEST_FACTOR,
            "median_factor": MEDIAN_FACTOR,
            "geometry_fraction": GEOMETRY_GOAL,
        },
        "seconds": time.perf_counter() - started,
        "paper": paper,
        "starts": others,
        "summary": {name: _fractions(others, name) for name in names},
        "summary_by_target_motion": {
            motion: {
                name: _fractions([r for r in others if r["target_motion"] == motion], name)
                for name in names
            }
            for motion in dict.fromkeys(r["target_motion"] for r in others)
        },
    }
    if late_turn:
        results["late_turn"] = late_turn_results(late, main)
    return results


def late_turn_results(
    late: Sequence[dict[str, Any]], main: Sequence[dict[str, Any]]
) -> dict[str, Any]:
    """The late-turn condition (module doc): its records, the default variant's and the
    oracle's fractions over its geometries, and the same geometries' without the turn.

    :param late: the late-turn starts' records (the paper's first when it is one).
    :param main: every start's record without the turn (index order, the paper's first).
    """
    by_index = {r["index"]: r for r in main}
    paper = next((r for r in late if r["index"] == 0), None)
    others = [r for r in late if r["index"] != 0]
    same = [by_index[r["index"]] for r in others]
    names = list(late[0]["advised"]) if late else []
    return {
        "paper": paper,
        "starts": list(others),
        "summary": {name: _fractions(others, name) for name in names},
        "without_turn": {name: _fractions(same, name) for name in names},
    }


_StartArgs = tuple[int, Scenario, float, CellSpec, int, int, str, Sequence[Variant]]


def _start_record(args: _StartArgs) -> dict[str, Any]:
    return start_record(*args)


def _pct(value: float) -> str:
    return "–" if not math.isfinite(value) else f"{100.0 * value:.0f} %"


def advice_markdown(results: dict[str, Any]) -> str:
    """``report.md`` of the study (from its results only).

    :param results: :func:`run_advice_study`'s results.
    """
    default = results["default_variant"]
    goals = results["goals"]
    paper = results["paper"]
    pa = paper["advised"][default]
    lines = [
        "# Leg advice: the advised leg against every leg flown",
        "",
        f"Generated by `ppf-tma advise-study --runs {results['runs']} --geometries "
        f"{results['geometries']}{_options_text(results)}` (seed {results['seed']}, "
        f"{results['workers']} "
        f"process(es), {results['seconds']:.0f} s). The tracker is the shipped default "
        f"({results['filter']}). On each start the tracker runs to the advice's time, each "
        "run's solution is advised (12 courses, 0.5°/s, to the last scan; "
        "`ppf_tma/core/advice.py`) and every candidate is flown to the end by a copy of that "
        "run's filter on the bearings it brings (common random numbers). The advised leg's "
        "final RMS is over the legs each run's own advice picked. " + _prior_text(results),
        "",
        f"Goals: advised final RMS ≤ {goals['best_factor']:g} × the best candidate's and ≤ "
        f"{goals['median_factor']:g} × the median candidate's, on the paper's start and on ≥ "
        f"{100 * goals['geometry_fraction']:.0f} % of the geometries.",
        "",
        "## The paper's start (ownship holding 140°, advice at 600 s)",
        "",
        f"Final RMS of the candidates: best {paper['best_rms_m']:.0f} m (course "
        f"{paper['best_course_deg']:.0f}°), median {paper['median_rms_m']:.0f} m, worst "
        f"{paper['worst_rms_m']:.0f} m. The advised leg ({_chosen_text(pa)}): "
        f"**{pa['rms_m']:.0f} m = {pa['over_best']:.2f} × the best** (95 % bootstrap "
        f"[{pa['over_best_ci'][0]:.2f}, {pa['over_best_ci'][1]:.2f}]) **and "
        f"{pa['over_median']:.2f} × the median** ([{pa['over_median_ci'][0]:.2f}, "
        f"{pa['over_median_ci'][1]:.2f}]): "
        + ("both goals met." if pa["meets_best"] and pa["meets_median"] else _missed(pa)),
        "",
        "| course | turn | final RMS | final median | predicted range σ (median) |",
        "|---|---|---|---|---|",
    ]
    for leg in paper["legs"]:
        lines.append(
            f"| {leg['course_deg']:.0f}° | {leg['turn_rate_deg_s']:+.1f}°/s | "
            f"{leg['final_rms_m']:.0f} m | {leg['final_median_m']:.0f} m | "
            f"{leg['predicted_range_sigma_m_median']:.0f} m |"
        )
    summary = results["summary"]
    lines += [
        "",
        f"## The geometries ({results['geometries']})",
        "",
        "| variant | ≤ 1.1 × best | ≤ 0.5 × median | both (goal ≥ 90 %) | both, of the attainable "
        "| advised / best: median, geometric mean |",
        "|---|---|---|---|---|---|",
    ]
    for name, f in summary.items():
        label = _variant_label(results, name)
        lines.append(
            f"| {label} | {_frac(f['meets_best'])} | {_frac(f['meets_median'])} | "
            f"{_frac(f['meets_both'])} | {f['meets_both_of_attainable']['count']} of "
            f"{f['attainable']} | {f['over_best_median']:.2f}, "
            f"{f['over_best_geometric_mean']:.2f} |"
        )
    motions = results.get("summary_by_target_motion", {})
    if motions:
        lines += [
            "",
            "By the target's motion after the advice (a `turn` geometry's target turns later: "
            "the advice, like any leg planning on a constant-velocity solution, cannot foresee "
            "it), the default variant and the oracle:",
            "",
            "| target motion | geometries | attainable | ≤ 1.1 × best | ≤ 0.5 × median | both | "
            "oracle: ≤ 1.1 × best, both |",
            "|---|---|---|---|---|---|---|",
        ]
        for motion, block in motions.items():
            f, o = block[default], block[ORACLE]
            lines.append(
                f"| {motion} | {f['geometries']} | {f['attainable']} | {_frac(f['meets_best'])} "
                f"| {_frac(f['meets_median'])} | {_frac(f['meets_both'])} | "
                f"{_pct(o['meets_best']['fraction'])}, {_pct(o['meets_both']['fraction'])} |"
            )
    d = summary[default]
    lines += [
        "",
        f"*Attainable*: a geometry on which the best candidate itself is at most "
        f"{goals['median_factor']:g} × the median candidate ({d['attainable']} of "
        f"{d['geometries']}); on the others no one leg meets the median goal. "
        "The *oracle* row is the default criterion on the true state at the advice's time: "
        "what the advice picks when the solution is exact, so the gap between it and the "
        "default row is what the solution's uncertainty before the manoeuvre costs, and the "
        "gap between the oracle and 1.0 what the Fisher information does not predict of the "
        "tracker's actual final error.",
        "",
        "The variants (`ppf_tma/core/advice.py`): `range_sigma`, the predicted range σ at the "
        "last scan; `det_fim`, the predicted log det of the information; `position_error`, the "
        "predicted final position error (the root of the bound's position trace); `rollout`, "
        "that error found by refitting, with the batch estimator's cost and solver, the "
        "noise-free bearings of the states the advice is scored on; *3 range hypotheses* "
        "(Gauss-Hermite along the range) or *8 cubature points of the covariance*: the "
        "criterion averaged over states drawn from the solution's covariance; *scored at "
        "1200 s*: the criterion at the CLI's default horizon instead of at the last scan, "
        "where the final error is measured. " + _reachable_text(d, goals),
        "",
        "## Every start, the default variant",
        "",
        "The ratios' 95 % intervals are bootstrap percentiles over the start's runs (the "
        "candidates and the advice of a run resampled together). "
        "*Rank ρ*: Spearman's rank correlation over the 12 legs between the predicted range σ "
        "(the median over the runs' advice) and the final RMS flown (1: the prediction ranks "
        "the legs as flying them does); *RMS / σ*: the median over the legs of the final RMS "
        "over the predicted σ (below 1: the tracker does better than the prediction says).",
        "",
        "| start | target | advice at | best (course) | median | worst | advised (courses picked) "
        "| / best | / median | met | rank ρ | RMS / σ |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in [paper, *results["starts"]]:
        a = r["advised"][default]
        met = _met(a)
        note = "" if r["attainable"] else " (median unattainable)"
        lines.append(
            f"| {r['name']} | {r['target_motion']} | {r['at_s']:.0f} s | "
            f"{r['best_rms_m']:.0f} m ({r['best_course_deg']:.0f}°) | {r['median_rms_m']:.0f} m "
            f"| {r['worst_rms_m']:.0f} m | {a['rms_m']:.0f} m ({_chosen_text(a)}) | "
            f"{_with_ci(a, 'over_best')} | {_with_ci(a, 'over_median')} | {met}{note} | "
            f"{prediction_rank_correlation(r):+.2f} | {_rms_over_predicted(r):.2f} |"
        )
    misses = [
        r
        for r in results["starts"]
        if not (r["advised"][default]["meets_best"] and r["advised"][default]["meets_median"])
    ]
    lines += [
        "",
        f"## Misses ({len(misses)} of {results['geometries']} geometries) and why",
        "",
        "Each miss is given its causes from the study's own numbers (`miss_causes`): "
        "*unattainable* (the best candidate itself is above "
        f"{goals['median_factor']:g} × the median: no leg meets the median goal), "
        "*target turn* (the target turns after the advice: a plan on the constant-velocity "
        "solution cannot foresee it), *solution* (the oracle, advised on the true state, "
        "meets the goal the advice missed: the solution's error at the advice misled it) and "
        "*criterion* (the oracle misses it too: the predicted range σ does not rank the legs "
        "as the tracker's final error does). The best candidate is picked after the fact on "
        "the same runs (the minimum of 12 noisy RMS values), so even a perfect ranking "
        "scores above 1.0 × the best.",
        "",
    ]
    open_misses = [r["name"] for r in misses if not_excluded(r, default)]
    if any("over_best_ci" in r["advised"][default] for r in misses):
        lines += [
            f"Misses that their 95 % bootstrap intervals do not exclude (both lower ends "
            f"within the goals: {results['runs']} runs cannot tell): {len(open_misses)} of "
            f"{len(misses)}" + (f": {', '.join(open_misses)}." if open_misses else "."),
            "",
        ]
    counts = dict.fromkeys(MISS_CAUSES, 0)
    for r in misses:
        causes = miss_causes(r, default)
        for cause in causes:
            counts[cause] += 1
        lines.append(
            f"- {r['name']} ({r['target_motion']}): {_missed(r['advised'][default])}; "
            f"causes: {', '.join(causes)}; {miss_text(r, default)}. {r['description']}"
        )
    lines += [
        "",
        "Causes over the misses (a miss may have several): "
        + ", ".join(f"{cause} {n}" for cause, n in counts.items())
        + ". What a Fisher criterion could do at best on these starts (the whole track's "
        "bound on the true state), and why the fixed prior makes the least informative leg "
        "fly best where it happens to sit on the truth: `benchmarks/advice_ceiling.py`, "
        "docs/studies.md.",
        "",
    ]
    if results.get("late_turn"):
        lines += late_turn_lines(results)
    return "\n".join(lines) + "\n"


def _options_text(results: dict[str, Any]) -> str:
    """The study's options besides its size, as given on the command line."""
    text = " --prior fixed" if results.get("prior", "fixed") == "fixed" else ""
    return text + ("" if results.get("late_turn") else " --no-late-turn")


def _prior_text(results: dict[str, Any]) -> str:
    """How the runs' priors were set (:mod:`ppf_tma.studies.advice_conditions`)."""
    if results.get("prior", "fixed") == "fixed":
        return (
            "Prior: the scenario's one prior on every run (`--prior fixed`; range 10 ± 3.5 km "
            "at the first scan), which sits near the truth on some starts by chance."
        )
    within = [r["prior"]["within_10_percent"] for r in [results["paper"], *results["starts"]]]
    return (
        "Prior: each run's own (`--prior drawn`, `ppf_tma/studies/advice_conditions.py`): "
        "range R̄ = R₀ exp(s ε) at the first scan, R₀ the true range, s = 0.35 the "
        "scenario prior's relative σ (kept: σ_R = s R̄), ε a standard normal discretised to "
        "10 equally likely values, each run's own draw; the truth is a draw from the prior "
        "the tracker states, and a run's prior is within 10 % of the truth on "
        f"{_pct(float(np.mean(within)))} of the runs."
    )


def late_turn_lines(results: dict[str, Any]) -> list[str]:
    """The report's section on the late-turn condition.

    :param results: the study's results with ``late_turn``.
    """
    late = results["late_turn"]
    default = results["default_variant"]
    with_turn, without = late["summary"][default], late["without_turn"][default]
    oracle, oracle_without = late["summary"][ORACLE], late["without_turn"][ORACLE]
    n = with_turn["geometries"]
    lines = [
        "## A target that turns after the advice",
        "",
        "Every start whose target does not turn (the paper's, the cv and ncv geometries) "
        "flown again, the same runs, with the target turning once after the advised leg has "
        "begun (`late_turn_start`: from 20-40 % of the way from the advice to the last scan, "
        "30-150° to port or starboard at 0.5°/s); the default variant and the oracle. The "
        "advice plans on the constant-velocity solution and cannot foresee the turn.",
        "",
        "| condition | geometries | attainable | ≤ 1.1 × best | ≤ 0.5 × median | both | "
        "oracle: both |",
        "|---|---|---|---|---|---|---|",
    ]
    for label, f, o in (
        ("without the turn", without, oracle_without),
        ("target turns after the advice", with_turn, oracle),
    ):
        lines.append(
            f"| {label} | {f['geometries']} | {f['attainable']} | {_frac(f['meets_best'])} | "
            f"{_frac(f['meets_median'])} | {_frac(f['meets_both'])} | "
            f"{_frac(o['meets_both'])} |"
        )
    lines += [
        "",
        "| start | late turn | best (course) | median | advised (courses picked) | / best | "
        "/ median | met | met without the turn |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    by_index = {r["index"]: r for r in [results["paper"], *results["starts"]]}
    starts = ([late["paper"]] if late.get("paper") else []) + late["starts"]
    for r in starts:
        a, before = r["advised"][default], by_index[r["index"]]["advised"][default]
        turn = r["description"].rsplit("; late target turn ", 1)[-1]
        lines.append(
            f"| {r['name']} | {turn} | {r['best_rms_m']:.0f} m ({r['best_course_deg']:.0f}°) | "
            f"{r['median_rms_m']:.0f} m | {a['rms_m']:.0f} m ({_chosen_text(a)}) | "
            f"{_with_ci(a, 'over_best')} | {_with_ci(a, 'over_median')} | {_met(a)} | "
            f"{_met(before)} |"
        )
    if n:
        lines += [
            "",
            f"With the late turn {with_turn['meets_both']['count']} of {n} geometries meet "
            f"both goals, {without['meets_both']['count']} of the same {n} without it.",
        ]
    return [*lines, ""]


def _met(advised: dict[str, Any]) -> str:
    if advised["meets_best"] and advised["meets_median"]:
        return "both"
    return "best" if advised["meets_best"] else ("median" if advised["meets_median"] else "none")


def _reachable_text(summary: dict[str, Any], goals: dict[str, Any]) -> str:
    """Whether the geometry goal can be met at all: one leg per geometry meets both goals on
    the attainable ones only; a per-run choice could do more only by knowing which leg each
    run will fly best (the clairvoyant count: each run on its own best leg)."""
    n, attainable = summary["geometries"], summary["attainable"]
    if not n:
        return ""
    lo, hi = wilson_interval(attainable, n)
    reachable = attainable / n >= goals["geometry_fraction"]
    text = (
        f"One leg per geometry, the best candidate itself, meets both goals on the "
        f"{attainable} attainable geometries of {n} ({_pct(attainable / n)}, Wilson "
        f"[{_pct(lo)}, {_pct(hi)}]): for a ranking of the legs the "
        f"≥ {100 * goals['geometry_fraction']:.0f} % goal is "
        + ("within reach on these geometries." if reachable else "out of reach on them.")
    )
    if "clairvoyant_meets_both" in summary:
        text += (
            " The advice chooses per run, and a per-run choice can beat the best fixed leg: "
            "each run flown on the leg it flies best (knowing its future bearings, which no "
            f"advice can) meets both on {summary['clairvoyant_meets_both']} of {n}; no "
            "criterion here, the oracle on the true state included, comes near it."
        )
    return text


MISS_CAUSES = ("unattainable", "target turn", "solution", "criterion")
"""The causes a miss is given (:func:`miss_causes`)."""


def miss_causes(record: dict[str, Any], variant: str) -> list[str]:
    """Why a start's advised leg missed a goal, from the study's numbers (the report's
    "Misses"): ``unattainable`` (the best candidate is above the median factor times the
    median), ``target turn`` (the target turns after the advice), ``solution`` (the oracle
    meets a goal the variant missed) and ``criterion`` (the oracle misses one the variant
    missed).

    :param record: a start's record (:func:`start_record`, as in ``results.json``).
    :param variant: the advice variant.
    """
    advised, oracle = record["advised"][variant], record["advised"][ORACLE]
    causes = []
    if not record["attainable"]:
        causes.append("unattainable")
    if record["target_motion"] == "turn":
        causes.append("target turn")
    missed = [g for g in ("meets_best", "meets_median") if not advised[g]]
    if not record["attainable"]:
        missed = [g for g in missed if g != "meets_median"]
    if any(oracle[g] for g in missed):
        causes.append("solution")
    if any(not oracle[g] for g in missed):
        causes.append("criterion")
    return causes


def miss_text(record: dict[str, Any], variant: str) -> str:
    """The numbers behind :func:`miss_causes`: the best candidate against the median, the
    solution's error at the advice and the oracle's result.

    :param record: a start's record.
    :param variant: the advice variant.
    """
    oracle = record["advised"][ORACLE]
    best_over_median = record["best_rms_m"] / record["median_rms_m"]
    return (
        f"best = {best_over_median:.2f} × median, solution "
        f"{record['error_at_advice_m_median']:.0f} m off at the advice (median), oracle "
        f"{oracle['over_best']:.2f} × best and "
        f"{oracle['over_median']:.2f} × median ({_chosen_text(oracle)})"
    )


def prediction_rank_correlation(record: dict[str, Any]) -> float:
    """Spearman's rank correlation over a start's legs between the predicted range sigma
    (the median over its runs) and the final RMS flown.

    :param record: a start's record.
    """
    predicted = [leg["predicted_range_sigma_m_median"] for leg in record["legs"]]
    flown = [leg["final_rms_m"] for leg in record["legs"]]
    return float(spearmanr(predicted, flown).statistic)


def _rms_over_predicted(record: dict[str, Any]) -> float:
    return float(
        np.median(
            [leg["final_rms_m"] / leg["predicted_range_sigma_m_median"] for leg in record["legs"]]
        )
    )


def _with_ci(advised: dict[str, Any], key: str) -> str:
    """A ratio with its bootstrap interval when the results have one."""
    ci = advised.get(f"{key}_ci")
    if ci is None:
        return f"{advised[key]:.2f}"
    return f"{advised[key]:.2f} [{ci[0]:.2f}, {ci[1]:.2f}]"


def not_excluded(record: dict[str, Any], variant: str) -> bool:
    """Whether a start's intervals leave both goals possible (the lower ends of the
    advised / best and advised / median intervals within the goals).

    :param record: a start's record with its intervals.
    :param variant: the advice variant.
    """
    a = record["advised"][variant]
    if "over_best_ci" not in a:
        return bool(a["meets_best"] and a["meets_median"])
    return bool(a["over_best_ci"][0] <= BEST_FACTOR and a["over_median_ci"][0] <= MEDIAN_FACTOR)


def _chosen_text(advised: dict[str, Any]) -> str:
    picks = sorted(advised["legs_chosen"].items(), key=lambda kv: -kv[1])
    return ", ".join(f"{course}° × {n}" for course, n in picks[:3]) + (
        ", …" if len(picks) > 3 else ""
    )


def _missed(advised: dict[str, Any]) -> str:
    parts = []
    if not advised["meets_best"]:
        parts.append(f"{advised['over_best']:.2f} × the best (goal ≤ {BEST_FACTOR:g})")
    if not advised["meets_median"]:
        parts.append(f"{advised['over_median']:.2f} × the median (goal ≤ {MEDIAN_FACTOR:g})")
    return "missed: " + ", ".join(parts) if parts else "met"


def _frac(f: dict[str, Any]) -> str:
    lo, hi = f.get("wilson_95", (math.nan, math.nan))
    return f"{_pct(f['fraction'])} [{_pct(lo)}, {_pct(hi)}]"


def _variant_label(results: dict[str, Any], name: str) -> str:
    if name == ORACLE:
        return "oracle (true state)"
    v = results["variants"][name]
    where = HYPOTHESIS_LABELS.get(v["hypotheses"], f"{v['hypotheses']} hypotheses")
    horizon = f", scored at {v['horizon_s']:g} s" if v.get("horizon_s") else ""
    default = " (default)" if name == results["default_variant"] else ""
    return f"`{v['criterion']}`, {where}{horizon}{default}"


HYPOTHESIS_LABELS = {
    1: "at the solution",
    3: "3 range hypotheses",
    8: "8 cubature points of the covariance",
}
"""How the report names a variant's hypotheses (:data:`~ppf_tma.core.advice.HYPOTHESES`)."""


def advice_figure(results: dict[str, Any], path: Path) -> Path:
    """The paper start's candidates and the advised leg; the geometries' advised / best and
    advised / median ratios.

    :param results: the study's results.
    :param path: PNG to write.
    """
    default = results["default_variant"]
    paper = results["paper"]
    fig, (left, right) = plt.subplots(1, 2, figsize=(12, 4.5))
    courses = [leg["course_deg"] for leg in paper["legs"]]
    rms = [leg["final_rms_m"] for leg in paper["legs"]]
    left.bar(courses, rms, width=20, color="0.7", label="candidate leg")
    advised = paper["advised"][default]["rms_m"]
    left.axhline(advised, color="C0", lw=2, label=f"advised ({advised:.0f} m)")
    left.axhline(paper["best_rms_m"] * BEST_FACTOR, color="C2", ls="--", label="1.1 × best")
    left.axhline(paper["median_rms_m"] * MEDIAN_FACTOR, color="C3", ls=":", label="0.5 × median")
    left.set_yscale("log")
    left.set_xlabel("course of the leg (deg)")
    left.set_ylabel("final RMS position error (m)")
    left.set_title("paper's start, advice at 600 s")
    left.legend(fontsize=8)
    starts = results["starts"]
    best = [r["advised"][default]["over_best"] for r in starts]
    median = [r["advised"][default]["over_median"] for r in starts]
    colors = ["C0" if r["attainable"] else "0.6" for r in starts]
    right.scatter(best, median, c=colors, s=18)
    right.axvline(BEST_FACTOR, color="C2", ls="--")
    right.axhline(MEDIAN_FACTOR, color="C3", ls=":")
    right.set_xscale("log")
    right.set_xlabel("advised / best candidate")
    right.set_ylabel("advised / median candidate")
    right.set_title("geometries (grey: median goal unattainable)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_advice_outputs(results: dict[str, Any], out_dir: Path) -> Path:
    """Write ``results.json``, ``fig_advice.png`` and ``report.md``; return the report's path.

    :param results: :func:`run_advice_study`'s results.
    :param out_dir: output directory.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    write_finite_json(out_dir / "results.json", results)
    advice_figure(results, out_dir / "fig_advice.png")
    report = out_dir / "report.md"
    report.write_text(advice_markdown(results))
    return report

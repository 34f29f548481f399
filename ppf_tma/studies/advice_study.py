"""``ppf-tma advise-study``: is the advised leg a good one?  Measured by flying every
candidate (its report and figure: :mod:`ppf_tma.studies.advice_report`).

The starts are the paper's (its ownship holding 140 degrees, the advice at 600 s: the
issue's motivating experiment) and the study's random geometries (each with its ownship
holding its first leg, the advice when its own turn would have begun).  On each start
:func:`ppf_tma.studies.advice_trials.fly_start` runs the shipped tracker to the advice's
time and flies every candidate leg to the end, and
:func:`~ppf_tma.studies.advice_trials.advise_flights` asks every run's solution for advice
(each variant of :data:`~ppf_tma.studies.advice_trials.VARIANTS`, and the oracle on the true
state).  The figures per start: the final RMS position error of each candidate over the runs,
of the best and the median candidate, and of the advised leg (each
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
from typing import Any

import numpy as np

from ppf_tma.core.advice_legs import LegRequest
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
from ppf_tma.studies.advice_trials import ORACLE, VARIANTS, Variant, advise_flights, fly_start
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
    flights = fly_start(start, cell, at_s, LegRequest(), seed, runs, priors)
    trial = advise_flights(flights, variants)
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

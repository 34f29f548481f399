"""NEES census: is the covariance each filter publishes honest? (docs/filters.md, "A covariance
that tells the truth")

    .venv/bin/python benchmarks/nees_census.py [--runs R] [--seed S] [--filters A,B,...]
        [--motions drawn,paper,manoeuvre_cv,manoeuvre60,manoeuvre30] [--noises gaussian,t3,c5]
        [--particles N] [--q Q] [--truth-q Q] [--json OUT]

Per filter configuration (a spelling of ``ppf-tma montecarlo --filters``), noise and motion:
lost % (final error > 1 km), each run's NEES averaged over the last third of the scans, its
mean and median over the runs (``nees_mean`` / ``nees_median`` of a cell) and over the
converged runs, the average NEES over the runs at the last scan (ANEES, against the
chi2(4 R) / R interval the footer prints) and the share of converged runs whose last-third
NEES exceeds 12 (a covariance three times too small).

Motions: ``drawn`` draws each run's truth from the filters' own model on the paper's ownship
track (:func:`ppf_tma.core.consistency.prior_drawn_runs`: the prior of eq. 13 about the first
bearing, the filters' ``q``, or ``--truth-q``), the test of consistency proper; the presets are
one truth each (``paper``: the paper's target at the prior's mean range; ``manoeuvre_cv``,
``manoeuvre60``, ``manoeuvre30``: issue 19's 120-scan encounter without a turn and with the
target's +60 / +30 degree turn at 2400 s), run by the Monte Carlo runner as a study's cells
(with initiation, the gate, the same seeds).  Tuned baselines as fielded by default
(studies/robust_grid.py).  Seeded: the same seed gives every filter the same bearings.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import time
from typing import Any

import numpy as np

from ppf_tma.core.consistency import filter_nees, prior_drawn_runs
from ppf_tma.core.models import BearingNoise
from ppf_tma.core.montecarlo import StudyCell, run_cells
from ppf_tma.core.presets import load_scenario
from ppf_tma.core.scenario import Scenario
from ppf_tma.core.spelling import parse_spelling
from ppf_tma.core.statistics import chi2_band
from ppf_tma.studies.robust_grid import TUNED_KALMAN_FILTERS, TUNED_PARTICLE_FILTERS

NOISES = {"gaussian": (math.inf, 0.0), "t3": (3.0, 0.0), "c5": (math.inf, 0.05)}
PRESETS = ("paper", "manoeuvre_cv", "manoeuvre60", "manoeuvre30")
OVERCONFIDENT = 12.0
"""A run's last-third NEES beyond this says its covariance is three times too small."""


def figures(nees: np.ndarray, final_error_m: np.ndarray, threshold_m: float) -> dict[str, Any]:
    """The census figures of one cell from its NEES ``(R, K)`` and final errors ``(R,)``."""
    third = max(1, nees.shape[1] // 3)
    per_run = np.mean(nees[:, -third:], axis=1)
    good = final_error_m <= threshold_m
    converged = per_run[good]
    return {
        "lost_pct": 100.0 * float(np.mean(~good)),
        "nees_mean": float(np.mean(per_run)),
        "nees_median": float(np.median(per_run)),
        "nees_converged_mean": float(np.mean(converged)) if converged.size else None,
        "nees_converged_median": float(np.median(converged)) if converged.size else None,
        "last_scan_anees": float(np.mean(nees[:, -1])),
        "overconfident_pct": (
            100.0 * float(np.mean(converged > OVERCONFIDENT)) if converged.size else None
        ),
        "final_rms_m": float(np.sqrt(np.mean(final_error_m**2))),
    }


def drawn_cells(
    args: argparse.Namespace, scenario: Scenario, filters: list[str]
) -> list[dict[str, Any]]:
    """The ``drawn`` cells: every filter on runs drawn from its own model."""
    out = []
    truth_q = args.truth_q
    for noise_name in args.noises.split(","):
        nu, eps = NOISES[noise_name]
        noise = BearingNoise(scenario.bearing_sigma_rad, nu, eps)
        data = prior_drawn_runs(scenario, args.runs, args.seed, noise, truth_q)
        for text in filters:
            spec = parse_spelling(text).cell(args.particles)
            made = filter_nees(spec, scenario, data, args.seed)
            fig = figures(made.nees, made.errors_m[:, -1], scenario.divergence_threshold_m)
            out.append({"motion": "drawn", "noise": noise_name, "filter": spec.label, **fig})
    return out


def preset_cells(
    args: argparse.Namespace, motions: list[str], filters: list[str]
) -> list[dict[str, Any]]:
    """The preset cells, run as a study's (one call of the Monte Carlo runner)."""
    cells, labels = [], []
    for motion in motions:
        scenario = _tuned(load_scenario(motion), args)
        for noise_name in args.noises.split(","):
            nu, eps = NOISES[noise_name]
            for text in filters:
                spec = parse_spelling(text).cell(args.particles, nu=nu, outlier_fraction=eps)
                cells.append(StudyCell(scenario, spec))
                labels.append((motion, noise_name, spec.label))
    results = run_cells(cells, args.runs, args.seed, workers=1, with_nees=True)
    out = []
    for (motion, noise_name, label), result in zip(labels, results, strict=True):
        assert result.nees is not None
        fig = figures(result.nees, result.final_error_m, result.threshold_m)
        out.append({"motion": motion, "noise": noise_name, "filter": label, **fig})
    return out


def _tuned(scenario: Scenario, args: argparse.Namespace) -> Scenario:
    """The scenario with ``--q`` and ``--truth-q`` when given."""
    if args.q is not None:
        scenario = dataclasses.replace(scenario, process_noise=args.q)
    if args.truth_q is not None:
        scenario = dataclasses.replace(scenario, truth_process_noise=args.truth_q)
    return scenario


def main() -> None:
    """Run the census and print one line per cell."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", type=int, default=100)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument(
        "--filters", default=",".join((*TUNED_KALMAN_FILTERS, *TUNED_PARTICLE_FILTERS))
    )
    parser.add_argument("--motions", default="drawn,paper,manoeuvre_cv,manoeuvre60")
    parser.add_argument("--noises", default="gaussian,t3,c5")
    parser.add_argument("--particles", type=int, default=5000)
    parser.add_argument("--q", type=float, help="the filters' process noise (default: preset's)")
    parser.add_argument("--truth-q", type=float, help="the truth's (drawn: the filters' q)")
    parser.add_argument("--json")
    args = parser.parse_args()
    filters = args.filters.split(",")
    motions = args.motions.split(",")
    start = time.perf_counter()
    out: list[dict[str, Any]] = []
    if "drawn" in motions:
        out += drawn_cells(args, _tuned(load_scenario("paper"), args), filters)
    out += preset_cells(args, [m for m in motions if m != "drawn"], filters)
    print(
        f"{'motion':12s} {'noise':8s} {'filter':32s} {'lost%':>5s} {'NEES mean':>10s} "
        f"{'median':>7s} {'conv mean':>10s} {'conv med':>8s} {'ANEES last':>10s} "
        f"{'>12 %':>6s} {'RMS m':>7s}"
    )
    for cell in out:
        print(
            f"{cell['motion']:12s} {cell['noise']:8s} {cell['filter']:32s} "
            f"{cell['lost_pct']:5.1f} {cell['nees_mean']:10.3g} {cell['nees_median']:7.3g} "
            f"{_g(cell['nees_converged_mean']):>10s} {_g(cell['nees_converged_median']):>8s} "
            f"{cell['last_scan_anees']:10.3g} {_g(cell['overconfident_pct']):>6s} "
            f"{cell['final_rms_m']:7.0f}"
        )
    lo, hi = chi2_band(args.runs)
    print(
        f"\n{len(out)} cells x {args.runs} runs, seed {args.seed}, in "
        f"{time.perf_counter() - start:.0f} s; the average NEES of {args.runs} consistent runs "
        f"at one scan is in [{lo:.2f}, {hi:.2f}] with 95 %"
    )
    if args.json:
        with open(args.json, "w") as stream:
            json.dump({"runs": args.runs, "seed": args.seed, "cells": out}, stream, indent=1)


def _g(value: float | None) -> str:
    return "–" if value is None else f"{value:.3g}"


if __name__ == "__main__":
    main()

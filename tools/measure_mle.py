"""The batch estimator's goals on the paper scenario, with intervals.

``python tools/measure_mle.py [--runs 500] [--workers 2] [--seed 1] [--json out.json]`` runs
``mle``, ``mle+student-t`` and ``mle+huber`` under Gaussian noise, Student-t noise (nu = 3) and
5 % / 10 % spurious bearings (the cells of ``ppf-tma montecarlo --filters
mle,mle+student-t,mle+huber --nu 3,inf --outlier-fraction 0,0.05,0.1``, same seed, same
bearings) and prints, per cell: divergence with its 95 % Wilson interval, the final RMS, the
final RMS over the Gaussian CRLB with its bootstrap interval, over the Student-t bound
(``scenario_bound(scenario, nu, student_t_information=True)``) for the Student-t cells, NEES
and ms per run-step.  The contaminated cells are held against the Gaussian bound (the
mixture's bound is another module's).  A measurement, not a test.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from ppf_tma.core.cells import BOOTSTRAP_SEED
from ppf_tma.core.crlb import scenario_bound
from ppf_tma.core.metrics import rms
from ppf_tma.core.montecarlo import CellSpec, run_study
from ppf_tma.core.presets import load_scenario
from ppf_tma.core.statistics import bootstrap_interval

FILTERS = ("gaussian", "student-t", "huber")
NOISES = ((math.inf, 0.0), (3.0, 0.0), (math.inf, 0.05), (math.inf, 0.1))


def main() -> None:
    """Run the cells, print a Markdown table."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--runs", type=int, default=500)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--preset", default="paper")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    scenario = load_scenario(args.preset)
    specs = [
        CellSpec("mle", 0, nu, likelihood=lik, outlier_fraction=frac)
        for lik in FILTERS
        for nu, frac in NOISES
    ]
    results = run_study(scenario, specs, args.runs, args.seed, args.workers, with_nees=True)
    print(
        "| filter | noise | divergence % [95 % Wilson] | final RMS m | RMS / Gaussian CRLB "
        "[bootstrap] | RMS / Student-t bound [bootstrap] | NEES (last third) | ms per "
        "run-step |"
    )
    print("|---|---|---|---|---|---|---|---|")
    rows = []
    for result in results:
        d = result.details()
        final = result.final_error_m
        t_cell = not math.isinf(result.spec.nu) and result.spec.outlier_fraction == 0.0
        t_text = "–"
        t_ratio = None
        if t_cell:
            bound = float(scenario_bound(scenario, result.spec.nu, True)[-1])
            rng = np.random.default_rng(np.random.SeedSequence(BOOTSTRAP_SEED, spawn_key=(7,)))
            lo, hi = bootstrap_interval(final, lambda e: float(rms(e)), rng)
            t_ratio = [float(rms(final)) / bound, lo / bound, hi / bound]
            t_text = f"{t_ratio[0]:.3f} [{t_ratio[1]:.3f}, {t_ratio[2]:.3f}] ({bound:.1f} m)"
        lo_d, hi_d = d["divergence_ci_pct"]
        ci = d["final_rms_over_crlb_ci"]
        print(
            f"| {result.spec.label} | {result.spec.noise_label} | {result.divergence_pct:.1f} "
            f"[{lo_d:.1f}, {hi_d:.1f}] | {float(rms(final)):.1f} | "
            f"{d['final_rms_over_crlb']:.3f} [{ci[0]:.3f}, {ci[1]:.3f}] | {t_text} | "
            f"{d['nees_mean']:.2f} | {d['ms_per_step']:.3f} |"
        )
        rows.append(
            {
                **result.summary(detail=True),
                "final_rms_over_student_t_bound": t_ratio,
            }
        )
    print(f"\n{len(results)} cells x {args.runs} runs, seed {args.seed}")
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"runs": args.runs, "cells": rows}, indent=1) + "\n")
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()

"""Accuracy against the initiation window: a measurement, not a test.

``python tools/init_accuracy.py [--runs 500] [--seed 1] [--workers 2]`` prints, for the
paper scenario under Gaussian and Student-t (ν = 3) bearings, each filter's divergence and its
converged runs' final RMS over the CRLB of the noise (with the bootstrap interval) and over
the Gaussian CRLB, at ``init_scans`` 1, 3 and 5.
"""

from __future__ import annotations

import argparse
import math

from ppf_tma.core.cells import CellSpec
from ppf_tma.core.montecarlo import run_study
from ppf_tma.core.presets import load_scenario

FILTERS = (("ppf", 5000, "student-t"), ("pf", 5000, "student-t"), ("rpekf", 0, "gaussian"))
FILTERS += (("ekf", 0, "gaussian"),)


def main() -> None:
    """Run the cells; print one Markdown row per cell."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--runs", type=int, default=500)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    specs = [
        CellSpec(name, particles, nu, likelihood=likelihood, init_scans=m)
        for name, particles, likelihood in FILTERS
        for nu in (math.inf, 3.0)
        for m in (1, 3, 5)
    ]
    print("| filter | noise | divergence % | RMS / CRLB of the noise | RMS / Gaussian CRLB |")
    print("|---|---|---|---|---|")
    scenario = load_scenario("paper")
    for result in run_study(scenario, specs, args.runs, args.seed, workers=args.workers):
        d = result.summary(detail=True)
        lo, hi = d["converged_final_rms_over_crlb_ci"]
        print(
            f"| {d['filter']} | {d['noise']} | {d['divergence_pct']:.1f} | "
            f"{d['converged_final_rms_over_crlb']:.2f} [{lo:.2f}, {hi:.2f}] | "
            f"{d['converged_final_rms_over_gaussian_crlb']:.2f} |"
        )


if __name__ == "__main__":
    main()

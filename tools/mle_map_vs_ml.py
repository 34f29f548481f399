"""Is keeping the prior right?  MAP (the eq. 13 prior kept, what ``mle`` does) against ML (the
prior dropped at the final scan and the cost re-solved from the MAP solution).

``python tools/mle_map_vs_ml.py [--runs 500] [--likelihood gaussian] [--nu inf]
[--geometry 0]`` (geometry 0: the paper scenario; k: the study's random geometry k of seed
2026, with the study's runs) prints both final RMS errors over the bound of the data's noise
with bootstrap intervals, and the paired mean difference of the squared errors.  A
measurement, not a test.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import replace

import numpy as np
import numpy.typing as npt

from ppf_tma.core.crlb import scenario_bound
from ppf_tma.core.filters import MaximumLikelihoodFilter, make_filter
from ppf_tma.core.filters.mle_solver import levenberg_marquardt
from ppf_tma.core.geometries import draw_geometries
from ppf_tma.core.montecarlo import CellSpec, simulate_batch
from ppf_tma.core.presets import load_scenario
from ppf_tma.core.statistics import bootstrap_interval
from ppf_tma.studies.robust_grid import DEFAULT_SEED, RUNS_PER_GEOMETRY

FloatArray = npt.NDArray[np.float64]


def rms(errors: FloatArray) -> float:
    """Root mean square."""
    return float(np.sqrt(np.mean(errors**2)))


def final_errors(
    runs: int, likelihood: str, nu: float, geometry: int
) -> tuple[FloatArray, FloatArray, float]:
    """Final position errors of MAP and ML per run, and the final bound."""
    scenario = (
        load_scenario("paper") if geometry == 0 else draw_geometries(geometry, DEFAULT_SEED)[-1]
    )
    spec = CellSpec("mle", 0, nu, likelihood=likelihood, run_offset=geometry * RUNS_PER_GEOMETRY)
    own = scenario.ownship.state(scenario.scan_times)
    map_err, ml_err = [], []
    for first in range(0, runs, 50):
        rows = list(range(first, min(runs, first + 50)))
        batch = simulate_batch(scenario, spec, DEFAULT_SEED, rows)
        flt = make_filter(
            "mle", spec.filter_config(scenario), [np.random.default_rng(0)] * len(rows)
        )
        assert isinstance(flt, MaximumLikelihoodFilter)
        for k, t in enumerate(scenario.scan_times):
            z = batch.bearings[:, k]
            est = flt.initialise(z, own[0], 0.0) if k == 0 else flt.step(z, own[k], float(t))
        assert flt._history is not None
        window = replace(flt._window(flt._history, flt.time_s, flt._prior, None), origin=None)
        ml = levenberg_marquardt(window, flt.loss, flt.target_state, 200).states - own[-1]
        truth = batch.relative[:, -1]
        map_err.append(np.hypot(*(est.state - truth)[:, [0, 2]].T))
        ml_err.append(np.hypot(*(ml - truth)[:, [0, 2]].T))
    bound = float(scenario_bound(scenario, nu, student_t_information=not math.isinf(nu))[-1])
    return np.concatenate(map_err), np.concatenate(ml_err), bound


def main() -> None:
    """Print the comparison."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--runs", type=int, default=500)
    parser.add_argument("--likelihood", default="gaussian")
    parser.add_argument("--nu", type=float, default=math.inf)
    parser.add_argument("--geometry", type=int, default=0)
    args = parser.parse_args()
    map_err, ml_err, bound = final_errors(args.runs, args.likelihood, args.nu, args.geometry)
    rng = np.random.default_rng(1)
    name = "paper" if args.geometry == 0 else f"geometry-{args.geometry}"
    for what, errors in (("MAP (prior kept)", map_err), ("ML (prior dropped)", ml_err)):
        lo, hi = bootstrap_interval(errors, rms, rng)
        print(
            f"{name} {args.likelihood} nu={args.nu:g}: {what}: final RMS {rms(errors):.1f} m = "
            f"{rms(errors) / bound:.3f} x bound [{lo / bound:.3f}, {hi / bound:.3f}]"
        )
    diff = ml_err**2 - map_err**2
    lo, hi = bootstrap_interval(diff, lambda d: float(np.mean(d)), rng)
    print(f"  paired mean(ML^2 - MAP^2) = {diff.mean():.0f} m^2 [{lo:.0f}, {hi:.0f}]")


if __name__ == "__main__":
    main()

"""Lock-out census of the Kalman filters' innovation gate (docs/notes/kalman.md).

    python tools/kalman_lockout.py [FILTER] [RUNS]

For a hard gate (no guard) and the two guards, at 3 and 4 sigma, under Student-t nu = 3 and
5 % spurious bearings (paper scenario, seed 1, the bearings of ``ppf-tma montecarlo``): the
divergent runs, how many of them end locked out (the last 5 or more bearings all gated), and
how many bearings the guard took.
"""

from __future__ import annotations

import math
import sys

import numpy as np

from ppf_tma.core.cells import CellSpec
from ppf_tma.core.filters import KalmanFilterBase, make_filter
from ppf_tma.core.metrics import position_error
from ppf_tma.core.montecarlo import simulate_batch
from ppf_tma.core.presets import load_scenario

GATES = [
    (g, guard, k)
    for g in (3.0, 4.0)
    for guard, k in (("restart", 0), ("inflate", 3), ("restart", 3))
]


def census(name: str, runs: int) -> None:
    """Print one line per gate, guard and noise."""
    scenario = load_scenario("paper")
    own = scenario.ownship.state(scenario.scan_times)
    for gate, guard, k in GATES:
        for nu, eps in ((3.0, 0.0), (math.inf, 0.05)):
            spec = CellSpec(
                name,
                0,
                nu,
                outlier_fraction=eps,
                gate_sigma=gate,
                gate_guard=guard,
                gate_max_consecutive=k,
            )
            batch = simulate_batch(scenario, spec, 1, range(runs))
            flt = make_filter(
                name, spec.filter_config(scenario), [np.random.default_rng(0)] * runs
            )
            assert isinstance(flt, KalmanFilterBase), name
            est = flt.initialise(batch.bearings[:, 0], own[0], 0.0)
            for scan in range(1, scenario.scans):
                est = flt.step(
                    batch.bearings[:, scan], own[scan], float(scenario.scan_times[scan])
                )
            error = position_error(est.state, batch.relative[:, -1])
            diverged = error > scenario.divergence_threshold_m
            locked = np.asarray(flt.gated_in_a_row) >= 5
            print(
                f"{spec.label:26s} {spec.noise_label:17s} diverged {int(diverged.sum()):3d}/"
                f"{runs}, locked out at the end {int((diverged & locked).sum()):3d}; "
                f"gated {int(flt.gated_scans.sum()):5d}, taken by the guard "
                f"{int(np.asarray(flt.guarded_scans).sum()):4d}"
            )


if __name__ == "__main__":
    census(
        sys.argv[1] if len(sys.argv) > 1 else "ekf", int(sys.argv[2]) if len(sys.argv) > 2 else 500
    )

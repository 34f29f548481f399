"""Cost of a Kalman Monte Carlo cell (docs/notes/kalman.md), measured in this process.

    python tools/kalman_speed.py [RUNS] [REPEATS]

For every Kalman filter with the Gaussian update, the gate, Huber + gate and Student-t + gate
(4 sigma, the default guard), on the paper scenario with 5 % spurious bearings: one cell of
RUNS runs (500) in the chunks ``ppf-tma montecarlo --workers 1`` makes, the best of REPEATS
(3).  Printed: CPU seconds of the whole cell (simulation, filter, errors) and of the filter's
steps alone, and wall seconds (which other processes on the machine inflate; CPU time does
not count their share).
"""

from __future__ import annotations

import math
import sys
import time
from typing import Any

from ppf_tma.core.cells import CellSpec
from ppf_tma.core.montecarlo import StudyCell, chunk_tasks, run_chunk
from ppf_tma.core.presets import load_scenario

CONFIGS: dict[str, dict[str, Any]] = {
    "gaussian": {},
    "gate=4": {"gate_sigma": 4.0},
    "huber gate=4": {"likelihood": "huber", "gate_sigma": 4.0},
    "student-t gate=4": {"likelihood": "student-t", "gate_sigma": 4.0},
}


def measure(runs: int, repeats: int) -> None:
    """Print one line per filter and configuration."""
    scenario = load_scenario("paper")
    print("| filter | update | CPU s per cell | of which filter, wall s | wall s per cell |")
    print("|---|---|---|---|---|")
    for name in ("ekf", "mpekf", "rpekf", "ukf"):
        for label, settings in CONFIGS.items():
            spec = CellSpec(name, 0, math.inf, outlier_fraction=0.05, **settings)
            tasks = chunk_tasks([StudyCell(scenario, spec)], runs, 1, workers=1)
            best = (math.inf, math.inf, math.inf)
            for _ in range(repeats):
                cpu, wall, filter_s = time.process_time(), time.perf_counter(), 0.0
                for task in tasks:
                    filter_s += run_chunk(scenario, spec, 1, task.run_indices).filter_seconds
                cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
                best = min(best, (cpu, filter_s, wall))
            print(f"| {name} | {label} | {best[0]:.3f} | {best[1]:.3f} | {best[2]:.3f} |")


if __name__ == "__main__":
    measure(
        int(sys.argv[1]) if len(sys.argv) > 1 else 500,
        int(sys.argv[2]) if len(sys.argv) > 2 else 3,
    )

"""The cost of a Kalman Monte Carlo cell (docs/benchmarks.md, "Kalman Monte Carlo cells").

For every Kalman filter with the Gaussian update, the gate, Huber + gate and Student-t + gate
(4 sigma, the default guard), on the paper scenario with 5 % spurious bearings: one cell of
``--kalman-runs`` runs (500) in the chunks ``ppf-tma montecarlo --workers 1`` makes, three
rounds.  The time is the wall time of the cell; the figures are the least CPU seconds of the
whole cell (simulation, filter, errors: other processes do not count in it) and the least
wall seconds inside the filter's steps.
"""

from __future__ import annotations

import math
import time
from typing import Any

import pytest
from support import Benchmark

from ppf_tma.core.cells import GATED_FILTERS, CellSpec
from ppf_tma.core.montecarlo import StudyCell, chunk_tasks, run_chunk
from ppf_tma.core.presets import load_scenario

UPDATES: dict[str, dict[str, Any]] = {
    "gaussian": {},
    "gate=4": {"gate_sigma": 4.0},
    "huber gate=4": {"likelihood": "huber", "gate_sigma": 4.0},
    "student-t gate=4": {"likelihood": "student-t", "gate_sigma": 4.0},
}


@pytest.mark.parametrize("update", UPDATES)
@pytest.mark.parametrize("name", GATED_FILTERS)
def bench_kalman_cell(
    benchmark: Benchmark,
    figures: dict[str, Any],
    request: pytest.FixtureRequest,
    name: str,
    update: str,
) -> None:
    scenario = load_scenario("paper")
    spec = CellSpec(name, 0, math.inf, outlier_fraction=0.05, **UPDATES[update])
    runs = int(request.config.getoption("--kalman-runs"))
    tasks = chunk_tasks([StudyCell(scenario, spec)], runs, 1, workers=1)
    best = {"cpu_s": math.inf, "filter_s": math.inf}

    def cell() -> None:
        cpu, filter_s = time.process_time(), 0.0
        for task in tasks:
            filter_s += run_chunk(scenario, spec, 1, task.run_indices).filter_seconds
        best["cpu_s"] = min(best["cpu_s"], time.process_time() - cpu)
        best["filter_s"] = min(best["filter_s"], filter_s)

    benchmark.pedantic(cell, rounds=3)
    figures.update(runs=runs, **best)

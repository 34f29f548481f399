"""The paper reproduction: Table 1, Fig. 2a and Fig. 2b of Ristic, Houssineau & Arulampalam.

:func:`run_paper_study` runs the cells and returns the results (the content of
``results.json``); :func:`write_paper_outputs` writes that file, the figures and
``report.md`` (:mod:`ppf_tma.studies.paper_report`), reading every number from the results.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import Any

from ppf_tma.core.cell_results import CellResult
from ppf_tma.core.chunk_cache import ChunkCache
from ppf_tma.core.crlb import scenario_bound
from ppf_tma.core.executors import Executor
from ppf_tma.core.montecarlo import run_study
from ppf_tma.core.progress import Progress
from ppf_tma.core.scenario import Scenario
from ppf_tma.core.spelling import spelling_of
from ppf_tma.studies.figures import plot_rms, plot_scenario
from ppf_tma.studies.paper_grid import (
    FIG2B_PARTICLES,
    PAPER_TABLE1,
    ROBUST_DEFAULT_FILTERS,
    ROBUST_DEFAULT_NOISES,
    paper_cells,
    robust_default_cells,
)
from ppf_tma.studies.paper_report import report_markdown
from ppf_tma.studies.tables import index


def run_paper_study(
    scenario: Scenario,
    runs: int,
    seed: int,
    workers: int | None = None,
    ablation: bool = True,
    baselines: bool = True,
    executor: Executor | None = None,
    cache: ChunkCache | None = None,
) -> dict[str, Any]:
    """Run the reproduction's cells; return the results (``results.json``'s content).

    :param scenario: the scenario (the ``paper`` preset).
    :param runs: Monte Carlo runs per cell (the paper: 500).
    :param seed: study seed.
    :param workers: local worker processes (default: all cores); ignored with *executor*.
    :param ablation: also run the Alg. 1 variants.
    :param baselines: also run the baselines (Kalman filters, Student-t particle filters,
        the batch estimator, the tuned baselines, ``default``) and "the robust default on
        the paper scenario" (:func:`~ppf_tma.studies.paper_grid.robust_default_cells`).
    :param executor: where the chunks run (default: a local pool of *workers*).
    :param cache: finished chunks to reuse, and where to store the others.
    """
    cells = paper_cells(ablation, baselines)
    robust = robust_default_cells() if baselines else []
    specs = [*cells, *(spec for _, spec in robust)]
    progress = Progress(len(specs) * runs, label="paper")
    start = time.perf_counter()
    results = run_study(  # one run: a cell that repeats another (default) is computed once
        scenario,
        specs,
        runs,
        seed,
        workers=workers,
        progress=progress.advance,
        executor=executor,
        cache=cache,
    )
    elapsed = time.perf_counter() - start
    extra: dict[str, Any] = {}
    if robust:
        extra["robust_default"] = {
            "filters": list(ROBUST_DEFAULT_FILTERS),
            "noises": list(ROBUST_DEFAULT_NOISES),
            "cells": [
                _robust_record(result, noise)
                for result, (noise, _) in zip(results[len(cells) :], robust, strict=True)
            ],
        }
    return {
        **extra,
        "cells": [r.summary() for r in results[: len(cells)]],
        "crlb_m": scenario_bound(scenario).tolist(),
        "scenario": scenario.summary(),
        "seed": seed,
        "runs": runs,
        "seconds": elapsed,
        "paper_table1": {
            f: {str(n): list(v) for n, v in rows.items()} for f, rows in PAPER_TABLE1.items()
        },
    }


def _robust_record(result: CellResult, noise: str) -> dict[str, Any]:
    """A cell of "the robust default" with its intervals, diverged runs and options."""
    record = result.summary(detail=True)
    record["noise_condition"] = noise
    record["spelling"] = spelling_of(result.spec)
    record["filter_options"] = result.spec.filter_options()
    return record


def fig2b_curves(results: dict[str, Any]) -> dict[str, list[float]]:
    """The RMS curves of Fig. 2b (N = 20000, Gaussian noise) from the results.

    :param results: ``results.json``'s content.
    """
    cells = index(results["cells"])
    pf = cells[("pf", FIG2B_PARTICLES, math.inf)]
    ppf = cells[("ppf", FIG2B_PARTICLES, math.inf)]
    return {
        "standard PF (mean)": pf["rms_m"],
        "possibility PF (mean, default)": ppf["rms_m"],
        "possibility PF (MAP, Alg. 1 line 10)": ppf["map_rms_m"],
    }


def write_paper_outputs(
    scenario: Scenario, results: dict[str, Any], out_dir: Path, write_results: bool = True
) -> Path:
    """Write ``results.json``, the figures and ``report.md``; return the report's path.

    :param scenario: the scenario the results were computed on.
    :param results: :func:`run_paper_study`'s results.
    :param out_dir: output directory.
    :param write_results: also (re)write ``results.json``.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    if write_results:
        (out_dir / "results.json").write_text(json.dumps(results, indent=1) + "\n")
    plot_scenario(scenario, out_dir / "fig2a_scenario.png")
    plot_rms(
        scenario.scan_times,
        fig2b_curves(results),
        results["crlb_m"],
        out_dir / "fig2b_rms.png",
        title=(
            f"RMS position error, N = {FIG2B_PARTICLES}, Gaussian noise, {results['runs']} runs"
        ),
    )
    report = out_dir / "report.md"
    report.write_text(report_markdown(scenario, results))
    return report

"""The robust-TMA study: every filter under every noise on the paper's and random geometries.

``ppf-tma study`` runs the grid (filters x noises x geometries), writes ``results.json`` (every
figure with its interval), the figures and ``report.md`` (:mod:`ppf_tma.studies.robust_report`,
which reads only the results).  Geometry ``g`` (0 = the paper's scenario) uses runs
``g * RUNS_PER_GEOMETRY + r`` of the seed, so geometries do not share noise, while every filter
and every noise condition of a geometry sees the same runs (common random numbers).
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ppf_tma.core.cell_results import CellResult
from ppf_tma.core.chunk_cache import ChunkCache
from ppf_tma.core.crlb import scenario_bound
from ppf_tma.core.executors import Executor, LocalExecutor, worker_count
from ppf_tma.core.geometries import draw_geometries
from ppf_tma.core.montecarlo import StudyCell, run_cells
from ppf_tma.core.presets import load_scenario
from ppf_tma.core.progress import Progress
from ppf_tma.core.scenario import TARGET_MOTIONS, Scenario
from ppf_tma.core.spelling import spelling_of
from ppf_tma.studies.results_file import finite_json as finite_json  # for its old importers
from ppf_tma.studies.results_file import write_finite_json
from ppf_tma.studies.robust_grid import (
    ALL_NOISES,
    DEFAULT_GEOMETRIES,
    DEFAULT_RUNS,
    DEFAULT_SEED,
    FILTER_NAMES,
    NOISES,
    PARTICLES,
    RUNS_PER_GEOMETRY,
    parse_filter,
    specs_for,
)
from ppf_tma.studies.robust_report import study_figures, study_markdown


def study_geometries(
    count: int, seed: int | None, motions: Sequence[str] | None = None
) -> list[Scenario]:
    """The paper's scenario, then *count* random geometries (or those of them whose target
    moves as *motions* say): :func:`indexed_geometries` without the indices.

    :param count: random geometries drawn (``geometry-1`` .. ``geometry-count``).
    :param seed: their seed (default: the preset file's).
    :param motions: target motions to keep (None: all).
    """
    return [scenario for _, scenario in indexed_geometries(count, seed, motions)]


def indexed_geometries(
    count: int,
    seed: int | None,
    motions: Sequence[str] | None = None,
    target_turn_rate_deg_s: float | None = None,
) -> list[tuple[int, Scenario]]:
    """``(g, scenario)``: the paper's scenario (``g = 0``), then geometry ``g`` of the
    *count* drawn for ``g = 1 .. count`` whose target moves as *motions* say.  ``g`` fixes
    the geometry's runs, so a study of some motions only has the same numbers as the full one.

    :param count: random geometries drawn.
    :param seed: their seed (default: the preset file's).
    :param motions: target motions to keep (:data:`~ppf_tma.core.scenario.TARGET_MOTIONS`;
        None: all); the paper's scenario always stays.
    :param target_turn_rate_deg_s: the turning targets' rate, deg/s (default: the preset
        file's; :func:`~ppf_tma.core.geometries.draw_geometries`).
    :raises ValueError: for an unknown motion.
    """
    if motions is not None:
        unknown = [m for m in motions if m not in TARGET_MOTIONS]
        if unknown:
            raise ValueError(
                f"unknown target motion {unknown}; choose from {', '.join(TARGET_MOTIONS)}"
            )
    drawn = enumerate(
        draw_geometries(count, seed, target_turn_rate_deg_s=target_turn_rate_deg_s), start=1
    )
    kept = [(g, s) for g, s in drawn if motions is None or s.target_motion in motions]
    return [(0, load_scenario("paper")), *kept]


def _geometry_summary(scenario: Scenario, index: int) -> dict[str, Any]:
    bound = scenario_bound(scenario)
    times = scenario.scan_times
    rel = scenario.target.state(times) - scenario.ownship.state(times)
    ranges = np.hypot(rel[:, 0], rel[:, 2])
    return {
        "index": index,
        "name": scenario.name,
        "description": scenario.description,
        "run_offset": index * RUNS_PER_GEOMETRY,
        "threshold_m": scenario.divergence_threshold_m,
        "target_motion": scenario.target_motion,
        "scans": scenario.scans,
        "crlb_m": bound.tolist(),
        "final_crlb_m": float(bound[-1]),
        "range_start_m": float(ranges[0]),
        "range_min_m": float(ranges.min()),
        "range_end_m": float(ranges[-1]),
        "scenario": scenario.summary(),
    }


def _cell_record(result: CellResult, geometry: Scenario, noise: str) -> dict[str, Any]:
    record = result.summary(detail=True)
    record["geometry"] = geometry.name
    record["target_motion"] = geometry.target_motion
    record["noise_condition"] = noise
    record["spelling"] = spelling_of(result.spec)  # what it ran (default: what it resolved to)
    record["filter_options"] = result.spec.filter_options()
    record["diverged_runs"] = np.flatnonzero(result.diverged).tolist()
    return record


def run_robust_study(
    runs: int = DEFAULT_RUNS,
    geometries: int = DEFAULT_GEOMETRIES,
    seed: int = DEFAULT_SEED,
    filters: Sequence[str] = FILTER_NAMES,
    noises: Sequence[str] = tuple(NOISES),
    particles: Sequence[int] = PARTICLES,
    workers: int | None = None,
    chunk_runs: int | None = None,
    geometry_seed: int | None = None,
    executor: Executor | None = None,
    cache: ChunkCache | None = None,
    gate_sigmas: Sequence[float] = (0.0,),
    filter_settings: Mapping[str, Any] | None = None,
    init_scans: Sequence[int] = (1,),
    target_motions: Sequence[str] | None = None,
    target_turn_rate_deg_s: float | None = None,
) -> dict[str, Any]:
    """Run the study; return its results (``results.json``'s content).

    :param runs: runs per cell.
    :param geometries: random geometries besides the paper's scenario.
    :param seed: the study's seed.
    :param filters: study filter names (:data:`FILTER_NAMES`).
    :param noises: noise condition names (:data:`NOISES`, or an optional one of
        :data:`~ppf_tma.studies.robust_grid.OPTIONAL_NOISES`).
    :param particles: particle counts of the particle filters.
    :param workers: local worker processes (default: all cores); ignored with *executor*.
    :param chunk_runs: runs per chunk (default: by memory and balance).
    :param geometry_seed: seed of the random geometries (default: the preset file's).
    :param executor: where the chunks run (default: a local pool of *workers*).
    :param cache: finished chunks to reuse, and where to store the others.
    :param gate_sigmas: innovation gates of the Kalman filters, one cell each (0: none).
    :param filter_settings: other cell fields of every cell (``likelihood_nu``,
        ``gate_max_consecutive``, ``gate_guard``; recorded in the results when given).
    :param init_scans: the initiation windows of every filter (one cell each).
    :param target_motions: run only the random geometries whose target moves so (``cv``,
        ``turn``, ``ncv``; None: every one; the paper's scenario always runs).
    :param target_turn_rate_deg_s: the turning geometries' target turn rate, deg/s (None: the
        preset file's, 0.5; recorded in the results when given: other rates draw other
        turning geometries).
    """
    settings = dict(filter_settings or {})
    unknown = [n for n in noises if n not in ALL_NOISES]
    if unknown:
        raise ValueError(f"unknown noise {unknown}; choose from {', '.join(ALL_NOISES)}")
    for text in filters:
        parse_filter(text)
    scenarios = indexed_geometries(
        geometries, geometry_seed, target_motions, target_turn_rate_deg_s
    )
    cells: list[StudyCell] = []
    labels: list[tuple[Scenario, str]] = []
    for g, scenario in scenarios:
        for noise in noises:
            offset = g * RUNS_PER_GEOMETRY
            for spec in specs_for(
                filters, particles, ALL_NOISES[noise], offset, gate_sigmas, init_scans, **settings
            ):
                cells.append(StudyCell(scenario, spec))
                labels.append((scenario, noise))
    executor = executor or LocalExecutor(worker_count(workers))
    n_workers = executor.workers  # before the run: a cluster may lose workers during it
    progress = Progress(len(cells) * runs, label="study")
    start = time.perf_counter()
    results = run_cells(
        cells, runs, seed, None, chunk_runs, progress.advance, True, executor, cache
    )
    elapsed = time.perf_counter() - start
    options: dict[str, Any] = {}
    if tuple(gate_sigmas) != (0.0,) or settings:
        options = {"gate_sigmas": list(gate_sigmas), "filter_settings": settings}
    if target_motions is not None:
        options["target_motions"] = list(target_motions)
    if target_turn_rate_deg_s is not None:
        options["target_turn_rate_deg_s"] = target_turn_rate_deg_s
    return {
        **options,
        "seed": seed,
        "runs": runs,
        "workers": n_workers,
        "seconds": elapsed,
        "filters": list(filters),
        "particles": list(particles),
        "init_scans": list(init_scans),
        "noises": {n: ALL_NOISES[n].record() for n in noises},
        "geometries": [_geometry_summary(s, g) for g, s in scenarios],
        "cells": [
            _cell_record(r, geometry, noise)
            for r, (geometry, noise) in zip(results, labels, strict=True)
        ],
    }


def write_study_outputs(
    results: dict[str, Any], out_dir: Path, write_results: bool = True
) -> Path:
    """Write ``results.json``, the figures and ``report.md``; return the report's path.

    :param results: :func:`run_robust_study`'s results.
    :param out_dir: output directory.
    :param write_results: also (re)write ``results.json``.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    if write_results:
        write_finite_json(out_dir / "results.json", results)
    study_figures(results, out_dir)
    report = out_dir / "report.md"
    report.write_text(study_markdown(results))
    return report

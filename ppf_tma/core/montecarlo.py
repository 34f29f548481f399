"""Batched Monte Carlo evaluation of the filters: a study's cells cut into chunks of runs,
spread over workers, cached and gathered.

Runs are batched in one array (leading axis) and chunked to bound memory; the chunks of every
cell are spread over workers (:mod:`ppf_tma.core.executors`).  A chunk is one
:func:`~ppf_tma.core.batch_runs.run_chunk` (:mod:`ppf_tma.core.batch_runs`: the runs
simulated and tracked as one batch).  Run ``r`` of a study with seed ``S`` always uses the
same numbers (:func:`ppf_tma.core.runs.run_seed`: one sequence for the truth, one for the
bearing noise, one for the filter, one for spurious detections and one for missed scans), and
its truth and bearings come from :func:`ppf_tma.core.runs.simulate_contact`, as the
simulator's do.  So a result does not depend on the chunking or on the number of workers, and
every cell with the same noise sees the same bearings (common random numbers: the filters are
compared on identical data).  A cell may shift its runs by ``run_offset`` (the study gives
each geometry its own runs).

:func:`run_cells` runs the chunks on an executor (a local pool by default, or a Dask cluster:
:func:`ppf_tma.core.executors.make_executor`) and, given a
:class:`~ppf_tma.core.chunk_cache.ChunkCache`, reads the chunks it holds and stores every
chunk computed as soon as it is finished, so a study killed halfway resumes.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any, TypedDict, Unpack

from ppf_tma.core.batch_runs import run_chunk, simulate_batch, simulate_runs
from ppf_tma.core.cell_results import CellResult, ChunkOutput
from ppf_tma.core.cells import CellSpec
from ppf_tma.core.chunk_cache import ChunkCache, chunk_key
from ppf_tma.core.executors import Executor, LocalExecutor, worker_count
from ppf_tma.core.scenario import Scenario

BYTES_PER_PARTICLE_RUN = 160
"""Approximate working memory of one particle of one run (cloud, noise, temporaries)."""
MAX_CHUNK_RUNS = 50
"""Most runs in a chunk of a particle filter (progress and balance over the workers)."""
MAX_KALMAN_CHUNK_RUNS = 250
"""Most runs in a chunk of a Kalman filter: its step costs little more for 250 runs than for
50 (numpy's per-call overhead dominates), so its runs are batched wide (measured, 500 runs
of the paper scenario, CPU s per cell in chunks of 125 / 250 / 500 runs: ekf 0.12 / 0.10 /
0.09, ukf 0.24 / 0.13 / 0.11, rpekf 0.39 / 0.34 / 0.42: its bank's arrays outgrow the
cache)."""

# The names of a chunk's runs (ppf_tma.core.batch_runs) are named here too, where a study
# and its tests find them.
__all__ = [
    "CellResult",
    "CellSpec",
    "StudyCell",
    "run_chunk",
    "run_study",
    "simulate_batch",
    "simulate_runs",
]


def default_chunk_runs(
    particles: int,
    runs: int,
    workers: int,
    memory_mb: float = 256.0,
    max_runs: int = MAX_CHUNK_RUNS,
    chunks_per_worker: int = 2,
) -> int:
    """Runs per chunk: bounded by a memory budget, small enough to balance the workers.

    :param particles: particles per run (1 for a Kalman filter).
    :param runs: runs of the cell.
    :param workers: worker processes.
    :param memory_mb: working-memory budget of one chunk.
    :param max_runs: the most runs of a chunk (:data:`MAX_KALMAN_CHUNK_RUNS` for a Kalman
        filter).
    :param chunks_per_worker: chunks of the cell per worker at least (1 for a Kalman
        filter, whose chunks are short anyway).
    """
    by_memory = int(memory_mb * 2**20 // (BYTES_PER_PARTICLE_RUN * particles))
    balanced = math.ceil(runs / (chunks_per_worker * max(workers, 1)))
    return max(1, min(by_memory, balanced, max_runs))


@dataclass(frozen=True)
class StudyCell:
    """A cell of a study on its scenario.

    :param scenario: the scenario (trajectories, scan times, prior, q).
    :param spec: the filter and the noise.
    :param threshold_m: divergence threshold (default: the scenario's).
    """

    scenario: Scenario
    spec: CellSpec
    threshold_m: float | None = None


@dataclass(frozen=True)
class ChunkTask:
    """One chunk of runs of one cell: the unit of work given to a worker.

    :param cell: index of the cell.
    :param scenario: its scenario.
    :param spec: its spec.
    :param seed: the study's seed.
    :param run_indices: the runs of the chunk.
    :param with_nees: compute the NEES.
    """

    cell: int
    scenario: Scenario
    spec: CellSpec
    seed: int
    run_indices: tuple[int, ...]
    with_nees: bool

    @property
    def cost(self) -> float:
        """A relative cost, to schedule the largest chunks first."""
        return float(self.spec.work_per_run * len(self.run_indices))

    def cache_key(self) -> str:
        """The key of the chunk's cache file (:func:`~ppf_tma.core.chunk_cache.chunk_key`)."""
        return chunk_key(self.scenario, self.spec, self.seed, self.run_indices, self.with_nees)


def execute_task(task: ChunkTask) -> ChunkOutput:
    """Run one chunk (a module-level function: workers of every kind can pickle it).

    :param task: the chunk.
    """
    return run_chunk(
        task.scenario, task.spec, task.seed, task.run_indices, with_nees=task.with_nees
    )


def twin_cells(cells: Sequence[StudyCell | None]) -> list[int]:
    """For every cell, the first cell that computes the same numbers (itself if none): the
    same scenario, threshold and :meth:`~CellSpec.computed` spec (a run's numbers depend on
    the seed, the run and what is run, never on the label or on a gate the filter does not
    have), e.g. ``default`` and the configuration the tracker ships.

    :param cells: the cells.
    """
    first: dict[Any, int] = {}
    out = []
    for index, cell in enumerate(cells):
        if cell is None:
            out.append(index)
            continue
        key = (cell.scenario, cell.spec.computed(), cell.threshold_m)
        out.append(first.setdefault(key, index))
    return out


def chunk_tasks(
    cells: Sequence[StudyCell | None],
    runs: int,
    seed: int,
    workers: int,
    chunk_runs: int | None = None,
    with_nees: bool = False,
) -> list[ChunkTask]:
    """Split every cell's runs into chunks, largest first.

    :param cells: the cells (None: a cell not to run, e.g. a twin of another).
    :param runs: runs per cell.
    :param seed: the study's seed.
    :param workers: workers the chunks are balanced for.
    :param chunk_runs: runs per chunk (default: :func:`default_chunk_runs`).
    :param with_nees: compute the NEES.
    """
    if runs < 1:
        raise ValueError(f"runs must be >= 1, got {runs}")
    if chunk_runs is not None and chunk_runs < 1:
        raise ValueError(f"chunk_runs must be >= 1, got {chunk_runs}")
    tasks = []
    for index, cell in enumerate(cells):
        if cell is None:  # a twin of an earlier cell (:func:`twin_cells`)
            continue
        particle = cell.spec.is_particle_filter
        size = chunk_runs or default_chunk_runs(
            cell.spec.memory_particles,
            runs,
            workers,
            max_runs=MAX_CHUNK_RUNS if particle else MAX_KALMAN_CHUNK_RUNS,
            chunks_per_worker=2 if particle else 1,
        )
        for lo in range(0, runs, size):
            rows = tuple(range(lo, min(lo + size, runs)))
            tasks.append(ChunkTask(index, cell.scenario, cell.spec, seed, rows, with_nees))
    tasks.sort(key=lambda task: -task.cost)
    return tasks


def run_cells(
    cells: Sequence[StudyCell],
    runs: int,
    seed: int,
    workers: int | None = None,
    chunk_runs: int | None = None,
    progress: Callable[[int], None] | None = None,
    with_nees: bool = False,
    executor: Executor | None = None,
    cache: ChunkCache | None = None,
) -> list[CellResult]:
    """Run every cell (each on its own scenario), chunks spread over the workers.

    :param cells: the cells.
    :param runs: Monte Carlo runs per cell.
    :param seed: the study's seed.
    :param workers: local worker processes (default: all cores; 1 runs in this process);
        ignored with *executor*.
    :param chunk_runs: runs per chunk (default: :func:`default_chunk_runs`, balanced for the
        executor's workers).
    :param progress: called with the number of runs finished by each chunk.
    :param with_nees: also compute every estimate's NEES (costs the covariances).
    :param executor: where the chunks run (default: a local pool of *workers*).
    :param cache: finished chunks to reuse, and where to store the others.
    :returns: one result per cell, in order.
    """
    executor = executor or LocalExecutor(worker_count(workers))
    twins = twin_cells(cells)
    unique = [cells[i] if twins[i] == i else None for i in range(len(cells))]
    tasks = chunk_tasks(unique, runs, seed, executor.workers, chunk_runs, with_nees)
    results = [CellResult.empty(c.spec, runs, c.scenario, c.threshold_m) for c in cells]
    copies = [[j for j, t in enumerate(twins) if t == i] for i in range(len(cells))]

    def finish(task: ChunkTask, output: ChunkOutput) -> None:
        for j in copies[task.cell]:  # the cell and its twins
            results[j].store(task.run_indices, output)
            if progress is not None:
                progress(len(task.run_indices))

    todo = []
    for task in tasks:
        cached = _cached(cache, task)
        if cached is None:
            todo.append(task)
        else:
            finish(task, cached)
    for task, output in executor.run(execute_task, todo):
        if cache is not None:
            cache.save(task.cache_key(), output)
        finish(task, output)
    return results


def _cached(cache: ChunkCache | None, task: ChunkTask) -> ChunkOutput | None:
    if cache is None:
        return None
    return cache.load(task.cache_key(), (len(task.run_indices), task.scenario.scans))


class RunOptions(TypedDict, total=False):
    """How :func:`run_cells` runs the chunks: its keyword parameters, for the functions that
    hand them on (:func:`run_study`)."""

    workers: int | None
    chunk_runs: int | None
    progress: Callable[[int], None] | None
    with_nees: bool
    executor: Executor | None
    cache: ChunkCache | None


def run_study(
    scenario: Scenario,
    specs: Iterable[CellSpec],
    runs: int,
    seed: int,
    **options: Unpack[RunOptions],
) -> list[CellResult]:
    """Run every cell of a study on one scenario: :func:`run_cells` of one
    :class:`StudyCell` per spec, with *options* (:class:`RunOptions`) as it takes them.

    :param scenario: the scenario.
    :param specs: the cells.
    :param runs: Monte Carlo runs per cell.
    :param seed: the study's seed.
    :returns: one result per cell, in the order of ``specs``.
    """
    return run_cells([StudyCell(scenario, spec) for spec in specs], runs, seed, **options)

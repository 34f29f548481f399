"""Batched Monte Carlo evaluation of the filters.

Runs are batched in one array (leading axis) and chunked to bound memory; the chunks of every
cell are spread over workers (:mod:`ppf_tma.core.executors`).  Run ``r`` of a study with seed
``S`` always uses the same numbers (:func:`ppf_tma.core.runs.run_seed`: one sequence for the
truth, one for the bearing noise, one for the filter, one for spurious detections and one for
missed scans), and its truth and bearings come from
:func:`ppf_tma.core.runs.simulate_contact`, as the simulator's do.  So a result does not depend
on the chunking or on the number of workers, and every cell with the same noise sees the same
bearings (common random numbers: the filters are compared on identical data).  A cell may
shift its runs by ``run_offset`` (the study gives each geometry its own runs).

:func:`run_cells` runs the chunks on an executor (a local pool by default, or a Dask cluster:
:func:`ppf_tma.core.executors.make_executor`) and, given a
:class:`~ppf_tma.core.chunk_cache.ChunkCache`, reads the chunks it holds and stores every
chunk computed as soon as it is finished, so a study killed halfway resumes.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any, TypedDict, Unpack

import numpy as np
import numpy.typing as npt

from ppf_tma.core.arrays import BoolArray, FloatArray
from ppf_tma.core.cell_results import CellResult, ChunkOutput
from ppf_tma.core.cells import CellSpec
from ppf_tma.core.chunk_cache import ChunkCache, chunk_key
from ppf_tma.core.conical_runs import track_conical
from ppf_tma.core.executors import Executor, LocalExecutor, worker_count
from ppf_tma.core.filters import BearingFilter, Estimate, make_filter
from ppf_tma.core.initiation import initiate, window_scans
from ppf_tma.core.metrics import position_error
from ppf_tma.core.runs import run_seed, simulate_contacts
from ppf_tma.core.scenario import Scenario
from ppf_tma.core.statistics import nees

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

__all__ = ["CellResult", "CellSpec", "StudyCell", "run_chunk", "run_study", "simulate_runs"]


@dataclass(frozen=True)
class RunBatch:
    """The simulated data of a batch of runs.

    :param relative: true relative states ``(R, K, 4)``.
    :param bearings: bearings ``(R, K)`` (a missed scan's value is to be ignored).
    :param detected: ``(R, K)`` whether each scan has a bearing.
    """

    relative: FloatArray
    bearings: FloatArray
    detected: BoolArray


def simulate_batch(
    scenario: Scenario, spec: CellSpec, seed: int, run_indices: Sequence[int]
) -> RunBatch:
    """Truth and bearings of the given runs of a cell (:func:`simulate_contact`).

    :param scenario: the scenario.
    :param spec: the cell (its noise).
    :param seed: the study's seed.
    :param run_indices: which runs (before the cell's ``run_offset``).
    """
    runs = simulate_contacts(
        scenario.ownship,
        scenario.target,
        scenario.scan_times,
        spec.noise(scenario),
        [run_seed(seed, spec.run_offset + r) for r in run_indices],
        scenario.truth_process_noise,
    )
    return RunBatch(
        np.stack([run.relative for run in runs]),
        np.stack([run.bearings for run in runs]),
        np.stack([run.detected for run in runs]),
    )


def simulate_runs(
    scenario: Scenario, nu: float, seed: int, run_indices: Sequence[int]
) -> tuple[FloatArray, FloatArray]:
    """True relative states and bearings of the given runs under Gaussian or Student-t noise.

    :param scenario: the scenario.
    :param nu: noise degrees of freedom (``inf``: Gaussian).
    :param seed: the study's seed.
    :param run_indices: which runs.
    :returns: relative truth ``(len, K, 4)`` and bearings ``(len, K)``.
    """
    batch = simulate_batch(scenario, CellSpec("pf", 1, nu), seed, run_indices)
    return batch.relative, batch.bearings


def run_chunk(
    scenario: Scenario,
    spec: CellSpec,
    seed: int,
    run_indices: Sequence[int],
    detections: BoolArray | None = None,
    with_nees: bool = False,
) -> ChunkOutput:
    """Run one cell's filter on a batch of runs, all runs in one array.

    Runs that miss a scan (the cell's detection probability, or *detections*) only predict
    across it: the estimate of a missed scan is the prediction.  A cell of a towed array's
    cone angles (``spec.bearings``) runs through
    :func:`~ppf_tma.core.conical_runs.track_conical`.  The track is initiated from
    each run's first ``spec.init_scans`` bearings (:func:`ppf_tma.core.initiation.initiate`,
    which with one bearing is the filter's own initialisation).

    :param scenario: the scenario.
    :param spec: the cell.
    :param seed: the study's seed.
    :param run_indices: which runs.
    :param detections: ``(len, K)`` detections to use instead of the simulated ones (True
        where a run has a bearing; a run whose first scan has none is initiated from its
        later bearings, at the first scan's time).
    :param with_nees: also compute each estimate's covariance and its NEES.
    :returns: the position errors of the estimate and of the MAP estimate, the NEES (NaN
        when not asked for) and the time spent in the filter.
    """
    start = time.perf_counter()
    if spec.conical:
        if detections is not None:
            raise ValueError("run_chunk: a conical cell takes no detections override")
        conical = track_conical(scenario, spec, seed, run_indices, with_nees)
        return ChunkOutput(
            conical.errors_m,
            conical.map_errors_m,
            conical.nees,
            conical.filter_seconds,
            time.perf_counter() - start,
            conical.gated_scans,
        )
    batch = simulate_batch(scenario, spec, seed, run_indices)
    if detections is not None:
        mask = check_detection_mask(detections, len(run_indices), scenario.scans)
        batch = RunBatch(batch.relative, batch.bearings, mask)
    flt = cell_filter(scenario, spec, seed, run_indices)
    times = scenario.scan_times
    ownship = scenario.ownship.state(times)
    shape = batch.bearings.shape
    errors, map_errors = np.empty(shape), np.empty(shape)
    nees_values = np.full(shape, math.nan)
    first_leg = np.full(shape[0], -1, dtype=np.int64)
    filter_s = 0.0

    def record(k: int, est: Estimate) -> None:
        first_leg[(first_leg < 0) & (flt.legs > 0)] = k
        errors[:, k] = position_error(est.state, batch.relative[:, k])
        assert est.map_state is not None
        map_errors[:, k] = position_error(est.map_state, batch.relative[:, k])
        if with_nees and est.covariance is not None:
            nees_values[:, k] = nees(est.state, est.covariance, batch.relative[:, k])

    tick = time.perf_counter()
    for k, est in track_batch(flt, batch, times, ownship, spec.init_scans, with_nees):
        filter_s += time.perf_counter() - tick
        record(k, est)
        tick = time.perf_counter()
    return ChunkOutput(
        errors,
        map_errors,
        nees_values,
        filter_s,
        time.perf_counter() - start,
        np.array(flt.gated_scans, dtype=np.int64),
        np.array(flt.legs, dtype=np.int64),
        first_leg,
    )


def cell_filter(
    scenario: Scenario, spec: CellSpec, seed: int, run_indices: Sequence[int]
) -> BearingFilter:
    """A new filter of *spec* for these runs of *scenario*, each run's generator from its
    filter seed (:func:`~ppf_tma.core.runs.run_seed`).

    :param scenario: the scenario (its filter configuration).
    :param spec: the cell.
    :param seed: the study's seed.
    :param run_indices: which runs.
    """
    rngs = [np.random.default_rng(run_seed(seed, spec.run_offset + r).filter) for r in run_indices]
    return make_filter(spec.filter, spec.filter_config(scenario), rngs)


def track_batch(
    flt: BearingFilter,
    batch: RunBatch,
    times_s: FloatArray,
    ownship: FloatArray,
    init_scans: int,
    with_covariance: bool,
    *,
    width: int | None = None,
    stop: int | None = None,
) -> Iterator[tuple[int, Estimate]]:
    """Run a new *flt* over a batch scan by scan: initiated over the first *width* scans
    (:func:`~ppf_tma.core.initiation.initiate`), then a step per scan, the runs that missed
    a scan only predicted; yields ``(k, estimate)`` after each scan ``k``.

    :param flt: a new filter of the batch's runs.
    :param batch: the runs' bearings and detections.
    :param times_s: ``(K,)`` the scan times.
    :param ownship: ``(K, 4)`` the ownship states.
    :param init_scans: the initiation's ``M``.
    :param with_covariance: also compute the covariances.
    :param width: the initiation window (default: up to the ``M``-th bearing of the slowest
        run, :func:`~ppf_tma.core.initiation.window_scans`).
    :param stop: the scans to run (default: all ``K``).
    """
    scans = batch.bearings.shape[1]
    detected = None if batch.detected.all() else batch.detected
    if width is None:
        width = window_scans(detected, scans, init_scans)
    for k, est, _ in initiate(
        flt,
        batch.bearings[:, :width],
        times_s[:width],
        ownship,
        init_scans,
        None if detected is None else detected[:, :width],
        with_covariance=with_covariance,
    ):
        yield k, est
    for k in range(width, scans if stop is None else stop):
        seen = batch.detected[:, k]
        mask = None if seen.all() else seen
        yield (
            k,
            flt.step(
                batch.bearings[:, k],
                ownship[k],
                float(times_s[k]),
                with_covariance=with_covariance,
                detected=mask,
            ),
        )


def check_detection_mask(detections: npt.ArrayLike, runs: int, scans: int) -> BoolArray:
    """Validate a detection history given to :func:`run_chunk`: a bool array
    ``(runs, scans)``, True where the run has a bearing (a first scan may be missed).

    :raises ValueError: for another dtype or shape.
    """
    mask = np.asarray(detections)
    if mask.dtype != np.bool_ or mask.shape != (runs, scans):
        raise ValueError(
            f"detections must be a bool array of shape ({runs}, {scans}), "
            f"got dtype {mask.dtype} and shape {mask.shape}"
        )
    return np.array(mask, dtype=bool)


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

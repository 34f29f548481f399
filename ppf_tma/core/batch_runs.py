"""One cell's runs as one batch: their truth and bearings simulated, the cell's filter run
over them scan by scan, and the errors, MAP errors and NEES of every scan.

Runs are one array (leading axis); run ``r`` of seed ``S`` draws its truth, its bearing noise
and its filter from :func:`ppf_tma.core.runs.run_seed`, and its truth and bearings come from
:func:`ppf_tma.core.runs.simulate_contacts`, as the simulator's do, so a run's numbers do not
depend on its batch.  :func:`run_chunk` is what a study's chunk computes
(:mod:`ppf_tma.core.montecarlo` schedules the chunks); :func:`simulate_batch`,
:func:`cell_filter` and :func:`track_batch` are its parts, for the studies and benchmarks
that record more of a run than its errors.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ppf_tma.core.arrays import BoolArray, FloatArray
from ppf_tma.core.cell_results import ChunkOutput
from ppf_tma.core.cells import CellSpec
from ppf_tma.core.conical_runs import track_conical
from ppf_tma.core.filters import BearingFilter, Estimate, make_filter
from ppf_tma.core.initiation import initiate, window_scans
from ppf_tma.core.metrics import position_error
from ppf_tma.core.runs import run_seed, simulate_contacts
from ppf_tma.core.scenario import Scenario
from ppf_tma.core.statistics import nees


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

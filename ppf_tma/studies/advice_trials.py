"""The Monte Carlo trial of leg advice on one start: fly every candidate leg, and the leg
each run's advice picked.

On a *start* (a scenario whose ownship holds its first leg) the default tracker runs on the
bearings up to ``at_s``; each run's solution then gets its own advice
(:func:`ppf_tma.core.advice.advise`, every ranking variant of :data:`VARIANTS`); every
candidate leg is flown from there to the end of the scenario by a copy of that run's filter,
on the bearings the leg brings.  Common random numbers: a run's bearings before ``at_s`` are
the same whatever the leg (the same ownship), and after it the same noise draws meet a
different geometry; so the advised leg's final error is read off the run's own row, and the
best and median candidates are compared on the same runs.  Run ``r`` of seed ``S`` with run
offset ``o`` is run ``o + r`` (:func:`ppf_tma.core.runs.run_seed`), as everywhere.
"""

from __future__ import annotations

import copy
import math
import time
from dataclasses import dataclass, replace

import numpy as np

from ppf_tma.core.advice import (
    ContactSolution,
    Leg,
    LegRequest,
    OwnshipNow,
    advise,
    candidate_legs,
    leg_ownship,
)
from ppf_tma.core.arrays import FloatArray, IntArray
from ppf_tma.core.batch_runs import cell_filter, simulate_batch, track_batch
from ppf_tma.core.cells import CellSpec
from ppf_tma.core.metrics import position_error
from ppf_tma.core.scenario import Scenario

VARIANTS: tuple[tuple[str, str, int], ...] = (
    ("range_sigma", "range_sigma", 1),
    ("range_sigma_3", "range_sigma", 3),
    ("det_fim", "det_fim", 1),
    ("det_fim_3", "det_fim", 3),
)
"""The advice variants measured: ``(name, criterion, hypotheses)``; the first is the shipped
default (:class:`~ppf_tma.core.advice.LegRequest`'s)."""
ORACLE = "oracle"
"""A diagnostic variant: the default criterion on the *true* state at the advice's time
(with the run's covariance): what the advice would pick if the solution were exact."""


def start_ownship_at(scenario: Scenario, at_s: float) -> OwnshipNow:
    """The ownship of *scenario* at *at_s*.

    :param scenario: the start.
    :param at_s: the time, s.
    """
    return OwnshipNow(at_s, scenario.ownship.state(np.array([at_s]))[0])


@dataclass(frozen=True)
class TrialResult:
    """What one start's trial measured.

    :param legs: the candidate legs (grid order).
    :param final_errors_m: ``(R, C)`` each run's final position error flown on each leg.
    :param chosen: variant name (:data:`VARIANTS`, :data:`ORACLE`) -> ``(R,)`` the leg index
        each run's advice picked.
    :param predicted_sigma_m: variant name -> ``(R, C)`` the predicted range sigmas.
    :param at_errors_m: ``(R,)`` the solutions' position errors at ``at_s``.
    :param advice_s: wall time of the advice, per run, s (median).
    """

    legs: tuple[Leg, ...]
    final_errors_m: FloatArray
    chosen: dict[str, IntArray]
    predicted_sigma_m: dict[str, FloatArray]
    at_errors_m: FloatArray
    advice_s: float


def run_trial(
    start: Scenario,
    spec: CellSpec,
    at_s: float,
    request: LegRequest,
    seed: int,
    runs: int,
) -> TrialResult:
    """Fly every candidate leg of *start* from *at_s* (module doc).

    :param start: the start (its ownship's turns at or after *at_s* are replaced by the leg).
    :param spec: the tracker's cell (the default tracker); its ``run_offset`` is used.
    :param at_s: when the advice is asked and the leg starts, s (a scan time or between).
    :param request: the grid (``start_delay_s`` must be 0; ``horizon_s`` is replaced by the
        time to the last scan).
    :param seed: the study's seed.
    :param runs: runs.
    :raises ValueError: when *at_s* leaves fewer than one scan before or after it.
    """
    times = start.scan_times
    k_at = int(np.searchsorted(times, at_s, side="right")) - 1
    if k_at < spec.init_scans or k_at >= times.size - 1:
        raise ValueError(f"at_s = {at_s!r} must leave scans before and after it")
    own_at = start_ownship_at(start, at_s)
    request = replace(request, horizon_s=float(times[-1]) - at_s, start_delay_s=0.0)
    legs = tuple(candidate_legs(own_at, request))
    scenarios = [replace(start, ownship=leg_ownship(start.ownship, leg)) for leg in legs]
    indices = list(range(runs))
    batches = [simulate_batch(s, spec, seed, indices) for s in scenarios]
    for b in batches[1:]:  # common random numbers: the same bearings before the leg
        if not np.array_equal(b.bearings[:, : k_at + 1], batches[0].bearings[:, : k_at + 1]):
            raise AssertionError("the legs' bearings differ before the leg starts")
    flt = cell_filter(start, spec, seed, indices)
    own_times = start.ownship.state(times)
    first = batches[0]
    est = None
    for _, scan_est in track_batch(
        flt, first, times, own_times, spec.init_scans, True, width=spec.init_scans, stop=k_at + 1
    ):
        est = scan_est
    assert est is not None and est.covariance is not None
    at_errors = position_error(est.state, first.relative[:, k_at])
    absolute = est.state + own_times[k_at]
    model = spec.filter_config(start).likelihood_model
    information = model.information(start.bearing_sigma_rad)
    names = [name for name, _, _ in VARIANTS] + [ORACLE]
    chosen = {name: np.zeros(runs, dtype=np.int64) for name in names}
    predicted = {name: np.zeros((runs, len(legs))) for name in names}
    truth_at = first.relative[:, k_at] + own_times[k_at]
    timings = []
    for r in range(runs):
        solution = ContactSolution(
            "target",
            float(times[k_at]),
            absolute[r],
            est.covariance[r],
            start.scan_interval_s,
            information,
        )
        for name, criterion, hypotheses in VARIANTS:
            tick = time.perf_counter()
            advice = advise(
                [solution], own_at, replace(request, criterion=criterion, hypotheses=hypotheses)
            )
            timings.append(time.perf_counter() - tick)
            chosen[name][r] = legs.index(advice.best.leg)
            for scored in advice.candidates:
                predicted[name][r, legs.index(scored.leg)] = scored.range_sigma_m
        exact = replace(solution, state=truth_at[r])
        oracle = advise([exact], own_at, request)
        chosen[ORACLE][r] = legs.index(oracle.best.leg)
        for scored in oracle.candidates:
            predicted[ORACLE][r, legs.index(scored.leg)] = scored.range_sigma_m
    finals = np.zeros((runs, len(legs)))
    for c, (scenario, batch) in enumerate(zip(scenarios, batches, strict=True)):
        leg_flt = copy.deepcopy(flt)
        own = scenario.ownship.state(times)
        leg_detected = None if batch.detected.all() else batch.detected
        state = est.state
        for k in range(k_at + 1, times.size):
            mask = None if leg_detected is None else leg_detected[:, k]
            state = leg_flt.step(
                batch.bearings[:, k], own[k], float(times[k]), detected=mask
            ).state
        finals[:, c] = position_error(state, batch.relative[:, -1])
    return TrialResult(
        legs,
        finals,
        chosen,
        predicted,
        at_errors,
        float(np.median(timings)) if timings else math.nan,
    )

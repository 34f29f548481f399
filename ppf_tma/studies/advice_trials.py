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
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from ppf_tma.core.advice import Advice, ScoredLeg, advise
from ppf_tma.core.advice_legs import (
    CRITERIA_BY_NAME,
    Leg,
    LegRequest,
    OwnshipNow,
    candidate_legs,
    leg_ownship,
)
from ppf_tma.core.advice_scores import ContactSolution
from ppf_tma.core.arrays import FloatArray, IntArray
from ppf_tma.core.batch_runs import RunBatch, cell_filter, simulate_batch, track_batch
from ppf_tma.core.cells import CellSpec
from ppf_tma.core.filters.base import BearingFilter
from ppf_tma.core.filters.config import PriorConfig
from ppf_tma.core.metrics import position_error
from ppf_tma.core.scenario import Scenario


@dataclass(frozen=True)
class Variant:
    """A way of advising that the study measures.

    :param name: its name in the results.
    :param criterion: :data:`~ppf_tma.core.advice_legs.CRITERIA`.
    :param hypotheses: :data:`~ppf_tma.core.advice_legs.HYPOTHESES` (0: the criterion's own).
    :param horizon_s: the criterion's horizon from the advice, s (0: to the last scan, where
        the final error is measured).
    """

    name: str
    criterion: str
    hypotheses: int = 0
    horizon_s: float = 0.0

    def request(self, grid: LegRequest) -> LegRequest:
        """*grid* (horizon to the last scan) advised this way."""
        horizon = self.horizon_s or grid.horizon_s
        return replace(
            grid, criterion=self.criterion, hypotheses=self.hypotheses, horizon_s=horizon
        )


VARIANTS: tuple[Variant, ...] = (
    Variant("range_sigma", "range_sigma", 1),
    Variant("range_sigma_3", "range_sigma", 3),
    Variant("range_sigma_1200s", "range_sigma", 1, 1200.0),
    Variant("det_fim", "det_fim", 1),
    Variant("det_fim_3", "det_fim", 3),
    Variant("position_error_8", "position_error", 8),
    Variant("rollout_8", "rollout", 8),
)
"""The advice variants measured; the first is the shipped default
(:class:`~ppf_tma.core.advice_legs.LegRequest`'s)."""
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
class Flights:
    """One start's candidates flown, and every run's solution at the advice: what the advice
    variants are scored against (:func:`fly_start`; :func:`advise_flights` advises on it).

    :param at_s: the advice's time, s.
    :param own_at: the ownship then.
    :param request: the grid (its horizon: to the last scan).
    :param legs: the candidate legs (grid order).
    :param final_errors_m: ``(R, C)`` each run's final position error flown on each leg.
    :param solution_time_s: the solutions' time (the last scan at or before ``at_s``), s.
    :param states: ``(R, 4)`` the runs' absolute solutions then.
    :param covariances: ``(R, 4, 4)`` their covariances.
    :param truth: ``(R, 4)`` the true absolute states then.
    :param at_errors_m: ``(R,)`` the solutions' position errors then.
    :param scan_interval_s: the scan interval, s.
    :param bearing_information: the tracker's information of one bearing, rad^-2.
    """

    at_s: float
    own_at: OwnshipNow
    request: LegRequest
    legs: tuple[Leg, ...]
    final_errors_m: FloatArray
    solution_time_s: float
    states: FloatArray
    covariances: FloatArray
    truth: FloatArray
    at_errors_m: FloatArray
    scan_interval_s: float
    bearing_information: float

    def solution(self, run: int, exact: bool = False) -> ContactSolution:
        """Run *run*'s solution (*exact*: the true state with the run's covariance)."""
        return ContactSolution(
            "target",
            self.solution_time_s,
            self.truth[run] if exact else self.states[run],
            self.covariances[run],
            self.scan_interval_s,
            self.bearing_information,
        )


@dataclass(frozen=True)
class TrialResult:
    """What one start's trial measured.

    :param legs: the candidate legs (grid order).
    :param final_errors_m: ``(R, C)`` each run's final position error flown on each leg.
    :param chosen: variant name (:data:`VARIANTS`, :data:`ORACLE`) -> ``(R,)`` the leg index
        each run's advice picked.
    :param predicted_sigma_m: variant name -> ``(R, C)`` the predicted range sigmas.
    :param predicted_score: variant name -> ``(R, C)`` what its criterion ranked by, lower
        first (:func:`criterion_score`).
    :param at_errors_m: ``(R,)`` the solutions' position errors at ``at_s``.
    :param advice_s: wall time of the advice, per run, s (median).
    """

    legs: tuple[Leg, ...]
    final_errors_m: FloatArray
    chosen: dict[str, IntArray]
    predicted_sigma_m: dict[str, FloatArray]
    predicted_score: dict[str, FloatArray]
    at_errors_m: FloatArray
    advice_s: float


def fly_start(
    start: Scenario,
    spec: CellSpec,
    at_s: float,
    request: LegRequest,
    seed: int,
    runs: int,
    priors: Sequence[PriorConfig] | None = None,
) -> Flights:
    """Track *start* to *at_s*, then fly every candidate leg to the end (module doc).

    :param start: the start (its ownship's turns at or after *at_s* are replaced by the leg).
    :param spec: the tracker's cell (the default tracker); its ``run_offset`` is used.
    :param at_s: when the advice is asked and the leg starts, s (a scan time or between).
    :param request: the grid (``start_delay_s`` must be 0; ``horizon_s`` is replaced by the
        time to the last scan).
    :param seed: the study's seed.
    :param runs: runs.
    :param priors: each run's prior (None: the start's on every run); the runs of one prior
        are tracked as one batch (a filter has one prior), so a run's numbers do not depend
        on which others share its batch.
    :raises ValueError: when *at_s* leaves fewer than one scan before or after it, or for a
        number of priors other than *runs*.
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
    own_times = start.ownship.state(times)
    first = batches[0]
    groups = _prior_groups(start, priors, runs)
    states = np.zeros((runs, 4))
    covariances = np.zeros((runs, 4, 4))
    finals = np.zeros((runs, len(legs)))
    for prior, rows in groups.items():
        tracked = replace(start, prior=prior)
        flt = cell_filter(tracked, spec, seed, rows)
        est = None
        for _, scan_est in track_batch(
            flt,
            _batch_rows(first, rows),
            times,
            own_times,
            spec.init_scans,
            True,
            width=spec.init_scans,
            stop=k_at + 1,
        ):
            est = scan_est
        assert est is not None and est.covariance is not None
        states[rows] = est.state
        covariances[rows] = np.asarray(est.covariance)
        for c, (scenario, batch) in enumerate(zip(scenarios, batches, strict=True)):
            finals[rows, c] = _fly_leg(
                copy.deepcopy(flt), scenario, _batch_rows(batch, rows), k_at
            )
    at_errors = position_error(states, first.relative[:, k_at])
    model = spec.filter_config(start).likelihood_model
    return Flights(
        at_s,
        own_at,
        request,
        legs,
        finals,
        float(times[k_at]),
        states + own_times[k_at],
        covariances,
        first.relative[:, k_at] + own_times[k_at],
        at_errors,
        start.scan_interval_s,
        model.information(start.bearing_sigma_rad),
    )


def _prior_groups(
    start: Scenario, priors: Sequence[PriorConfig] | None, runs: int
) -> dict[PriorConfig, list[int]]:
    """The runs of each prior, in run order (one group: the start's prior)."""
    if priors is None:
        return {start.prior: list(range(runs))}
    if len(priors) != runs:
        raise ValueError(f"priors: {len(priors)} given for {runs} runs")
    groups: dict[PriorConfig, list[int]] = {}
    for r, prior in enumerate(priors):
        groups.setdefault(prior, []).append(r)
    return groups


def _batch_rows(batch: RunBatch, rows: Sequence[int]) -> RunBatch:
    """The runs *rows* of *batch*."""
    return RunBatch(batch.relative[rows], batch.bearings[rows], batch.detected[rows])


def _fly_leg(flt: BearingFilter, scenario: Scenario, batch: RunBatch, k_at: int) -> FloatArray:
    """*flt* (tracked to scan *k_at*) stepped to the last scan on *scenario*'s ownship and
    *batch*'s bearings; the runs' final position errors."""
    times = scenario.scan_times
    own = scenario.ownship.state(times)
    detected = None if batch.detected.all() else batch.detected
    state = None
    for k in range(k_at + 1, times.size):
        mask = None if detected is None else detected[:, k]
        state = flt.step(batch.bearings[:, k], own[k], float(times[k]), detected=mask).state
    assert state is not None
    return position_error(state, batch.relative[:, -1])


def advise_flights(flights: Flights, variants: Sequence[Variant] = VARIANTS) -> TrialResult:
    """Every run's advice by each variant and by the oracle (the first variant's criterion
    on the true state), against the legs flown.

    :param flights: :func:`fly_start`'s.
    :param variants: the variants (:data:`VARIANTS`).
    """
    legs = flights.legs
    runs = flights.final_errors_m.shape[0]
    names = [v.name for v in variants] + [ORACLE]
    chosen = {name: np.zeros(runs, dtype=np.int64) for name in names}
    predicted = {name: np.zeros((runs, len(legs))) for name in names}
    scores = {name: np.zeros((runs, len(legs))) for name in names}
    oracle_request = variants[0].request(flights.request)
    timings = []
    for r in range(runs):
        solution = flights.solution(r)
        for variant in variants:
            tick = time.perf_counter()
            advice = advise([solution], flights.own_at, variant.request(flights.request))
            if variant is variants[0]:
                timings.append(time.perf_counter() - tick)
            _record(advice, legs, chosen[variant.name], predicted[variant.name], r)
            _score(advice, legs, scores[variant.name], r)
        oracle = advise([flights.solution(r, exact=True)], flights.own_at, oracle_request)
        _record(oracle, legs, chosen[ORACLE], predicted[ORACLE], r)
        _score(oracle, legs, scores[ORACLE], r)
    return TrialResult(
        legs,
        flights.final_errors_m,
        chosen,
        predicted,
        scores,
        flights.at_errors_m,
        float(np.median(timings)) if timings else math.nan,
    )


def _record(
    advice: Advice, legs: tuple[Leg, ...], chosen: IntArray, predicted: FloatArray, run: int
) -> None:
    chosen[run] = legs.index(advice.best.leg)
    for scored in advice.candidates:
        predicted[run, legs.index(scored.leg)] = scored.range_sigma_m


def criterion_score(advice: Advice, scored: ScoredLeg) -> float:
    """What *advice*'s criterion ranked *scored* by, lower first: the predicted range sigma,
    minus ``log det J``, or the predicted position error."""
    criterion = CRITERIA_BY_NAME[advice.criterion]
    return criterion.key(scored.range_sigma_m, scored.log_det_fim, scored.position_error_m)


def _score(advice: Advice, legs: tuple[Leg, ...], scores: FloatArray, run: int) -> None:
    for scored in advice.candidates:
        scores[run, legs.index(scored.leg)] = criterion_score(advice, scored)

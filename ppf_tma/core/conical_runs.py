"""Monte Carlo runs of a towed array: a cell's filter on conical bearings, with the ambiguity
(the tracker's :class:`~ppf_tma.core.ambiguity.MirrorPair`) or with the side known.

A cell's ``bearings`` (:data:`BEARING_KINDS`) says what its filter is given:

* ``true``: true bearings (every other cell; :func:`ppf_tma.core.batch_runs.run_chunk`);
* ``conical``: the cone angles of an array along the ownship's heading
  (:func:`~ppf_tma.core.conical.measure_cone_angles`, the run's own noise draws), through a
  mirror pair as the tracker runs them (both hypotheses seeded with the run's filter seed);
* ``conical-known``: the same cone angles with the truth's side told: each scan's true
  bearing ``psi + s theta`` with the side ``s`` of the true bearing, and the same widened
  sigma (:func:`~ppf_tma.core.conical.endfire_sigma`), seeded like the pair's hypotheses.
  It is the reference of "no extra divergence against the same bearings with known side":
  the ambiguity is all that differs.

Every run is its own filter (one run each; the pair's widened sigma is per bearing, and a
filter takes one sigma per scan), so these cells cost about 10 times the runs of a batched
``true`` cell.  Besides the errors, a run records the scan at which its pair resolved
(-1: never), whether it resolved to the true hypothesis, and at every scan whether the
published hypothesis is the true one (the hypothesis born on the truth's side at the first
scan: a hypothesis follows its contact across the axis).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from ppf_tma.core.ambiguity import ConeBearing, MirrorPair, PairEstimate
from ppf_tma.core.ambiguity_rule import AmbiguityConfig
from ppf_tma.core.arrays import BoolArray, FloatArray, IntArray
from ppf_tma.core.cells import CellSpec
from ppf_tma.core.conical import STARBOARD, array_axes, endfire_sigma, side_of, true_bearing
from ppf_tma.core.filters import BearingFilter, Estimate, FilterConfig, make_filter
from ppf_tma.core.initiation import initiate, window_scans
from ppf_tma.core.metrics import position_error
from ppf_tma.core.models import bearing_of
from ppf_tma.core.runs import ContactRun, run_seed, simulate_contacts
from ppf_tma.core.scenario import Scenario
from ppf_tma.core.statistics import nees


@dataclass(frozen=True)
class ConicalRuns:
    """What a batch of conical runs gave.

    :param errors_m: position errors of the published estimate ``(R, K)``.
    :param map_errors_m: the same for its filter's MAP estimate ``(R, K)``.
    :param nees: its NEES ``(R, K)`` (NaN when not asked for).
    :param gated_scans: bearings the published filter's gate refused ``(R,)``.
    :param resolved_scan: the scan index at which each run's pair resolved ``(R,)`` (-1:
        never; ``conical-known`` runs: 0).
    :param resolved_correct: whether it resolved to the true hypothesis ``(R,)`` (False when
        unresolved).
    :param leader_correct: whether the published hypothesis is the true one ``(R, K)``.
    :param filter_seconds: time inside the filters.
    :param true_hypothesis: the hypothesis born on the truth's side ``(R,)`` (0: starboard;
        ``conical-known`` runs: 0).
    :param log_ratio: the pair's log likelihood ratio after each scan ``(R, K)`` (NaN for
        ``conical-known`` runs).
    :param turn_rad: the axis's heading span after each scan ``(R, K)``.
    :param hypothesis_errors_m: each hypothesis's position error ``(R, 2, K)`` (NaN once
        dropped; ``conical-known`` runs: the filter's in row 0).
    :param merged: whether the pair's two hypotheses were one contact after each scan
        ``(R, K)`` (:func:`~ppf_tma.core.ambiguity_rule.same_contact`; ``conical-known``: False).
    """

    errors_m: FloatArray
    map_errors_m: FloatArray
    nees: FloatArray
    gated_scans: IntArray
    resolved_scan: IntArray
    resolved_correct: BoolArray
    leader_correct: BoolArray
    filter_seconds: float
    true_hypothesis: IntArray
    log_ratio: FloatArray
    turn_rad: FloatArray
    hypothesis_errors_m: FloatArray
    merged: BoolArray


def track_conical(
    scenario: Scenario,
    spec: CellSpec,
    seed: int,
    run_indices: Sequence[int],
    with_nees: bool = False,
    recording: bool = False,
) -> ConicalRuns:
    """Run a ``conical`` or ``conical-known`` cell's filter on the given runs (module doc).

    :param scenario: the scenario (an array along its ownship's heading).
    :param spec: the cell.
    :param seed: the study's seed.
    :param run_indices: which runs (before the cell's ``run_offset``).
    :param with_nees: also compute the NEES.
    :param recording: the pairs resolve by their ratio only, never by merging (a recording
        for :func:`~ppf_tma.core.ambiguity_rule.replay`, with a threshold never reached).
    """
    if not spec.conical:
        raise ValueError(f"track_conical needs a conical cell, got bearings={spec.bearings!r}")
    times = scenario.scan_times
    own = scenario.ownship.state(times)
    axis = array_axes(own)
    seeds = [run_seed(seed, spec.run_offset + r) for r in run_indices]
    runs = simulate_contacts(
        scenario.ownship,
        scenario.target,
        times,
        spec.noise(scenario),
        seeds,
        scenario.truth_process_noise,
        axis,
    )
    shape = (len(runs), times.size)
    out = ConicalRuns(
        np.full(shape, math.nan),
        np.full(shape, math.nan),
        np.full(shape, math.nan),
        np.zeros(len(runs), dtype=np.int64),
        np.full(len(runs), -1, dtype=np.int64),
        np.zeros(len(runs), dtype=bool),
        np.zeros(shape, dtype=bool),
        0.0,
        np.zeros(len(runs), dtype=np.int64),
        np.full(shape, math.nan),
        np.full(shape, math.nan),
        np.full((len(runs), 2, times.size), math.nan),
        np.zeros(shape, dtype=bool),
    )
    spent = 0.0
    ambiguity = spec.ambiguity_config()
    chunk = _Chunk(
        out,
        axis,
        spec.filter_config(scenario),
        spec,
        scenario.bearing_sigma_rad,
        with_nees,
        replace(ambiguity, merge=False) if recording else ambiguity,
    )
    run_one = _run_pair if spec.bearings == "conical" else _run_known
    for i, (run, seq) in enumerate(zip(runs, seeds, strict=True)):
        start = time.perf_counter()
        run_one(chunk, i, run, seq.filter)
        spent += time.perf_counter() - start
    return replace(out, filter_seconds=spent)


@dataclass(frozen=True)
class _Chunk:
    """What every run of a chunk shares: the outputs it fills and the cell's settings.

    :param out: the chunk's outputs, filled row by row.
    :param axis: ``(K,)`` the array's axis at each scan (its true heading).
    :param config: the cell's filter configuration.
    :param spec: the cell.
    :param sigma_rad: the cone angles' sigma.
    :param with_nees: also compute the NEES.
    :param ambiguity: the pairs' resolution rule.
    """

    out: ConicalRuns
    axis: FloatArray
    config: FilterConfig
    spec: CellSpec
    sigma_rad: float
    with_nees: bool
    ambiguity: AmbiguityConfig


def _record(
    out: ConicalRuns, i: int, k: int, est: Estimate, truth: FloatArray, with_nees: bool
) -> None:
    out.errors_m[i, k] = position_error(est.state[0], truth)
    assert est.map_state is not None
    out.map_errors_m[i, k] = position_error(est.map_state[0], truth)
    if with_nees and est.covariance is not None:
        out.nees[i, k] = nees(est.state, est.covariance, truth[None])[0]


def _first_sigma(config: FilterConfig, cone_rad: float, sigma_rad: float) -> FilterConfig:
    """The filter configuration of a run: the prior's bearing sigma widened at the first
    cone angle (as the tracker's :func:`~ppf_tma.core.tracking.ambiguity.first_sigma`)."""
    widened = float(endfire_sigma(cone_rad, sigma_rad))
    return replace(config, prior=replace(config.prior, bearing_sigma_rad=widened))


def _run_pair(chunk: _Chunk, i: int, run: ContactRun, filter_seed: np.random.SeedSequence) -> None:
    """Run *i* through a mirror pair."""
    out, axis, spec = chunk.out, chunk.axis, chunk.spec
    sigma_rad, with_nees = chunk.sigma_rad, chunk.with_nees
    rel, cones, seen = run.relative, run.bearings, run.detected
    truth_side = int(side_of(bearing_of(rel[0]), axis[0]))
    true_hypothesis = 0 if truth_side == STARBOARD else 1
    cfg = _first_sigma(chunk.config, float(cones[0]), sigma_rad)
    pair = MirrorPair(
        (
            make_filter(spec.filter, cfg, np.random.default_rng(filter_seed)),
            make_filter(spec.filter, cfg, np.random.default_rng(filter_seed)),
        ),
        chunk.ambiguity,
    )
    times, own = run.times_s, run.ownship

    out.true_hypothesis[i] = true_hypothesis

    def record(k: int, est: PairEstimate) -> None:
        _record(out, i, k, est.estimate, rel[k], with_nees)
        out.leader_correct[i, k] = est.leader == true_hypothesis
        out.log_ratio[i, k], out.turn_rad[i, k] = est.log_ratio, est.turn_rad
        out.merged[i, k] = est.merged
        out.hypothesis_errors_m[i, est.leader, k] = out.errors_m[i, k]
        if est.mirror is not None:
            out.hypothesis_errors_m[i, 1 - est.leader, k] = position_error(
                est.mirror.state[0], rel[k]
            )
        if est.just_resolved:
            out.resolved_scan[i] = k
            out.resolved_correct[i] = est.leader == true_hypothesis

    width = window_scans(seen[None], seen.size, spec.init_scans)
    if spec.init_scans == 1:
        first = pair.initialise(
            ConeBearing(float(cones[0]), float(axis[0]), own[0], float(times[0]), sigma_rad)
        )
        record(0, first)
    else:
        window = pair.initiate(
            [
                float(c) if d else math.nan
                for c, d in zip(cones[:width], seen[:width], strict=True)
            ],
            [float(a) for a in axis[:width]],
            [float(t) for t in times[:width]],
            list(own[:width]),
            [sigma_rad] * width,
            spec.init_scans,
            list(seen[:width]),
        )
        for k, est, _ in window:
            record(k, est)
    for k in range(width, times.size):
        if seen[k]:
            bearing = ConeBearing(
                float(cones[k]), float(axis[k]), own[k], float(times[k]), sigma_rad
            )
            est = pair.step(bearing)
        else:
            est = pair.miss(own[k], float(times[k]))
        record(k, est)
    out.gated_scans[i] = int(pair.leading_filter.gated_scans[0])


def _run_known(
    chunk: _Chunk, i: int, run: ContactRun, filter_seed: np.random.SeedSequence
) -> None:
    """Run *i* with the side told (module doc)."""
    out, axis, spec = chunk.out, chunk.axis, chunk.spec
    sigma_rad, with_nees = chunk.sigma_rad, chunk.with_nees
    rel, cones, seen = run.relative, run.bearings, run.detected
    sides = side_of(bearing_of(rel), axis)
    bearings = np.where(seen, true_bearing(cones, axis, sides), np.nan)
    cfg = _first_sigma(chunk.config, float(cones[0]), sigma_rad)
    flt: BearingFilter = make_filter(spec.filter, cfg, np.random.default_rng(filter_seed))
    times, own = run.times_s, run.ownship
    width = window_scans(seen[None], seen.size, spec.init_scans)
    sigmas = [
        float(endfire_sigma(c, sigma_rad)) if d else None for c, d in zip(cones, seen, strict=True)
    ]
    window = initiate(
        flt,
        bearings[:width],
        times[:width],
        own[:width],
        spec.init_scans,
        None if seen[:width].all() else seen[:width],
        sigmas_rad=sigmas[:width],
        with_covariance=True,
    )
    for k, est, _ in window:
        _record(out, i, k, est, rel[k], with_nees)
        out.hypothesis_errors_m[i, 0, k] = out.errors_m[i, k]
    for k in range(width, times.size):
        est = flt.step(
            bearings[k] if seen[k] else 0.0,
            own[k],
            float(times[k]),
            sigma_rad=sigmas[k],
            with_covariance=True,
            detected=None if seen[k] else np.zeros(1, dtype=bool),
        )
        _record(out, i, k, est, rel[k], with_nees)
        out.hypothesis_errors_m[i, 0, k] = out.errors_m[i, k]
    out.leader_correct[i] = True
    out.resolved_scan[i], out.resolved_correct[i] = 0, True
    out.gated_scans[i] = int(flt.gated_scans[0])

"""``ppf-tma towed-study``: a towed array's left/right ambiguity, measured.

**Encounters** (:func:`towed_geometries`).  An array along the ownship's heading (5 kn),
scans every 40 s (sigma 1 deg broadside, Gaussian, in the direction cosine:
:mod:`ppf_tma.core.conical`), the paper preset's prior and q.  The ownship holds a first leg
of :data:`LEG_SCANS` scans on a random course, turns by the cell's size (port or starboard,
equally likely) at :data:`TURN_RATE_DEG_S`, and holds the new course to :data:`SCANS` scans
(40 min).  The target starts :data:`RANGE_KM` away at a bearing
:data:`RELATIVE_BEARING_DEG` off the first leg's course on either side (clear of the endfire
cones at the start; it may cross them later), on a random course at :data:`SPEED_KN`,
constant velocity; a draw that comes within :data:`MIN_RANGE_KM` with any of the turn sizes
is drawn again.  Geometry ``g`` is drawn by ``SeedSequence(seed, spawn_key=(g,))`` whatever
the turn size, so every turn size sees the same targets and first legs (only the turn
differs); its runs are runs ``g * 10^6 + r`` of the seed.  A turn size of 0 is the
straight leg throughout.

**Cells.**  Per geometry, the tracker's shipped filter (the ``default`` cell, whatever the
default is) runs the cone angles through a mirror pair (:mod:`ppf_tma.core.ambiguity`)
recorded to the end without resolving, and the same cone angles with the side known
(``conical-known``, the paired reference: :mod:`ppf_tma.core.conical_runs`).  The
recordings are replayed under the shipped resolution rule and a sweep of thresholds
(:func:`~ppf_tma.core.ambiguity_rule.replay`: the pair's rule, scan by scan; dropping the loser
changes nothing of the winner's filter, so a replay is what the tracker does).

**Figures** (per turn size; intervals: Wilson for rates, percentile bootstrap for RMS):
resolutions before the turn (must be 0), the correct-side rate (resolved to the true side
within :data:`WITHIN_SCANS` scans after the turn's end), wrong resolutions (ever), the scans
from the turn's start to the resolution, the published side's correctness at that scan, and
after it the final RMS error over the final bound of the side-known array under the cell's
noise (:func:`~ppf_tma.core.crlb.conical_bound`), pooled as ``sqrt(mean((e / b)^2))``, beside the
side-known reference's, with their divergence (final error above max(1 km, 5 bounds))
compared run by run (McNemar's exact test).  The report is written from the results alone
(:mod:`ppf_tma.studies.towed_report`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ppf_tma.core.ambiguity_rule import AmbiguityConfig, replay
from ppf_tma.core.arrays import FloatArray
from ppf_tma.core.cells import CellSpec
from ppf_tma.core.conical_runs import track_conical
from ppf_tma.core.crlb import conical_bound
from ppf_tma.core.executors import run_tasks, worker_count
from ppf_tma.core.presets import load_presets
from ppf_tma.core.scenario import Ownship, Scenario, Target, Turn
from ppf_tma.core.spelling import parse_spelling, spelling_of
from ppf_tma.core.statistics import bootstrap_interval, wilson_interval
from ppf_tma.interface.default_tracker import DEFAULT_FILTER, default_cell
from ppf_tma.studies.robust_aggregate import mcnemar
from ppf_tma.studies.robust_grid import RUNS_PER_GEOMETRY

TURNS_DEG: tuple[float, ...] = (0.0, 10.0, 20.0, 30.0, 45.0, 60.0, 90.0)
"""Turn sizes of the cells, degrees (0: a straight leg to the end)."""
THRESHOLDS_NATS: tuple[float, ...] = (3.0, 5.0, 7.0, 9.0, 12.0, 15.0)
"""Resolution thresholds the report compares (the shipped one among them or added)."""
LEG_SCANS = 20
"""Scans of the first leg: the turn starts at scan index 20 (800 s)."""
SCANS = 60
"""Scans of an encounter (40 min at 40 s)."""
TURN_RATE_DEG_S = 0.5
"""The ownship's rate of turn, degrees per second."""
RANGE_KM = (4.0, 12.0)
"""Initial range of the target, km."""
RELATIVE_BEARING_DEG = (15.0, 165.0)
"""Initial bearing of the target off the first leg's course, degrees (either side)."""
SPEED_KN = (2.0, 7.0)
"""Target speed, knots."""
MIN_RANGE_KM = 1.0
"""A draw whose range falls below this at any scan is drawn again."""
WITHIN_SCANS = 10
"""The correct-side rate counts resolutions at most this many scans after the turn's end."""
RECORD_THRESHOLD_NATS = 1e9
"""The pairs are recorded with this threshold: they never resolve by their ratio."""
DIVERGENCE_BOUNDS = 5.0
"""A run diverged when its final error exceeds max(1 km, this many final bounds)."""
MIN_DIVERGENCE_M = 1000.0
DEFAULT_GEOMETRIES = 50
DEFAULT_RUNS = 10
DEFAULT_SEED = 2023
BOOTSTRAP_SEED = 23


NOISES: dict[str, tuple[float, float]] = {
    "gaussian": (math.inf, 0.0),
    "student-t3": (3.0, 0.0),
    "contaminated5": (math.inf, 0.05),
}
"""The noise conditions: ``(nu, outlier_fraction)`` of the direction cosine's noise
(contaminated: 5 % of the cone angles spurious, uniform on ``[0, pi]``)."""
DEFAULT_NOISES: tuple[str, ...] = ("gaussian", "contaminated5")


@dataclass(frozen=True)
class TowedTask:
    """One geometry of one turn size under one noise: the unit of work.

    :param turn_deg: the turn's size.
    :param geometry: its index (from 1).
    :param seed: the study's seed.
    :param runs: runs.
    :param spelling: the filter (``default``: the shipped tracker).
    :param noise: a key of :data:`NOISES`.
    """

    turn_deg: float
    geometry: int
    seed: int
    runs: int
    spelling: str
    noise: str = "gaussian"


def towed_geometry(turn_deg: float, geometry: int, seed: int) -> Scenario:
    """Encounter *geometry* with a turn of *turn_deg* (module doc).

    A draw is kept when it stays :data:`MIN_RANGE_KM` away with every turn size of
    :data:`TURNS_DEG` (and *turn_deg*), so geometry *g* is the same encounter whatever the
    turn.

    :param turn_deg: the turn's size, degrees (0: none).
    :param geometry: the geometry's index (>= 1).
    :param seed: the study's seed.
    :raises RuntimeError: when no draw keeps :data:`MIN_RANGE_KM` (never with these ranges).
    """
    base = load_presets()["paper"]
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(geometry,)))
    for _ in range(1000):
        draw = _Draw(
            course=float(rng.uniform(0.0, 360.0)),
            side=1.0 if rng.random() < 0.5 else -1.0,
            offset=float(rng.uniform(*RELATIVE_BEARING_DEG)),
            direction=1.0 if rng.random() < 0.5 else -1.0,
            range_m=1000.0 * float(rng.uniform(*RANGE_KM)),
            target_course=float(rng.uniform(0.0, 360.0)),
            speed_kn=float(rng.uniform(*SPEED_KN)),
        )
        if all(_clear(draw.scenario(base, t, geometry)) for t in {*TURNS_DEG, turn_deg}):
            return draw.scenario(base, turn_deg, geometry)
    raise RuntimeError(f"towed geometry {geometry}: no draw keeps {MIN_RANGE_KM} km")


@dataclass(frozen=True)
class _Draw:
    """One draw of an encounter (degrees, metres, knots)."""

    course: float
    side: float
    offset: float
    direction: float
    range_m: float
    target_course: float
    speed_kn: float

    def scenario(self, base: Scenario, turn_deg: float, geometry: int) -> Scenario:
        start = LEG_SCANS * base.scan_interval_s
        turns = (
            (Turn(start, start + turn_deg / TURN_RATE_DEG_S, self.direction * TURN_RATE_DEG_S),)
            if turn_deg > 0.0
            else ()
        )
        bearing = math.radians(self.course + self.side * self.offset)
        return replace(
            base,
            name=f"towed-{turn_deg:g}-{geometry}",
            description=(
                f"towed-study geometry {geometry}: ownship 5 kn on {self.course:.0f} deg, turn "
                f"{self.direction * turn_deg:+.0f} deg from {start:.0f} s; target "
                f"{self.range_m / 1e3:.1f} km at {self.side * self.offset:+.0f} deg off the "
                f"bow, {self.speed_kn:.1f} kn on {self.target_course:.0f} deg"
            ),
            scans=SCANS,
            ownship=Ownship(0.0, 0.0, base.ownship.speed_kn, self.course, turns=turns),
            target=Target(
                self.range_m * math.sin(bearing),
                self.range_m * math.cos(bearing),
                self.speed_kn,
                self.target_course,
            ),
        )


def _clear(scenario: Scenario) -> bool:
    """Whether the target stays :data:`MIN_RANGE_KM` away at every scan."""
    times = scenario.scan_times
    rel = scenario.target.state(times) - scenario.ownship.state(times)
    return float(np.min(np.hypot(rel[:, 0], rel[:, 2]))) >= 1000.0 * MIN_RANGE_KM


def study_cell(spelling: str) -> CellSpec:
    """The study's filter: the shipped tracker (``default``) or a spelling.

    :param spelling: ``default`` or ``FILTER[+LIKELIHOOD][:KEY=VALUE]...``.
    """
    if spelling == DEFAULT_FILTER:
        return default_cell()
    return parse_spelling(spelling).cell(2000)


def turn_scans(scenario: Scenario) -> tuple[int, int]:
    """The scan indices of the turn's start and of the first scan at or after its end."""
    times = scenario.scan_times
    turns = scenario.ownship.turns
    if not turns:
        return LEG_SCANS, LEG_SCANS
    start = int(np.searchsorted(times, turns[0].start_s - 1e-9))
    end = int(np.searchsorted(times, turns[0].end_s - 1e-9))
    return start, end


def run_task(task: TowedTask) -> dict[str, Any]:
    """One geometry's recorded pairs and side-known runs (a module-level function: pickled
    to the workers).

    :param task: the task.
    """
    scenario = towed_geometry(task.turn_deg, task.geometry, task.seed)
    nu, outliers = NOISES[task.noise]
    base = replace(
        study_cell(task.spelling),
        run_offset=task.geometry * RUNS_PER_GEOMETRY,
        nu=nu,
        outlier_fraction=outliers,
    )
    runs = list(range(task.runs))
    started, cpu = time.perf_counter(), time.process_time()
    pair = track_conical(
        scenario,
        replace(base, bearings="conical", ambiguity_threshold=RECORD_THRESHOLD_NATS),
        task.seed,
        runs,
        recording=True,
    )
    known = None
    if task.turn_deg > 0.0:
        known = track_conical(scenario, replace(base, bearings="conical-known"), task.seed, runs)
    start, end = turn_scans(scenario)
    return {
        "turn_deg": task.turn_deg,
        "noise": task.noise,
        "geometry": task.geometry,
        "description": scenario.description,
        "turn_scans": (start, end),
        "bound_m": conical_bound(scenario, base.noise(scenario)),
        "log_ratio": pair.log_ratio,
        "turn_rad": pair.turn_rad,
        "merged": pair.merged,
        "true_hypothesis": pair.true_hypothesis,
        "hypothesis_errors_m": pair.hypothesis_errors_m,
        "known_errors_m": None if known is None else known.errors_m,
        "seconds": time.perf_counter() - started,
        "cpu_seconds": time.process_time() - cpu,
    }


def rate_summary(successes: int, trials: int) -> dict[str, Any]:
    """A rate as ``results.json`` holds it: count, trials, rate and its Wilson interval."""
    low, high = wilson_interval(successes, trials) if trials else (math.nan, math.nan)
    return {
        "count": successes,
        "of": trials,
        "rate": successes / trials if trials else None,
        "ci": [low, high],
    }


def _rms_ratio(ratios: FloatArray, rng: np.random.Generator) -> dict[str, Any]:
    if ratios.size == 0:
        return {"value": None, "ci": [None, None], "runs": 0}

    def stat(x: FloatArray) -> float:
        return float(np.sqrt(np.mean(x * x)))

    low, high = bootstrap_interval(ratios, stat, rng)
    return {"value": stat(ratios), "ci": [low, high], "runs": int(ratios.size)}


def summarize_turn(
    chunks: Sequence[dict[str, Any]], rule: AmbiguityConfig, rng: np.random.Generator
) -> dict[str, Any]:
    """The figures of one turn size under one resolution rule (module doc).

    :param chunks: its geometries' :func:`run_task` outputs.
    :param rule: the resolution rule.
    :param rng: the bootstrap's generator.
    """
    before = correct_within = wrong = resolved_any = total = 0
    published_ok = 0
    misses: list[dict[str, Any]] = []
    from_start: list[int] = []
    from_end: list[int] = []
    ratios: list[float] = []
    known_ratios: list[float] = []
    pair_div: list[bool] = []
    known_div: list[bool] = []
    for chunk in chunks:
        start, end = chunk["turn_scans"]
        outcome = replay(chunk["log_ratio"], chunk["turn_rad"], rule, chunk["merged"])
        truth = chunk["true_hypothesis"]
        runs, scans = chunk["log_ratio"].shape
        total += runs
        resolved = outcome.resolved_scan >= 0
        right = resolved & (outcome.winner == truth)
        before += int(np.sum(resolved & (outcome.resolved_scan < start)))
        wrong += int(np.sum(resolved & (outcome.winner != truth)))
        resolved_any += int(np.sum(resolved))
        in_time = resolved & (outcome.resolved_scan <= end + WITHIN_SCANS)
        correct_within += int(np.sum(right & in_time))
        for r in np.flatnonzero(~(right & in_time)):
            misses.append(
                {
                    "geometry": chunk["geometry"],
                    "run": int(r),
                    "resolved_scan": int(outcome.resolved_scan[r]),
                    "wrong": bool(resolved[r] and not right[r]),
                }
            )
        at = min(end + WITHIN_SCANS, scans - 1)
        published_ok += int(np.sum(outcome.leader[:, at] == truth))
        from_start += (outcome.resolved_scan[resolved] - start).tolist()
        from_end += (outcome.resolved_scan[resolved] - end).tolist()
        if chunk["known_errors_m"] is None:
            continue
        bound = float(chunk["bound_m"][-1])
        limit = max(MIN_DIVERGENCE_M, DIVERGENCE_BOUNDS * bound)
        last = outcome.leader[:, -1]
        final = chunk["hypothesis_errors_m"][np.arange(runs), last, -1]
        known = chunk["known_errors_m"][:, -1]
        ratios += (final / bound).tolist()
        known_ratios += (known / bound).tolist()
        pair_div += (final > limit).tolist()
        known_div += (known > limit).tolist()
    figures: dict[str, Any] = {
        "contacts": total,
        "resolved_before_turn": before,
        "correct_within": rate_summary(correct_within, total),
        "misses": misses,
        "published_correct_at_within": rate_summary(published_ok, total),
        "wrong_resolutions": rate_summary(wrong, total),
        "resolved": rate_summary(resolved_any, total),
        "scans_from_start": _quantiles(from_start),
        "scans_from_end": _quantiles(from_end),
    }
    if ratios:
        a, b = np.array(pair_div), np.array(known_div)
        paired = mcnemar(int(np.sum(a & ~b)), int(np.sum(b & ~a)))
        figures.update(
            {
                "final_rms_over_bound": _rms_ratio(np.array(ratios), rng),
                "known_final_rms_over_bound": _rms_ratio(np.array(known_ratios), rng),
                "diverged": rate_summary(int(a.sum()), a.size),
                "known_diverged": rate_summary(int(b.sum()), b.size),
                "mcnemar": {
                    "only_pair": paired.only_a,
                    "only_known": paired.only_b,
                    "p": paired.p_value,
                },
            }
        )
    return figures


def _quantiles(values: Sequence[int]) -> dict[str, Any]:
    if not values:
        return {"median": None, "p90": None, "max": None, "runs": 0}
    data = np.asarray(values, dtype=np.float64)
    return {
        "median": float(np.median(data)),
        "p90": float(np.percentile(data, 90)),
        "max": float(data.max()),
        "runs": int(data.size),
    }


def run_towed_study(
    geometries: int = DEFAULT_GEOMETRIES,
    runs: int = DEFAULT_RUNS,
    seed: int = DEFAULT_SEED,
    turns_deg: Sequence[float] = TURNS_DEG,
    spelling: str = DEFAULT_FILTER,
    workers: int | None = 1,
    noises: Sequence[str] = DEFAULT_NOISES,
) -> dict[str, Any]:
    """Run the study; return ``results.json``'s content.

    :param geometries: geometries per turn size.
    :param runs: runs per geometry.
    :param seed: the study's seed.
    :param turns_deg: the turn sizes.
    :param spelling: the filter (``default``: the shipped tracker).
    :param workers: worker processes (1: this process).
    :param noises: the noise conditions (keys of :data:`NOISES`).
    """
    started = time.perf_counter()
    cell = study_cell(spelling)
    shipped = cell.ambiguity_config()
    tasks = [
        TowedTask(float(turn), g, seed, runs, spelling, noise)
        for noise in noises
        for turn in turns_deg
        for g in range(1, geometries + 1)
    ]
    tasks.sort(key=lambda t: (t.turn_deg == 0.0, -t.turn_deg))
    groups: dict[tuple[str, float], list[dict[str, Any]]] = {
        (noise, float(t)): [] for noise in noises for t in turns_deg
    }
    for _, output in run_tasks(run_task, tasks, worker_count(workers)):
        groups[(output["noise"], output["turn_deg"])].append(output)
    thresholds = sorted({*THRESHOLDS_NATS, shipped.threshold_nats})
    cells: list[dict[str, Any]] = []
    cpu_total = 0.0
    for (noise, turn), chunks in groups.items():
        cpu_total += float(sum(c["cpu_seconds"] for c in chunks))
        chunks.sort(key=lambda c: c["geometry"])
        rng = np.random.default_rng(BOOTSTRAP_SEED)
        sweep = {
            f"{t:g}": summarize_turn(chunks, replace(shipped, threshold_nats=t), rng)
            for t in thresholds
        }
        straight = np.concatenate([np.nanmax(np.abs(c["log_ratio"]), axis=1) for c in chunks])
        missed = {m["geometry"] for m in sweep[f"{shipped.threshold_nats:g}"]["misses"]}
        cells.append(
            {
                "noise": noise,
                "turn_deg": turn,
                "geometries": len(chunks),
                "shipped": sweep[f"{shipped.threshold_nats:g}"],
                "sweep": sweep,
                "max_abs_log_ratio_p50": float(np.median(straight)),
                "final_bound_m_median": float(np.median([c["bound_m"][-1] for c in chunks])),
                "seconds": float(sum(c["seconds"] for c in chunks)),
                "cpu_seconds": float(sum(c["cpu_seconds"] for c in chunks)),
                "geometry_descriptions": [c["description"] for c in chunks[:5]],
                "miss_descriptions": {
                    str(c["geometry"]): c["description"] for c in chunks if c["geometry"] in missed
                },
            }
        )
    return {
        "seed": seed,
        "geometries": geometries,
        "runs": runs,
        "filter": spelling_of(cell),
        "spelling": spelling,
        "noises": list(noises),
        "rule": {
            "threshold_nats": shipped.threshold_nats,
            "min_turn_deg": math.degrees(shipped.min_turn_rad),
        },
        "design": {
            "leg_scans": LEG_SCANS,
            "scans": SCANS,
            "turn_rate_deg_s": TURN_RATE_DEG_S,
            "range_km": list(RANGE_KM),
            "relative_bearing_deg": list(RELATIVE_BEARING_DEG),
            "speed_kn": list(SPEED_KN),
            "within_scans": WITHIN_SCANS,
        },
        "workers": worker_count(workers),
        "seconds": time.perf_counter() - started,
        "cpu_seconds": cpu_total,
        "cells": cells,
    }

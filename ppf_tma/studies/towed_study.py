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
(:func:`~ppf_tma.core.ambiguity.replay`: the pair's rule, scan by scan; dropping the loser
changes nothing of the winner's filter, so a replay is what the tracker does).

**Figures** (per turn size; intervals: Wilson for rates, percentile bootstrap for RMS):
resolutions before the turn (must be 0), the correct-side rate (resolved to the true side
within :data:`WITHIN_SCANS` scans after the turn's end), wrong resolutions (ever), the scans
from the turn's start to the resolution, the published side's correctness at that scan, and
after it the final RMS error over the final bound of the side-known array under the cell's
noise (:func:`~ppf_tma.core.crlb.conical_bound`), pooled as ``sqrt(mean((e / b)^2))``, beside the
side-known reference's, with their divergence (final error above max(1 km, 5 bounds))
compared run by run (McNemar's exact test).
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from ppf_tma.core.ambiguity import AmbiguityConfig, replay
from ppf_tma.core.arrays import FloatArray
from ppf_tma.core.cells import CellSpec
from ppf_tma.core.conical_runs import track_conical
from ppf_tma.core.crlb import conical_bound
from ppf_tma.core.executors import run_tasks, worker_count
from ppf_tma.core.presets import load_presets
from ppf_tma.core.scenario import Ownship, Scenario, Target, Turn
from ppf_tma.core.spelling import parse_spelling, spelling_of
from ppf_tma.core.statistics import bootstrap_interval, wilson_interval
from ppf_tma.interface.default_tracker import default_cell
from ppf_tma.studies.robust import finite_json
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
NOISE_TEXT = {
    "gaussian": "gaussian: Gaussian",
    "student-t3": "student-t3: Student-t, nu = 3, scale sigma",
    "contaminated5": "contaminated5: Gaussian with 5 % of the cone angles spurious, uniform "
    "on [0, π]",
}
"""How the report names each noise."""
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
    if spelling == "default":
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
        "true_hypothesis": pair.true_hypothesis,
        "hypothesis_errors_m": pair.hypothesis_errors_m,
        "known_errors_m": None if known is None else known.errors_m,
        "seconds": time.perf_counter() - started,
        "cpu_seconds": time.process_time() - cpu,
    }


def _rate(successes: int, trials: int) -> dict[str, Any]:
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
        outcome = replay(chunk["log_ratio"], chunk["turn_rad"], rule)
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
        "correct_within": _rate(correct_within, total),
        "misses": misses,
        "published_correct_at_within": _rate(published_ok, total),
        "wrong_resolutions": _rate(wrong, total),
        "resolved": _rate(resolved_any, total),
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
                "diverged": _rate(int(a.sum()), a.size),
                "known_diverged": _rate(int(b.sum()), b.size),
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
    spelling: str = "default",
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


# -- the report ---------------------------------------------------------------------------------


def _pct(rate: dict[str, Any] | None) -> str:
    """``99.6 % [98.9, 99.9]`` of a rate with its interval."""
    if not rate or rate.get("rate") is None:
        return "–"
    low, high = rate["ci"]
    return f"{100 * rate['rate']:.1f} % [{100 * low:.1f}, {100 * high:.1f}]"


def _count(rate: dict[str, Any] | None) -> str:
    """``3 / 500 (0.6 % [0.2, 1.7])``."""
    if not rate or rate.get("rate") is None:
        return "–"
    low, high = rate["ci"]
    share = f"{100 * rate['rate']:.1f} % [{100 * low:.1f}, {100 * high:.1f}]"
    return f"{rate['count']} / {rate['of']} ({share})"


def _ratio(entry: dict[str, Any] | None) -> str:
    if not entry or entry.get("value") is None:
        return "–"
    low, high = entry["ci"]
    return f"{entry['value']:.2f} [{low:.2f}, {high:.2f}]"


def _scans(q: dict[str, Any]) -> str:
    if not q.get("runs"):
        return "–"
    return f"{q['median']:.0f} / {q['p90']:.0f} / {q['max']:.0f}"


def towed_markdown(results: dict[str, Any]) -> str:
    """``report.md`` of the study (from its results only).

    :param results: :func:`run_towed_study`'s results.
    """
    d, rule = results["design"], results["rule"]
    within = d["within_scans"]
    command = (
        f"ppf-tma towed-study --geometries {results['geometries']} --runs {results['runs']} "
        f"--seed {results['seed']}"
        + ("" if results["spelling"] == "default" else f" --filter {results['spelling']}")
        + f" --noises {','.join(results['noises'])} --workers {results['workers']} "
        "--out docs/towed"
    )
    lines = [
        "# Towed arrays: the left/right ambiguity and the ownship's turn",
        "",
        f"Generated by `{command}` ({results['seconds']:.0f} s wall time on "
        f"{results['workers']} worker(s), {results['cpu_seconds']:.0f} s of CPU in the "
        "runs).  The tracker is the shipped one "
        f"(`{results['filter']}`); its resolution rule: the array axis turned "
        f"{rule['min_turn_deg']:g} deg and the log likelihood ratio at "
        f"{rule['threshold_nats']:g} nats (`ambiguity_min_turn_deg`, `ambiguity_threshold`; "
        "docs/ros.md, *Towed arrays*).",
        "",
        f"Each turn size has {results['geometries']} random encounters × {results['runs']} "
        f"runs: an array along the ownship's heading, 5 kn, scans every 40 s (σ = 1° "
        "broadside, the noise in the direction cosine: "
        + "; ".join(NOISE_TEXT[n] for n in results["noises"])
        + f"), a first leg of {d['leg_scans']} scans, "
        f"the turn at {d['turn_rate_deg_s']:g} deg/s to port or starboard, then the new "
        f"course to {d['scans']} scans; the target {d['range_km'][0]:g}–{d['range_km'][1]:g} "
        f"km away, {d['relative_bearing_deg'][0]:g}–{d['relative_bearing_deg'][1]:g}° off "
        f"the bow on either side, {d['speed_kn'][0]:g}–{d['speed_kn'][1]:g} kn on a random "
        "course (`ppf_tma/studies/towed_study.py`).  Every turn size sees the same targets and "
        "first legs.  *Correct side* = resolved to the true hypothesis within "
        f"{within} scans after the turn's end; *scans* are counted from the turn's start "
        "(median / 90th percentile / max of the resolved runs); the final RMS is over the "
        "final bound of the array with its side known (`conical_bound`), pooled "
        "`sqrt(mean((e/b)²))`; *diverged* = final error above max(1 km, 5 bounds); the "
        "side-known reference runs the same cone angles with the side told.  Intervals: "
        "Wilson 95 % for rates, percentile bootstrap for RMS.",
        "",
    ]
    for noise in results["noises"]:
        cells = [c for c in results["cells"] if c["noise"] == noise]
        lines += _turn_table(cells, noise, within)
    lines += ["", *_goals(results)]
    for noise in results["noises"]:
        cells = [c for c in results["cells"] if c["noise"] == noise]
        lines += _misses(cells, noise, within)
    for noise in results["noises"]:
        cells = [c for c in results["cells"] if c["noise"] == noise]
        lines += ["", *_sweep(results, cells, noise), "", *_straight(results, cells, noise)]
    return "\n".join(lines) + "\n"


def _turn_table(cells: Sequence[dict[str, Any]], noise: str, within: int) -> list[str]:
    """The shipped rule's figures by turn size, one noise."""
    lines = [
        f"## The shipped rule by turn size: {noise}",
        "",
        "| turn | contacts | resolved before the turn | correct side within "
        f"{within} scans | published side correct {within} scans after | wrong resolutions | "
        "scans to resolution | final RMS / bound | side known: RMS / bound | diverged | "
        "side known: diverged | McNemar (only pair / only known, p) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for cell in cells:
        s = cell["shipped"]
        if cell["turn_deg"] == 0.0:
            lines.append(
                f"| none (straight) | {s['contacts']} | {s['resolved_before_turn']} "
                f"(resolved at all: {s['resolved']['count']}) | – | – | – | – | – | – | – "
                f"| – | – |"
            )
            continue
        m = s.get("mcnemar")
        paired = "–" if m is None else f"{m['only_pair']} / {m['only_known']}, p = {m['p']:.2g}"
        lines.append(
            f"| {cell['turn_deg']:g}° | {s['contacts']} | {s['resolved_before_turn']} | "
            f"{_pct(s['correct_within'])} | {_pct(s['published_correct_at_within'])} | "
            f"{_count(s['wrong_resolutions'])} | {_scans(s['scans_from_start'])} | "
            f"{_ratio(s.get('final_rms_over_bound'))} | "
            f"{_ratio(s.get('known_final_rms_over_bound'))} | {_count(s.get('diverged'))} | "
            f"{_count(s.get('known_diverged'))} | {paired} |"
        )
    return [*lines, ""]


def _misses(cells: Sequence[dict[str, Any]], noise: str, within: int) -> list[str]:
    """The contacts the shipped rule did not put on the correct side in time, one noise."""
    turned = [c for c in cells if c["turn_deg"] > 0.0 and c["shipped"].get("misses")]
    if not turned:
        return []
    lines = [
        "",
        f"## The misses: {noise}",
        "",
        f"The contacts not resolved to the true hypothesis (the one born on the truth's side) "
        f"within {within} scans after the turn: geometry (run) and what happened (the scan "
        "index of the resolution; the turn starts at scan "
        f"{LEG_SCANS}), then the geometries.",
        "",
    ]
    described: dict[str, str] = {}
    for cell in turned:
        items = []
        for m in cell["shipped"]["misses"]:
            described.update(cell.get("miss_descriptions", {}))
            where = f"g{m['geometry']} (run {m['run']})"
            if m["resolved_scan"] < 0:
                items.append(f"{where}: never resolved")
                continue
            what = "the wrong hypothesis" if m["wrong"] else "late"
            items.append(f"{where}: {what} at scan {m['resolved_scan']}")
        lines.append(f"- {cell['turn_deg']:g}°: " + "; ".join(items) + ".")
    lines += ["", *(f"- g{g}: {d}" for g, d in sorted(described.items(), key=lambda x: int(x[0])))]
    return lines


def _goals(results: dict[str, Any]) -> list[str]:
    """The issue's goals against the figures, per noise."""
    lines = ["## The goals", ""]
    for noise in results["noises"]:
        cells = [c for c in results["cells"] if c["noise"] == noise]
        lines += [f"**{noise}**", "", *_noise_goals(cells, results["design"]["within_scans"]), ""]
    return lines


def _noise_goals(cells: Sequence[dict[str, Any]], within: int) -> list[str]:
    big = [c for c in cells if c["turn_deg"] >= 30.0]
    turned = [c for c in cells if c["turn_deg"] > 0.0]
    lines = []
    if big:
        worst = min(big, key=lambda c: c["shipped"]["correct_within"]["rate"] or 0.0)
        rate = worst["shipped"]["correct_within"]
        met = (rate["rate"] or 0.0) >= 0.99
        lines.append(
            f"- ≥ 99 % of contacts on the correct side within {within} scans after a turn of "
            f"≥ 30°: worst cell {worst['turn_deg']:g}°, {_pct(rate)} — "
            + ("**met**" if met else "**not met**")
            + " (on the point estimate; the interval's lower end says how sure; the misses "
            "are listed below)."
        )
    before = sum(c["shipped"]["resolved_before_turn"] for c in cells)
    contacts = sum(c["shipped"]["contacts"] for c in cells)
    lines.append(
        f"- Before any turn, never resolved: {before} of {contacts} contacts resolved before "
        "their turn (the straight legs included), "
        + ("**met**" if before == 0 else "**not met**")
        + " (the turn guard makes it so by construction)."
    )
    ratios = [
        (c["turn_deg"], c["shipped"]["final_rms_over_bound"])
        for c in turned
        if c["shipped"].get("final_rms_over_bound", {}).get("value") is not None
    ]
    if ratios:
        over = [(t, r) for t, r in ratios if r["value"] > 1.5]
        verdict = (
            "**met** in every cell"
            if not over
            else f"**not met** at {', '.join(f'{t:g}°' for t, _ in over)}"
        )
        lines.append(
            "- After resolution, final RMS ≤ 1.5 × the bound of the side-known array: "
            + ", ".join(f"{t:g}° {_ratio(r)}" for t, r in ratios)
            + f" — {verdict}; the side-known reference's own ratios are in the table (what "
            "the filter does without the ambiguity)."
        )
    worse = [
        c["turn_deg"]
        for c in turned
        if c["shipped"].get("mcnemar")
        and c["shipped"]["mcnemar"]["p"] < 0.05
        and c["shipped"]["mcnemar"]["only_pair"] > c["shipped"]["mcnemar"]["only_known"]
    ]
    verdict = (
        "**met** in every cell"
        if not worse
        else f"**not met** at {', '.join(f'{t:g}°' for t in worse)}"
    )
    lines.append(
        "- No extra divergence against the same bearings with the side known (McNemar, "
        f"α = 0.05): {verdict}."
    )
    return lines


def _sweep(results: dict[str, Any], all_cells: Sequence[dict[str, Any]], noise: str) -> list[str]:
    """The thresholds compared on the turns of 30° and more, pooled, one noise."""
    within = results["design"]["within_scans"]
    cells = [c for c in all_cells if c["turn_deg"] >= 30.0]
    if not cells:
        return []
    lines = [
        f"## The threshold: {noise}",
        "",
        f"The recordings replayed under other thresholds (turns of 30° and more pooled; the "
        f"shipped one is {results['rule']['threshold_nats']:g} nats): a lower threshold "
        "resolves sooner and errs more often.",
        "",
        f"| threshold (nats) | correct side within {within} scans | wrong resolutions | "
        "median scans to resolution (by turn) |",
        "|---|---|---|---|",
    ]
    for key in cells[0]["sweep"]:
        correct = sum(c["sweep"][key]["correct_within"]["count"] for c in cells)
        wrong = sum(c["sweep"][key]["wrong_resolutions"]["count"] for c in cells)
        total = sum(c["sweep"][key]["contacts"] for c in cells)
        medians = ", ".join(
            f"{c['turn_deg']:g}°: {c['sweep'][key]['scans_from_start']['median']:.0f}"
            if c["sweep"][key]["scans_from_start"]["median"] is not None
            else f"{c['turn_deg']:g}°: –"
            for c in cells
        )
        lines.append(
            f"| {key} | {_pct(_rate(correct, total))} | {_count(_rate(wrong, total))} | "
            f"{medians} |"
        )
    small = [c for c in all_cells if 0.0 < c["turn_deg"] < 30.0]
    if small:
        lines += [
            "",
            "Small turns, the shipped threshold: "
            + "; ".join(
                f"{c['turn_deg']:g}°: correct side within {within} scans "
                f"{_pct(c['shipped']['correct_within'])}, resolved by the end "
                f"{_pct(c['shipped']['resolved'])}, wrong "
                f"{_count(c['shipped']['wrong_resolutions'])}"
                for c in small
            )
            + ".",
        ]
    return lines


def _straight(results: dict[str, Any], cells: Sequence[dict[str, Any]], noise: str) -> list[str]:
    straight = [c for c in cells if c["turn_deg"] == 0.0]
    if not straight:
        return []
    c = straight[0]
    return [
        f"## A straight leg: {noise}",
        "",
        f"{c['shipped']['contacts']} contacts on a straight leg for {results['design']['scans']} "
        f"scans: resolved {c['shipped']['resolved']['count']} times under the shipped rule and "
        f"{max(v['resolved']['count'] for v in c['sweep'].values())} under any threshold of "
        "the sweep (the turn guard holds them all); the median over the runs of the largest "
        f"|log likelihood ratio| they reached is {c['max_abs_log_ratio_p50']:.2g} nats (the "
        "two hypotheses are mirror images there: what the ratio holds is rounding, and the "
        "particle filters' own noise).",
    ]


def write_towed_outputs(results: dict[str, Any], out: Path) -> Path:
    """Write ``results.json`` and ``report.md`` into *out*; return the report's path.

    :param results: :func:`run_towed_study`'s results.
    :param out: the directory (created).
    """
    out.mkdir(parents=True, exist_ok=True)
    (out / "results.json").write_text(json.dumps(finite_json(results), indent=1) + "\n")
    report = out / "report.md"
    report.write_text(towed_markdown(results))
    return report

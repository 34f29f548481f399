"""``ppf-tma quality-study``: what the solution-quality states mean, measured.

The default tracker runs on the paper's scenario and the study's random geometries
(:func:`ppf_tma.studies.robust.study_geometries`, each with its ownship manoeuvre) under
Gaussian and Student-t (nu = 3) bearings; at every scan of every run the quality of the
estimate is computed from the estimate, its covariance and the run's recent bearings
(:func:`ppf_tma.core.quality.solution_quality`, as the tracker does) and set against the
truth: the actual range error, normalised by the stated range sigma, and the position error.
``results.json`` holds the figures, ``report.md`` says what they mean; the thresholds of
:class:`~ppf_tma.core.quality.QualityThresholds` are chosen from them (the sweep of the
``solid`` threshold is in the report).  Geometry ``g`` uses runs ``g * 10^6 + r`` of the seed,
as in the robust study.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from ppf_tma.core.arrays import FloatArray
from ppf_tma.core.batch_runs import cell_filter, simulate_batch, track_batch
from ppf_tma.core.cells import CellSpec
from ppf_tma.core.quality import (
    DEFAULT_THRESHOLDS,
    QUALITY_NAMES,
    QUALITY_SOLID,
    QualityThresholds,
    solution_quality,
)
from ppf_tma.core.scenario import Scenario
from ppf_tma.core.spelling import spelling_of
from ppf_tma.interface.default_tracker import default_cell
from ppf_tma.studies.results_file import write_finite_json
from ppf_tma.studies.robust import study_geometries
from ppf_tma.studies.robust_grid import RUNS_PER_GEOMETRY

DEFAULT_RUNS = 100
"""Runs per geometry and noise."""
DEFAULT_GEOMETRIES = 30
"""Random geometries besides the paper's."""
DEFAULT_SEED = 2022
"""The study's seed."""
NOISE_NUS: dict[str, float] = {"gaussian": math.inf, "student-t3": 3.0}
"""The noise conditions: Gaussian, Student-t nu = 3 (scale = the preset's sigma)."""
SOLID_SWEEP = (0.05, 0.075, 0.1, 0.15, 0.2, 0.3)
"""The ``solid`` thresholds the report compares (relative range sigma)."""


@dataclass(frozen=True)
class TrackedRuns:
    """A batch of runs tracked scan by scan.

    :param states: absolute estimates ``(R, K, 4)``.
    :param covariances: their covariances ``(R, K, 4, 4)``.
    :param truth: absolute true states ``(R, K, 4)``.
    :param bearings: the true bearings ``(R, K)``.
    :param detected: ``(R, K)`` whether the scan had one.
    :param ownship: ``(K, 4)``.
    :param times_s: ``(K,)``.
    """

    states: FloatArray
    covariances: FloatArray
    truth: FloatArray
    bearings: FloatArray
    detected: npt.NDArray[np.bool_]
    ownship: FloatArray
    times_s: FloatArray


def track_runs(scenario: Scenario, spec: CellSpec, seed: int, runs: int) -> TrackedRuns:
    """Run *spec*'s filter on *runs* runs of *scenario*, keeping every estimate and
    covariance (as :func:`ppf_tma.core.batch_runs.run_chunk` runs them).

    :param scenario: the scenario.
    :param spec: the cell (its run offset, noise and filter).
    :param seed: the study's seed.
    :param runs: runs.
    """
    indices = list(range(runs))
    batch = simulate_batch(scenario, spec, seed, indices)
    flt = cell_filter(scenario, spec, seed, indices)
    times = scenario.scan_times
    own = scenario.ownship.state(times)
    states = np.empty((runs, times.size, 4))
    covs = np.empty((runs, times.size, 4, 4))
    for k, est in track_batch(flt, batch, times, own, spec.init_scans, True):
        assert est.covariance is not None
        states[:, k], covs[:, k] = est.state + own[k], est.covariance
    return TrackedRuns(
        states, covs, batch.relative + own, batch.bearings, batch.detected, own, times
    )


def scan_qualities(
    tracked: TrackedRuns, sigma_rad: float, thresholds: QualityThresholds = DEFAULT_THRESHOLDS
) -> dict[str, FloatArray]:
    """Every scan's quality against the truth, ``(R, K)`` arrays: ``quality``,
    ``range_sigma_m``, ``range_error_m`` (estimated minus true range), ``true_range_m``,
    ``position_error_m`` and ``range_fraction`` (``sigma_r / r``, the estimated range's).

    :param tracked: the tracked runs.
    :param sigma_rad: the bearings' sigma.
    :param thresholds: the state's thresholds (its window).
    """
    runs, scans = tracked.bearings.shape
    w = thresholds.window_scans
    out: dict[str, FloatArray] = {
        k: np.empty((runs, scans))
        for k in (
            "quality",
            "range_sigma_m",
            "range_error_m",
            "true_range_m",
            "position_error_m",
            "range_fraction",
        )
    }
    for k in range(scans):
        lo = max(0, k - w + 1)
        q = solution_quality(
            tracked.states[:, k],
            tracked.covariances[:, k],
            tracked.ownship[k],
            np.full(runs, tracked.times_s[k]),
            np.broadcast_to(tracked.times_s[lo : k + 1], (runs, k + 1 - lo)),
            tracked.bearings[:, lo : k + 1],
            np.broadcast_to(tracked.ownship[lo : k + 1], (runs, k + 1 - lo, 4)),
            sigma_rad,
            tracked.detected[:, lo : k + 1],
            thresholds,
        )
        rel = tracked.states[:, k] - tracked.ownship[k]
        true_rel = tracked.truth[:, k] - tracked.ownship[k]
        r_est = np.hypot(rel[:, 0], rel[:, 2])
        r_true = np.hypot(true_rel[:, 0], true_rel[:, 2])
        out["quality"][:, k] = q.quality
        out["range_sigma_m"][:, k] = q.range_sigma_m
        out["range_error_m"][:, k] = r_est - r_true
        out["true_range_m"][:, k] = r_true
        out["position_error_m"][:, k] = np.hypot(
            tracked.states[:, k, 0] - tracked.truth[:, k, 0],
            tracked.states[:, k, 2] - tracked.truth[:, k, 2],
        )
        out["range_fraction"][:, k] = q.range_sigma_m / r_est
    return out


def _figures(values: dict[str, FloatArray], where: npt.NDArray[np.bool_]) -> dict[str, Any]:
    """What the estimates selected by *where* say against the truth."""
    n = int(where.sum())
    if n == 0:
        return {"estimates": 0}
    z = np.abs(values["range_error_m"][where]) / values["range_sigma_m"][where]
    rel = np.abs(values["range_error_m"][where]) / values["true_range_m"][where]
    pos = values["position_error_m"][where]
    return {
        "estimates": n,
        "within_1_sigma": float(np.mean(z <= 1.0)),
        "within_2_sigma": float(np.mean(z <= 2.0)),
        "beyond_3_sigma": float(np.mean(z > 3.0)),
        "relative_range_error_p50": float(np.percentile(rel, 50)),
        "relative_range_error_p95": float(np.percentile(rel, 95)),
        "relative_range_error_above_20pct": float(np.mean(rel > 0.2)),
        "position_error_p50_m": float(np.percentile(pos, 50)),
        "position_error_p95_m": float(np.percentile(pos, 95)),
    }


def summarize(values: dict[str, FloatArray]) -> dict[str, Any]:
    """Per state, the figures of :func:`_figures`; and the ``solid`` sweep.

    :param values: :func:`scan_qualities`' arrays, concatenated over geometries.
    """
    states = {
        name: _figures(values, values["quality"] == code)
        for code, name in enumerate(QUALITY_NAMES)
    }
    not_unobservable = values["quality"] != 0
    consistent = values["consistent"].astype(bool)
    sweep = {}
    for solid in SOLID_SWEEP:
        # the states that would be solid at this threshold: consistent, enough scans, and the
        # relative sigma below it (the residual test and the scans as shipped)
        candidate = not_unobservable & (values["range_fraction"] <= solid) & consistent
        sweep[f"{solid:g}"] = _figures(values, candidate)
    solid_th = DEFAULT_THRESHOLDS.solid
    blocked = not_unobservable & (values["range_fraction"] <= solid_th) & ~consistent
    return {
        "states": states,
        "solid_sweep": sweep,
        "blocked_by_residual": _figures(values, blocked),
    }


def run_quality_study(
    runs: int = DEFAULT_RUNS,
    geometries: int = DEFAULT_GEOMETRIES,
    seed: int = DEFAULT_SEED,
    noises: Sequence[str] = tuple(NOISE_NUS),
    spec: CellSpec | None = None,
) -> dict[str, Any]:
    """Run the study; return ``results.json``'s content.

    :param runs: runs per geometry and noise.
    :param geometries: random geometries besides the paper's.
    :param seed: the study's seed.
    :param noises: noise conditions (:data:`NOISE_NUS`).
    :param spec: the tracker's cell (default: the shipped tracker).
    """
    base = spec or default_cell()
    started = time.perf_counter()
    thresholds = DEFAULT_THRESHOLDS
    pooled: dict[str, list[FloatArray]] = {}
    by_motion: dict[str, dict[str, list[FloatArray]]] = {}
    per_noise: dict[str, Any] = {}
    scenarios = study_geometries(geometries, None)
    for noise in noises:
        chunks: dict[str, list[FloatArray]] = {}
        for g, scenario in enumerate(scenarios):
            cell = replace(base, nu=NOISE_NUS[noise], run_offset=g * RUNS_PER_GEOMETRY)
            tracked = track_runs(scenario, cell, seed, runs)
            values = scan_qualities(tracked, scenario.bearing_sigma_rad, thresholds)
            loose = replace(thresholds, solid=thresholds.unobservable)
            values["consistent"] = (
                scan_qualities(tracked, scenario.bearing_sigma_rad, loose)["quality"]
                == QUALITY_SOLID
            ).astype(np.float64)
            motion = by_motion.setdefault(scenario.target_motion, {})
            for key, array in values.items():
                chunks.setdefault(key, []).append(array.reshape(-1))
                motion.setdefault(key, []).append(array.reshape(-1))
        joined = {k: np.concatenate(v) for k, v in chunks.items()}
        per_noise[noise] = summarize(joined)
        for key, array in joined.items():
            pooled.setdefault(key, []).append(array)
    all_values = {k: np.concatenate(v) for k, v in pooled.items()}
    return {
        "seed": seed,
        "runs": runs,
        "geometries": len(scenarios),
        "noises": list(noises),
        "filter": spelling_of(base),
        "thresholds": asdict(thresholds),
        "seconds": time.perf_counter() - started,
        "by_noise": per_noise,
        "by_target_motion": {
            name: summarize({k: np.concatenate(v) for k, v in arrays.items()})
            for name, arrays in by_motion.items()
        },
        "pooled": summarize(all_values),
    }


def _pct(value: float | None) -> str:
    return "–" if value is None else f"{100.0 * value:.1f} %"


def quality_markdown(results: dict[str, Any]) -> str:
    """``report.md`` of the study (from its results only).

    :param results: :func:`run_quality_study`'s results.
    """
    th = results["thresholds"]
    lines = [
        "# Solution quality: what the states mean",
        "",
        f"Generated by `ppf-tma quality-study --runs {results['runs']} --geometries "
        f"{results['geometries'] - 1}` (seed {results['seed']}, {results['seconds']:.0f} s). "
        f"The tracker is the shipped default ({results['filter']}); every scan of every run "
        "gets the quality the tracker publishes (`ppf_tma/core/quality.py`), set against the "
        "truth. The paper's scenario and the study's random geometries (their target "
        "motion as drawn: constant velocity, a turn followed by an ownship leg, or nearly "
        "constant velocity) "
        f"({results['geometries']} in all), noises {', '.join(results['noises'])}.",
        "",
        f"Thresholds: `unobservable` above σ_r / r = {th['unobservable']:g}; `solid` at or "
        f"below {th['solid']:g}, with the bearing-rate residual and the residuals' median "
        f"within {th['residual_sigmas']:g} of their sigmas over the last "
        f"{th['window_scans']} bearings "
        f"({th['window_s']:g} s at most) and at least {th['min_scans']} of them; else "
        "`converging`.",
        "",
    ]
    header = (
        "| state | estimates | range error within 1σ (68 % if honest) | within 2σ (95 %) | "
        "beyond 3σ | relative range error p50 | p95 | > 20 % | position error p50 | p95 |"
    )
    rule = "|---|---|---|---|---|---|---|---|---|---|"

    def row(name: str, f: dict[str, Any]) -> str:
        if not f.get("estimates"):
            return f"| {name} | 0 | | | | | | | | |"
        return (
            f"| {name} | {f['estimates']} | {_pct(f['within_1_sigma'])} | "
            f"{_pct(f['within_2_sigma'])} | {_pct(f['beyond_3_sigma'])} | "
            f"{_pct(f['relative_range_error_p50'])} | {_pct(f['relative_range_error_p95'])} | "
            f"{_pct(f['relative_range_error_above_20pct'])} | "
            f"{f['position_error_p50_m']:.0f} m | {f['position_error_p95_m']:.0f} m |"
        )

    pooled = results["pooled"]
    solid = pooled["states"]["solid"]
    if solid.get("estimates"):
        lines += [
            "**What it means.** Over every noise and geometry, a `solid` estimate's actual "
            f"range error is within its stated sigma in {_pct(solid['within_1_sigma'])} of "
            f"the estimates and within twice it in {_pct(solid['within_2_sigma'])} (an "
            "honest Gaussian: 68 % and 95 %); its relative range error has a median of "
            f"{_pct(solid['relative_range_error_p50'])} and a 95th percentile of "
            f"{_pct(solid['relative_range_error_p95'])}, and exceeds 20 % in "
            f"{_pct(solid['relative_range_error_above_20pct'])} of them.  `unobservable` "
            "estimates are off by "
            f"{_pct(pooled['states']['unobservable'].get('relative_range_error_p50'))} of the "
            "range at the median: the prior's range, not a solution.  The sweep below shows "
            f"why `solid` is {th['solid']:g}: a looser threshold lets through estimates off "
            "by more than 20 % of the range ("
            + ", ".join(
                f"{_pct(f.get('relative_range_error_above_20pct'))} of them at {k}"
                for k, f in pooled["solid_sweep"].items()
                if float(k) > th["solid"]
            )
            + "), a tighter one leaves fewer solid estimates for no more honesty.",
            "",
        ]
    motions = results.get("by_target_motion", {})
    if motions:
        lines += [
            "By the target's motion, the `solid` estimates' range error within 1σ / 2σ / "
            "beyond 3σ, and how many estimates the residual tests kept from being `solid` "
            "(and how many of those were beyond 3σ):",
            "",
        ]
        for name, block in motions.items():
            f, b = block["states"]["solid"], block["blocked_by_residual"]
            if not f.get("estimates"):
                continue
            caught = (
                f", {_pct(b['beyond_3_sigma'])} of them beyond 3σ" if b.get("estimates") else ""
            )
            lines.append(
                f"- `{name}`: {f['estimates']} solid, {_pct(f['within_1_sigma'])} / "
                f"{_pct(f['within_2_sigma'])} / {_pct(f['beyond_3_sigma'])}; "
                f"{b.get('estimates', 0)} held back{caught}."
            )
        lines.append("")
    motions = results.get("by_target_motion", {})
    for title, block in (
        [("All noises", pooled)]
        + [(f"Noise {n}", results["by_noise"][n]) for n in results["noises"]]
        + [(f"Target motion {m} (both noises)", b) for m, b in motions.items()]
    ):
        lines += [f"## {title}", "", header, rule]
        lines += [row(name, f) for name, f in block["states"].items()]
        lines.append(row("(σ_r / r ≤ solid, residual test failed)", block["blocked_by_residual"]))
        lines += [
            "",
            "The `solid` threshold swept (the estimates that pass the residual test and would "
            "be `solid` at each threshold of σ_r / r):",
            "",
            header.replace("| state |", "| solid at σ_r / r ≤ |"),
            rule,
        ]
        lines += [row(k, f) for k, f in block["solid_sweep"].items()]
        lines.append("")
    return "\n".join(lines) + "\n"


def write_quality_outputs(results: dict[str, Any], out_dir: Path) -> Path:
    """Write ``results.json`` and ``report.md``; return the report's path.

    :param results: :func:`run_quality_study`'s results.
    :param out_dir: output directory.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    write_finite_json(out_dir / "results.json", results)
    report = out_dir / "report.md"
    report.write_text(quality_markdown(results))
    return report

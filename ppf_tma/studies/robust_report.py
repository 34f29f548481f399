"""``report.md`` and the figures of the robust-TMA study, from ``results.json`` alone.

Every number in the text is read from the results; the statements (who wins where) are
computed from them with the paired test of :mod:`ppf_tma.studies.robust_aggregate`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ppf_tma.studies.figures import plot_divergence_by_noise, plot_rms
from ppf_tma.studies.robust_aggregate import (
    ALPHA,
    FilterKey,
    Rate,
    Results,
    bound_ratio,
    cells_by_key,
    divergence,
    filter_keys,
    filter_name,
    geometry_names,
    has_motion,
    mean_of,
    motions_of,
    paired,
    ranking,
)
from ppf_tma.studies.robust_choice import (
    PPF_LABEL,
    default_tests,
    selection_table,
    which_filter,
)
from ppf_tma.studies.robust_goals import goals_section
from ppf_tma.studies.robust_grid import DEFAULT_RUNS, GAUSSIAN
from ppf_tma.studies.robust_motion import motion_section


def _fmt(value: float | None, spec: str = ".2f") -> str:
    return "–" if value is None or not math.isfinite(value) else format(value, spec)


def _ppf_key(results: Results) -> FilterKey | None:
    keys = [k for k in filter_keys(results) if k[0] == PPF_LABEL]
    return max(keys, key=lambda k: k[1]) if keys else None


def _header(results: Results) -> list[str]:
    geos = results["geometries"]
    return [
        "# Robust TMA study: which tracker to run, and will it hold up?",
        "",
        f"`ppf-tma study --runs {results['runs']} --geometries {len(geos) - 1} --seed "
        f"{results['seed']}`: {len(results['cells'])} cells x {results['runs']} runs, "
        f"{float(results['seconds']):.0f} s with {results['workers']} worker(s).  Every filter "
        "of a geometry and noise condition sees the same bearings (common random numbers); "
        "each figure carries its 95 % interval (Wilson for divergence, bootstrap over runs "
        "otherwise)." + _fewer_runs(int(results["runs"])),
        "",
    ]


def _fewer_runs(runs: int) -> str:
    """What a study with fewer runs per cell than the default study's gives up (empty for
    the default's or more)."""
    if runs >= DEFAULT_RUNS:
        return ""
    return (
        f"  {runs} runs per cell, fewer than the default study's {DEFAULT_RUNS} (to fit the "
        f"time of the machine it ran on): a cell with no lost run has a divergence interval "
        f"up to {Rate(0, runs).ci[1]:.1f} % (at {DEFAULT_RUNS} runs: "
        f"{Rate(0, DEFAULT_RUNS).ci[1]:.1f} %)."
    )


def _setup(results: Results) -> list[str]:
    lines = [
        "## Set-up",
        "",
        "Filters (all start from the paper's prior, R̄ = 10 km, σ_R = 3.5 km from the first "
        "bearing, whatever the true range): "
        + ", ".join(f"`{f}`" for f in results["filters"])
        + f"; particle filters at N = {', '.join(str(n) for n in results['particles'])}; "
        "`+student-t` is the filter told the noise is Student-t (ν = 3: the particle "
        "filters' likelihood, the Kalman filters' variational-Bayes update, the batch "
        "estimator's loss), `+huber` Huber's; `gate=G` the Kalman filters' innovation gate "
        "of G σ with its lock-out guard, `init=M` the track initiated from its first M "
        "bearings; the RP-EKF bank spans the range interval the prior allows, "
        "[max(R̄ − 3σ_R, 1 km), R̄ + 3σ_R].",
        "",
        "Noise conditions (σ = 1°): "
        + ", ".join(f"`{name}` ({_noise_text(n)})" for name, n in results["noises"].items())
        + ".",
        "",
    ]
    lines += _geometry_table(results)
    lines += [
        "",
        "The paper's scenario diverges at 1 km (the paper's rule); a random geometry at "
        "max(1 km, 5 × its final CRLB).  The geometries are drawn from the distribution "
        "documented in `ppf_tma/core/presets.toml` (`[geometries]`).",
        "",
        *_resolved_lines(results),
        *_bound_table(results),
    ]
    return lines


def _geometry_table(results: Results) -> list[str]:
    """One row per geometry (with its target motion and scans, for results that carry them)."""
    motion = has_motion(results)
    lines = [
        "| geometry | "
        + ("target motion | scans | " if motion else "")
        + "range start / min / end (km) | final CRLB (m) | divergence threshold (m) |",
        "|---|---|---|---|" + ("---|---|" if motion else ""),
    ]
    for g in results["geometries"]:
        lines.append(
            f"| {g['name']} | "
            + (f"{g['target_motion']} | {g['scans']} | " if motion else "")
            + f"{g['range_start_m'] / 1e3:.1f} / {g['range_min_m'] / 1e3:.1f} / "
            f"{g['range_end_m'] / 1e3:.1f} | {g['final_crlb_m']:.0f} | {g['threshold_m']:.0f} |"
        )
    return lines


def _resolved_lines(results: Results) -> list[str]:
    """What ``default`` (the tracker's shipped configuration) ran, from its cells."""
    resolved = next((c["resolved"] for c in results["cells"] if c.get("resolved")), None)
    if resolved is None:
        return []
    text = ", ".join(f"{k} = {v}" for k, v in resolved.items())
    return [
        f"`default` is the tracker node's default configuration (`config/tracker.yaml` as "
        f"shipped): {text}.",
        "",
    ]


def _noise_text(noise: dict[str, Any]) -> str:
    parts = []
    nu = noise["nu"]
    parts.append(
        "Gaussian"
        if nu is None or (isinstance(nu, float) and math.isinf(nu))
        else f"Student-t ν = {nu:g}"
    )
    if noise["outlier_fraction"] > 0:
        parts.append(f"{100 * noise['outlier_fraction']:g} % of bearings uniform on the circle")
    if noise["detection_probability"] < 1:
        parts.append(f"detection probability {noise['detection_probability']:g}")
    if noise.get("bearings", "true") != "true":
        parts.append(
            "a towed array's cone angles, the left/right ambiguity resolved by the ownship's "
            "turn (bound: the array with its side known)"
            + (", the side told" if noise["bearings"] == "conical-known" else "")
        )
    return ", ".join(parts)


def _ranking_table(results: Results, noise: str, geos: Sequence[str]) -> list[str]:
    paper = geos[:1]
    # Results written before the cells carried their median NEES make the table they made.
    medians = all("nees_median" in c for c in results["cells"])
    lines = [
        "| rank | filter | divergence %, all geometries | paper scenario % | converged final "
        "RMS / CRLB of the noise (paper) | … / Gaussian CRLB (paper) | converged RMS, last "
        "third of the scans (paper, m) | converged NEES (paper) | "
        + ("median NEES, all runs (paper) | " if medians else "")
        + "ms per run-step |",
        "|---|---|---|---|---|---|---|---|---|" + ("---|" if medians else ""),
    ]
    cells = cells_by_key(results)
    for rank, key in enumerate(ranking(results, noise, geos), start=1):
        cell = cells[(paper[0], noise, *key)]
        ratio, ci = bound_ratio(cell)
        gaussian, gaussian_ci = bound_ratio(cell, gaussian=True)
        nees, nees_ci = cell.get("nees_converged_mean"), cell.get("nees_converged_ci")
        third, third_ci = cell.get("last_third_rms_m"), cell.get("last_third_rms_ci_m")
        lines.append(
            f"| {rank} | {filter_name(key)} | {divergence(results, noise, key, geos).text()} | "
            f"{divergence(results, noise, key, paper).text()} | {_fmt(ratio)}"
            f"{_ci(ci, '.2f')} | {_fmt(gaussian)}{_ci(gaussian_ci, '.2f')} | "
            f"{_fmt(third, '.0f')}{_ci(third_ci, '.0f')} | "
            f"{_fmt(nees, '.3g')}{_ci(nees_ci, '.3g')} | "
            + (
                f"{_fmt(cell.get('nees_median'), '.3g')}"
                f"{_ci(cell.get('nees_median_ci'), '.3g')} | "
                if medians
                else ""
            )
            + f"{_fmt(mean_of(results, noise, key, 'ms_per_step', geos), '.3f')} |"
        )
    return lines


def _bound_table(results: Results) -> list[str]:
    """Final CRLB of every noise condition on every geometry, read from the cells."""
    cells = results["cells"]
    if not cells or "final_gaussian_crlb_m" not in cells[0]:
        return []  # results written before the cells carried their bound
    noises = list(results["noises"])
    bound: dict[tuple[str, str], float] = {}
    for c in cells:
        bound.setdefault((c["geometry"], c["noise_condition"]), c["final_crlb_m"])
    lines = [
        "Final RMS position CRLB (m) of the noise that made the bearings (Gaussian σ: "
        "1/σ²; Student-t: (ν+1)/((ν+3)σ²); contaminated: the Fisher information of the "
        "mixture with the uniform, by quadrature; missed scans: P_D times that per scan).  "
        "Every RMS / CRLB ratio below is held against it; the Gaussian bound has its own "
        "column.",
        "",
        "| geometry | " + " | ".join(noises) + " |",
        "|---|" + "---|" * len(noises),
    ]
    for g in geometry_names(results):
        values = [bound.get((g, n)) for n in noises]
        lines.append(f"| {g} | " + " | ".join(_fmt(v, ".0f") for v in values) + " |")
    return [*lines, ""]


def _ci(ci: Sequence[float] | None, spec: str) -> str:
    if not ci or any(v is None or not math.isfinite(v) for v in ci):
        return ""
    return f" [{format(ci[0], spec)}, {format(ci[1], spec)}]"


def _rankings(results: Results) -> list[str]:
    geos = geometry_names(results)
    lines = [
        "## Ranking per noise condition",
        "",
        "Filters ordered by divergence pooled over every geometry (ties: converged final "
        "RMS / CRLB of the noise).  NEES is the mean over the last third of the scans of the "
        "converged runs (4 for a consistent filter; the particle filters' covariance is the "
        "cloud's)"
        + (
            "; the median NEES is the median over all runs of each run's mean over the last "
            "third (a typical run's: near 4 for a consistent filter, and not moved by the few "
            "runs whose covariance collapsed)."
            if all("nees_median" in c for c in results["cells"])
            else "."
        ),
        "",
    ]
    for noise in results["noises"]:
        lines += [f"### {noise}", "", *_ranking_table(results, noise, geos), ""]
    return lines


def _verdicts(results: Results) -> list[str]:
    ppf = _ppf_key(results)
    if ppf is None:
        return []
    geos = geometry_names(results)
    lines = [
        "## Where the PPF wins and where it loses",
        "",
        f"{filter_name(ppf)} (the paper's filter) against every other filter, divergences "
        "compared run by run over all geometries (McNemar's exact test, two-sided, "
        f"α = {ALPHA:g}, no correction for the number of comparisons):",
        "",
    ]
    for noise in results["noises"]:
        wins: list[str] = []
        losses: list[str] = []
        ties: list[str] = []
        for other in filter_keys(results):
            if other == ppf:
                continue
            test = paired(results, noise, ppf, other, geos)
            text = f"{filter_name(other)} ({test.only_a} vs {test.only_b}, p = {test.p_value:.2g})"
            {"fewer": wins, "more": losses, "same": ties}[test.verdict].append(text)
        lines.append(
            f"- **{noise}**: fewer divergences than "
            + ("; ".join(wins) or "none")
            + "; more than "
            + ("; ".join(losses) or "none")
            + f"; no significant difference with {len(ties)} filter(s)."
        )
    return [*lines, ""]


def _timing(results: Results) -> list[str]:
    cells = results["cells"]
    lines = ["## Cost", "", "| filter | ms per run-step | s per 500-run cell |", "|---|---|---|"]
    for key in filter_keys(results):
        mine = [c for c in cells if (c["filter"], c["particles"]) == key]
        ms = np.mean([c["ms_per_step"] for c in mine])
        per_cell = np.mean([c["seconds_per_500_runs"] for c in mine])
        lines.append(f"| {filter_name(key)} | {ms:.3f} | {per_cell:.2f} |")
    lines += [
        "",
        "Run-steps are batched over the runs of a chunk; the times include the covariance "
        "each step needs for the NEES, and were measured with the stated number of workers "
        "sharing the machine.",
        "",
    ]
    return lines


def study_markdown(results: Results) -> str:
    """The text of the study's ``report.md``.

    :param results: ``results.json``'s content.
    """
    lines = [
        *_header(results),
        *which_filter(results),
        *goals_section(results),
        *_setup(results),
        "![divergence against noise](fig_divergence.png)",
        "",
        "![RMS on the paper scenario](fig_rms_paper.png)",
        "",
        *selection_table(results),
        *default_tests(results),
        *_verdicts(results),
        *motion_section(results),
        *_rankings(results),
        *_timing(results),
    ]
    return "\n".join(lines)


def study_figures(results: Results, out_dir: Path) -> None:
    """``fig_divergence.png`` (divergence against noise: on the paper's scenario, and on every
    geometry or, with target motions, on each motion's) and ``fig_rms_paper.png`` (RMS of
    every filter on the paper scenario under Gaussian noise, against the CRLB).

    :param results: ``results.json``'s content.
    :param out_dir: where to write them.
    """
    geos = geometry_names(results)
    noises = list(results["noises"])
    panels = {"paper scenario": geos[:1], f"all {len(geos)} geometries": geos}
    motions = motions_of(results)
    if set(motions) - {"cv"}:  # a panel per target motion instead of every geometry
        panels = {"paper scenario": geos[:1]}
        for motion, names in motions.items():
            panels[f"{motion}: {len(names)} geometr{'y' if len(names) == 1 else 'ies'}"] = names
    series: dict[str, dict[str, list[tuple[float, float, float]]]] = {}
    for title, pool in panels.items():
        series[title] = {}
        for key in filter_keys(results):
            rates = [divergence(results, n, key, pool) for n in noises]
            series[title][filter_name(key)] = [(r.pct, *r.ci) for r in rates]
    plot_divergence_by_noise(noises, series, out_dir / "fig_divergence.png")
    if GAUSSIAN.name not in noises:
        return
    cells = cells_by_key(results)
    biggest: dict[str, int] = {}
    for label, n in filter_keys(results):
        if n >= biggest.get(label, -1):
            biggest[label] = n
    curves = {
        filter_name((label, n)): cells[(geos[0], GAUSSIAN.name, label, n)]["rms_m"]
        for label, n in biggest.items()
    }
    paper = results["geometries"][0]
    times = np.asarray(paper["scenario"]["scan_interval_s"]) * np.arange(len(paper["crlb_m"]))
    plot_rms(
        times,
        curves,
        paper["crlb_m"],
        out_dir / "fig_rms_paper.png",
        title=f"RMS position error, paper scenario, Gaussian noise, {results['runs']} runs",
    )

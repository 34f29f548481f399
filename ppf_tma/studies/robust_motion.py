"""The study report's section "By target motion", from ``results.json`` alone.

For results whose geometries carry their target motion (issue 19) and have more than
constant-velocity ones: each filter on each motion pooled over every noise condition (the
overview), then per motion the tables the selection rule reads
(:mod:`ppf_tma.studies.robust_select`): for every configuration (in the rule's order) and
noise condition, the divergence pooled over the motion's geometries with its Wilson interval,
the mean over them of the converged final RMS over the CRLB of the truth and the noise with
an interval from the cells' bootstrap ones (:func:`~ppf_tma.studies.robust_aggregate.
mean_ratio`), and the NEES mean and median.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from ppf_tma.studies.robust_aggregate import (
    FilterKey,
    Rate,
    Results,
    cells_by_key,
    divergence,
    filter_keys,
    filter_name,
    mean_of,
    mean_ratio,
    motions_of,
)
from ppf_tma.studies.robust_select import median_nees, standings

MOTION_NAMES = {
    "cv": "constant velocity",
    "turn": "one target turn, then an ownship leg",
    "ncv": "process noise in the truth",
}
"""What each target motion is, for the report."""


def fmt(value: float | None, spec: str = ".2f") -> str:
    """A number, ``∞`` or ``–`` (unknown)."""
    if value is None:
        return "–"
    if math.isinf(value):
        return "∞"
    return "–" if math.isnan(value) else format(value, spec)


def interval(ci: Sequence[float] | None, spec: str = ".2f") -> str:
    """`` [lo, hi]`` or nothing (no interval, or a non-finite one)."""
    if not ci or any(v is None or not math.isfinite(v) for v in ci):
        return ""
    return f" [{format(ci[0], spec)}, {format(ci[1], spec)}]"


def turn_text(geometry: Mapping[str, Any]) -> str:
    """``target turn +145° from 1749 s`` (a geometry's target turns, from its summary)."""
    turns = geometry.get("scenario", {}).get("target", {}).get("turns") or []
    parts = [
        f"target turn {(t['end_s'] - t['start_s']) * t['rate_deg_s']:+.0f}° from "
        f"{t['start_s']:.0f} s"
        for t in turns
    ]
    return ", ".join(parts) or "no target turn"


def target_turns_deg(results: Results) -> list[float]:
    """The signed size of every target turn of the study's geometries, degrees."""
    out = []
    for g in results["geometries"]:
        for t in g.get("scenario", {}).get("target", {}).get("turns") or []:
            out.append((t["end_s"] - t["start_s"]) * t["rate_deg_s"])
    return out


def motion_section(results: Results) -> list[str]:
    """The section (empty for results without target motions, or with ``cv`` alone).

    :param results: the study's results.
    """
    motions = motions_of(results)
    if not motions or set(motions) == {"cv"}:
        return []
    lines = _overview(results, motions)
    for motion, geos in motions.items():
        lines += _motion_tables(results, motion, geos)
    return lines


def _overview(results: Results, motions: Mapping[str, list[str]]) -> list[str]:
    """Each filter on each target motion, pooled over its geometries and every noise."""
    noises = list(results["noises"])
    medians = all("nees_median" in c for c in results["cells"])
    cells = cells_by_key(results)
    lines = [
        "## By target motion",
        "",
        "Each filter on the geometries of each target motion (`cv`: constant velocity, `turn`: "
        "one target turn then an ownship leg, `ncv`: process noise in the truth), pooled over "
        "every noise condition: divergence % with its interval; the converged final RMS over "
        "the CRLB of the truth and the noise that made the bearings (for `turn` the bound with "
        "the turn's time and new leg unknown, for `ncv` the posterior bound), the mean over "
        "the cells"
        + (
            "; the median NEES, the median over the cells of each cell's median (the "
            "selection rule's figure)."
            if medians
            else "."
        )
        + "  Geometries: "
        + "; ".join(f"{m}: {len(names)}" for m, names in motions.items())
        + ".",
        "",
        "| filter | " + " | ".join(motions) + " |",
        "|---|" + "---|" * len(motions),
    ]
    for key in filter_keys(results):
        parts = []
        for geos in motions.values():
            rates = [divergence(results, n, key, geos) for n in noises]
            pooled = Rate(sum(r.diverged for r in rates), sum(r.runs for r in rates))
            ratio = _mean(
                [mean_of(results, n, key, "converged_final_rms_over_crlb", geos) for n in noises]
            )
            text = f"{pooled.text()}; {fmt(ratio)}×"
            if medians:
                nees = median_nees(
                    [cells[(g, n, *key)].get("nees_median") for g in geos for n in noises]
                )
                text += f"; NEES {fmt(nees, '.3g')}"
            parts.append(text)
        lines.append(f"| {filter_name(key)} | " + " | ".join(parts) + " |")
    return [*lines, ""]


def _mean(values: Sequence[float | None]) -> float | None:
    numbers = [v for v in values if v is not None]
    return sum(numbers) / len(numbers) if numbers else None


def _motion_tables(results: Results, motion: str, geos: Sequence[str]) -> list[str]:
    """The three tables of one target motion (configurations in the rule's order)."""
    noises = list(results["noises"])
    cells = cells_by_key(results)
    described = {g["name"]: g for g in results["geometries"]}
    keys = [s.key for s in standings(results)]
    runs = sum(int(cells[(g, noises[0], *keys[0])]["runs"]) for g in geos)
    where = "; ".join(
        f"{g} ({turn_text(described[g])}; final bound {described[g]['final_crlb_m']:.0f} m)"
        if motion == "turn"
        else f"{g} (final bound {described[g]['final_crlb_m']:.0f} m)"
        for g in geos
    )

    def table(caption: str, cell: Callable[[FilterKey, str], str]) -> list[str]:
        rows = [
            f"| {filter_name(key)} | " + " | ".join(cell(key, n) for n in noises) + " |"
            for key in keys
        ]
        return [caption, "", "| configuration | " + " | ".join(noises) + " |", rule, *rows]

    def divergence_cell(key: FilterKey, noise: str) -> str:
        return divergence(results, noise, key, geos).text()

    def ratio_cell(key: FilterKey, noise: str) -> str:
        mean, ci = mean_ratio([cells[(g, noise, *key)] for g in geos])
        return fmt(mean) + interval(ci)

    def nees_cell(key: FilterKey, noise: str) -> str:
        mine = [cells[(g, noise, *key)] for g in geos]
        mean = median_nees([c.get("nees_mean") for c in mine])
        median = median_nees([c.get("nees_median") for c in mine])
        return f"{fmt(mean, '.3g')} / {fmt(median, '.3g')}"

    rule = "|---|" + "---|" * len(noises)
    lines = [
        f"### {motion}: {MOTION_NAMES.get(motion, motion)}",
        "",
        f"{len(geos)} geometr{'y' if len(geos) == 1 else 'ies'}, {runs} runs per noise "
        f"condition: {where}.  Configurations in the order of the selection rule.",
        "",
        *table(
            "Divergence % [95 % Wilson interval], pooled over the geometries:", divergence_cell
        ),
        "",
        *table(
            "Converged runs' final RMS over the CRLB of the truth and the noise, the mean over "
            "the geometries [95 %: the cells' bootstrap intervals combined]:",
            ratio_cell,
        ),
        "",
        *table(
            "NEES mean / median (each run's NEES averaged over the last third of the scans; the "
            "mean and the median over a cell's runs, then the median over the geometries; 4 for "
            "a consistent filter; ∞: a cell without a NEES, its covariance singular):",
            nees_cell,
        ),
    ]
    return [*lines, ""]

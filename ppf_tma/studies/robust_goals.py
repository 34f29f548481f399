"""The study report's section "Goals": issue 19's goals for the tracker's default, checked
from ``results.json`` alone.

Each goal is a row: the figure with its 95 % interval (Wilson for divergence, bootstrap over
the runs otherwise), where it was measured, and **met** or **not met** by the measured figure
(an interval that reaches past the goal is said so).  The goals (issue 19, "Goals"):

- manoeuvring cells (every cell of a ``turn`` geometry: one target turn of 30-150 deg either
  way, then an ownship leg): lost (diverged) in at most :data:`TURN_LOST_PCT` of the runs of
  *every* cell; the converged runs' final RMS at most :data:`TURN_RMS_RATIO` times the CRLB
  of the manoeuvring truth and the noise, in every cell; the cell's median NEES inside
  :data:`~ppf_tma.studies.robust_select.NEES_BAND`, in every cell;
- constant-velocity cells unchanged: on the paper's scenario no run diverged under each of
  :data:`PAPER_NOISES`, and the converged final RMS at most :data:`PAPER_RMS_RATIO` times the
  CRLB of the noise under each;
- cost: at most :data:`COST_MS` ms per run-step, the mean over the configuration's cells.

The same rows are given for the best all-rounder when it is not ``default``'s configuration.
The leg-change goals (detection delay, false leg changes) need each run's leg index, which the
study's cells do not keep: they are measured by the benchmarks.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from ppf_tma.studies.robust_aggregate import (
    FilterKey,
    Rate,
    Results,
    bound_ratio,
    cells_by_key,
    filter_keys,
    filter_name,
    geometry_names,
    motions_of,
)
from ppf_tma.studies.robust_config import DEFAULT_LABEL, default_key, same_configuration
from ppf_tma.studies.robust_motion import fmt, interval, target_turns_deg
from ppf_tma.studies.robust_select import NEES_BAND, best_all_rounder

TURN_LOST_PCT = 2.0
"""Largest share of lost runs in any manoeuvring cell, percent."""
TURN_RMS_RATIO = 1.5
"""Largest converged final RMS over the manoeuvring bound in any manoeuvring cell."""
PAPER_NOISES: tuple[str, ...] = ("gaussian", "t3", "contaminated5", "contaminated10")
"""The paper scenario's noise conditions where the default must not diverge."""
PAPER_RMS_RATIO = 1.1
"""Largest converged final RMS over the CRLB of the noise on the paper's scenario."""
COST_MS = 0.2
"""Largest cost of the default, ms per run-step (the mean over its cells)."""
TURN = "turn"
PAPER = "paper"

Cell = Mapping[str, Any]


@dataclass(frozen=True)
class Check:
    """One goal checked on one configuration.

    :param figure: the figure with its interval and where it was measured.
    :param met: whether the measured figure meets the goal (None: not measured).
    :param note: what the interval says when it reaches past the goal.
    """

    figure: str
    met: bool | None
    note: str = ""

    def verdict(self) -> str:
        """``**met**``, ``**not met**`` or ``–``."""
        if self.met is None:
            return "–"
        return ("**met**" if self.met else "**not met**") + (
            f" ({self.note})" if self.note else ""
        )


def _rate(cell: Cell) -> Rate:
    return Rate(len(cell["diverged_runs"]), int(cell["runs"]))


def _where(cell: Cell) -> str:
    return f"{cell['geometry']}, {cell['noise_condition']}"


def _turn_cells(results: Results, key: FilterKey) -> list[Cell]:
    cells = cells_by_key(results)
    geos = motions_of(results).get(TURN, [])
    return [cells[(g, n, *key)] for g in geos for n in results["noises"]]


def turn_lost(results: Results, key: FilterKey) -> Check:
    """Lost in at most :data:`TURN_LOST_PCT` of every manoeuvring cell's runs."""
    cells = _turn_cells(results, key)
    if not cells:
        return Check("no turning geometry", None)
    worst = max(cells, key=lambda c: _rate(c).pct)
    rate = _rate(worst)
    within = sum(_rate(c).pct <= TURN_LOST_PCT for c in cells)
    met = rate.pct <= TURN_LOST_PCT
    note = f"its interval reaches {rate.ci[1]:.1f} %" if met and rate.ci[1] > TURN_LOST_PCT else ""
    return Check(
        f"worst cell {rate.text()} % ({_where(worst)}); {within} of {len(cells)} cells "
        f"≤ {TURN_LOST_PCT:g} %",
        met,
        note,
    )


def _ratio(cell: Cell) -> tuple[float, Sequence[float] | None]:
    """The converged final RMS over the cell's bound (inf without a converged run)."""
    if cell.get("final_rms_converged_m") is None:
        return math.inf, None
    ratio, ci = bound_ratio(cell)
    return (math.inf if ratio is None else float(ratio)), ci


def turn_rms(results: Results, key: FilterKey) -> Check:
    """The converged final RMS at most :data:`TURN_RMS_RATIO` x the bound in every cell."""
    cells = _turn_cells(results, key)
    if not cells:
        return Check("no turning geometry", None)
    worst = max(cells, key=lambda c: _ratio(c)[0])
    ratio, ci = _ratio(worst)
    within = sum(_ratio(c)[0] <= TURN_RMS_RATIO for c in cells)
    met = ratio <= TURN_RMS_RATIO
    note = f"its interval reaches {ci[1]:.2f}" if met and ci and ci[1] > TURN_RMS_RATIO else ""
    return Check(
        f"worst cell {fmt(ratio)}{interval(ci)}× ({_where(worst)}); {within} of {len(cells)} "
        f"cells ≤ {TURN_RMS_RATIO:g}×",
        met,
        note,
    )


def _nees(cell: Cell) -> float:
    value = cell.get("nees_median")
    return float(value) if isinstance(value, int | float) and math.isfinite(value) else math.inf


def turn_nees(results: Results, key: FilterKey) -> Check:
    """Every manoeuvring cell's median NEES inside :data:`NEES_BAND`."""
    cells = _turn_cells(results, key)
    if not cells:
        return Check("no turning geometry", None)
    if not all("nees_median" in c for c in cells):
        return Check("not in these results", None)
    low, high = NEES_BAND
    lowest = min(cells, key=_nees)
    highest = max(cells, key=_nees)
    within = sum(low <= _nees(c) <= high for c in cells)

    def text(cell: Cell) -> str:
        return f"{fmt(_nees(cell), '.3g')}{interval(cell.get('nees_median_ci'), '.3g')}"

    return Check(
        f"lowest {text(lowest)} ({_where(lowest)}), highest {text(highest)} "
        f"({_where(highest)}); {within} of {len(cells)} cells in [{low:g}, {high:g}]",
        within == len(cells),
    )


def paper_lost(results: Results, key: FilterKey, noise: str) -> Check:
    """No run diverged on the paper's scenario under *noise*."""
    cell = cells_by_key(results).get((PAPER, noise, *key))
    if cell is None:
        return Check("not in these results", None)
    rate = _rate(cell)
    met = rate.diverged == 0
    return Check(f"{rate.text()} % ({rate.diverged} of {rate.runs} runs)", met)


def paper_rms(results: Results, key: FilterKey, noise: str) -> Check:
    """The converged final RMS at most :data:`PAPER_RMS_RATIO` x the bound of the noise."""
    cell = cells_by_key(results).get((PAPER, noise, *key))
    if cell is None:
        return Check("not in these results", None)
    ratio, ci = _ratio(cell)
    met = ratio <= PAPER_RMS_RATIO
    note = f"its interval reaches {ci[1]:.2f}" if met and ci and ci[1] > PAPER_RMS_RATIO else ""
    return Check(f"{fmt(ratio)}{interval(ci)}×", met, note)


def cost(results: Results, key: FilterKey) -> Check:
    """The mean ms per run-step over the configuration's cells, at most :data:`COST_MS`."""
    mine = [c for c in results["cells"] if (c["filter"], int(c["particles"])) == key]
    values = [float(c["ms_per_step"]) for c in mine if c.get("ms_per_step") is not None]
    if not values:
        return Check("not in these results", None)
    mean = sum(values) / len(values)
    by_motion = []
    for motion, geos in motions_of(results).items():
        own = [float(c["ms_per_step"]) for c in mine if c["geometry"] in geos]
        if own:
            by_motion.append(f"{motion} {sum(own) / len(own):.3f}")
    return Check(
        f"{mean:.3f} ms, the mean over {len(values)} cells"
        + (f" ({', '.join(by_motion)})" if by_motion else ""),
        mean <= COST_MS,
    )


def _rows(results: Results, key: FilterKey) -> list[tuple[str, Check]]:
    low, high = NEES_BAND
    rows = [
        (f"manoeuvring cells: lost ≤ {TURN_LOST_PCT:g} % in every cell", turn_lost(results, key)),
        (
            f"manoeuvring cells: converged final RMS ≤ {TURN_RMS_RATIO:g}× the manoeuvring "
            "bound in every cell",
            turn_rms(results, key),
        ),
        (
            f"manoeuvring cells: median NEES in [{low:g}, {high:g}] in every cell",
            turn_nees(results, key),
        ),
    ]
    for noise in PAPER_NOISES:
        rows.append((f"paper scenario, {noise}: 0 % diverged", paper_lost(results, key, noise)))
    for noise in PAPER_NOISES:
        rows.append(
            (
                f"paper scenario, {noise}: converged final RMS ≤ {PAPER_RMS_RATIO:g}× the CRLB "
                "of the noise",
                paper_rms(results, key, noise),
            )
        )
    rows.append((f"cost ≤ {COST_MS:g} ms per run-step", cost(results, key)))
    return rows


def _span(sizes: Sequence[float]) -> str:
    """``50–100°`` (or ``50°``) of sorted turn sizes."""
    low, high = f"{sizes[0]:.0f}", f"{sizes[-1]:.0f}"
    return f"{low}°" if low == high else f"{low}–{high}°"


def goals_section(results: Results) -> list[str]:
    """The section (empty for results without target motions, or without ``default``).

    :param results: the study's results.
    """
    motions = motions_of(results)
    key = default_key(results)
    if not motions or key is None or PAPER not in geometry_names(results):
        return []
    columns = {"`default`": key}
    if any(k[0] != DEFAULT_LABEL for k in filter_keys(results)):
        winner = best_all_rounder(results).key
        if not same_configuration(results, key, winner):
            columns[f"the best all-rounder, `{filter_name(winner)}`"] = winner
    checks = {name: _rows(results, k) for name, k in columns.items()}
    turns = target_turns_deg(results)
    sizes = sorted(abs(t) for t in turns)
    covered = (
        "the study's turning geometries turn the target by "
        + ", ".join(f"{t:+.0f}°" for t in turns)
        + f" ({_span(sizes)}; {sum(t < 0 for t in turns)} to port, "
        f"{sum(t > 0 for t in turns)} to starboard), each followed by an ownship leg"
        if turns
        else "the study has no turning geometry"
    )
    lines = [
        "## Goals",
        "",
        "Issue 19's goals for the tracker's default, checked from these results "
        "(`ppf_tma/studies/robust_goals.py`): each figure with its 95 % interval (Wilson for "
        "divergence, bootstrap over the runs otherwise) and where it was measured; met or not "
        "by the measured figure.  Manoeuvring cells are every noise condition on every "
        f"`turn` geometry: {covered}; their bound is the CRLB of the manoeuvring truth (the "
        "turn's time and new leg unknown) and the noise.  The cost is the study's, measured "
        f"with {results['workers']} worker(s) sharing the machine.  The leg-change goals "
        "(delay, false changes) need each run's leg index, which the study does not keep: "
        "the benchmarks measure them.",
        "",
        "| goal | " + " | ".join(f"{name} | verdict" for name in columns) + " |",
        "|---|" + "---|---|" * len(columns),
    ]
    for row, (goal, _) in enumerate(next(iter(checks.values()))):
        texts = [f"{rows[row][1].figure} | {rows[row][1].verdict()}" for rows in checks.values()]
        lines.append(f"| {goal} | " + " | ".join(texts) + " |")
    for name, rows in checks.items():
        verdicts = [c.met for _, c in rows if c.met is not None]
        missed = [goal for goal, c in rows if c.met is False]
        lines += [
            "",
            f"{name}: {sum(verdicts)} of {len(verdicts)} goals met"
            + (f"; not met: {'; '.join(missed)}." if missed else "."),
        ]
    return [*lines, ""]

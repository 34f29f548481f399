"""Markdown tables of study results, computed from the cells' summaries (``results.json``).

A cell summary is the dict of :meth:`ppf_tma.core.montecarlo.CellResult.summary`; ``nu`` is a
number or ``"inf"``.  Tables read only those dicts, so a report can be regenerated from a
results file without running anything.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

Cell = Mapping[str, Any]
CellKey = tuple[str, int, float]

ROW_NAMES = {"pf": "standard PF", "ppf": "possibility PF"}


def nu_of(cell: Cell) -> float:
    """The cell's degrees of freedom as a float (``inf`` for Gaussian noise)."""
    nu = cell["nu"]
    return math.inf if nu == "inf" else float(nu)


def key_of(cell: Cell) -> CellKey:
    """``(label, particles, nu)`` of a cell."""
    return str(cell["filter"]), int(cell["particles"]), nu_of(cell)


def index(cells: Iterable[Cell]) -> dict[CellKey, Cell]:
    """The cells by :func:`key_of`."""
    return {key_of(c): c for c in cells}


def nu_text(nu: float) -> str:
    """``∞`` or the number."""
    return "∞" if math.isinf(nu) else f"{nu:g}"


def row_name(label: str) -> str:
    """A filter label as a table row name."""
    return ROW_NAMES.get(label, label)


def binomial_se_pct(pct: float, runs: int) -> float:
    """One binomial standard error of a percentage over *runs* runs (floored at p = 1/(4R)).

    :param pct: the percentage.
    :param runs: number of runs.
    """
    p = pct / 100.0
    return 100.0 * math.sqrt(max(p * (1 - p), 0.25 / runs) / runs)


def noise_column(cell: Cell) -> str:
    """A table column of a cell's noise: ``ν=3``, ``ν=∞``, ``ν=∞ 5% outliers``, ``... pd=0.8``."""
    text = f"ν={nu_text(nu_of(cell))}"
    outliers = float(cell.get("outlier_fraction", 0.0))
    if outliers > 0.0:
        text += f" {100 * outliers:g}% outliers"
    detection = float(cell.get("detection_probability", 1.0))
    if detection < 1.0:
        text += f" pd={detection:g}"
    return text


def _noise_order(cell: Cell) -> tuple[float, float, float]:
    return (
        float(cell.get("outlier_fraction", 0.0)),
        -float(cell.get("detection_probability", 1.0)),
        nu_of(cell),
    )


def divergence_table(cells: Sequence[Cell], use_map: bool = False) -> str:
    """Markdown table of divergence percentages: a row per filter and particle count, a
    column per noise (as the paper's Table 1).

    :param cells: cell summaries.
    :param use_map: tabulate the MAP estimate's divergence instead of the estimate's.
    """
    columns = list(dict.fromkeys(noise_column(c) for c in sorted(cells, key=_noise_order)))
    rows = list(dict.fromkeys((str(c["filter"]), int(c["particles"])) for c in cells))
    field = "map_divergence_pct" if use_map else "divergence_pct"
    value = {(str(c["filter"]), int(c["particles"]), noise_column(c)): c[field] for c in cells}
    lines = [
        "| filter | N | " + " | ".join(columns) + " |",
        "|---|---|" + "---|" * len(columns),
    ]
    for label, n in rows:
        values = [value.get((label, n, col)) for col in columns]
        texts = ["–" if v is None else f"{v:.1f}" for v in values]
        name = row_name(label) + (" (MAP)" if use_map else "")
        lines.append(f"| {name} | {n or '–'} | " + " | ".join(texts) + " |")
    return "\n".join(lines)


def gated_table(cells: Sequence[Cell]) -> str:
    """Markdown table of the bearings the Kalman filters' innovation gate refused (percent of
    the scans after the first), a row per gated filter, a column per noise; empty when no
    cell gates.

    :param cells: cell summaries.
    """
    gated = [c for c in cells if c.get("gate_sigma")]
    if not gated:
        return ""
    columns = list(dict.fromkeys(noise_column(c) for c in sorted(gated, key=_noise_order)))
    rows = list(dict.fromkeys(str(c["filter"]) for c in gated))
    value = {(str(c["filter"]), noise_column(c)): c["gated_pct"] for c in gated}
    lines = [
        "| gated bearings (%) | " + " | ".join(columns) + " |",
        "|---|" + "---|" * len(columns),
    ]
    for label in rows:
        texts = [
            "–" if value.get((label, col)) is None else f"{value[(label, col)]:.1f}"
            for col in columns
        ]
        lines.append(f"| {label} | " + " | ".join(texts) + " |")
    return "\n".join(lines)


def nees_table(cells: Sequence[Cell]) -> str:
    """Markdown table of the NEES (``nees_mean`` / ``nees_median`` of each cell: each run's
    NEES averaged over the last third of the scans, then the mean and the median over the
    runs; 4 for a consistent filter), a row per filter and particle count, a column per
    noise; empty when no cell has a NEES.

    :param cells: cell summaries with their NEES.
    """
    with_nees = [c for c in cells if c.get("nees_mean") is not None]
    if not with_nees:
        return ""
    columns = list(dict.fromkeys(noise_column(c) for c in sorted(with_nees, key=_noise_order)))
    rows = list(dict.fromkeys((str(c["filter"]), int(c["particles"])) for c in with_nees))
    value = {(str(c["filter"]), int(c["particles"]), noise_column(c)): c for c in with_nees}
    lines = [
        "| NEES mean / median | N | " + " | ".join(columns) + " |",
        "|---|---|" + "---|" * len(columns),
    ]
    for label, n in rows:
        texts = []
        for col in columns:
            cell = value.get((label, n, col))
            texts.append(
                "–" if cell is None else f"{cell['nees_mean']:.3g} / {cell['nees_median']:.3g}"
            )
        lines.append(f"| {row_name(label)} | {n or '–'} | " + " | ".join(texts) + " |")
    return "\n".join(lines)

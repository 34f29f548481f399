"""The Kalman table of docs/notes/kalman.md from a ``ppf-tma montecarlo --json`` file.

    python tools/kalman_table.py out/kalman.json

Two tables, one row per filter label (``ekf``, ``ekf gate=4``, ``ekf+huber``, ...), one column
per noise: the divergence in percent with its 95 % Wilson interval and how many divergent runs
had a spurious first bearing (the prior is built on it; recomputed from the runs' seeds as
:func:`ppf_tma.core.runs.simulate_contacts` draws them); then the final RMS over the Gaussian
CRLB (all runs / converged runs) and the gated bearings in percent, with the wall time
inside the filter per run and scan (the smallest of the row's cells: the least disturbed by
other processes).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from ppf_tma.core.runs import run_seed
from ppf_tma.core.statistics import wilson_interval
from ppf_tma.studies.tables import noise_column


def first_bearing_spurious(seed: int, runs: int, fraction: float) -> np.ndarray:
    """Whether run ``r``'s first bearing was replaced by a spurious one (``(runs,)``): the
    first of the uniforms ``BearingNoise.outliers`` draws from the run's ``outliers`` seed.

    :param seed: the study's seed.
    :param runs: runs of the cell (offset 0).
    :param fraction: the outlier fraction.
    """
    if fraction <= 0.0:
        return np.zeros(runs, dtype=bool)
    first = [np.random.default_rng(run_seed(seed, r).outliers).random(1)[0] for r in range(runs)]
    return np.asarray(first) < fraction


def divergence_text(cell: dict[str, Any], seed: int) -> str:
    """``div% [lo, hi]``, and `` (1st n/m)`` when bearings are spurious and runs diverged."""
    runs = int(cell["runs"])
    diverged = cell["diverged_runs"]
    lo, hi = wilson_interval(len(diverged), runs)
    text = f"{cell['divergence_pct']:.1f} [{100 * lo:.1f}, {100 * hi:.1f}]"
    if diverged and float(cell["outlier_fraction"]) > 0.0:
        spurious = first_bearing_spurious(seed, runs, float(cell["outlier_fraction"]))
        text += f" (1st {int(spurious[diverged].sum())}/{len(diverged)})"
    return text


def rms_text(cell: dict[str, Any], crlb_m: float) -> str:
    """``all / converged`` final RMS over the CRLB, and `` · g x%`` when the cell gates."""
    converged = cell["final_rms_converged_m"]
    text = f"{cell['final_rms_m'] / crlb_m:.2f}"
    text += f" / {converged / crlb_m:.2f}" if converged is not None else " / –"
    if cell.get("gate_sigma"):
        text += f" · g {cell['gated_pct']:.1f}%"
    return text


def table(data: dict[str, Any], kind: str) -> str:
    """A markdown table of a montecarlo JSON's cells: ``divergence`` or ``rms``."""
    cells = data["cells"]
    crlb = float(data["crlb_m"][-1])
    seed = int(data["seed"])
    columns = list(dict.fromkeys(noise_column(c) for c in cells))
    rows = list(dict.fromkeys(str(c["filter"]) for c in cells))
    by_key = {(str(c["filter"]), noise_column(c)): c for c in cells}
    extra = " µs per run-step |" if kind == "rms" else ""
    lines = [
        "| filter | " + " | ".join(columns) + " |" + extra,
        "|---|" + "---|" * (len(columns) + (kind == "rms")),
    ]
    for label in rows:
        texts = []
        for col in columns:
            cell = by_key.get((label, col))
            if cell is None:
                texts.append("–")
            else:
                texts.append(
                    divergence_text(cell, seed) if kind != "rms" else rms_text(cell, crlb)
                )
        line = f"| {label} | " + " | ".join(texts) + " |"
        if kind == "rms":
            steps = [by_key[(label, c)]["ms_per_step"] for c in columns if (label, c) in by_key]
            line += f" {1e3 * min(steps):.1f} |"
        lines.append(line)
    return "\n".join(lines)


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print(__doc__, file=sys.stderr)
        return 2
    data = json.loads(Path(argv[0]).read_text())
    bound = data["crlb_m"][-1]
    print("Divergence % [95 % Wilson interval] (divergent runs whose first bearing was spurious)")
    print(table(data, "divergence"))
    print(f"\nFinal RMS / Gaussian CRLB ({bound:.1f} m): all runs / converged runs · gated %")
    print(table(data, "rms"))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

"""Divergence against the initiation window ``M`` (``init_scans``): a measurement, not a test.

``python tools/init_study.py [--runs 500] [--seed 1] [--workers 2] [--json out.json]`` runs
every filter of ``--filters`` with every ``M`` of ``--init-scans`` under every condition of
``--conditions`` on the paper scenario (the Monte Carlo runner's runs: the same bearings for
every filter and every ``M``), and prints, per condition, the divergence with its 95 % Wilson
interval, McNemar's exact test of each ``M`` against ``M = 1`` on the same runs, and for the
contaminated conditions the runs whose first bearing is spurious (how many of them diverge,
how many first bearings the consensus rejects).

Conditions: ``gaussian``, ``t3`` (Student-t ν = 3), ``c5`` / ``c10`` (5 / 10 % of the bearings
uniform on the circle), ``pd0.8`` (a scan has a bearing with probability 0.8, the first
always), ``late`` (5 % spurious bearings and no bearing at the first scan: the track starts at
t = 0 from the later bearings; with ``M = 1`` the prior is centred on the first bearing).
"""

from __future__ import annotations

import argparse
import json
import math
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import binomtest

from ppf_tma.core.cells import CellSpec
from ppf_tma.core.initiation import initiation_consensus
from ppf_tma.core.metrics import diverged
from ppf_tma.core.montecarlo import run_chunk, simulate_batch
from ppf_tma.core.presets import load_scenario
from ppf_tma.core.runs import run_seed
from ppf_tma.core.statistics import wilson_interval

CONDITIONS: dict[str, dict[str, float]] = {
    "gaussian": {},
    "t3": {"nu": 3.0},
    "c5": {"outlier_fraction": 0.05},
    "c10": {"outlier_fraction": 0.10},
    "pd0.8": {"detection_probability": 0.8},
    "late": {"outlier_fraction": 0.05},
}
CHUNK = 50


@dataclass(frozen=True)
class Task:
    """One chunk of one cell."""

    cell: int
    spec: CellSpec
    late: bool
    seed: int
    rows: tuple[int, ...]


def spec_of(text: str, particles: int, condition: str, init_scans: int) -> CellSpec:
    """The cell of a filter (``name`` or ``name+likelihood``) under a condition."""
    name, _, likelihood = text.partition("+")
    n = particles if name in ("pf", "ppf") else 0
    spec = CellSpec(name, n, likelihood=likelihood or "gaussian", init_scans=init_scans)
    return replace(spec, **CONDITIONS[condition])


def run_task(task: Task) -> tuple[Task, np.ndarray, np.ndarray, np.ndarray]:
    """Final errors, first-bearing-spurious flags and first-bearing-rejected flags."""
    scenario = load_scenario("paper")
    batch = simulate_batch(scenario, task.spec, task.seed, task.rows)
    mask = None
    first = 0
    if task.late:
        mask = batch.detected.copy()
        mask[:, 0] = False
        first = 1
    out = run_chunk(scenario, task.spec, task.seed, task.rows, mask)
    eps = task.spec.outlier_fraction
    spurious = np.zeros(len(task.rows), dtype=bool)
    if eps > 0.0:
        for i, r in enumerate(task.rows):  # the draw of BearingNoise.outliers, again
            rng = np.random.default_rng(run_seed(task.seed, r).outliers)
            spurious[i] = (rng.random(scenario.scans) < eps)[first]
    detected = batch.detected if mask is None else mask
    decision = initiation_consensus(
        batch.bearings,
        scenario.scan_times,
        scenario.bearing_sigma_rad,
        task.spec.init_scans,
        detected,
    )
    first_column = np.argmax(detected, axis=1)
    rejected_first = decision.rejected[np.arange(len(task.rows)), first_column]
    return task, out.errors_m[:, -1], spurious, rejected_first


def mcnemar(a: np.ndarray, b: np.ndarray) -> tuple[int, int, float]:
    """Runs where only *a* diverged, only *b*, and the exact two-sided p-value."""
    only_a, only_b = int(np.sum(a & ~b)), int(np.sum(b & ~a))
    total = only_a + only_b
    return only_a, only_b, 1.0 if total == 0 else float(binomtest(only_a, total, 0.5).pvalue)


def main() -> None:
    """Run the grid; print the tables; write the JSON."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--runs", type=int, default=500)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--particles", type=int, default=5000)
    parser.add_argument("--filters", default="ekf,rpekf,pf+student-t,ppf+student-t")
    parser.add_argument("--init-scans", default="1,2,3,4,5")
    parser.add_argument("--conditions", default=",".join(CONDITIONS))
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    filters = args.filters.split(",")
    windows = [int(m) for m in args.init_scans.split(",")]
    conditions = args.conditions.split(",")
    scenario = load_scenario("paper")
    cells = [
        (f, c, m, spec_of(f, args.particles, c, m))
        for c in conditions
        for f in filters
        for m in windows
    ]
    tasks = [
        Task(i, spec, c == "late", args.seed, tuple(range(lo, min(lo + CHUNK, args.runs))))
        for i, (_, c, _, spec) in enumerate(cells)
        for lo in range(0, args.runs, CHUNK)
    ]
    tasks.sort(key=lambda t: -t.spec.work_per_run)
    final = np.full((len(cells), args.runs), math.nan)
    spurious = np.zeros((len(cells), args.runs), dtype=bool)
    rejected = np.zeros((len(cells), args.runs), dtype=bool)
    start = time.perf_counter()
    with ProcessPoolExecutor(args.workers) as pool:
        futures = [pool.submit(run_task, t) for t in tasks]
        for done, future in enumerate(as_completed(futures), start=1):
            task, errors, first_spurious, first_rejected = future.result()
            rows = list(task.rows)
            final[task.cell, rows] = errors
            spurious[task.cell, rows] = first_spurious
            rejected[task.cell, rows] = first_rejected
            if done % 20 == 0:
                print(
                    f"{done}/{len(tasks)} chunks, {time.perf_counter() - start:.0f} s", flush=True
                )
    elapsed = time.perf_counter() - start
    div = diverged(final, scenario.divergence_threshold_m)
    records: list[dict[str, Any]] = []
    base = {(f, c): i for i, (f, c, m, _) in enumerate(cells) if m == windows[0]}
    for i, (f, c, m, spec) in enumerate(cells):
        k = int(div[i].sum())
        lo, hi = wilson_interval(k, args.runs)
        only_m, only_1, p = mcnemar(div[i], div[base[(f, c)]])
        first = spurious[i]
        records.append(
            {
                "filter": f,
                "condition": c,
                "init_scans": m,
                "label": spec.label,
                "runs": args.runs,
                "diverged": k,
                "divergence_pct": 100.0 * k / args.runs,
                "divergence_ci_pct": [100.0 * lo, 100.0 * hi],
                "vs_first_window": {"only_this": only_m, "only_first": only_1, "p_value": p},
                "first_spurious_runs": int(first.sum()),
                "first_spurious_diverged": int((div[i] & first).sum()),
                "first_rejected_runs": int(rejected[i].sum()),
                "first_rejected_spurious": int((rejected[i] & first).sum()),
                "diverged_runs": np.flatnonzero(div[i]).tolist(),
            }
        )
    print_tables(records, conditions, filters, windows, args.runs)
    print(f"\n{len(cells)} cells x {args.runs} runs in {elapsed:.0f} s ({args.workers} workers)")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        meta = {"runs": args.runs, "seed": args.seed, "particles": args.particles}
        args.json.write_text(json.dumps({**meta, "seconds": elapsed, "cells": records}, indent=1))
        print(f"wrote {args.json}")


def print_tables(
    records: list[dict[str, Any]],
    conditions: list[str],
    filters: list[str],
    windows: list[int],
    runs: int,
) -> None:
    """Divergence % [Wilson 95 %] per filter and M (rows) and condition (columns); then the
    runs with a spurious first bearing."""
    by = {(r["filter"], r["condition"], r["init_scans"]): r for r in records}
    print(f"\nDivergence % [95 % Wilson], paper scenario, {runs} runs per cell")
    print("| filter | M | " + " | ".join(conditions) + " |")
    print("|---|---|" + "---|" * len(conditions))
    for f in filters:
        for m in windows:
            texts = []
            for c in conditions:
                r = by[(f, c, m)]
                lo, hi = r["divergence_ci_pct"]
                star = "*" if r["vs_first_window"]["p_value"] < 0.05 else ""
                texts.append(f"{r['divergence_pct']:.1f} [{lo:.1f}, {hi:.1f}]{star}")
            print(f"| {f} | {m} | " + " | ".join(texts) + " |")
    print(f"\n(* McNemar exact p < 0.05 against M = {windows[0]} on the same runs)")
    spurious_conditions = [c for c in conditions if CONDITIONS[c].get("outlier_fraction")]
    if not spurious_conditions:
        return
    print(
        "\nRuns with a spurious first bearing: diverged / of them; first bearings rejected "
        "(of which spurious)"
    )
    print("| filter | M | " + " | ".join(spurious_conditions) + " |")
    print("|---|---|" + "---|" * len(spurious_conditions))
    for f in filters:
        for m in windows:
            texts = []
            for c in spurious_conditions:
                r = by[(f, c, m)]
                texts.append(
                    f"{r['first_spurious_diverged']}/{r['first_spurious_runs']}; "
                    f"{r['first_rejected_runs']} ({r['first_rejected_spurious']})"
                )
            print(f"| {f} | {m} | " + " | ".join(texts) + " |")


if __name__ == "__main__":
    main()

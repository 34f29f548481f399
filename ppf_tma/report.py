"""Tables and the paper-reproduction report (Table 1, Fig. 2a, Fig. 2b)."""

from __future__ import annotations

import json
import math
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ppf_tma.core.crlb import scenario_bound
from ppf_tma.core.montecarlo import CellResult, CellSpec, Progress, run_study
from ppf_tma.core.scenario import Scenario

PAPER_PARTICLES = (2000, 5000)
PAPER_NUS = (3.0, 5.0, 8.0, math.inf)
PAPER_TABLE1: dict[str, dict[int, tuple[float, ...]]] = {
    "pf": {2000: (45.2, 23.4, 16.4, 7.2), 5000: (33.4, 13.2, 7.0, 1.0)},
    "ppf": {2000: (25.0, 5.4, 2.0, 0.0), 5000: (19.0, 4.2, 0.8, 0.0)},
}
"""Percentage of divergent runs published in the paper's Table 1 (500 runs per cell)."""

ROW_NAMES = {"pf": "standard PF", "ppf": "possibility PF"}
ABLATION_VARIANTS = ("transition", "max_entropy_init", "alg1")


def _nu_text(nu: float) -> str:
    return "∞" if math.isinf(nu) else f"{nu:g}"


def _row_name(label: str) -> str:
    return ROW_NAMES.get(label, label)


def divergence_table(results: Sequence[CellResult], use_map: bool = False) -> str:
    """Markdown table of divergence percentages laid out like the paper's Table 1.

    :param results: cells of a study.
    :param use_map: tabulate the MAP particle's divergence instead of the estimate's.
    """
    particles = sorted({r.spec.particles for r in results})
    nus = sorted({r.spec.nu for r in results})
    labels = list(dict.fromkeys(r.spec.label for r in results))
    cell = {(r.spec.label, r.spec.particles, r.spec.nu): r for r in results}
    head = (
        "| filter | "
        + " | ".join(f"N={n} ν={_nu_text(nu)}" for n in particles for nu in nus)
        + " |"
    )
    lines = [head, "|---" * (1 + len(particles) * len(nus)) + "|"]
    for label in labels:
        values = []
        for n in particles:
            for nu in nus:
                r = cell.get((label, n, nu))
                pct = (
                    None if r is None else (r.map_divergence_pct if use_map else r.divergence_pct)
                )
                values.append("–" if pct is None else f"{pct:.1f}")
        name = _row_name(label) + (" (MAP)" if use_map else "")
        lines.append(f"| {name} | " + " | ".join(values) + " |")
    return "\n".join(lines)


def paper_cells(ablation: bool) -> list[CellSpec]:
    """The cells of the reproduction: Table 1, Fig. 2b and the ablation of Alg. 1 options.

    :param ablation: include the literal-Algorithm-1 variants on Table 1's grid.
    """
    cells = [
        CellSpec(f, n, nu) for f in ("pf", "ppf") for n in PAPER_PARTICLES for nu in PAPER_NUS
    ]
    cells += [CellSpec(f, 20000, math.inf) for f in ("pf", "ppf")]
    if ablation:
        cells += [
            CellSpec("ppf", n, nu, v)
            for v in ABLATION_VARIANTS
            for n in PAPER_PARTICLES
            for nu in PAPER_NUS
        ]
    return cells


def reproduce_paper(
    scenario: Scenario,
    runs: int,
    seed: int,
    out_dir: Path,
    workers: int | None = None,
    ablation: bool = True,
) -> Path:
    """Run the reproduction and write the JSON, the figures and ``report.md``.

    :param scenario: the scenario (the ``paper`` preset).
    :param runs: Monte Carlo runs per cell (the paper: 500).
    :param seed: study seed.
    :param out_dir: output directory.
    :param workers: worker processes (default: all cores).
    :param ablation: also run the Alg. 1 variants.
    :returns: the report's path.
    """
    from ppf_tma.plots import plot_rms, plot_scenario

    out_dir.mkdir(parents=True, exist_ok=True)
    cells = paper_cells(ablation)
    progress = Progress(len(cells) * runs, label="paper")
    start = time.perf_counter()
    results = run_study(scenario, cells, runs, seed, workers, progress=progress.advance)
    elapsed = time.perf_counter() - start
    bound = scenario_bound(scenario)
    data = {
        "cells": [r.summary() for r in results],
        "crlb_m": bound.tolist(),
        "scenario": scenario.summary(),
        "seed": seed,
        "runs": runs,
        "seconds": elapsed,
        "paper_table1": {
            f: {str(n): list(v) for n, v in rows.items()} for f, rows in PAPER_TABLE1.items()
        },
    }
    (out_dir / "results.json").write_text(json.dumps(data, indent=1) + "\n")
    plot_scenario(scenario, out_dir / "fig2a_scenario.png")
    big = {r.spec.filter: r for r in results if r.spec.particles == 20000}
    curves = {
        "standard PF (mean)": big["pf"].rms_m.tolist(),
        "possibility PF (mean, default)": big["ppf"].rms_m.tolist(),
        "possibility PF (MAP, Alg. 1 line 10)": np.sqrt(
            np.mean(big["ppf"].map_errors_m ** 2, axis=0)
        ).tolist(),
    }
    plot_rms(
        scenario.scan_times,
        curves,
        bound.tolist(),
        out_dir / "fig2b_rms.png",
        title=f"RMS position error, N = 20000, Gaussian noise, {runs} runs",
    )
    text = report_markdown(scenario, results, bound, runs, seed, elapsed)
    report = out_dir / "report.md"
    report.write_text(text)
    return report


def _se_pct(pct: float, runs: int) -> float:
    p = pct / 100.0
    return 100.0 * math.sqrt(max(p * (1 - p), 0.25 / runs) / runs)


def _table1_comparison(results: Sequence[CellResult], runs: int) -> list[str]:
    cell = {(r.spec.label, r.spec.particles, r.spec.nu): r for r in results}
    lines = [
        "| filter | N | " + " | ".join(f"ν={_nu_text(nu)}" for nu in PAPER_NUS) + " |",
        "|---|---|" + "---|" * len(PAPER_NUS),
    ]
    for f in ("pf", "ppf"):
        for n in PAPER_PARTICLES:
            ours = [cell[(f, n, nu)].divergence_pct for nu in PAPER_NUS]
            paper = PAPER_TABLE1[f][n]
            values = [
                f"{o:.1f} ± {_se_pct(o, runs):.1f} (paper {p:.1f})"
                for o, p in zip(ours, paper, strict=True)
            ]
            lines.append(f"| {_row_name(f)} | {n} | " + " | ".join(values) + " |")
    return lines


def _claims(results: Sequence[CellResult], bound: np.ndarray) -> tuple[list[str], dict[str, Any]]:
    cell = {(r.spec.label, r.spec.particles, r.spec.nu): r for r in results}
    lines: list[str] = []
    worse = []
    for n in PAPER_PARTICLES:
        for nu in PAPER_NUS:
            if math.isinf(nu):
                continue
            pf, ppf = cell[("pf", n, nu)], cell[("ppf", n, nu)]
            if not ppf.divergence_pct < pf.divergence_pct:
                worse.append(
                    f"N={n} ν={_nu_text(nu)} (PPF {ppf.divergence_pct:.1f} %, "
                    f"PF {pf.divergence_pct:.1f} %)"
                )
    if worse:
        lines.append("- The PPF does **not** diverge less than the PF in: " + "; ".join(worse))
    else:
        lines.append("- The PPF diverges less than the PF in every cell with ν ≤ 8 (both N).")
    big = {r.spec.label: r for r in results if r.spec.particles == 20000}
    final_bound = float(bound[-1])
    ratios = {
        "pf": float(big["pf"].rms_m[-1]) / final_bound,
        "ppf": float(big["ppf"].rms_m[-1]) / final_bound,
        "ppf_map": float(np.sqrt(np.mean(big["ppf"].map_errors_m[:, -1] ** 2))) / final_bound,
    }
    lines.append(
        f"- N = 20000, Gaussian noise, final RMS position error / CRLB ({final_bound:.0f} m): "
        f"PF {ratios['pf']:.2f}, PPF (mean, default) {ratios['ppf']:.2f}, "
        f"PPF (MAP particle) {ratios['ppf_map']:.2f}; "
        f"divergent runs: PF {big['pf'].divergence_pct:.1f} %, "
        f"PPF {big['ppf'].divergence_pct:.1f} % (paper: none for either)."
    )
    within = ratios["pf"] <= 1.5 and ratios["ppf"] <= 1.5
    lines.append(
        f"- PF and default PPF within 1.5× the CRLB at the end: {'yes' if within else 'no'}."
    )
    return lines, ratios


def _ablation_lines(results: Sequence[CellResult]) -> list[str]:
    cell = {(r.spec.label, r.spec.particles, r.spec.nu): r for r in results}
    rows = [
        ("ppf", "default: no transition weighting, Gaussian sampling, mean estimate"),
        ("ppf[transition]", "default + transition weighting (Alg. 1 line 6)"),
        ("ppf[max_entropy_init]", "default + initial particles from P*(π₁) (Alg. 1 line 1)"),
        ("ppf[alg1]", "literal Alg. 1: transition weighting, P* sampling, MAP"),
    ]
    if not any(label == "ppf[alg1]" for label, *_ in cell):
        return []
    lines = [
        "| variant | N | "
        + " | ".join(f"ν={_nu_text(nu)}" for nu in PAPER_NUS)
        + " | final RMS ν=∞ (m) |",
        "|---|---|" + "---|" * (len(PAPER_NUS) + 1),
    ]
    for label, text in rows:
        for n in PAPER_PARTICLES:
            pcts = [f"{cell[(label, n, nu)].divergence_pct:.1f}" for nu in PAPER_NUS]
            final = cell[(label, n, math.inf)].rms_m[-1]
            lines.append(f"| {label}: {text} | {n} | " + " | ".join(pcts) + f" | {final:.0f} |")
    lines.append("")
    lines.append(
        "MAP-particle divergence (%) of the default PPF (same runs, the MAP particle "
        "instead of the mean as the estimate):"
    )
    lines.append("")
    lines.append(
        divergence_table(
            [cell[("ppf", n, nu)] for n in PAPER_PARTICLES for nu in PAPER_NUS], use_map=True
        )
    )
    return lines


def report_markdown(
    scenario: Scenario,
    results: Sequence[CellResult],
    bound: np.ndarray,
    runs: int,
    seed: int,
    seconds: float,
) -> str:
    """The text of ``report.md``.

    :param scenario: the scenario.
    :param results: every cell of the reproduction.
    :param bound: the CRLB per scan.
    :param runs: runs per cell.
    :param seed: the study's seed.
    :param seconds: wall time of the study.
    """
    claims, _ = _claims(results, bound)
    big = {r.spec.label: r for r in results if r.spec.particles == 20000}
    lines = [
        "# Reproduction of Ristic, Houssineau & Arulampalam, *Robust TMA using the possibility "
        "particle filter*",
        "",
        f"`ppf-tma paper --runs {runs} --seed {seed}`: {runs} Monte Carlo runs per cell, "
        f"{len(results)} cells, {seconds:.0f} s on this machine.  Every cell with the same ν "
        "sees the same bearings (common random numbers).",
        "",
        "## Scenario (our reconstruction)",
        "",
        "The paper gives T = 40 s, the prior (R̄ = 10 km, σ_R = 3.5 km, σ = 1°) and the noise, "
        "but not the trajectories or q.  The preset `paper` assumes:",
        "",
        "```",
        _describe(scenario),
        "```",
        "",
        "The filters' process noise q is not in the paper.  Method: we calibrated this unknown "
        "on the well-known baseline — q was chosen so that the standard PF's divergence on "
        "this reconstruction is close to the paper's PF column for ν ≥ 5 (with q = 9e-6 our PF "
        "diverged 2–3× more often than the paper's) — and then tested the paper's claim about "
        "the PPF with q fixed.  The CRLB is the bound of the model that generated the data "
        "(no process noise in the truth, Gaussian σ = 1°); the filters' q does not enter it.",
        "",
        "The prior covariance is eq. (13) propagated from range and bearing to x = R sin z, "
        "y = R cos z (σ_x² = σ_R² sin²z + R̄²σ² cos²z, σ_y² = σ_R² cos²z + R̄²σ² sin²z).  The "
        "paper prints sin and cos the other way round in σ_x² and σ_y², which with its σ_xy "
        "and h = atan2(x, y) lays the range uncertainty across the line of sight; with that "
        "literal prior 3 of our first 20 Gaussian runs of the PF at N = 5000 diverged "
        "(paper: 1 %).",
        "",
        "![scenario](fig2a_scenario.png)",
        "",
        "## Table 1: percentage of divergent runs (final position error > 1 km)",
        "",
        f"Ours ± one binomial standard error over {runs} runs, with the paper's value:",
        "",
        *_table1_comparison(results, runs),
        "",
        "Where they differ: " + _differences(results),
        "",
        "## Fig. 2b: RMS position error, N = 20000, Gaussian noise",
        "",
        "![rms](fig2b_rms.png)",
        "",
        "| scan time (s) | CRLB (m) | PF (m) | PPF mean (m) | PPF MAP (m) |",
        "|---|---|---|---|---|",
    ]
    map_rms = np.sqrt(np.mean(big["ppf"].map_errors_m ** 2, axis=0))
    for k in sorted(set(range(0, scenario.scans, 8)) | {scenario.scans - 1}):
        lines.append(
            f"| {scenario.scan_times[k]:.0f} | {bound[k]:.0f} | "
            f"{big['pf'].rms_m[k]:.0f} | {big['ppf'].rms_m[k]:.0f} | "
            f"{map_rms[k]:.0f} |"
        )
    lines += ["", "## The paper's claims on this reconstruction", "", *claims, ""]
    ablation = _ablation_lines(results)
    prior_top = _prior_flat_top(scenario)
    if ablation:
        lines += [
            "## Readings of Algorithm 1 (ablation) and the defaults",
            "",
            "Divergence (%) of PPF variants on Table 1's grid, same runs and bearings:",
            "",
            *ablation,
            "",
            "Defaults chosen from these measurements: no transition weighting (Alg. 1 line 6 "
            "read literally adds −χ²₄/2 of noise per scan to the log-weights, unrelated to "
            "the fit to the bearings), Gaussian sampling (with Q in metres ∫N̄(0, Q) < 1, so "
            "P* of the transition is the Gaussian anyway; P* of the prior is flat-topped out "
            f"to {prior_top:.1f} σ, i.e. uniform over most of its support), and the mean of "
            "the water-poured probabilities as the estimate "
            "(the MAP particle is noisy).  `--ppf-variant alg1` runs the literal algorithm.",
            "",
        ]
    return "\n".join(lines)


def _prior_flat_top(scenario: Scenario) -> float:
    """Whitened radius of the flat top of P*(π₁) for the scenario's first bearing."""
    from ppf_tma.core.filters import prior_moments
    from ppf_tma.core.models import bearing_of
    from ppf_tma.core.possibility import MaxEntropyGaussian

    times = scenario.scan_times[:1]
    rel = scenario.relative_states(scenario.target_states())[:1]
    _, cov = prior_moments(
        bearing_of(rel), scenario.ownship.state(times)[:, [1, 3]], scenario.prior
    )
    return MaxEntropyGaussian.from_cov(cov[0]).radius


def _describe(scenario: Scenario) -> str:
    from ppf_tma.commands import describe_scenario

    return describe_scenario(scenario)


def _differences(results: Sequence[CellResult]) -> str:
    cell = {(r.spec.label, r.spec.particles, r.spec.nu): r for r in results}
    runs = next(iter(results)).runs
    far = []
    for f in ("pf", "ppf"):
        for n in PAPER_PARTICLES:
            for nu, paper in zip(PAPER_NUS, PAPER_TABLE1[f][n], strict=True):
                ours = cell[(f, n, nu)].divergence_pct
                se = math.hypot(_se_pct(ours, runs), _se_pct(paper, 500))
                if abs(ours - paper) > 2 * se:
                    far.append(
                        f"{_row_name(f)} N={n} ν={_nu_text(nu)}: {ours:.1f} % vs {paper:.1f} %"
                    )
    if not far:
        return "no cell differs from the paper by more than two standard errors."
    return (
        "cells more than two standard errors from the paper's value: "
        + "; ".join(far)
        + ".  The trajectories and q are reconstructions, so the absolute rates are not "
        "expected to match; the comparison that carries over is PPF against PF on the "
        "same runs."
    )

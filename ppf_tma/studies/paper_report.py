"""The text of the paper reproduction's ``report.md``, built from ``results.json`` alone.

Every number in the report is read from the results (or derived from the scenario, which is
an input, not a measurement), so ``ppf-tma paper --report-only`` rewrites the report of a
committed results file without running anything.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from ppf_tma.core.cells import CellSpec
from ppf_tma.core.filters import prior_moments
from ppf_tma.core.models import bearing_of
from ppf_tma.core.possibility import MaxEntropyGaussian
from ppf_tma.core.scenario import Scenario
from ppf_tma.studies.paper_grid import (
    BATCH_LIKELIHOODS,
    FIG2B_PARTICLES,
    KALMAN_BASELINES,
    PAPER_NUS,
    PAPER_PARTICLES,
    ROBUST_LIKELIHOOD,
)
from ppf_tma.studies.scenario_text import describe_scenario
from ppf_tma.studies.tables import (
    Cell,
    CellKey,
    binomial_se_pct,
    divergence_table,
    index,
    nu_text,
    row_name,
)

Results = Mapping[str, Any]


def _published(results: Results, label: str, particles: int) -> list[float]:
    return [float(v) for v in results["paper_table1"][label][str(particles)]]


def _table1_comparison(results: Results, cells: Mapping[CellKey, Cell]) -> list[str]:
    runs = int(results["runs"])
    lines = [
        "| filter | N | " + " | ".join(f"ν={nu_text(nu)}" for nu in PAPER_NUS) + " |",
        "|---|---|" + "---|" * len(PAPER_NUS),
    ]
    for f in ("pf", "ppf"):
        for n in PAPER_PARTICLES:
            ours = [float(cells[(f, n, nu)]["divergence_pct"]) for nu in PAPER_NUS]
            values = [
                f"{o:.1f} ± {binomial_se_pct(o, runs):.1f} (paper {p:.1f})"
                for o, p in zip(ours, _published(results, f, n), strict=True)
            ]
            lines.append(f"| {row_name(f)} | {n} | " + " | ".join(values) + " |")
    return lines


def _differences(results: Results, cells: Mapping[CellKey, Cell]) -> str:
    runs = int(results["runs"])
    far = []
    for f in ("pf", "ppf"):
        for n in PAPER_PARTICLES:
            for nu, paper in zip(PAPER_NUS, _published(results, f, n), strict=True):
                ours = float(cells[(f, n, nu)]["divergence_pct"])
                se = math.hypot(binomial_se_pct(ours, runs), binomial_se_pct(paper, 500))
                if abs(ours - paper) > 2 * se:
                    far.append(
                        f"{row_name(f)} N={n} ν={nu_text(nu)}: {ours:.1f} % vs {paper:.1f} %"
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


def _claims(cells: Mapping[CellKey, Cell], bound: list[float]) -> list[str]:
    lines: list[str] = []
    worse = []
    for n in PAPER_PARTICLES:
        for nu in PAPER_NUS:
            if math.isinf(nu):
                continue
            pf, ppf = cells[("pf", n, nu)], cells[("ppf", n, nu)]
            if not ppf["divergence_pct"] < pf["divergence_pct"]:
                worse.append(
                    f"N={n} ν={nu_text(nu)} (PPF {ppf['divergence_pct']:.1f} %, "
                    f"PF {pf['divergence_pct']:.1f} %)"
                )
    if worse:
        lines.append("- The PPF does **not** diverge less than the PF in: " + "; ".join(worse))
    else:
        lines.append("- The PPF diverges less than the PF in every cell with ν ≤ 8 (both N).")
    pf, ppf = (cells[(f, FIG2B_PARTICLES, math.inf)] for f in ("pf", "ppf"))
    final_bound = float(ppf.get("final_crlb_m") or bound[-1])  # Gaussian noise: the same
    ratios = {
        "pf": float(pf["rms_m"][-1]) / final_bound,
        "ppf": float(ppf["rms_m"][-1]) / final_bound,
        "ppf_map": float(ppf["map_final_rms_m"]) / final_bound,
    }
    lines.append(
        f"- N = {FIG2B_PARTICLES}, Gaussian noise, final RMS position error / CRLB "
        f"({final_bound:.0f} m): PF {ratios['pf']:.2f}, PPF (mean, default) "
        f"{ratios['ppf']:.2f}, PPF (MAP particle) {ratios['ppf_map']:.2f}; "
        f"divergent runs: PF {pf['divergence_pct']:.1f} %, "
        f"PPF {ppf['divergence_pct']:.1f} % (paper: none for either)."
    )
    within = ratios["pf"] <= 1.5 and ratios["ppf"] <= 1.5
    lines.append(
        f"- PF and default PPF within 1.5× the CRLB at the end: {'yes' if within else 'no'}."
    )
    return lines


ABLATION_ROWS = (
    ("ppf", "default: no transition weighting, Gaussian sampling, mean estimate"),
    ("ppf[transition]", "default + transition weighting (Alg. 1 line 6)"),
    ("ppf[max_entropy_init]", "default + initial particles from P*(π₁) (Alg. 1 line 1)"),
    ("ppf[alg1]", "literal Alg. 1: transition weighting, P* sampling, MAP"),
)


def _ablation_lines(cells: Mapping[CellKey, Cell]) -> list[str]:
    if not any(label == "ppf[alg1]" for label, *_ in cells):
        return []
    lines = [
        "| variant | N | "
        + " | ".join(f"ν={nu_text(nu)}" for nu in PAPER_NUS)
        + " | final RMS ν=∞ (m) |",
        "|---|---|" + "---|" * (len(PAPER_NUS) + 1),
    ]
    for label, text in ABLATION_ROWS:
        for n in PAPER_PARTICLES:
            pcts = [f"{cells[(label, n, nu)]['divergence_pct']:.1f}" for nu in PAPER_NUS]
            final = cells[(label, n, math.inf)]["rms_m"][-1]
            lines.append(f"| {label}: {text} | {n} | " + " | ".join(pcts) + f" | {final:.0f} |")
    lines += [
        "",
        "MAP-particle divergence (%) of the default PPF (same runs, the MAP particle "
        "instead of the mean as the estimate):",
        "",
        divergence_table(
            [cells[("ppf", n, nu)] for n in PAPER_PARTICLES for nu in PAPER_NUS], use_map=True
        ),
    ]
    return lines


def prior_flat_top(scenario: Scenario) -> float:
    """Whitened radius of the flat top of P*(π₁) for the scenario's noise-free first bearing.

    :param scenario: the scenario.
    """
    times = scenario.scan_times[:1]
    rel = scenario.relative_states(scenario.target.state(scenario.scan_times))[:1]
    _, cov = prior_moments(
        bearing_of(rel), scenario.ownship.state(times)[:, [1, 3]], scenario.prior
    )
    return MaxEntropyGaussian.from_cov(cov[0]).radius


def _fig2b_table(
    scenario: Scenario, cells: Mapping[CellKey, Cell], bound: list[float]
) -> list[str]:
    pf, ppf = (cells[(f, FIG2B_PARTICLES, math.inf)] for f in ("pf", "ppf"))
    lines = [
        "| scan time (s) | CRLB (m) | PF (m) | PPF mean (m) | PPF MAP (m) |",
        "|---|---|---|---|---|",
    ]
    for k in sorted(set(range(0, scenario.scans, 8)) | {scenario.scans - 1}):
        lines.append(
            f"| {scenario.scan_times[k]:.0f} | {bound[k]:.0f} | {pf['rms_m'][k]:.0f} | "
            f"{ppf['rms_m'][k]:.0f} | {ppf['map_rms_m'][k]:.0f} |"
        )
    return lines


def _method_lines(scenario: Scenario) -> list[str]:
    return [
        "## Scenario (our reconstruction)",
        "",
        "The paper gives T = 40 s, the prior (R̄ = 10 km, σ_R = 3.5 km, σ = 1°) and the noise, "
        "but not the trajectories or q.  The preset `paper` assumes:",
        "",
        "```",
        describe_scenario(scenario),
        "```",
        "",
        "The filters' process noise q is not in the paper.  Method: we calibrated this unknown "
        "on the well-known baseline — q was chosen so that the standard PF's divergence on "
        "this reconstruction is close to the paper's PF column for ν ≥ 5 (the calibration is "
        "recorded beside the value in `ppf_tma/core/presets.toml`) — and then tested the "
        "paper's claim about the PPF with q fixed.  The CRLB is the bound of the model that "
        "generated the data (no process noise in the truth, Gaussian σ = 1°); the filters' q "
        "does not enter it.",
        "",
        "The prior covariance is eq. (13) propagated from range and bearing to x = R sin z, "
        "y = R cos z (σ_x² = σ_R² sin²z + R̄²σ² cos²z, σ_y² = σ_R² cos²z + R̄²σ² sin²z).  The "
        "paper prints sin and cos the other way round in σ_x² and σ_y², which with its σ_xy "
        "and h = atan2(x, y) lays the range uncertainty across the line of sight.",
        "",
        "![scenario](fig2a_scenario.png)",
        "",
    ]


def _baseline_rows() -> list[tuple[str, int]]:
    rows = [(f, n) for f in ("pf", "ppf") for n in PAPER_PARTICLES]
    rows += [(f"{f}+{ROBUST_LIKELIHOOD}", n) for f in ("pf", "ppf") for n in PAPER_PARTICLES]
    rows += [(f, 0) for f in KALMAN_BASELINES]
    return rows + [(CellSpec("mle", 0, likelihood=lik).label, 0) for lik in BATCH_LIKELIHOODS]


def _baseline_lines(results: Results, cells: Mapping[CellKey, Cell]) -> list[str]:
    rows = _baseline_rows()
    if not all((label, n, nu) in cells for label, n in rows for nu in PAPER_NUS):
        return []
    runs = int(results["runs"])
    lines = [
        "## Table 1 with the baselines TMA practice is built on",
        "",
        "Divergence (%) ± one binomial standard error on the same runs and bearings: the "
        "paper's two filters, the same particle filters told the noise is Student-t "
        f"(`+{ROBUST_LIKELIHOOD}`, ν = 3), and the Kalman-family filters (Cartesian EKF, "
        "modified-polar EKF, range-parameterised EKF bank, UKF) and the batch "
        "maximum-likelihood estimator (`mle`, Gaussian and `+student-t`), every one from the "
        "paper's prior.",
        "",
        "| filter | N | "
        + " | ".join(f"ν={nu_text(nu)}" for nu in PAPER_NUS)
        + " | final RMS ν=∞ (m) |",
        "|---|---|" + "---|" * (len(PAPER_NUS) + 1),
    ]
    for label, n in rows:
        pcts = [float(cells[(label, n, nu)]["divergence_pct"]) for nu in PAPER_NUS]
        values = [f"{p:.1f} ± {binomial_se_pct(p, runs):.1f}" for p in pcts]
        final = cells[(label, n, math.inf)]["rms_m"][-1]
        lines.append(
            f"| {row_name(label)} | {n or '–'} | " + " | ".join(values) + f" | {final:.0f} |"
        )
    lines += ["", *_baseline_claims(cells, runs), ""]
    return lines


def _baseline_claims(cells: Mapping[CellKey, Cell], runs: int) -> list[str]:
    n = max(PAPER_PARTICLES)
    out = [
        f"Against the PPF at N = {n}, filters whose divergence differs by more than two "
        "standard errors:",
        "",
    ]
    for nu in PAPER_NUS:
        ppf = float(cells[("ppf", n, nu)]["divergence_pct"])
        fewer, more = [], []
        for label, m in _baseline_rows():
            if (label, m) == ("ppf", n):
                continue
            other = float(cells[(label, m, nu)]["divergence_pct"])
            se = math.hypot(binomial_se_pct(ppf, runs), binomial_se_pct(other, runs))
            text = f"{row_name(label)}{f' N={m}' if m else ''} ({other:.1f} %)"
            if other < ppf - 2 * se:
                fewer.append(text)
            elif other > ppf + 2 * se:
                more.append(text)
        out.append(
            f"- ν = {nu_text(nu)} (PPF {ppf:.1f} %): fewer: {'; '.join(fewer) or 'none'}; "
            f"more: {'; '.join(more) or 'none'}."
        )
    return out


def _noise_bound_lines(cells: Mapping[CellKey, Cell]) -> list[str]:
    """Converged final RMS over the CRLB of each ν's noise (and over the Gaussian one)."""
    rows = [(f, n) for f in ("pf", "ppf") for n in PAPER_PARTICLES]
    rows += [(f"{f}+{ROBUST_LIKELIHOOD}", max(PAPER_PARTICLES)) for f in ("pf", "ppf")]
    rows = [r for r in rows if all((*r, nu) in cells for nu in PAPER_NUS)]
    if not rows or "final_gaussian_crlb_m" not in cells[(*rows[0], PAPER_NUS[0])]:
        return []  # results written before the cells carried their own bound
    first = [cells[(*rows[0], nu)] for nu in PAPER_NUS]
    lines = [
        "## RMS against the bound of the noise that made the bearings",
        "",
        "The CRLB of Student-t bearings (information (ν+1)/((ν+3)σ²) per bearing instead of "
        "1/σ²) lies above the Gaussian bound; each ratio is the converged runs' final RMS "
        "over the bound of the cell's own noise, then (in parentheses) over the Gaussian "
        "bound.",
        "",
        "| filter | N | " + " | ".join(f"ν={nu_text(nu)}" for nu in PAPER_NUS) + " |",
        "|---|---|" + "---|" * len(PAPER_NUS),
        "| final CRLB of the noise (m) | – | "
        + " | ".join(f"{float(c['final_crlb_m']):.1f}" for c in first)
        + " |",
    ]
    for label, n in rows:
        texts = []
        for nu in PAPER_NUS:
            c = cells[(label, n, nu)]
            rms = c.get("final_rms_converged_m")
            if rms is None:
                texts.append("–")
                continue
            right = float(rms) / float(c["final_crlb_m"])
            gaussian = float(rms) / float(c["final_gaussian_crlb_m"])
            texts.append(f"{right:.2f} ({gaussian:.2f})")
        lines.append(f"| {row_name(label)} | {n} | " + " | ".join(texts) + " |")
    return [*lines, ""]


def report_markdown(scenario: Scenario, results: Results) -> str:
    """The text of ``report.md``.

    :param scenario: the scenario the results were computed on.
    :param results: ``results.json``'s content.
    """
    cells = index(results["cells"])
    bound = [float(b) for b in results["crlb_m"]]
    runs, seed = int(results["runs"]), int(results["seed"])
    lines = [
        "# Reproduction of Ristic, Houssineau & Arulampalam, *Robust TMA using the possibility "
        "particle filter*",
        "",
        f"`ppf-tma paper --runs {runs} --seed {seed}`: {runs} Monte Carlo runs per cell, "
        f"{len(results['cells'])} cells, {float(results['seconds']):.0f} s on this machine.  "
        "Every cell with the same ν sees the same bearings (common random numbers).",
        "",
        *_method_lines(scenario),
        "## Table 1: percentage of divergent runs (final position error > 1 km)",
        "",
        f"Ours ± one binomial standard error over {runs} runs, with the paper's value:",
        "",
        *_table1_comparison(results, cells),
        "",
        "Where they differ: " + _differences(results, cells),
        "",
        f"## Fig. 2b: RMS position error, N = {FIG2B_PARTICLES}, Gaussian noise",
        "",
        "![rms](fig2b_rms.png)",
        "",
        *_fig2b_table(scenario, cells, bound),
        "",
        "## The paper's claims on this reconstruction",
        "",
        *_claims(cells, bound),
        "",
    ]
    lines += _baseline_lines(results, cells)
    lines += _noise_bound_lines(cells)
    ablation = _ablation_lines(cells)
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
            f"to {prior_flat_top(scenario):.1f} σ, i.e. uniform over most of its support), and "
            "the mean of the water-poured probabilities as the estimate "
            "(the MAP particle is noisy).  `--ppf-variant alg1` runs the literal algorithm.",
            "",
        ]
    return "\n".join(lines)

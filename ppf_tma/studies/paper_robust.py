"""The paper report's section "the robust default on the paper scenario", from
``results.json``'s ``robust_default`` alone.

``default`` (the tracker as ``config/tracker.yaml`` ships it) beside the tuned and untuned
``ppf+student-t``, the robust EKFs, the robust batch estimator and the paper's PPF, under
Gaussian, Student-t (ν = 3), 5 % and 10 % spurious bearings, on the same runs: divergence
with its Wilson interval, the converged runs' final RMS over the CRLB of the noise and over
the Gaussian one (bootstrap intervals), McNemar's test of ``default`` against each, and
issue 14's goals for the default (:data:`~ppf_tma.studies.paper_grid.DEFAULT_GOALS_PCT`)
met or not, from the numbers.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from ppf_tma.studies.paper_grid import DEFAULT_GOALS_PCT
from ppf_tma.studies.robust_aggregate import ALPHA, Rate, mcnemar
from ppf_tma.studies.robust_config import DEFAULT_LABEL

Results = Mapping[str, Any]
Cell = Mapping[str, Any]


def _name(cell: Cell) -> str:
    n = int(cell["particles"])
    return f"`{cell['filter']}`" + (f" N={n}" if n else "")


def _rate(cell: Cell) -> Rate:
    return Rate(len(cell["diverged_runs"]), int(cell["runs"]))


def _ratio(cell: Cell, field: str) -> str:
    value, ci = cell.get(field), cell.get(f"{field}_ci")
    if value is None:
        return "–"
    text = f"{float(value):.2f}"
    return text + (f" [{ci[0]:.2f}, {ci[1]:.2f}]" if ci else "")


def robust_default_lines(results: Results) -> list[str]:
    """The section (empty for results without it).

    :param results: ``results.json``'s content.
    """
    section = results.get("robust_default")
    if not section:
        return []
    noises: list[str] = list(section["noises"])
    cells = {(c["filter"], c["noise_condition"]): c for c in section["cells"]}
    labels = list(dict.fromkeys(c["filter"] for c in section["cells"]))
    first = {label: cells[(label, noises[0])] for label in labels}
    lines = [
        "## The robust default on the paper scenario",
        "",
        *_intro(results, first),
        "",
        "Divergence % (final error > 1 km) [95 % Wilson interval]:",
        "",
        "| filter | " + " | ".join(noises) + " |",
        "|---|" + "---|" * len(noises),
    ]
    for label in labels:
        texts = [_rate(cells[(label, n)]).text() for n in noises]
        lines.append(f"| {_name(first[label])} | " + " | ".join(texts) + " |")
    lines += [
        "",
        "Converged runs' final RMS over the CRLB of the noise that made the bearings "
        "[bootstrap 95 %], then over the Gaussian CRLB:",
        "",
        "| filter | " + " | ".join(noises) + " |",
        "|---|" + "---|" * len(noises),
        "| final CRLB of the noise / Gaussian (m) | "
        + " | ".join(
            f"{cells[(labels[0], n)]['final_crlb_m']:.1f} / "
            f"{cells[(labels[0], n)]['final_gaussian_crlb_m']:.1f}"
            for n in noises
        )
        + " |",
    ]
    for label in labels:
        texts = [
            f"{_ratio(c, 'converged_final_rms_over_crlb')} / "
            f"{_ratio(c, 'converged_final_rms_over_gaussian_crlb')}"
            for c in (cells[(label, n)] for n in noises)
        ]
        lines.append(f"| {_name(first[label])} | " + " | ".join(texts) + " |")
    lines += ["", *_paired_lines(cells, labels, noises), "", *_goal_lines(cells, noises), ""]
    return lines


def _intro(results: Results, first: Mapping[str, Cell]) -> list[str]:
    runs = int(results["runs"])
    resolved = first.get(DEFAULT_LABEL, {}).get("resolved")
    shipped = (
        ", ".join(f"{k} = {v}" for k, v in resolved.items())
        if resolved
        else "not in these results"
    )
    return [
        f"`default` is the tracker node as `config/tracker.yaml` ships it ({shipped}).  "
        f"Beside it, on the same {runs} runs per noise condition (the same bearings for "
        "every filter): "
        + ", ".join(_name(c) for label, c in first.items() if label != DEFAULT_LABEL)
        + ".",
    ]


def _paired_lines(
    cells: Mapping[tuple[str, str], Cell], labels: Sequence[str], noises: Sequence[str]
) -> list[str]:
    if DEFAULT_LABEL not in labels:
        return []
    others = [label for label in labels if label != DEFAULT_LABEL]
    lines = [
        "`default` against each, run by run: runs where only `default` diverged vs runs "
        "where only the other did, McNemar's exact two-sided p, and the verdict (`fewer`: "
        f"`default` diverged significantly less, `more`: more, α = {ALPHA:g}; `same`: no "
        "significant difference):",
        "",
        "| noise | " + " | ".join(f"`{label}`" for label in others) + " |",
        "|---|" + "---|" * len(others),
    ]
    for noise in noises:
        mine = set(cells[(DEFAULT_LABEL, noise)]["diverged_runs"])
        texts = []
        for label in others:
            theirs = set(cells[(label, noise)]["diverged_runs"])
            test = mcnemar(len(mine - theirs), len(theirs - mine))
            texts.append(f"{test.only_a} vs {test.only_b}, p = {test.p_value:.2g}: {test.verdict}")
        lines.append(f"| {noise} | " + " | ".join(texts) + " |")
    return lines


def _goal_lines(cells: Mapping[tuple[str, str], Cell], noises: Sequence[str]) -> list[str]:
    goals = {n: g for n, g in DEFAULT_GOALS_PCT.items() if n in noises}
    if not goals or any((DEFAULT_LABEL, n) not in cells for n in goals):
        return []
    lines = ["Issue 14's goals for the tracker's default on the paper scenario:", ""]
    met_all = True
    for noise, goal in goals.items():
        rate = _rate(cells[(DEFAULT_LABEL, noise)])
        met = rate.pct <= goal
        met_all &= met
        lines.append(
            f"- {noise}: divergence ≤ {goal:g} %: {rate.text()} — "
            f"**{'met' if met else 'not met'}**"
            + (
                f" (by the measured rate; its interval reaches {rate.ci[1]:.1f} %)"
                if met and rate.ci[1] > goal
                else ""
            )
            + "."
        )
    lines += [
        "",
        f"All of them: **{'met' if met_all else 'not met'}** (by the measured rate over "
        f"{rate.runs} runs).",
    ]
    return lines

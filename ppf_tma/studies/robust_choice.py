"""The study report's choice of a tracker: "Which filter", the ranking by the selection rule
and the paired tests of ``default`` (:mod:`ppf_tma.studies.robust_select`).

Every sentence is computed from ``results.json``: which configuration wins, by how much, what
the tracker's default is and what it should become, and where one filter diverges
significantly less than another (McNemar's exact test on the runs they share).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from ppf_tma.core.cells import GATED_FILTERS
from ppf_tma.studies.robust_aggregate import (
    ALPHA,
    FilterKey,
    Results,
    filter_keys,
    filter_name,
    geometry_names,
    has_noise_bound,
    paired,
)
from ppf_tma.studies.robust_select import (
    DEFAULT_LABEL,
    GOAL_WORST_PCT,
    Standing,
    best_all_rounder,
    by_filter,
    configuration,
    default_key,
    same_configuration,
    standings,
    tied_with,
    tracker_yaml,
    untuned,
)

PPF_LABEL = "ppf"
"""The paper's filter (Gaussian possibility likelihood)."""


def _ratio_text(entry: Standing) -> str:
    ratio, noise = entry.worst_ratio, entry.worst_ratio_noise
    if noise is None:
        return "–"
    return ("∞" if math.isinf(ratio) else f"{ratio:.2f}") + f" ({noise})"


def _worst_noises(entry: Standing) -> str:
    """The condition(s) of the worst divergence, or ``every condition``."""
    worst = [n for n, r in entry.rates.items() if r.pct == entry.worst.pct]
    if len(worst) == len(entry.rates):
        return "every condition"
    return ", ".join(worst)


def _cost_text(entry: Standing) -> str:
    return "–" if entry.ms_per_step is None else f"{entry.ms_per_step:.3f}"


def _name(key: FilterKey) -> str:
    return f"`{filter_name(key)}`"


def _worst_text(entry: Standing) -> str:
    return f"{entry.worst.text()} ({_worst_noises(entry)})"


def _find(
    results: Results, entries: Sequence[Standing], want: dict[str, object]
) -> list[Standing]:
    """The standings (best first, ``default`` aside) whose configuration has *want*."""
    out = []
    for entry in entries:
        if entry.key[0] == DEFAULT_LABEL:
            continue
        options = configuration(results, entry.key)
        if all(options.get(k) == v for k, v in want.items()):
            out.append(entry)
    return out


def comparison_keys(results: Results) -> dict[str, FilterKey]:
    """The configurations ``default`` is tested against, by role: the winner, the tuned and
    the untuned ``ppf+student-t`` (the largest N), the best robust EKF (a gate or a robust
    update) and the paper's PPF, where the study ran them.

    :param results: the study's results.
    """
    entries = standings(results)
    roles: dict[str, FilterKey] = {"the best all-rounder": best_all_rounder(results).key}
    student = _find(results, entries, {"filter": "ppf", "likelihood": "student-t"})
    plain = [e for e in student if untuned_but_likelihood(results, e.key)]
    tuned = [e for e in student if e not in plain]
    if tuned:
        roles["tuned ppf+student-t"] = tuned[0].key
    if plain:
        roles["ppf+student-t"] = max(plain, key=lambda e: e.key[1]).key
    ekfs = [e for e in _find(results, entries, {"filter": "ekf"}) if not untuned(results, e.key)]
    if ekfs:
        roles["the best robust EKF"] = ekfs[0].key
    ppfs = [k for k in (e.key for e in entries) if k[0] == PPF_LABEL]
    if ppfs:
        roles["the paper's PPF"] = max(ppfs, key=lambda k: k[1])
    return roles


def untuned_but_likelihood(results: Results, key: FilterKey) -> bool:
    """Whether a configuration has no gate and no initiation window (any likelihood)."""
    options = configuration(results, key)
    return "gate_sigma" not in options and options["init_scans"] == 1


def which_filter(results: Results) -> list[str]:
    """The "Which filter" section: the winner by the rule, the tracker's default against
    it, the best configuration of every filter, tuned against untuned.

    :param results: the study's results.
    """
    entries = standings(results)
    if all(e.key[0] == DEFAULT_LABEL for e in entries):
        return ["## Which filter", "", "The study ran `default` alone: nothing to choose.", ""]
    winner = best_all_rounder(results)
    geos = geometry_names(results)
    runs = winner.worst.runs
    lines = [
        "## Which filter",
        "",
        "The rule (`ppf_tma/studies/robust_select.py`): the configuration with the lowest "
        f"worst-case divergence over the {len(results['noises'])} noise conditions, each "
        f"pooled over the {len(geos)} geometr{'y' if len(geos) == 1 else 'ies'} ({runs} "
        "runs); ties by the worst-case "
        "converged final RMS over the CRLB of the noise that made the bearings (per noise "
        "condition the mean over the geometries), at two decimals; then by cost (ms per "
        "run-step).",
        "",
        f"**The study's best all-rounder is {_name(winner.key)}**: worst-case divergence "
        f"{_worst_text(winner)}; worst-case converged final RMS "
        f"{_fmt(winner.worst_ratio)}× the CRLB of the noise ({winner.worst_ratio_noise}; "
        f"mean over the conditions {_fmt(winner.mean_ratio)}×); {_cost_text(winner)} ms per "
        "run-step.",
    ]
    if results["cells"] and not has_noise_bound(results["cells"][0]):
        lines.append(
            "(These results were written before the cells carried the bound of their own "
            "noise: the RMS tie-break reads the Gaussian conditions only.)"
        )
    ties = tied_with(results, winner)
    if ties:
        lines.append(
            "Equal to it on divergence and RMS, more costly: "
            + ", ".join(f"{_name(t.key)} ({_cost_text(t)} ms)" for t in ties)
            + "."
        )
    others = [e for e in entries if e.key != winner.key and e.key[0] != DEFAULT_LABEL]
    if others:
        lines.append(
            f"Next by the rule: {_name(others[0].key)} (worst case {_worst_text(others[0])}, "
            f"worst-case RMS {_ratio_text(others[0])})."
        )
    lines += ["", *_default_lines(results, winner), "", *_per_noise_table(results, entries)]
    lines += ["", *_per_filter_table(results, entries), "", *_statements(results, entries), ""]
    return lines


def _per_noise_table(results: Results, entries: Sequence[Standing]) -> list[str]:
    """Per noise condition: the lowest pooled divergence and who has it, the winner, the
    paper's PPF and ``default``."""
    winner = best_all_rounder(results)
    roles = comparison_keys(results)
    columns = {"the best all-rounder": winner.key}
    if "the paper's PPF" in roles:
        columns["the paper's PPF"] = roles["the paper's PPF"]
    key = default_key(results)
    if key is not None:
        columns["default"] = key
    named = [e for e in entries if e.key[0] != DEFAULT_LABEL]
    lines = [
        "Divergence % [95 %] pooled over the geometries, per noise condition:",
        "",
        "| noise | lowest (configurations that have it) | "
        + " | ".join(f"{role} ({_name(k)})" for role, k in columns.items())
        + " |",
        "|---|---|" + "---|" * len(columns),
    ]
    for noise in results["noises"]:
        low = min(e.rates[noise].pct for e in named)
        best = [e for e in named if e.rates[noise].pct == low]
        who = ", ".join(_name(e.key) for e in best[:4])
        if len(best) > 4:
            who += f" and {len(best) - 4} more"
        mine = {e.key: e for e in entries}
        values = " | ".join(mine[k].rates[noise].text() for k in columns.values())
        lines.append(f"| {noise} | {best[0].rates[noise].text()}: {who} | {values} |")
    return lines


def _fmt(value: float | None) -> str:
    return "–" if value is None or not math.isfinite(value) else f"{value:.2f}"


def _default_lines(results: Results, winner: Standing) -> list[str]:
    key = default_key(results)
    if key is None:
        return ["The study did not run `default` (the tracker's shipped configuration)."]
    entries = standings(results)
    mine = next(e for e in entries if e.key == key)
    rank = [e.key for e in entries if e.key[0] != DEFAULT_LABEL or e.key == key].index(key) + 1
    shipped = ", ".join(f"{k} = {v}" for k, v in configuration(results, key).items())
    lines = [
        f"`default`, the tracker as `config/tracker.yaml` ships it ({shipped}): worst-case "
        f"divergence {_worst_text(mine)}, worst-case RMS {_ratio_text(mine)}, rank {rank} of "
        f"{len(entries)}.",
    ]
    better = [e for e in entries if e.key[0] != DEFAULT_LABEL and e.worst.pct < mine.worst.pct]
    met = mine.worst.pct <= GOAL_WORST_PCT and not better
    lines.append(
        f"Issue 14's goal for the tracker's default over the study (worst case ≤ "
        f"{GOAL_WORST_PCT:g} % and no configuration better): **{'met' if met else 'not met'}**"
        + (f" ({len(better)} configuration(s) have a lower worst case)." if better else ".")
    )
    if same_configuration(results, key, winner.key):
        lines.append(
            f"**`default` is the best all-rounder** (it runs {_name(winner.key)}'s "
            "configuration): the tracker's default needs no change."
        )
        return lines
    lines += [
        f"**`default` is not the best all-rounder.**  The tracker's default should become "
        f"{_name(winner.key)}: in `ppf_tma/core/tracking/config.py` (then `ppf-tma params "
        "--write`), or a params file:",
        "",
        "```yaml",
        *tracker_yaml(configuration(results, winner.key)),
        "```",
    ]
    return lines


def _per_filter_table(results: Results, entries: Sequence[Standing]) -> list[str]:
    lines = [
        "The best configuration of each filter by the same rule, and the filter untuned "
        "(Gaussian update, no gate, the prior on the first bearing):",
        "",
        "| filter | best configuration | worst-case divergence % [95 %] | worst-case RMS / "
        "CRLB of the noise | ms per run-step | untuned: worst-case divergence % |",
        "|---|---|---|---|---|---|",
    ]
    for name, mine in by_filter(results, entries).items():
        best = mine[0]
        plain = [e for e in mine if untuned(results, e.key)]
        plain_text = _worst_text(plain[0]) if plain else "–"
        lines.append(
            f"| {name} | {_name(best.key)} | {_worst_text(best)} | {_ratio_text(best)} | "
            f"{_cost_text(best)} | {plain_text} |"
        )
    return lines


def _statements(results: Results, entries: Sequence[Standing]) -> list[str]:
    """Computed sentences: tuned against untuned Kalman filters, the PPF against the winner."""
    lines: list[str] = []
    kalman = set(GATED_FILTERS)
    plain = [e for e in entries if _base(results, e) in kalman and untuned(results, e.key)]
    tuned = [e for e in entries if _base(results, e) in kalman and not untuned(results, e.key)]
    if plain and tuned:
        lines.append(
            f"- Kalman filters untuned: worst-case divergence {_span(plain)}; with a gate, a "
            f"robust update and initiation: {_span(tuned)}."
        )
    winner = best_all_rounder(results)
    geos = geometry_names(results)
    roles = comparison_keys(results)
    for role in ("the paper's PPF", "tuned ppf+student-t"):
        key = roles.get(role, winner.key)
        if key == winner.key:
            continue
        fewer, more = [], []
        for noise in results["noises"]:
            test = paired(results, noise, winner.key, key, geos)
            text = f"{noise} ({test.only_a} vs {test.only_b}, p = {test.p_value:.2g})"
            if test.verdict == "fewer":
                fewer.append(text)
            elif test.verdict == "more":
                more.append(text)
        lines.append(
            f"- The best all-rounder against {role} ({_name(key)}), run by run: fewer "
            f"divergences under {'; '.join(fewer) or 'no condition'}; more under "
            f"{'; '.join(more) or 'no condition'} (McNemar, α = {ALPHA:g})."
        )
    return lines


def _base(results: Results, entry: Standing) -> str:
    return (
        "" if entry.key[0] == DEFAULT_LABEL else str(configuration(results, entry.key)["filter"])
    )


def _span(entries: Sequence[Standing]) -> str:
    low = min(entries, key=lambda e: e.worst.pct)
    high = max(entries, key=lambda e: e.worst.pct)
    if low.worst.pct == high.worst.pct:
        return f"{low.worst.pct:.1f} % for all {len(entries)}"
    return (
        f"{low.worst.pct:.1f} % ({_name(low.key)}) to {high.worst.pct:.1f} % "
        f"({_name(high.key)}, {high.worst_noise})"
    )


def selection_table(results: Results) -> list[str]:
    """Every configuration ranked by the rule, with its divergence under each condition.

    :param results: the study's results.
    """
    noises = list(results["noises"])
    lines = [
        "## The selection rule: every configuration ranked",
        "",
        "Divergence % pooled over the geometries under each noise condition; the worst case "
        "with its 95 % Wilson interval; the worst-case (and mean) converged final RMS over the "
        "CRLB of the noise; ms per run-step.",
        "",
        "| rank | configuration | worst-case divergence % [95 %] | "
        + " | ".join(noises)
        + " | worst-case RMS / CRLB | mean RMS / CRLB | ms per run-step |",
        "|---|---|---|" + "---|" * len(noises) + "---|---|---|",
    ]
    for rank, entry in enumerate(standings(results), start=1):
        rates = " | ".join(f"{entry.rates[n].pct:.1f}" for n in noises)
        lines.append(
            f"| {rank} | {_name(entry.key)} | {_worst_text(entry)} | {rates} | "
            f"{_ratio_text(entry)} | {_fmt(entry.mean_ratio)} | {_cost_text(entry)} |"
        )
    return [*lines, ""]


def default_tests(results: Results) -> list[str]:
    """McNemar's tests of ``default`` against each configuration of
    :func:`comparison_keys`, per noise condition, pooled over the geometries.

    :param results: the study's results.
    """
    key = default_key(results)
    if key is None or all(k[0] == DEFAULT_LABEL for k in filter_keys(results)):
        return []
    roles = {r: k for r, k in comparison_keys(results).items() if k != key}
    same = [r for r, k in roles.items() if same_configuration(results, key, k)]
    geos = geometry_names(results)
    lines = [
        "## `default` against the alternatives, run by run",
        "",
        "Per noise condition, pooled over the geometries: runs where only `default` diverged "
        "vs runs where only the other did, McNemar's exact two-sided p, and the verdict "
        f"(`fewer`: `default` diverged significantly less, `more`: more, α = {ALPHA:g}; "
        "`same`: no significant difference).  Columns: "
        + "; ".join(f"{role}, {_name(k)}" for role, k in roles.items())
        + "."
        + (
            f"  `default` runs the same configuration as {', '.join(same)} (0 vs 0 there)."
            if same
            else ""
        ),
        "",
        "| noise | " + " | ".join(roles) + " |",
        "|---|" + "---|" * len(roles),
    ]
    for noise in results["noises"]:
        texts = []
        for other in roles.values():
            test = paired(results, noise, key, other, geos)
            texts.append(f"{test.only_a} vs {test.only_b}, p = {test.p_value:.2g}: {test.verdict}")
        lines.append(f"| {noise} | " + " | ".join(texts) + " |")
    return [*lines, ""]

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
from ppf_tma.core.noise import StudentT
from ppf_tma.studies.robust_aggregate import (
    ALPHA,
    FilterKey,
    Results,
    conditions,
    filter_keys,
    filter_name,
    geometry_names,
    has_noise_bound,
    motions_of,
    paired,
)
from ppf_tma.studies.robust_config import (
    DEFAULT_LABEL,
    configuration,
    default_key,
    same_configuration,
    tracker_yaml,
    untuned,
)
from ppf_tma.studies.robust_select import (
    GOAL_WORST_PCT,
    MOVING_LABEL,
    MOVING_MOTIONS,
    NEES_BAND,
    Standing,
    best_all_rounder,
    by_filter,
    standings,
    tied_with,
)

PPF_LABEL = "ppf"
"""The paper's filter (Gaussian possibility likelihood)."""


def _ratio_text(entry: Standing) -> str:
    ratio, condition = entry.worst_ratio, entry.worst_ratio_condition
    if condition is None:
        return "–"
    return ("∞" if math.isinf(ratio) else f"{ratio:.2f}") + f" ({condition})"


def nees_text(entry: Standing) -> str:
    """``cv 3.1, turn 2.9, ncv 3.4; turn+ncv 3.1`` (each motion's median NEES, then the moving
    truths' pooled), or ``–``."""
    if entry.nees is None:
        return "–"
    text = ", ".join(f"{motion} {_nees(value)}" for motion, value in entry.nees.items())
    if entry.nees_moving is not None:
        text += f"; {MOVING_LABEL} {_nees(entry.nees_moving)}"
    return text


def _nees(value: float) -> str:
    return "–" if not math.isfinite(value) else f"{value:.3g}"


def nees_rule_text(results: Results) -> str:
    """The NEES criterion in words: ``at most 8 on every target motion and at least 2 pooled
    over the turn and ncv cells`` (``in [2, 8]`` for results without moving truths).

    :param results: the study's results.
    """
    low, high = NEES_BAND
    motions = motions_of(results)
    moving = [m for m in MOVING_MOTIONS if m in motions]
    if not moving:
        return f"in [{low:g}, {high:g}]" + (" on every target motion" if motions else "")
    return (
        f"at most {high:g} on every target motion and at least {low:g} over the "
        f"{' and '.join(moving)} cells pooled"
    )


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
    student = _find(results, entries, {"filter": "ppf", "likelihood": StudentT.name})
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
    lines = [
        "## Which filter",
        "",
        *_rule_lines(results, winner),
        "",
        f"**The study's best all-rounder is {_name(winner.key)}**: worst-case divergence "
        f"{_worst_text(winner)}; worst-case converged final RMS "
        f"{_fmt(winner.worst_ratio)}× the CRLB of the noise ({winner.worst_ratio_condition}; "
        f"mean over the conditions {_fmt(winner.mean_ratio)}×); "
        + (f"median NEES {nees_text(winner)}; " if winner.nees is not None else "")
        + f"{_cost_text(winner)} ms per run-step.",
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


def _rule_lines(results: Results, winner: Standing) -> list[str]:
    """The rule in words, and which configurations it could choose from."""
    geos = geometry_names(results)
    motions = motions_of(results)
    if not motions:
        runs = winner.worst.runs
        text = (
            "The rule (`ppf_tma/studies/robust_select.py`): the configuration with the lowest "
            f"worst-case divergence over the {len(results['noises'])} noise conditions, each "
            f"pooled over the {len(geos)} geometr{'y' if len(geos) == 1 else 'ies'} ({runs} "
            "runs); ties by the worst-case "
            "converged final RMS over the CRLB of the noise that made the bearings (per noise "
            "condition the mean over the geometries), at two decimals; then by cost (ms per "
            "run-step)."
        )
    else:
        text = (
            "The rule (`ppf_tma/studies/robust_select.py`, issue 19): "
            + (
                "a candidate is a configuration whose median NEES (the median over a set "
                "of cells of each cell's median NEES) is "
                f"{nees_rule_text(results)}: an overconfident covariance is disqualifying "
                "on any motion, a uselessly wide one where the truth moves (not on `cv` or "
                "`ncv` alone, where every filter with process noise is conservative by "
                "design: its q is above the truth's; the module says why); among the "
                "candidates, "
                if winner.nees is not None
                else ""
            )
            + "the lowest worst-case divergence over the "
            f"{len(conditions(results))} conditions, each of the {len(results['noises'])} "
            "noise conditions on the geometries of each target motion, pooled ("
            + ", ".join(
                f"{m}: {len(g)} geometr{'y' if len(g) == 1 else 'ies'}" for m, g in motions.items()
            )
            + "); ties by the worst-case converged final RMS over the CRLB of the truth and "
            "the noise that made the bearings (per condition the mean over its geometries), "
            "at two decimals; then by cost (ms per run-step).  So a turn counts as much as a "
            "straight leg, and no accuracy buys back a covariance that lies."
        )
    lines = [text]
    entries = [e for e in standings(results) if e.key[0] != DEFAULT_LABEL]
    dropped = [e for e in entries if not e.consistent]
    if dropped:
        lines += [
            "",
            f"Not candidates ({len(dropped)} of {len(entries)}; median NEES not "
            f"{nees_rule_text(results)}): "
            + "; ".join(
                f"{_name(e.key)} (" + ", ".join(m.text() for m in e.nees_misses) + ")"
                for e in dropped
            )
            + ".",
        ]
    if not winner.consistent:
        lines += [
            "",
            "**No configuration is a candidate**: none has a median NEES "
            f"{nees_rule_text(results)}.  The winner below is the best by divergence, RMS "
            "and cost alone, and misses the NEES criterion: "
            + ", ".join(m.text() for m in winner.nees_misses)
            + ".",
        ]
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
    motion = bool(motions_of(results))
    lines = [
        "Divergence % [95 %] pooled over the geometries, per "
        + (
            "condition (a noise condition on one target motion's geometries):"
            if motion
            else "noise condition:"
        ),
        "",
        f"| {'condition' if motion else 'noise'} | lowest (configurations that have it) | "
        + " | ".join(f"{role} ({_name(k)})" for role, k in columns.items())
        + " |",
        "|---|---|" + "---|" * len(columns),
    ]
    mine = {e.key: e for e in entries}
    for condition in (c.name for c in conditions(results)):
        low = min(e.rates[condition].pct for e in named)
        best = [e for e in named if e.rates[condition].pct == low]
        who = ", ".join(_name(e.key) for e in best[:4])
        if len(best) > 4:
            who += f" and {len(best) - 4} more"
        values = " | ".join(mine[k].rates[condition].text() for k in columns.values())
        lines.append(f"| {condition} | {best[0].rates[condition].text()}: {who} | {values} |")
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
    if not mine.consistent:
        lines.append(
            "`default` is not a candidate: its median NEES is "
            + ", ".join(m.text() for m in mine.nees_misses)
            + ": its covariance does not tell the truth there."
        )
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
            "configuration): "
            + (
                "the tracker's default needs no change."
                if winner.consistent
                else "no other configuration would do better by the rule, but the default "
                "is no candidate: its covariance needs fixing, not its configuration."
            )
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
    nees = bool(entries) and entries[0].nees is not None
    lines = [
        "The best configuration of each filter by the same rule, and the filter untuned "
        "(Gaussian update, no gate, the prior on the first bearing):",
        "",
        "| filter | best configuration | worst-case divergence % [95 %] | worst-case RMS / "
        "CRLB of the noise | "
        + ("median NEES | " if nees else "")
        + "ms per run-step | untuned: worst-case divergence % |",
        "|---|---|---|---|---|---|" + ("---|" if nees else ""),
    ]
    for name, mine in by_filter(results, entries).items():
        best = mine[0]
        plain = [e for e in mine if untuned(results, e.key)]
        plain_text = _worst_text(plain[0]) if plain else "–"
        lines.append(
            f"| {name} | {_name(best.key)} | {_worst_text(best)} | {_ratio_text(best)} | "
            + (f"{nees_text(best)} | " if nees else "")
            + f"{_cost_text(best)} | {plain_text} |"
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
    roles = comparison_keys(results)
    for role in ("the paper's PPF", "tuned ppf+student-t"):
        key = roles.get(role, winner.key)
        if key == winner.key:
            continue
        fewer, more = [], []
        for condition in conditions(results):
            test = paired(results, condition.noise, winner.key, key, condition.geometries)
            text = f"{condition.name} ({test.only_a} vs {test.only_b}, p = {test.p_value:.2g})"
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
        f"({_name(high.key)}, {high.worst_condition})"
    )


def selection_table(results: Results) -> list[str]:
    """Every configuration ranked by the rule, with its divergence under each condition.

    :param results: the study's results.
    """
    if motions_of(results):
        return _motion_selection_table(results)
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


def _motion_selection_table(results: Results) -> list[str]:
    """:func:`selection_table` for results with target motions: each motion's worst case over
    the noise conditions, and whether the configuration is a candidate (its NEES)."""
    motions = motions_of(results)
    entries = standings(results)
    nees = bool(entries) and entries[0].nees is not None
    lines = [
        "## The selection rule: every configuration ranked",
        "",
        (
            f"Candidates first (median NEES {nees_rule_text(results)}: the median over "
            "the cells of each cell's median NEES), then the others; "
            "each by "
            if nees
            else "Each configuration by "
        )
        + "its worst-case divergence over the conditions (a noise condition on one target "
        "motion's geometries, pooled), with its 95 % Wilson interval and the condition; the "
        "worst case of each motion over its noise conditions; the worst-case (and mean) "
        "converged final RMS over the CRLB of the truth and the noise; ms per run-step.",
        "",
        "| rank | configuration | "
        + ("candidate (median NEES) | " if nees else "")
        + "worst-case divergence % [95 %] | "
        + " | ".join(f"{m}: worst %" for m in motions)
        + " | worst-case RMS / CRLB | mean RMS / CRLB | ms per run-step |",
        "|---|---|---|" + ("---|" if nees else "") + "---|" * len(motions) + "---|---|---|",
    ]
    groups = {m: [c.name for c in conditions(results) if c.motion == m] for m in motions}
    for rank, entry in enumerate(entries, start=1):
        worst = " | ".join(
            f"{max(entry.rates[n].pct for n in names):.1f}" for names in groups.values()
        )
        candidate = (
            f"{'yes' if entry.consistent else '**no**'} ({nees_text(entry)}) | " if nees else ""
        )
        lines.append(
            f"| {rank} | {_name(entry.key)} | {candidate}{_worst_text(entry)} | {worst} | "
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
    motion = bool(motions_of(results))
    lines = [
        "## `default` against the alternatives, run by run",
        "",
        (
            "Per condition (a noise condition on one target motion's geometries), pooled over "
            "its geometries: "
            if motion
            else "Per noise condition, pooled over the geometries: "
        )
        + "runs where only `default` diverged "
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
        f"| {'condition' if motion else 'noise'} | " + " | ".join(roles) + " |",
        "|---|" + "---|" * len(roles),
    ]
    for condition in conditions(results):
        texts = []
        for other in roles.values():
            test = paired(results, condition.noise, key, other, condition.geometries)
            texts.append(f"{test.only_a} vs {test.only_b}, p = {test.p_value:.2g}: {test.verdict}")
        lines.append(f"| {condition.name} | " + " | ".join(texts) + " |")
    return [*lines, ""]

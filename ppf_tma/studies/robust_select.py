"""The study's best all-rounder, chosen from ``results.json`` alone.

The rule (issue 14): the configuration with the **lowest worst-case pooled divergence** over
the study's noise conditions (each condition's divergence pooled over the geometries); ties
by the **worst-case RMS over the right bound** (for each noise condition the mean over the
geometries of the converged runs' final RMS over the CRLB of the noise that made the
bearings; the worst condition counts), compared at the two decimals a report prints; then
by **cost** (ms per run-step, the mean over every cell).  ``default``, the tracker's shipped
configuration, is ranked beside the others but is never the winner itself: the question is
whether it *equals* the winner (:func:`same_configuration`).

Why these figures: divergence is what a user sees fail; the worst condition, because the
tracker's default must hold whatever the sonar delivers; the converged runs' RMS over the
bound of the noise, because it says how much accuracy is left on the table once on track
(over the Gaussian bound a Student-t cell would look 1.2x worse than it is); the worst
condition again, for the same reason.  The RMS is compared at two decimals because its
bootstrap intervals are +-0.05 or wider at 100 runs per cell: a smaller difference is not
one to pick a default by.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from ppf_tma.core.cells import GATED_FILTERS, PARTICLE_FILTERS
from ppf_tma.core.noise import DEFAULT_LIKELIHOOD, LikelihoodSettings, likelihood_type
from ppf_tma.core.spelling import parse_spelling
from ppf_tma.studies.robust_aggregate import (
    FilterKey,
    Rate,
    Results,
    bound_ratio,
    cells_by_key,
    divergence,
    filter_keys,
    geometry_names,
)

DEFAULT_LABEL = "default"
"""The label of the tracker's shipped configuration in a study."""
GOAL_WORST_PCT = 2.0
"""Issue 14's goal for the tracker's default: worst-case pooled divergence at most this."""
RATIO_DECIMALS = 2
"""Decimals at which two RMS ratios are compared (a tie below)."""
TRACKER_PARAMETERS: tuple[str, ...] = (
    "filter",
    "likelihood",
    "likelihood_nu",
    "gate_sigma",
    "gate_max_consecutive",
    "gate_guard",
    "vb_iterations",
    "init_scans",
    "particles",
)
"""The tracker parameters a configuration sets (names of ``config/tracker.yaml``)."""


@dataclass(frozen=True)
class Standing:
    """One configuration's figures for the rule.

    :param key: the configuration.
    :param rates: its divergence under each noise condition, pooled over the geometries.
    :param ratios: per noise condition, the mean over the geometries of the converged final
        RMS over the CRLB of the noise (inf where a geometry has no converged run; absent
        where the results do not know it: old results, non-Gaussian noise).
    :param ms_per_step: mean ms per run-step over its cells (None when not recorded).
    """

    key: FilterKey
    rates: Mapping[str, Rate]
    ratios: Mapping[str, float]
    ms_per_step: float | None

    @property
    def worst_noise(self) -> str:
        """The noise condition of the worst divergence (the first of equal ones)."""
        return max(self.rates, key=lambda n: self.rates[n].pct)

    @property
    def worst(self) -> Rate:
        """The worst-case pooled divergence."""
        return self.rates[self.worst_noise]

    @property
    def worst_ratio_noise(self) -> str | None:
        """The noise condition of the worst RMS ratio."""
        return max(self.ratios, key=lambda n: self.ratios[n]) if self.ratios else None

    @property
    def worst_ratio(self) -> float:
        """The worst-case RMS over the bound (inf when unknown)."""
        noise = self.worst_ratio_noise
        return math.inf if noise is None else self.ratios[noise]

    @property
    def mean_ratio(self) -> float | None:
        """The mean of :attr:`ratios` over the noise conditions."""
        values = list(self.ratios.values())
        return sum(values) / len(values) if values else None

    def order(self) -> tuple[float, float, float]:
        """The rule's sort key: worst divergence, worst ratio (two decimals), cost."""
        ratio = self.worst_ratio
        rounded = round(ratio, RATIO_DECIMALS) if math.isfinite(ratio) else math.inf
        cost = self.ms_per_step if self.ms_per_step is not None else math.inf
        return self.worst.pct, rounded, cost


def standing(results: Results, key: FilterKey) -> Standing:
    """The figures of one configuration.

    :param results: the study's results.
    :param key: the configuration.
    """
    geos = geometry_names(results)
    cells = cells_by_key(results)
    rates = {n: divergence(results, n, key, geos) for n in results["noises"]}
    ratios: dict[str, float] = {}
    for noise in results["noises"]:
        values = []
        for g in geos:
            cell = cells[(g, noise, *key)]
            ratio, _ = bound_ratio(cell)
            if cell.get("final_rms_converged_m") is None:
                values.append(math.inf)  # no converged run
            elif ratio is not None:
                values.append(float(ratio))
        if values:
            ratios[noise] = sum(values) / len(values)
    mine = [c for c in results["cells"] if (c["filter"], int(c["particles"])) == key]
    costs = [float(c["ms_per_step"]) for c in mine if c.get("ms_per_step") is not None]
    return Standing(key, rates, ratios, sum(costs) / len(costs) if costs else None)


def standings(results: Results) -> list[Standing]:
    """Every configuration, best first by the rule (``default`` included).

    :param results: the study's results.
    """
    return sorted((standing(results, k) for k in filter_keys(results)), key=Standing.order)


def best_all_rounder(results: Results) -> Standing:
    """The study's best all-rounder (``default`` aside).

    :param results: the study's results.
    :raises ValueError: when the study has no configuration but ``default``.
    """
    for entry in standings(results):
        if entry.key[0] != DEFAULT_LABEL:
            return entry
    raise ValueError("the study has no configuration besides default to choose from")


def tied_with(results: Results, entry: Standing) -> list[Standing]:
    """The other configurations (``default`` aside) the rule cannot tell from *entry* on
    divergence and RMS (they differ only in cost, or not at all).

    :param results: the study's results.
    :param entry: a standing.
    """
    return [
        s
        for s in standings(results)
        if s.key != entry.key and s.key[0] != DEFAULT_LABEL and s.order()[:2] == entry.order()[:2]
    ]


def configuration(results: Results, key: FilterKey) -> dict[str, Any]:
    """What a configuration runs, as tracker parameters (:data:`TRACKER_PARAMETERS`),
    keeping only those that matter for its filter (no gate for a filter that does not gate,
    no particles for a Kalman filter, no nu without a Student-t likelihood, ...).

    :param results: the study's results.
    :param key: the configuration.
    :raises KeyError: when no cell has it.
    """
    cell = next(c for c in results["cells"] if (c["filter"], int(c["particles"])) == key)
    options = cell.get("filter_options") or cell.get("resolved")
    if options is None:  # results written before the cells recorded their options
        spelling = parse_spelling(str(cell["filter"]))
        options = {
            **spelling.cell(int(cell["particles"])).filter_options(),
            "likelihood": cell.get("likelihood", spelling.likelihood),
        }
    return effective(options)


def effective(options: Mapping[str, Any]) -> dict[str, Any]:
    """The tracker parameters of *options* (a cell's ``filter_options`` or ``resolved``)
    that change what its filter computes.

    :param options: a cell's filter options.
    """
    name = str(options["filter"])
    likelihood = str(options.get("likelihood", DEFAULT_LIKELIHOOD))
    out: dict[str, Any] = {"filter": name, "likelihood": likelihood}
    model = likelihood_type(likelihood)
    defaults = LikelihoodSettings()
    for key in model.settings + (model.kalman_settings if name in GATED_FILTERS else ()):
        if key in TRACKER_PARAMETERS:  # the others (huber_c) a configuration leaves alone
            default = getattr(defaults, key)
            out[key] = type(default)(options.get(key, default))
    gate = float(options.get("gate_sigma", 0.0))
    if name in GATED_FILTERS and gate > 0:
        out["gate_sigma"] = gate
        out["gate_max_consecutive"] = int(options.get("gate_max_consecutive", 3))
        if out["gate_max_consecutive"] > 0:
            out["gate_guard"] = str(options.get("gate_guard", "restart"))
    out["init_scans"] = int(options.get("init_scans", 1))
    if name in PARTICLE_FILTERS:
        out["particles"] = int(options["particles"])
    if name == "ppf":
        out["ppf_variant"] = str(options.get("ppf_variant", "default"))
    return out


def default_key(results: Results) -> FilterKey | None:
    """The ``default`` configuration of a study (None when it did not run it).

    :param results: the study's results.
    """
    keys = [k for k in filter_keys(results) if k[0] == DEFAULT_LABEL]
    return keys[0] if keys else None


def same_configuration(results: Results, a: FilterKey, b: FilterKey) -> bool:
    """Whether two configurations run the same filter with the same settings.

    :param results: the study's results.
    :param a: one configuration.
    :param b: the other.
    """
    return configuration(results, a) == configuration(results, b)


def tracker_yaml(options: Mapping[str, Any]) -> list[str]:
    """The ``config/tracker.yaml`` lines that set a configuration (the PPF variant aside:
    it is the tracker's PPF options), every parameter of :data:`TRACKER_PARAMETERS` it has.

    :param options: :func:`configuration`'s dict.
    """
    lines = []
    for name in TRACKER_PARAMETERS:
        if name in options:
            value = options[name]
            lines.append(f"{name}: {value:g}" if isinstance(value, float) else f"{name}: {value}")
    return lines


def by_filter(results: Results, entries: Sequence[Standing]) -> dict[str, list[Standing]]:
    """The standings of each base filter (``ekf``, ``ppf``, ...), best first.

    :param results: the study's results.
    :param entries: standings, best first.
    """
    out: dict[str, list[Standing]] = {}
    for entry in entries:
        if entry.key[0] == DEFAULT_LABEL:
            continue
        out.setdefault(str(configuration(results, entry.key)["filter"]), []).append(entry)
    return out


def untuned(results: Results, key: FilterKey) -> bool:
    """Whether a configuration is its filter as the textbook gives it: Gaussian update or
    likelihood, no gate, the prior on the first bearing.

    :param results: the study's results.
    :param key: the configuration.
    """
    options = configuration(results, key)
    return (
        likelihood_type(options["likelihood"]).gaussian
        and "gate_sigma" not in options
        and options["init_scans"] == 1
    )

"""The study's best all-rounder, chosen from ``results.json`` alone.

The rule (issue 14, with issue 19's target motions and NEES consistency), in order:

1. **Candidates: a covariance that tells the truth.**  A configuration's figure on a set of
   cells is the median over them of the cells' ``nees_median`` (a typical run's NEES over the
   last third of the scans); a cell without a NEES (none computed, or a singular covariance)
   counts as infinite.  A configuration is a candidate when (:data:`NEES_BAND`, [2, 8]: half
   and twice the state dimension 4)

   - *not overconfident anywhere*: on every target motion (the cells of the ``cv``,
     ``turn``, ``ncv`` geometries under every noise condition) the median is at most 8;
   - *not uselessly wide where the truth moves*: pooled over the cells of
     :data:`MOVING_MOTIONS` (``turn`` and ``ncv``), the median is at least 2.

   Configurations that are not candidates are ranked after every candidate, by the same
   figures below; when none is a candidate the best of them is the winner and the report says
   which criterion it missed.
2. **The lowest worst-case divergence** over the *conditions*: a condition is one noise
   condition on the geometries of one target motion, its divergence pooled over their runs
   (7 noise conditions x 3 motions: 21 conditions).
3. Ties: **the lowest worst-case RMS over the bound**: per condition the mean over its
   geometries of the converged runs' final RMS over the CRLB of the truth and the noise that
   made the bearings (for a turning target the bound with the turn's time and new leg
   unknown, for process noise the posterior bound), compared at the two decimals a report
   prints.
4. Then **cost**: ms per run-step, the mean over every cell.

``default``, the tracker's shipped configuration, is ranked beside the others but is never
the winner itself: the question is whether it *equals* the winner
(:func:`~ppf_tma.studies.robust_config.same_configuration`).
Results without target motions (written before issue 19) have one motion, every geometry;
results without ``nees_median`` have every configuration a candidate: both then make the
choice they made (issue 14's rule).

Why these figures.  Divergence is what a user sees fail; the worst condition, because the
tracker's default must hold whatever the sonar delivers and whatever the contact does.  Per
target motion, because pooled over every geometry the turning ones weigh what their number
does (4 of the default study's 13): a configuration lost in 30 % of the turning runs would
show 9 % pooled, and 3x the bound on turns (1x elsewhere) would average to 1.6x; taken per
motion, a turn counts as much as a straight leg.  The NEES gate first, because a tracker
whose covariance says "certain" while it is kilometres off is worse than none (an operator
acts on the ellipse): no accuracy buys that back.  ``nees_median`` is a typical run's NEES
(the mean is made by the few runs whose covariance collapsed), and its median over a motion's
cells a typical cell's: a configuration is dropped when its covariance is wrong on most of a
motion's cells, not for one geometry and noise where a 100-run median sits near the band's
edge by chance (where it is wrong by 10x there, its divergence and RMS there count against it
anyway; the report shows every condition's NEES).

Why the lower edge only where the truth moves, and pooled.  On ``cv`` the truth is exactly
constant velocity (process noise 0), and every Kalman and particle filter carries a process
noise q > 0 by design (the scenario's q = 5e-5, what lets it follow a turn); on ``ncv`` the
truth's process noise is 1e-5, a fifth of the filters'.  So on either alone their covariance
is larger than their error by construction, and their median NEES sits near or below 2.  That
covariance is conservative, not a lie: an operator who trusts the ellipse is not led to act on
a position that is kilometres off.  A lower edge there, motion by motion, would drop every
filter with q > 0 for the very property that makes it follow a manoeuvring contact, and leave
the choice to the batch estimators.  Pooled over the turning and the process-noise cells, the
truths that move as no constant-velocity model says, a typical cell's NEES below 2 is a
covariance wider than the error even where the filter's process noise is earned: too wide to
steer by, and that is a miss.  An overconfident covariance (above 8) is disqualifying on each
motion alone: pooling must not let straight legs hide a lie on turns.  Results without moving
truths have both edges on each motion.

The band is wide on purpose: a consistent filter's per-run NEES, averaged over the last third
of the scans, has its median a little below 4, and a factor of 2 either way is already a
covariance that is too small (or too large) by 40 % in each axis.  The converged runs' RMS
over the bound of the truth and the noise, because it says how much accuracy is left on the
table once on track; the worst condition again, for the same reason.  The RMS is compared at
two decimals because its bootstrap intervals are +-0.05 or wider at 100 runs per cell: a
smaller difference is not one to pick a default by.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from ppf_tma.studies.robust_aggregate import (
    Condition,
    FilterKey,
    Rate,
    Results,
    bound_ratio,
    cells_by_key,
    conditions,
    filter_keys,
    geometry_names,
    motions_of,
)
from ppf_tma.studies.robust_config import DEFAULT_LABEL, configuration

GOAL_WORST_PCT = 2.0
"""Issue 14's goal for the tracker's default: worst-case pooled divergence at most this."""
RATIO_DECIMALS = 2
"""Decimals at which two RMS ratios are compared (a tie below)."""
NEES_BAND = (2.0, 8.0)
"""The median NEES a candidate has on every target motion whose truth departs from constant
velocity (half and twice the state dimension)."""
MOVING_MOTIONS: tuple[str, ...] = ("turn", "ncv")
"""The target motions whose truth departs from constant velocity: the band's lower edge holds
on their cells pooled (the module doc says why)."""
MOVING_LABEL = "turn+ncv"
"""The name of :data:`MOVING_MOTIONS`' pooled cells in the report."""
ALL_GEOMETRIES = "all"
"""The one motion of results without target motions (every geometry)."""


@dataclass(frozen=True)
class NeesMiss:
    """A NEES criterion a configuration misses.

    :param where: a target motion, or :data:`MOVING_LABEL`.
    :param value: its median NEES there.
    :param edge: the edge of :data:`NEES_BAND` it is beyond.
    """

    where: str
    value: float
    edge: float

    def text(self) -> str:
        """``turn 9.54 > 8``, ``turn+ncv 1.7 < 2``."""
        value = "∞" if not math.isfinite(self.value) else f"{self.value:.3g}"
        return f"{self.where} {value} {'<' if self.value < self.edge else '>'} {self.edge:g}"


@dataclass(frozen=True)
class Standing:
    """One configuration's figures for the rule.

    :param key: the configuration.
    :param rates: its divergence under each condition (:class:`Condition` by name), pooled
        over the condition's geometries.
    :param ratios: per condition, the mean over its geometries of the converged final RMS
        over the CRLB of the noise (inf where a geometry has no converged run; absent where
        the results do not know it: old results, non-Gaussian noise).
    :param ms_per_step: mean ms per run-step over its cells (None when not recorded).
    :param nees: per target motion, the median over its cells of ``nees_median`` (inf where
        a cell has none); None when the results carry no ``nees_median``.
    :param nees_moving: the same pooled over the cells of :data:`MOVING_MOTIONS` (None when
        the study has none of them, or no ``nees_median``).
    """

    key: FilterKey
    rates: Mapping[str, Rate]
    ratios: Mapping[str, float]
    ms_per_step: float | None
    nees: Mapping[str, float] | None = None
    nees_moving: float | None = None

    @property
    def worst_condition(self) -> str:
        """The condition of the worst divergence (the first of equal ones)."""
        return max(self.rates, key=lambda n: self.rates[n].pct)

    @property
    def worst(self) -> Rate:
        """The worst-case pooled divergence."""
        return self.rates[self.worst_condition]

    @property
    def worst_ratio_condition(self) -> str | None:
        """The condition of the worst RMS ratio."""
        return max(self.ratios, key=lambda n: self.ratios[n]) if self.ratios else None

    @property
    def worst_ratio(self) -> float:
        """The worst-case RMS over the bound (inf when unknown)."""
        condition = self.worst_ratio_condition
        return math.inf if condition is None else self.ratios[condition]

    @property
    def mean_ratio(self) -> float | None:
        """The mean of :attr:`ratios` over the conditions."""
        values = list(self.ratios.values())
        return sum(values) / len(values) if values else None

    @property
    def consistent(self) -> bool:
        """Whether the configuration is a candidate: no NEES criterion missed
        (:attr:`nees_misses`; True for results without ``nees_median``)."""
        return not self.nees_misses

    @property
    def nees_misses(self) -> list[NeesMiss]:
        """The NEES criteria missed: each target motion's median above :data:`NEES_BAND`'s
        upper edge; the moving truths' pooled median (:attr:`nees_moving`; each motion's
        for results without them) below its lower edge."""
        if self.nees is None:
            return []
        low, high = NEES_BAND
        out = [NeesMiss(m, v, high) for m, v in self.nees.items() if not v <= high]
        lower = {MOVING_LABEL: self.nees_moving} if self.nees_moving is not None else self.nees
        out += [NeesMiss(m, v, low) for m, v in lower.items() if v < low]
        return out

    def order(self) -> tuple[int, float, float, float]:
        """The rule's sort key: not a candidate, worst divergence, worst ratio (two
        decimals), cost."""
        ratio = self.worst_ratio
        rounded = round(ratio, RATIO_DECIMALS) if math.isfinite(ratio) else math.inf
        cost = self.ms_per_step if self.ms_per_step is not None else math.inf
        return 0 if self.consistent else 1, self.worst.pct, rounded, cost


def _pooled(cells: Mapping[tuple[str, str, str, int], Any], c: Condition, key: FilterKey) -> Rate:
    mine = [cells[(g, c.noise, *key)] for g in c.geometries]
    return Rate(sum(len(x["diverged_runs"]) for x in mine), sum(int(x["runs"]) for x in mine))


def median_nees(values: Sequence[Any]) -> float:
    """The median of cells' ``nees_median`` (a missing or non-finite one counts as inf)."""
    numbers = [
        float(v) if isinstance(v, int | float) and math.isfinite(v) else math.inf for v in values
    ]
    return float(statistics.median(numbers)) if numbers else math.inf


def has_nees_median(results: Results) -> bool:
    """Whether every cell carries ``nees_median`` (results since issue 19)."""
    return all("nees_median" in c for c in results["cells"])


def nees_by_motion(results: Results, key: FilterKey) -> dict[str, float] | None:
    """Per target motion the median over its cells of ``nees_median`` (the rule's NEES
    figure; :data:`ALL_GEOMETRIES` for results without motions), None without the field.

    :param results: the study's results.
    :param key: the configuration.
    """
    if not has_nees_median(results):
        return None
    motions = motions_of(results) or {ALL_GEOMETRIES: geometry_names(results)}
    return {motion: _median_over(results, key, geos) for motion, geos in motions.items()}


def nees_of_moving(results: Results, key: FilterKey) -> float | None:
    """The median of ``nees_median`` over the cells of :data:`MOVING_MOTIONS` pooled (None
    without them or without the field).

    :param results: the study's results.
    :param key: the configuration.
    """
    if not has_nees_median(results):
        return None
    motions = motions_of(results)
    geos = [g for m in MOVING_MOTIONS for g in motions.get(m, [])]
    return _median_over(results, key, geos) if geos else None


def _median_over(results: Results, key: FilterKey, geos: Sequence[str]) -> float:
    cells = cells_by_key(results)
    return median_nees(
        [cells[(g, n, *key)].get("nees_median") for g in geos for n in results["noises"]]
    )


def standing(results: Results, key: FilterKey) -> Standing:
    """The figures of one configuration.

    :param results: the study's results.
    :param key: the configuration.
    """
    cells = cells_by_key(results)
    rates: dict[str, Rate] = {}
    ratios: dict[str, float] = {}
    for condition in conditions(results):
        rates[condition.name] = _pooled(cells, condition, key)
        values = []
        for g in condition.geometries:
            cell = cells[(g, condition.noise, *key)]
            ratio, _ = bound_ratio(cell)
            if cell.get("final_rms_converged_m") is None:
                values.append(math.inf)  # no converged run
            elif ratio is not None:
                values.append(float(ratio))
        if values:
            ratios[condition.name] = sum(values) / len(values)
    mine = [c for c in results["cells"] if (c["filter"], int(c["particles"])) == key]
    costs = [float(c["ms_per_step"]) for c in mine if c.get("ms_per_step") is not None]
    cost = sum(costs) / len(costs) if costs else None
    return Standing(
        key, rates, ratios, cost, nees_by_motion(results, key), nees_of_moving(results, key)
    )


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
    candidacy, divergence and RMS (they differ only in cost, or not at all).

    :param results: the study's results.
    :param entry: a standing.
    """
    return [
        s
        for s in standings(results)
        if s.key != entry.key and s.key[0] != DEFAULT_LABEL and s.order()[:3] == entry.order()[:3]
    ]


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

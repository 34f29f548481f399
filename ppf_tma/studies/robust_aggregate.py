"""Figures of the robust-TMA study computed from ``results.json`` alone.

Cells are keyed ``(geometry, noise condition, filter label, particles)``.  Divergence pools
runs over geometries (each geometry with its own threshold); a paired comparison of two
filters uses the runs they share (every filter of a geometry and noise condition sees the
same bearings), with McNemar's exact test on the runs where exactly one of them diverged.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from ppf_tma.core.statistics import wilson_interval

Results = Mapping[str, Any]
Cell = Mapping[str, Any]
FilterKey = tuple[str, int]
"""A filter configuration: ``(label, particles)`` (0 particles for a Kalman filter)."""

ALPHA = 0.05
"""Significance level of the paired comparisons (two-sided, no multiplicity correction)."""


def filter_key(cell: Cell) -> FilterKey:
    """``(label, particles)`` of a cell."""
    return str(cell["filter"]), int(cell["particles"])


def filter_name(key: FilterKey) -> str:
    """``ekf`` or ``ppf N=5000``."""
    label, particles = key
    return label if particles == 0 else f"{label} N={particles}"


def cells_by_key(results: Results) -> dict[tuple[str, str, str, int], Cell]:
    """Cells by ``(geometry, noise condition, label, particles)``."""
    return {
        (c["geometry"], c["noise_condition"], str(c["filter"]), int(c["particles"])): c
        for c in results["cells"]
    }


def filter_keys(results: Results) -> list[FilterKey]:
    """Every filter configuration, in the study's order."""
    return list(dict.fromkeys(filter_key(c) for c in results["cells"]))


def geometry_names(results: Results) -> list[str]:
    """The geometries, the paper's first."""
    return [g["name"] for g in results["geometries"]]


def has_motion(results: Results) -> bool:
    """Whether the results carry the target motion of each geometry (older ones do not)."""
    return all("target_motion" in g for g in results["geometries"])


def motions_of(results: Results) -> dict[str, list[str]]:
    """The geometries of each target motion, in the order met (empty for older results).

    :param results: the study's results.
    """
    if not has_motion(results):
        return {}
    out: dict[str, list[str]] = {}
    for g in results["geometries"]:
        out.setdefault(g["target_motion"], []).append(g["name"])
    return out


@dataclass(frozen=True)
class Condition:
    """What the selection rule takes a worst case over: a noise condition on the geometries
    of one target motion, pooled (or, for results without target motions, on every geometry).

    :param noise: the noise condition.
    :param motion: the target motion (None: every geometry).
    :param geometries: the geometries pooled.
    """

    noise: str
    motion: str | None
    geometries: tuple[str, ...]

    @property
    def name(self) -> str:
        """``t3`` or ``t3 · turn``."""
        return self.noise if self.motion is None else f"{self.noise} · {self.motion}"


def conditions(results: Results) -> list[Condition]:
    """The conditions of a study: every noise condition on each target motion's geometries,
    motion by motion (on every geometry for results without target motions).

    :param results: the study's results.
    """
    motions = motions_of(results)
    if not motions:
        geos = tuple(geometry_names(results))
        return [Condition(n, None, geos) for n in results["noises"]]
    return [
        Condition(n, motion, tuple(geos))
        for motion, geos in motions.items()
        for n in results["noises"]
    ]


@dataclass(frozen=True)
class Rate:
    """A divergence rate with its Wilson 95 % interval, in percent.

    :param diverged: divergent runs.
    :param runs: runs.
    """

    diverged: int
    runs: int

    @property
    def pct(self) -> float:
        """The percentage."""
        return 100.0 * self.diverged / self.runs

    @property
    def ci(self) -> tuple[float, float]:
        """The interval, percent."""
        lo, hi = wilson_interval(self.diverged, self.runs)
        return 100.0 * lo, 100.0 * hi

    def text(self) -> str:
        """``12.5 [9.1, 16.9]``."""
        lo, hi = self.ci
        return f"{self.pct:.1f} [{lo:.1f}, {hi:.1f}]"


def divergence(results: Results, noise: str, key: FilterKey, geometries: Iterable[str]) -> Rate:
    """Divergence of a filter under a noise, pooled over *geometries*.

    :param results: the study's results.
    :param noise: the noise condition.
    :param key: the filter.
    :param geometries: the geometries pooled.
    """
    cells = cells_by_key(results)
    diverged = runs = 0
    for g in geometries:
        cell = cells[(g, noise, *key)]
        diverged += len(cell["diverged_runs"])
        runs += int(cell["runs"])
    return Rate(diverged, runs)


def mean_of(
    results: Results, noise: str, key: FilterKey, field: str, geometries: Iterable[str]
) -> float | None:
    """The mean over *geometries* of a cell field (None where a cell has none).

    :param results: the study's results.
    :param noise: the noise condition.
    :param key: the filter.
    :param field: e.g. ``converged_final_rms_over_crlb``.
    :param geometries: the geometries averaged.
    """
    cells = cells_by_key(results)
    values = [cells[(g, noise, *key)].get(field) for g in geometries]
    numbers = [float(v) for v in values if isinstance(v, int | float) and math.isfinite(v)]
    return sum(numbers) / len(numbers) if numbers else None


@dataclass(frozen=True)
class Paired:
    """McNemar's comparison of filter A against filter B on shared runs.

    :param only_a: runs where only A diverged.
    :param only_b: runs where only B diverged.
    :param p_value: exact two-sided p-value.
    """

    only_a: int
    only_b: int
    p_value: float

    @property
    def verdict(self) -> str:
        """``fewer``, ``more`` (A's divergences than B's, significant) or ``same``."""
        if self.p_value >= ALPHA or self.only_a == self.only_b:
            return "same"
        return "fewer" if self.only_a < self.only_b else "more"


def paired(
    results: Results, noise: str, a: FilterKey, b: FilterKey, geometries: Iterable[str]
) -> Paired:
    """Compare the divergences of *a* and *b* run by run, pooled over *geometries*.

    :param results: the study's results.
    :param noise: the noise condition.
    :param a: the first filter.
    :param b: the second filter.
    :param geometries: the geometries pooled.
    """
    cells = cells_by_key(results)
    only_a = only_b = 0
    for g in geometries:
        div_a = set(cells[(g, noise, *a)]["diverged_runs"])
        div_b = set(cells[(g, noise, *b)]["diverged_runs"])
        only_a += len(div_a - div_b)
        only_b += len(div_b - div_a)
    return mcnemar(only_a, only_b)


def mcnemar(only_a: int, only_b: int) -> Paired:
    """McNemar's exact two-sided test from the discordant runs.

    :param only_a: runs where only A diverged.
    :param only_b: runs where only B diverged.
    """
    from scipy.stats import binomtest  # scipy.stats is slow to import; only reports use it

    total = only_a + only_b
    p = 1.0 if total == 0 else float(binomtest(only_a, total, 0.5).pvalue)
    return Paired(only_a, only_b, p)


def has_noise_bound(cell: Cell) -> bool:
    """Whether a cell carries the CRLB of its own noise (results since the right bound; in
    older ones every ratio is held against the Gaussian bound)."""
    return "final_gaussian_crlb_m" in cell


def gaussian_noise(cell: Cell) -> bool:
    """Whether a cell's bearings are Gaussian without outliers or missed scans (its bound is
    the Gaussian one)."""
    nu = cell.get("nu", "inf")
    return (
        (nu == "inf" or nu is None or (isinstance(nu, float) and math.isinf(nu)))
        and not float(cell.get("outlier_fraction", 0.0))
        and float(cell.get("detection_probability", 1.0)) >= 1.0
    )


def bound_ratio(
    cell: Cell, gaussian: bool = False, converged: bool = True
) -> tuple[float | None, list[float] | None]:
    """A cell's final RMS over the CRLB of its noise (or the Gaussian one), with the interval.

    Results written before the cells carried their own bound held every ratio against the
    Gaussian bound: there, the ratio over the noise's bound is known for Gaussian cells only.

    :param cell: the cell.
    :param gaussian: over the Gaussian bound instead.
    :param converged: of the converged runs (else of every run).
    :returns: the ratio and its interval (None where unknown).
    """
    base = "converged_final_rms_over" if converged else "final_rms_over"
    if has_noise_bound(cell):
        name = f"{base}_gaussian_crlb" if gaussian else f"{base}_crlb"
    elif gaussian or gaussian_noise(cell):
        name = f"{base}_crlb"
    else:
        return None, None
    return cell.get(name), cell.get(f"{name}_ci")


def ranking(results: Results, noise: str, geometries: Sequence[str]) -> list[FilterKey]:
    """The filters by pooled divergence, then by converged final RMS / CRLB of the noise.

    :param results: the study's results.
    :param noise: the noise condition.
    :param geometries: the geometries pooled.
    """

    def order(key: FilterKey) -> tuple[float, float]:
        ratio = mean_of(results, noise, key, "converged_final_rms_over_crlb", geometries)
        return divergence(results, noise, key, geometries).pct, ratio if ratio else math.inf

    return sorted(filter_keys(results), key=order)


def mean_ratio(cells: Sequence[Cell]) -> tuple[float | None, tuple[float, float] | None]:
    """The mean over *cells* (one condition's geometries) of the converged final RMS over
    the CRLB of the truth and the noise, with an interval from the cells' bootstrap ones.

    The geometries' runs are independent, so the mean's interval is the cells' combined as
    independent estimates would be: each side's half-width the root sum of squares of the
    cells' half-widths on that side, over the number of cells (exact for normal errors; one
    cell's own interval for one geometry).

    :param cells: the cells, one per geometry.
    :returns: the mean (inf when a geometry has no converged run, None when a ratio is not
        known) and its interval (None when a cell has none).
    """
    values: list[float] = []
    lows: list[float] = []
    highs: list[float] = []
    for cell in cells:
        if cell.get("final_rms_converged_m") is None:
            return math.inf, None
        ratio, ci = bound_ratio(cell)
        if ratio is None:
            return None, None
        values.append(float(ratio))
        if ci and all(v is not None and math.isfinite(v) for v in ci):
            lows.append(float(ratio) - float(ci[0]))
            highs.append(float(ci[1]) - float(ratio))
    if not values:
        return None, None
    mean = sum(values) / len(values)
    if len(lows) < len(values):
        return mean, None
    n = len(values)
    low = math.sqrt(sum(x * x for x in lows)) / n
    high = math.sqrt(sum(x * x for x in highs)) / n
    return mean, (mean - low, mean + high)

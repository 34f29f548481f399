"""Random encounter geometries for the robust-TMA study, from a documented distribution.

The distribution is the ``[geometries]`` table of the preset file (``presets.toml`` documents
each interval).  :func:`draw_geometries` turns it into scenarios that keep the base preset's
scan times, noise, prior and q, so every filter starts from the same (paper) prior whatever
the true range.  The draws are seeded: the same seed gives the same geometries.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from ppf_tma.core.crlb import scenario_bound
from ppf_tma.core.models import KNOT_MPS
from ppf_tma.core.presets import GEOMETRIES_TABLE, ScenarioError, load_presets, read_preset_tables
from ppf_tma.core.scenario import Ownship, Scenario, Target, Turn

MAX_DRAWS_PER_GEOMETRY = 1000
"""Redraws allowed for one geometry before giving up (the minimum range is unreachable)."""
DIVERGENCE_CRLB_FACTOR = 5.0
"""A geometry's run diverges when its final error exceeds max(1 km, this x the final CRLB)."""
MIN_DIVERGENCE_M = 1000.0
"""The paper's divergence threshold, the floor of every geometry's."""

Interval = tuple[float, float]


@dataclass(frozen=True)
class GeometryDistribution:
    """Intervals of the uniform draws (see ``presets.toml``'s ``[geometries]`` table).

    :param description: what the distribution is.
    :param base: preset whose scan times, noise, prior and q the geometries keep.
    :param seed: the default seed of the draws.
    :param range_km: initial range of the target, km.
    :param bearing_deg: initial true bearing of the target, degrees.
    :param target_course_deg: target course, degrees.
    :param target_speed_kn: target speed, knots.
    :param ownship_leg_offset_deg: the first leg's course is the initial bearing plus or minus
        (equally likely) this offset, degrees.
    :param turn_start_s: duration of the first leg, s.
    :param turn_size_deg: size of the turn, degrees (port or starboard, equally likely).
    :param turn_rate_deg_s: rate of the turn, degrees per second (> 0).
    :param min_range_km: smallest range allowed at any scan, km.
    """

    description: str
    base: str
    seed: int
    range_km: Interval
    bearing_deg: Interval
    target_course_deg: Interval
    target_speed_kn: Interval
    ownship_leg_offset_deg: Interval
    turn_start_s: Interval
    turn_size_deg: Interval
    turn_rate_deg_s: float
    min_range_km: float

    @classmethod
    def from_table(cls, table: Any) -> GeometryDistribution:
        """Validate the ``[geometries]`` table.

        :param table: the TOML table.
        :raises ScenarioError: naming the field and the value.
        """
        if not isinstance(table, dict):
            raise ScenarioError(f"{GEOMETRIES_TABLE}: expected a table")
        names = [f for f in cls.__dataclass_fields__]
        missing = [n for n in names if n not in table]
        unknown = sorted(set(table) - set(names))
        if missing or unknown:
            raise ScenarioError(
                f"{GEOMETRIES_TABLE}: missing {missing or 'nothing'}, unknown {unknown or 'none'}"
            )
        values: dict[str, Any] = {}
        for name in names:
            values[name] = _field(name, table[name])
        if values["turn_rate_deg_s"] <= 0:
            raise ScenarioError(f"{GEOMETRIES_TABLE}.turn_rate_deg_s: must be > 0")
        return cls(**values)


def _field(name: str, value: Any) -> Any:
    where = f"{GEOMETRIES_TABLE}.{name}"
    if name in ("description", "base"):
        if not isinstance(value, str) or not value:
            raise ScenarioError(f"{where}: expected a non-empty string, got {value!r}")
        return value
    if name == "seed":
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise ScenarioError(f"{where}: expected an integer >= 0, got {value!r}")
        return value
    if name in ("turn_rate_deg_s", "min_range_km"):
        if isinstance(value, bool) or not isinstance(value, int | float) or value < 0:
            raise ScenarioError(f"{where}: expected a number >= 0, got {value!r}")
        return float(value)
    ok = isinstance(value, list) and len(value) == 2
    ok = ok and all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
    if not ok or not value[0] <= value[1]:
        raise ScenarioError(f"{where}: expected [low, high] with low <= high, got {value!r}")
    return (float(value[0]), float(value[1]))


def load_distribution(path: str | Path | None = None) -> GeometryDistribution:
    """The geometry distribution of a preset file (default: the package's).

    :param path: a preset TOML file.
    :raises ScenarioError: when the table is missing or invalid.
    """
    tables = read_preset_tables(path)
    if GEOMETRIES_TABLE not in tables:
        raise ScenarioError(f"presets {path or 'presets.toml'}: no [{GEOMETRIES_TABLE}] table")
    return GeometryDistribution.from_table(tables[GEOMETRIES_TABLE])


def _uniform(rng: np.random.Generator, interval: Interval) -> float:
    return float(rng.uniform(interval[0], interval[1]))


def _draw_one(
    base: Scenario, dist: GeometryDistribution, rng: np.random.Generator, name: str
) -> Scenario:
    rng_km, brg = _uniform(rng, dist.range_km), math.radians(_uniform(rng, dist.bearing_deg))
    target = Target(
        east_m=1000.0 * rng_km * math.sin(brg),
        north_m=1000.0 * rng_km * math.cos(brg),
        speed_kn=_uniform(rng, dist.target_speed_kn),
        course_deg=_uniform(rng, dist.target_course_deg),
    )
    start = _uniform(rng, dist.turn_start_s)
    size = _uniform(rng, dist.turn_size_deg)
    sign = 1.0 if rng.random() < 0.5 else -1.0
    turn = Turn(start, start + size / dist.turn_rate_deg_s, sign * dist.turn_rate_deg_s)
    side = 1.0 if rng.random() < 0.5 else -1.0
    course = (math.degrees(brg) + side * _uniform(rng, dist.ownship_leg_offset_deg)) % 360.0
    ownship = Ownship(
        east_m=0.0, north_m=0.0, speed_kn=base.ownship.speed_kn, course_deg=course, turns=(turn,)
    )
    description = (
        f"Random geometry drawn from presets.toml [geometries] (base {dist.base}): target at "
        f"{rng_km:.1f} km bearing {math.degrees(brg):.0f} deg, {target.speed_kn:.1f} kn course "
        f"{target.course_deg:.0f} deg; ownship course {ownship.course_deg:.0f} deg, turn "
        f"{sign * size:+.0f} deg from {start:.0f} s"
    )
    return replace(base, name=name, description=description, ownship=ownship, target=target)


def _min_range_m(scenario: Scenario) -> float:
    times = scenario.scan_times
    rel = scenario.target.state(times) - scenario.ownship.state(times)
    return float(np.min(np.hypot(rel[:, 0], rel[:, 2])))


def draw_geometries(
    count: int, seed: int | None = None, path: str | Path | None = None
) -> list[Scenario]:
    """Draw *count* geometries (``geometry-1`` ...), each with its divergence threshold.

    Geometry ``k`` is drawn by its own generator ``SeedSequence(seed, spawn_key=(k,))``, so
    the first geometries do not change when more are drawn.  Its divergence threshold is
    ``max(1 km, 5 x its final CRLB)``.

    :param count: number of geometries (>= 0).
    :param seed: seed of the draws (default: the table's).
    :param path: preset file (default: the package's).
    :raises ScenarioError: for an invalid table, or when no draw keeps the minimum range.
    """
    dist = load_distribution(path)
    base = load_presets(path)[dist.base] if dist.base else None
    if base is None:
        raise ScenarioError(f"{GEOMETRIES_TABLE}.base: unknown preset {dist.base!r}")
    root = dist.seed if seed is None else seed
    out = []
    for k in range(1, count + 1):
        rng = np.random.default_rng(np.random.SeedSequence(root, spawn_key=(k,)))
        for _ in range(MAX_DRAWS_PER_GEOMETRY):
            geometry = _draw_one(base, dist, rng, f"geometry-{k}")
            if _min_range_m(geometry) >= 1000.0 * dist.min_range_km:
                break
        else:
            raise ScenarioError(f"{GEOMETRIES_TABLE}: no draw keeps min_range_km")
        final_crlb = float(scenario_bound(geometry)[-1])
        threshold = max(MIN_DIVERGENCE_M, DIVERGENCE_CRLB_FACTOR * final_crlb)
        out.append(replace(geometry, divergence_threshold_m=threshold))
    return out


def speed_mps(speed_kn: float) -> float:
    """Knots to m/s (for the report's geometry table)."""
    return speed_kn * KNOT_MPS

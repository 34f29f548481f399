"""Random encounter geometries for the robust-TMA study, from a documented distribution.

The distribution is the ``[geometries]`` table of the preset file (``presets.toml`` documents
each interval).  :func:`draw_geometries` turns it into scenarios that keep the base preset's
scan times, noise, prior and q, so every filter starts from the same (paper) prior whatever
the true range.  The draws are seeded: the same seed gives the same geometries.

Target motion (issue 19): geometry ``k`` moves as ``target_motions[(k - 1) % n]`` says.  A
``cv`` geometry is the draw it always was (the same numbers); an ``ncv`` one is that draw
with nearly-constant-velocity process noise ``ncv_process_noise`` in the truth; a ``turn``
one draws, after the ``cv`` draw's numbers, one target turn and an ownship turn after it (so
that the target's new leg is observable), over ``turn_scans`` scans, and is drawn again until
its final manoeuvring bound (:func:`~ppf_tma.core.crlb.scenario_bound`: the turn's time and
new leg unknown) is at most ``max_final_bound_m``, so that a 1 km divergence threshold stays
fair.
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
from ppf_tma.core.scenario import TARGET_MOTIONS, Ownship, Scenario, Target, Turn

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
    :param target_motions: the cycle of target motions over the geometries
        (:data:`~ppf_tma.core.scenario.TARGET_MOTIONS`; optional in the table, default
        ``["cv"]``).
    :param turn_scans: scans of a ``turn`` geometry (the scan interval is the base's).
    :param target_turn_start_s: start of the target's turn, s.
    :param target_turn_size_deg: its size, degrees (port or starboard, equally likely).
    :param target_turn_rate_deg_s: its rate, degrees per second (> 0).
    :param second_turn_delay_s: the ownship's second turn starts this long after the end of
        the target's, s; its size and rate are drawn as the first turn's.
    :param max_final_bound_m: largest final manoeuvring bound of a ``turn`` geometry, m.
    :param ncv_process_noise: ``q`` of an ``ncv`` geometry's truth, m^2/s^3 (> 0).
    :param target_turn_strata: the turning geometries' turn sizes are stratified: the
        ``j``-th turning geometry draws its size in stratum ``j mod S`` of ``S`` equal parts
        of ``target_turn_size_deg``, to starboard when ``j + j // S`` is even, else to port
        (1: every size from the whole interval, either way with equal probability).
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
    target_motions: tuple[str, ...] = ("cv",)
    turn_scans: int = 120
    target_turn_start_s: Interval = (1400.0, 2400.0)
    target_turn_size_deg: Interval = (30.0, 150.0)
    target_turn_rate_deg_s: float = 0.5
    second_turn_delay_s: Interval = (120.0, 480.0)
    max_final_bound_m: float = 300.0
    ncv_process_noise: float = 1e-5
    target_turn_strata: int = 1

    @classmethod
    def from_table(cls, table: Any) -> GeometryDistribution:
        """Validate the ``[geometries]`` table.

        :param table: the TOML table.
        :raises ScenarioError: naming the field and the value.
        """
        if not isinstance(table, dict):
            raise ScenarioError(f"{GEOMETRIES_TABLE}: expected a table")
        names = [f for f in cls.__dataclass_fields__]
        missing = [n for n in names if n not in table and n not in OPTIONAL_FIELDS]
        unknown = sorted(set(table) - set(names))
        if missing or unknown:
            raise ScenarioError(
                f"{GEOMETRIES_TABLE}: missing {missing or 'nothing'}, unknown {unknown or 'none'}"
            )
        values: dict[str, Any] = {}
        for name in names:
            if name in table:
                values[name] = _field(name, table[name])
        for name in ("turn_rate_deg_s", "target_turn_rate_deg_s", "max_final_bound_m"):
            if values.get(name, 1.0) <= 0:
                raise ScenarioError(f"{GEOMETRIES_TABLE}.{name}: must be > 0, got {values[name]}")
        if values.get("ncv_process_noise", 1.0) <= 0:
            raise ScenarioError(
                f"{GEOMETRIES_TABLE}.ncv_process_noise: must be > 0, got "
                f"{values['ncv_process_noise']}"
            )
        return cls(**values)


OPTIONAL_FIELDS = frozenset(
    {
        "target_motions",
        "turn_scans",
        "target_turn_start_s",
        "target_turn_size_deg",
        "target_turn_rate_deg_s",
        "second_turn_delay_s",
        "max_final_bound_m",
        "ncv_process_noise",
        "target_turn_strata",
    }
)
"""The ``[geometries]`` fields a table may leave out (then: the dataclass's defaults, and
every geometry ``cv`` as before issue 19)."""


def _field(name: str, value: Any) -> Any:
    where = f"{GEOMETRIES_TABLE}.{name}"
    if name == "target_motions":
        ok = isinstance(value, list) and value and all(v in TARGET_MOTIONS for v in value)
        if not ok:
            raise ScenarioError(
                f"{where}: expected a non-empty list of {', '.join(TARGET_MOTIONS)}, got {value!r}"
            )
        return tuple(value)
    if name in ("turn_scans", "target_turn_strata"):
        low = 2 if name == "turn_scans" else 1
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            raise ScenarioError(f"{where}: expected an integer >= {low}, got {value!r}")
        return value
    if name in ("description", "base"):
        if not isinstance(value, str) or not value:
            raise ScenarioError(f"{where}: expected a non-empty string, got {value!r}")
        return value
    if name == "seed":
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise ScenarioError(f"{where}: expected an integer >= 0, got {value!r}")
        return value
    if name in (
        "turn_rate_deg_s",
        "min_range_km",
        "target_turn_rate_deg_s",
        "max_final_bound_m",
        "ncv_process_noise",
    ):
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


def turn_stratum(dist: GeometryDistribution, k: int) -> tuple[tuple[float, float], float] | None:
    """The turn-size interval and side (+1 starboard, -1 port) of geometry *k*'s target
    turn under ``target_turn_strata`` (None: the whole interval, either side at random).

    :param dist: the distribution.
    :param k: a turning geometry's index, >= 1.
    """
    strata = dist.target_turn_strata
    if strata <= 1:
        return None
    j = sum(motion_of(dist, i) == "turn" for i in range(1, k))  # turning geometries before k
    low, high = dist.target_turn_size_deg
    width = (high - low) / strata
    part = j % strata
    side = 1.0 if (j + j // strata) % 2 == 0 else -1.0
    return (low + part * width, low + (part + 1) * width), side


def _with_target_turn(
    geometry: Scenario, dist: GeometryDistribution, rng: np.random.Generator, k: int
) -> Scenario:
    """A ``cv`` draw given one target turn and an ownship turn after it (module doc)."""
    stratum = turn_stratum(dist, k)
    start = _uniform(rng, dist.target_turn_start_s)
    size = _uniform(rng, dist.target_turn_size_deg if stratum is None else stratum[0])
    sign = 1.0 if rng.random() < 0.5 else -1.0  # drawn either way: the later draws stay
    if stratum is not None:
        sign = stratum[1]
    rate = dist.target_turn_rate_deg_s
    target_turn = Turn(start, start + size / rate, sign * rate)
    own_start = target_turn.end_s + _uniform(rng, dist.second_turn_delay_s)
    own_size = _uniform(rng, dist.turn_size_deg)
    own_sign = 1.0 if rng.random() < 0.5 else -1.0
    own_rate = dist.turn_rate_deg_s
    own_turn = Turn(own_start, own_start + own_size / own_rate, own_sign * own_rate)
    description = (
        f"{geometry.description}; target turn {sign * size:+.0f} deg from {start:.0f} s, "
        f"ownship turn {own_sign * own_size:+.0f} deg from {own_start:.0f} s"
    )
    return replace(
        geometry,
        description=description,
        scans=dist.turn_scans,
        ownship=replace(geometry.ownship, turns=(*geometry.ownship.turns, own_turn)),
        target=replace(geometry.target, turns=(target_turn,)),
    )


def _min_range_m(scenario: Scenario) -> float:
    times = scenario.scan_times
    rel = scenario.target.state(times) - scenario.ownship.state(times)
    return float(np.min(np.hypot(rel[:, 0], rel[:, 2])))


def motion_of(dist: GeometryDistribution, k: int) -> str:
    """The target motion of geometry *k* (1-based): the cycle of ``target_motions``.

    :param dist: the distribution.
    :param k: the geometry's index, >= 1.
    """
    return dist.target_motions[(k - 1) % len(dist.target_motions)]


def _draw_geometry(
    base: Scenario, dist: GeometryDistribution, rng: np.random.Generator, k: int
) -> Scenario:
    """Geometry *k*: redrawn until it keeps the minimum range (and, turning, the bound)."""
    motion = motion_of(dist, k)
    for _ in range(MAX_DRAWS_PER_GEOMETRY):
        geometry = _draw_one(base, dist, rng, f"geometry-{k}")
        if motion == "turn":
            geometry = _with_target_turn(geometry, dist, rng, k)
        if _min_range_m(geometry) < 1000.0 * dist.min_range_km:
            continue
        if motion == "ncv":
            return replace(
                geometry,
                truth_process_noise=dist.ncv_process_noise,
                description=f"{geometry.description}; truth q {dist.ncv_process_noise:g}",
            )
        if motion == "turn" and scenario_bound(geometry)[-1] > dist.max_final_bound_m:
            continue
        return geometry
    raise ScenarioError(
        f"{GEOMETRIES_TABLE}: no draw of geometry {k} ({motion}) keeps min_range_km"
        + (" and max_final_bound_m" if motion == "turn" else "")
        + f" in {MAX_DRAWS_PER_GEOMETRY} draws"
    )


def draw_geometries(
    count: int,
    seed: int | None = None,
    path: str | Path | None = None,
    target_turn_rate_deg_s: float | None = None,
) -> list[Scenario]:
    """Draw *count* geometries (``geometry-1`` ...), each with its divergence threshold.

    Geometry ``k`` is drawn by its own generator ``SeedSequence(seed, spawn_key=(k,))``, so
    the first geometries do not change when more are drawn; its target motion is the
    ``target_motions`` cycle's (module doc).  Its divergence threshold is
    ``max(1 km, 5 x its final CRLB)`` (the bound of its own truth: turns, process noise).

    :param count: number of geometries (>= 0).
    :param seed: seed of the draws (default: the table's).
    :param path: preset file (default: the package's).
    :param target_turn_rate_deg_s: the turning targets' rate, deg/s, > 0 (default: the
        table's ``target_turn_rate_deg_s``).  The draws are the same numbers; a turning
        geometry whose bound then exceeds ``max_final_bound_m`` is drawn again, so the
        geometries after it differ.
    :raises ScenarioError: for an invalid table, or when no draw keeps the minimum range (or
        a turning geometry's bound), or for a rate <= 0.
    """
    dist = load_distribution(path)
    if target_turn_rate_deg_s is not None:
        if not target_turn_rate_deg_s > 0.0:
            raise ScenarioError(
                f"target_turn_rate_deg_s: must be > 0, got {target_turn_rate_deg_s!r}"
            )
        dist = replace(dist, target_turn_rate_deg_s=float(target_turn_rate_deg_s))
    base = load_presets(path)[dist.base] if dist.base else None
    if base is None:
        raise ScenarioError(f"{GEOMETRIES_TABLE}.base: unknown preset {dist.base!r}")
    root = dist.seed if seed is None else seed
    out = []
    for k in range(1, count + 1):
        rng = np.random.default_rng(np.random.SeedSequence(root, spawn_key=(k,)))
        geometry = _draw_geometry(base, dist, rng, k)
        final_crlb = float(scenario_bound(geometry)[-1])
        threshold = max(MIN_DIVERGENCE_M, DIVERGENCE_CRLB_FACTOR * final_crlb)
        out.append(replace(geometry, divergence_threshold_m=threshold))
    return out


def speed_mps(speed_kn: float) -> float:
    """Knots to m/s (for the report's geometry table)."""
    return speed_kn * KNOT_MPS

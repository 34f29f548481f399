"""Scenario presets: TOML tables validated into :class:`~ppf_tma.core.scenario.Scenario`.

The package's presets are in ``presets.toml`` beside this module; every assumption is written
next to its value there.  Errors name the table, the field and the value.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any

from ppf_tma.core.filters.config import PriorConfig
from ppf_tma.core.paths import turn_problem
from ppf_tma.core.scenario import Ownship, Scenario, Target, Turn


class ScenarioError(ValueError):
    """A preset is missing a field or has an invalid value."""


_SCENARIO_FIELDS = {
    "description": str,
    "scan_interval_s": float,
    "scans": int,
    "bearing_sigma_deg": float,
    "divergence_threshold_m": float,
    "truth_process_noise": float,
    "ownship": dict,
    "target": dict,
    "filter": dict,
}
_OWNSHIP_FIELDS = {
    "east_m": float,
    "north_m": float,
    "speed_kn": float,
    "course_deg": float,
    "turns": list,
}
_TARGET_FIELDS = {
    "east_m": float,
    "north_m": float,
    "speed_kn": float,
    "course_deg": float,
    "turns": list,
}
_TURN_FIELDS = {"start_s": float, "end_s": float, "rate_deg_s": float, "speed_kn": float}
_OPTIONAL: dict[str, Any] = {"target.turns": [], "turns.speed_kn": None}
"""Fields a table may leave out (``table.field`` -> the value it then has)."""
_FILTER_FIELDS = {
    "prior_range_m": float,
    "prior_range_sigma_m": float,
    "prior_velocity_sigma_mps": float,
    "process_noise": float,
}


def _fields(where: str, table: Any, spec: Mapping[str, type], kind_of: str = "") -> dict[str, Any]:
    """Check that ``table`` has exactly the fields of ``spec`` with the right types.

    :param where: the table's name in errors.
    :param table: the table.
    :param spec: field -> type.
    :param kind_of: the table's kind in :data:`_OPTIONAL` (``target``, ``turns``): the fields
        it may leave out.
    """
    if not isinstance(table, dict):
        raise ScenarioError(f"{where}: expected a table, got {type(table).__name__}")
    unknown = sorted(set(table) - set(spec))
    if unknown:
        raise ScenarioError(f"{where}: unknown field(s) {', '.join(unknown)}")
    out: dict[str, Any] = {}
    for key, kind in spec.items():
        if key not in table and f"{kind_of}.{key}" in _OPTIONAL:
            out[key] = _OPTIONAL[f"{kind_of}.{key}"]
            continue
        if key not in table:
            raise ScenarioError(f"{where}.{key}: missing")
        value = table[key]
        if kind is float and isinstance(value, int | float) and not isinstance(value, bool):
            value = float(value)
            if not math.isfinite(value):
                raise ScenarioError(f"{where}.{key}: must be finite, got {value!r}")
        elif (kind is int and isinstance(value, bool)) or not isinstance(value, kind):
            raise ScenarioError(
                f"{where}.{key}: expected {kind.__name__}, got {type(value).__name__} {value!r}"
            )
        out[key] = value
    return out


def _require(where: str, ok: bool, what: str, value: object) -> None:
    if not ok:
        raise ScenarioError(f"{where}: {what}, got {value!r}")


def scenario_from_table(name: str, table: Any) -> Scenario:
    """Build and validate a scenario from a preset table.

    :param name: preset name.
    :param table: the TOML table.
    :raises ScenarioError: naming the field and the value when anything is wrong.
    """
    f = _fields(name, table, _SCENARIO_FIELDS)
    _require(
        f"{name}.scan_interval_s", f["scan_interval_s"] > 0, "must be > 0", f["scan_interval_s"]
    )
    _require(f"{name}.scans", f["scans"] >= 2, "must be >= 2", f["scans"])
    _require(
        f"{name}.bearing_sigma_deg",
        0 < f["bearing_sigma_deg"] < 180,
        "must be in (0, 180)",
        f["bearing_sigma_deg"],
    )
    _require(
        f"{name}.divergence_threshold_m",
        f["divergence_threshold_m"] > 0,
        "must be > 0",
        f["divergence_threshold_m"],
    )
    _require(
        f"{name}.truth_process_noise",
        f["truth_process_noise"] >= 0,
        "must be >= 0",
        f["truth_process_noise"],
    )
    own = _fields(f"{name}.ownship", f["ownship"], _OWNSHIP_FIELDS)
    _require(f"{name}.ownship.speed_kn", own["speed_kn"] >= 0, "must be >= 0", own["speed_kn"])
    own["turns"] = _turns(f"{name}.ownship", own["turns"])
    tgt = _fields(f"{name}.target", f["target"], _TARGET_FIELDS, "target")
    _require(f"{name}.target.speed_kn", tgt["speed_kn"] >= 0, "must be >= 0", tgt["speed_kn"])
    tgt["turns"] = _turns(f"{name}.target", tgt["turns"])
    flt = _fields(f"{name}.filter", f["filter"], _FILTER_FIELDS)
    for key in _FILTER_FIELDS:
        _require(f"{name}.filter.{key}", flt[key] > 0, "must be > 0", flt[key])
    return Scenario(
        name=name,
        description=f["description"],
        scan_interval_s=f["scan_interval_s"],
        scans=f["scans"],
        bearing_sigma_deg=f["bearing_sigma_deg"],
        divergence_threshold_m=f["divergence_threshold_m"],
        truth_process_noise=f["truth_process_noise"],
        ownship=Ownship(**own),
        target=Target(**tgt),
        prior=PriorConfig(
            range_m=flt["prior_range_m"],
            range_sigma_m=flt["prior_range_sigma_m"],
            bearing_sigma_rad=math.radians(f["bearing_sigma_deg"]),
            velocity_sigma_mps=flt["prior_velocity_sigma_mps"],
        ),
        process_noise=flt["process_noise"],
    )


def _turns(where: str, raw: list[Any]) -> tuple[Turn, ...]:
    """The ``turns`` list of an ownship or target table, validated
    (:func:`~ppf_tma.core.paths.turn_problem`)."""
    turns = tuple(
        Turn(**_fields(f"{where}.turns[{i}]", item, _TURN_FIELDS, "turns"))
        for i, item in enumerate(raw)
    )
    problem = turn_problem(turns)
    if problem is not None:
        raise ScenarioError(f"{where}.{problem}")
    return turns


GEOMETRIES_TABLE = "geometries"
"""The table of a preset file that holds the study's geometry distribution (not a scenario)."""


def read_preset_tables(path: str | Path | None = None) -> dict[str, Any]:
    """The raw tables of a preset file (default: the package's ``presets.toml``).

    :param path: a TOML file of preset tables.
    :raises ScenarioError: for an unreadable file.
    """
    try:
        if path is None:
            text = resources.files("ppf_tma.core").joinpath("presets.toml").read_text()
        else:
            text = Path(path).read_text()
        return tomllib.loads(text)
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ScenarioError(f"cannot read presets {path or 'presets.toml'}: {exc}") from None


def load_presets(path: str | Path | None = None) -> dict[str, Scenario]:
    """Load every scenario of a preset file (default: the package's ``presets.toml``).

    :param path: a TOML file of preset tables.
    :raises ScenarioError: for an unreadable file or an invalid preset.
    """
    data = read_preset_tables(path)
    return {
        name: scenario_from_table(name, table)
        for name, table in data.items()
        if name != GEOMETRIES_TABLE
    }


def load_scenario(name: str = "paper", path: str | Path | None = None) -> Scenario:
    """Load one preset by name.

    :param name: preset name.
    :param path: preset file (default: the package's).
    :raises ScenarioError: for an unknown name or an invalid preset.
    """
    presets = load_presets(path)
    if name not in presets:
        raise ScenarioError(f"unknown scenario preset {name!r}; known: {', '.join(presets)}")
    return presets[name]

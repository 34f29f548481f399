"""Scenarios: ownship and target trajectories, scan times and noise (presets in a TOML file).

Trajectories are exact: the ownship moves at constant speed with constant-rate turns, so its
state can be queried at any time (the simulator publishes odometry between scans).
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from ppf_tma.core.filters.config import FilterConfig, PriorConfig
from ppf_tma.core.models import KNOT_MPS, STATE_DIM, BearingNoise, process_noise_cov

FloatArray = npt.NDArray[np.float64]


class ScenarioError(ValueError):
    """A preset is missing a field or has an invalid value."""


@dataclass(frozen=True)
class Turn:
    """A constant-rate turn.

    :param start_s: start time, s.
    :param end_s: end time, s (> start).
    :param rate_deg_s: turn rate, degrees per second, positive clockwise (starboard).
    """

    start_s: float
    end_s: float
    rate_deg_s: float


@dataclass(frozen=True)
class Ownship:
    """Ownship: constant speed, course changed by constant-rate turns.

    :param east_m: east position at t = 0.
    :param north_m: north position at t = 0.
    :param speed_kn: speed in knots.
    :param course_deg: course at t = 0, degrees clockwise from north.
    :param turns: non-overlapping turns in time order.
    """

    east_m: float
    north_m: float
    speed_kn: float
    course_deg: float
    turns: tuple[Turn, ...] = ()

    def _segments(self) -> list[tuple[float, float, float, float]]:
        """``(t_start, t_end, course_at_start_rad, rate_rad_s)`` covering ``(-inf, inf)``."""
        segments = []
        t, course = -math.inf, math.radians(self.course_deg)
        for turn in self.turns:
            segments.append((t, turn.start_s, course, 0.0))
            rate = math.radians(turn.rate_deg_s)
            segments.append((turn.start_s, turn.end_s, course, rate))
            course += rate * (turn.end_s - turn.start_s)
            t = turn.end_s
        segments.append((t, math.inf, course, 0.0))
        return segments

    def state(self, time_s: npt.ArrayLike) -> FloatArray:
        """Ownship state ``[x, vx, y, vy]`` at the given times, by exact integration.

        Before ``t = 0`` the initial course is extrapolated backwards.

        :param time_s: times ``(...)`` in seconds.
        :returns: states ``(..., 4)``.
        """
        t = np.asarray(time_s, dtype=np.float64)
        speed = self.speed_kn * KNOT_MPS
        east = np.full(t.shape, self.east_m)
        north = np.full(t.shape, self.north_m)
        course = np.full(t.shape, math.radians(self.course_deg))
        for t0, t1, c0, rate in self._segments():
            if math.isinf(t0):  # first leg: from t = 0, extended backwards in time
                elapsed = np.minimum(t, t1)
            else:
                elapsed = np.clip(t, t0, t1) - t0
                course = np.where(t >= t0, c0 + rate * elapsed, course)
            de, dn = _arc(speed, c0, rate, elapsed)
            east += de
            north += dn
        return np.stack([east, speed * np.sin(course), north, speed * np.cos(course)], axis=-1)


def _straight(speed: float, course: float, dt: FloatArray) -> tuple[FloatArray, FloatArray]:
    return speed * math.sin(course) * dt, speed * math.cos(course) * dt


def _arc(
    speed: float, course: float, rate: float, dt: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Displacement after ``dt`` on a constant-rate turn starting on ``course``."""
    if rate == 0.0:
        return _straight(speed, course, dt)
    end = course + rate * dt
    return speed * (np.cos(course) - np.cos(end)) / rate, speed * (
        np.sin(end) - np.sin(course)
    ) / rate


@dataclass(frozen=True)
class Target:
    """A constant-velocity target (the truth of the paper scenario).

    :param east_m: east position at t = 0.
    :param north_m: north position at t = 0.
    :param speed_kn: speed in knots.
    :param course_deg: course, degrees clockwise from north.
    """

    east_m: float
    north_m: float
    speed_kn: float
    course_deg: float

    def state(self, time_s: npt.ArrayLike) -> FloatArray:
        """Target state ``[x, vx, y, vy]`` at the given times (no process noise).

        :param time_s: times ``(...)``.
        :returns: states ``(..., 4)``.
        """
        t = np.asarray(time_s, dtype=np.float64)
        speed = self.speed_kn * KNOT_MPS
        course = math.radians(self.course_deg)
        vx, vy = speed * math.sin(course), speed * math.cos(course)
        return np.stack(
            [
                self.east_m + vx * t,
                np.full(t.shape, vx),
                self.north_m + vy * t,
                np.full(t.shape, vy),
            ],
            axis=-1,
        )


@dataclass(frozen=True)
class Scenario:
    """A TMA scenario: trajectories, scan times, bearing noise and the filters' tuning.

    :param name: preset name.
    :param description: what the scenario is and where it comes from.
    :param scan_interval_s: time between bearings ``T``.
    :param scans: number of bearings, the first at t = 0.
    :param bearing_sigma_deg: bearing noise standard deviation (Gaussian) or scale (Student-t).
    :param divergence_threshold_m: a run diverged when its final position error exceeds this.
    :param truth_process_noise: ``q`` of the truth's motion (0: constant velocity).
    :param ownship: the ownship.
    :param target: the target.
    :param prior: the filters' initialisation.
    :param process_noise: the filters' ``q`` (a tuning value, not the truth's).
    """

    name: str
    description: str
    scan_interval_s: float
    scans: int
    bearing_sigma_deg: float
    divergence_threshold_m: float
    truth_process_noise: float
    ownship: Ownship
    target: Target
    prior: PriorConfig = field(default_factory=PriorConfig)
    process_noise: float = 5e-5

    @property
    def scan_times(self) -> FloatArray:
        """Bearing times ``(K,)``: ``0, T, 2T, ...``."""
        return np.arange(self.scans, dtype=np.float64) * self.scan_interval_s

    @property
    def bearing_sigma_rad(self) -> float:
        """Bearing noise sigma in radians."""
        return math.radians(self.bearing_sigma_deg)

    def noise(self, nu: float = math.inf) -> BearingNoise:
        """The bearing noise with ``nu`` degrees of freedom (``inf``: Gaussian).

        :param nu: Student-t degrees of freedom.
        """
        return BearingNoise(self.bearing_sigma_rad, nu)

    def filter_config(self, particles: int, **kwargs: Any) -> FilterConfig:
        """The filters' configuration for this scenario.

        :param particles: number of particles.
        :param kwargs: other :class:`FilterConfig` fields (e.g. ``ppf``).
        """
        return FilterConfig(
            particles=particles,
            bearing_sigma_rad=self.bearing_sigma_rad,
            process_noise=self.process_noise,
            prior=self.prior,
            **kwargs,
        )

    def target_states(
        self, rng: np.random.Generator | None = None, times: npt.ArrayLike | None = None
    ) -> FloatArray:
        """Absolute target states ``(K, 4)`` at the scan times (or ``times``).

        With ``truth_process_noise > 0`` the truth follows the nearly-constant-velocity model
        with that ``q``, drawn from ``rng`` (required then).

        :param rng: generator for the truth's process noise.
        :param times: times to use instead of the scan times (increasing).
        """
        t = self.scan_times if times is None else np.asarray(times, dtype=np.float64)
        states = self.target.state(t)
        if self.truth_process_noise <= 0.0:
            return states
        if rng is None:
            raise ValueError("a generator is needed for a truth with process noise")
        for k in range(1, t.shape[0]):
            dt = float(t[k] - t[k - 1])
            chol = np.linalg.cholesky(process_noise_cov(dt, self.truth_process_noise))
            prev = states[k - 1]
            states[k] = np.array(
                [prev[0] + dt * prev[1], prev[1], prev[2] + dt * prev[3], prev[3]]
            )
            states[k] += chol @ rng.standard_normal(STATE_DIM)
        return states

    def relative_states(self, target_states: FloatArray) -> FloatArray:
        """Relative states ``target - ownship`` at the scan times.

        :param target_states: ``(..., K, 4)`` absolute target states.
        """
        return target_states - self.ownship.state(self.scan_times)

    def summary(self) -> dict[str, Any]:
        """The scenario as plain data (for JSON output)."""
        return {
            "name": self.name,
            "description": self.description,
            "scan_interval_s": self.scan_interval_s,
            "scans": self.scans,
            "bearing_sigma_deg": self.bearing_sigma_deg,
            "divergence_threshold_m": self.divergence_threshold_m,
            "truth_process_noise": self.truth_process_noise,
            "process_noise": self.process_noise,
            "ownship": {
                "east_m": self.ownship.east_m,
                "north_m": self.ownship.north_m,
                "speed_kn": self.ownship.speed_kn,
                "course_deg": self.ownship.course_deg,
                "turns": [vars(t) for t in self.ownship.turns],
            },
            "target": vars(self.target),
            "prior": vars(self.prior),
        }


# -- presets ---------------------------------------------------------------------------------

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
_TARGET_FIELDS = {"east_m": float, "north_m": float, "speed_kn": float, "course_deg": float}
_TURN_FIELDS = {"start_s": float, "end_s": float, "rate_deg_s": float}
_FILTER_FIELDS = {
    "prior_range_m": float,
    "prior_range_sigma_m": float,
    "prior_velocity_sigma_mps": float,
    "process_noise": float,
}


def _fields(where: str, table: Any, spec: Mapping[str, type]) -> dict[str, Any]:
    """Check that ``table`` has exactly the fields of ``spec`` with the right types."""
    if not isinstance(table, dict):
        raise ScenarioError(f"{where}: expected a table, got {type(table).__name__}")
    unknown = sorted(set(table) - set(spec))
    if unknown:
        raise ScenarioError(f"{where}: unknown field(s) {', '.join(unknown)}")
    out: dict[str, Any] = {}
    for key, kind in spec.items():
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
    turns = []
    last_end = 0.0
    for i, raw in enumerate(own.pop("turns")):
        where = f"{name}.ownship.turns[{i}]"
        turn = Turn(**_fields(where, raw, _TURN_FIELDS))
        _require(
            f"{where}.start_s",
            turn.start_s >= last_end,
            "must be >= 0 and after the previous turn's end",
            turn.start_s,
        )
        _require(f"{where}.end_s", turn.end_s > turn.start_s, "must be > start_s", turn.end_s)
        turns.append(turn)
        last_end = turn.end_s
    tgt = _fields(f"{name}.target", f["target"], _TARGET_FIELDS)
    _require(f"{name}.target.speed_kn", tgt["speed_kn"] >= 0, "must be >= 0", tgt["speed_kn"])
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
        ownship=Ownship(turns=tuple(turns), **own),
        target=Target(**tgt),
        prior=PriorConfig(
            range_m=flt["prior_range_m"],
            range_sigma_m=flt["prior_range_sigma_m"],
            bearing_sigma_rad=math.radians(f["bearing_sigma_deg"]),
            velocity_sigma_mps=flt["prior_velocity_sigma_mps"],
        ),
        process_noise=flt["process_noise"],
    )


def load_presets(path: str | Path | None = None) -> dict[str, Scenario]:
    """Load every scenario of a preset file (default: the package's ``presets.toml``).

    :param path: a TOML file of preset tables.
    :raises ScenarioError: for an unreadable file or an invalid preset.
    """
    try:
        if path is None:
            text = resources.files("ppf_tma.core").joinpath("presets.toml").read_text()
        else:
            text = Path(path).read_text()
        data = tomllib.loads(text)
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ScenarioError(f"cannot read presets {path or 'presets.toml'}: {exc}") from None
    return {name: scenario_from_table(name, table) for name, table in data.items()}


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

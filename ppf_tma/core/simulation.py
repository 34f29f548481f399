"""The simulator's deterministic event stream (ROS-free): odometry, bearings and truth.

The live ``sim`` node and the bag tool ``record-sim`` both iterate :func:`sim_events`, so the
content they publish is identical for a given :class:`SimConfig` (same seed, same numbers).

Contacts
--------
``SimConfig.contacts`` lists the contacts as ``"id"`` or ``"id:preset"``.  Every contact is
seen from the ownship of ``SimConfig.preset``, at that preset's scan times.  Its target is
the target of its own preset (``id:preset``) or of ``SimConfig.preset`` (plain ``id``),
then *varied deterministically by its index* ``i`` in the list: the target's initial
position is rotated about the ownship's initial position by ``i * contact_spread_deg``
(clockwise, degrees) and its course is turned by the same angle.  Contact 0 is therefore
exactly the preset's target; with the default spread of 40 degrees, three contacts on the
``paper`` preset start at bearings of about 80, 120 and 160 degrees, all near 10 km.

Seeds
-----
``root = SeedSequence(seed)``; contact ``i`` owns ``root.spawn(n)[i]`` (spawn key ``(i,)``).
Cycle ``c`` of the scenario (``c > 0`` only when a live node loops) uses the child with
spawn key ``(i, c)``, which in turn has two children: ``(i, c, 0)`` draws the bearing noise
and ``(i, c, 1)`` the truth's process noise (used only when the preset has
``truth_process_noise > 0``).  A contact's numbers therefore do not depend on the other
contacts, nor on the order in which the events are consumed.

Times
-----
Event times are message stamps in seconds: ``start_time_s + cycle * period_s + t`` with
``t`` the scenario time.  At one instant the order is odometry, then truth, then bearings
(contacts in list order), so that a tracker has the ownship state when a bearing arrives.
Odometry comes every ``1 / odom_rate_hz`` s from ``t = 0`` up to and including the last
scan time.  A clock tick is due at every odometry event (``publish_clock``).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ppf_tma.core.models import (
    BearingNoise,
    bearing_of,
    process_noise_cov,
    propagate_cv,
    wrap_angle,
)
from ppf_tma.core.scenario import Scenario, Target, load_presets

NOISES: tuple[str, ...] = ("gaussian", "student-t")
REFERENCES: tuple[str, ...] = ("true_north", "relative")
TRUE_NORTH = 0
"""Bearing reference code: clockwise from true north (as ``ppf_tma_msgs/Bearing``)."""
RELATIVE = 1
"""Bearing reference code: clockwise from the ownship's bow."""

State4 = tuple[float, float, float, float]


def _finite(name: str, value: float, low: float | None = None, strict: bool = False) -> None:
    """Raise ``ValueError`` unless *value* is a finite number above *low*."""
    ok = isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
    if ok and low is not None:
        ok = value > low if strict else value >= low
    if not ok:
        bound = "" if low is None else f" and {'>' if strict else '>='} {low:g}"
        raise ValueError(f"{name} must be a finite number{bound}, got {value!r}")


@dataclass(frozen=True)
class ContactSpec:
    """One simulated contact, parsed from ``"id"`` or ``"id:preset"``.

    :param contact_id: the ``contact_id`` of its bearings.
    :param preset: preset whose target it uses (None: the simulation's preset).
    """

    contact_id: str
    preset: str | None = None

    @classmethod
    def parse(cls, text: str) -> ContactSpec:
        """Parse ``"id"`` or ``"id:preset"``.

        :param text: the contact entry.
        :raises ValueError: for an empty id or preset, or characters outside ``[A-Za-z0-9_-.]``.
        """
        if not isinstance(text, str):
            raise ValueError(f"contacts entry must be a string, got {text!r}")
        contact_id, sep, preset = text.partition(":")
        if not contact_id or not all(ch.isalnum() or ch in "_-." for ch in contact_id):
            raise ValueError(
                f"contacts entry {text!r}: the id must be non-empty and use only letters, "
                "digits, '_', '-' and '.'"
            )
        if sep and not preset:
            raise ValueError(f"contacts entry {text!r}: empty preset after ':'")
        return cls(contact_id, preset or None)


@dataclass(frozen=True)
class SimConfig:
    """Everything that defines a simulation run (the sim node's parameters).

    :param preset: scenario preset of the ownship, scan times and default target.
    :param contacts: contact entries, ``"id"`` or ``"id:preset"`` (see the module doc).
    :param noise: ``gaussian`` or ``student-t``.
    :param nu: Student-t degrees of freedom (> 0; used when ``noise`` is ``student-t``).
    :param sigma_deg: bearing noise sigma/scale in degrees; None: the preset's.
    :param seed: seed of every random number (>= 0).
    :param odom_rate_hz: ownship odometry rate, Hz (scenario time).
    :param publish_clock: whether the node publishes ``/clock``.
    :param world_frame: frame of the odometry and truth poses (ENU).
    :param ownship_frame: child frame of the ownship odometry.
    :param bearing_reference: ``true_north`` or ``relative`` (to the ownship's bow).
    :param contact_spread_deg: rotation between consecutive contacts' targets, degrees.
    :param start_time_s: stamp of scenario time 0, seconds (> 0).
    :param loop_gap_s: scenario seconds between the end of a cycle and the next (loop).
    :param time_scale: scenario seconds per wall second (live node only).
    :param loop: restart at the end instead of stopping (live node only).
    :param presets_file: preset file (None: the package's ``presets.toml``).
    """

    preset: str = "paper"
    contacts: tuple[str, ...] = ("target",)
    noise: str = "gaussian"
    nu: float = 3.0
    sigma_deg: float | None = None
    seed: int = 0
    odom_rate_hz: float = 1.0
    publish_clock: bool = False
    world_frame: str = "map"
    ownship_frame: str = "base_link"
    bearing_reference: str = "true_north"
    contact_spread_deg: float = 40.0
    start_time_s: float = 1.0e9
    loop_gap_s: float = 600.0
    time_scale: float = 1.0
    loop: bool = False
    presets_file: str | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.contacts, tuple) or not self.contacts:
            raise ValueError(f"contacts must be a non-empty tuple, got {self.contacts!r}")
        ids = [ContactSpec.parse(c).contact_id for c in self.contacts]
        if len(set(ids)) != len(ids):
            raise ValueError(f"contacts: duplicate contact ids in {list(self.contacts)!r}")
        if self.noise not in NOISES:
            raise ValueError(f"noise must be one of {NOISES}, got {self.noise!r}")
        _finite("nu", self.nu, 0.0, strict=True)
        if self.sigma_deg is not None:
            _finite("sigma_deg", self.sigma_deg, 0.0, strict=True)
            if self.sigma_deg >= 180.0:
                raise ValueError(f"sigma_deg must be < 180, got {self.sigma_deg!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"seed must be an integer >= 0, got {self.seed!r}")
        _finite("odom_rate_hz", self.odom_rate_hz, 0.0, strict=True)
        if self.odom_rate_hz > 1000.0:
            raise ValueError(f"odom_rate_hz must be <= 1000, got {self.odom_rate_hz!r}")
        for name in ("world_frame", "ownship_frame"):
            if not isinstance(getattr(self, name), str) or not getattr(self, name):
                raise ValueError(f"{name} must be a non-empty string, got {getattr(self, name)!r}")
        if self.bearing_reference not in REFERENCES:
            raise ValueError(
                f"bearing_reference must be one of {REFERENCES}, got {self.bearing_reference!r}"
            )
        _finite("contact_spread_deg", self.contact_spread_deg)
        _finite("start_time_s", self.start_time_s, 0.0, strict=True)
        _finite("loop_gap_s", self.loop_gap_s, 0.0, strict=True)
        _finite("time_scale", self.time_scale, 0.0, strict=True)

    @property
    def contact_specs(self) -> tuple[ContactSpec, ...]:
        """The parsed contacts."""
        return tuple(ContactSpec.parse(c) for c in self.contacts)

    @property
    def contact_ids(self) -> tuple[str, ...]:
        """The contact ids, in list order."""
        return tuple(c.contact_id for c in self.contact_specs)


@dataclass(frozen=True)
class OdometryEvent:
    """The ownship's state at one instant.

    :param time_s: stamp, s.
    :param ownship: ``[x, vx, y, vy]`` in the world frame (ENU metres, m/s).
    :param heading_rad: heading, nautical (clockwise from true north), radians.
    """

    time_s: float
    ownship: State4
    heading_rad: float


@dataclass(frozen=True)
class BearingEvent:
    """One bearing measurement.

    :param time_s: stamp (time of the measurement), s.
    :param contact_id: contact measured.
    :param bearing_rad: noisy bearing, radians, clockwise from north or from the bow.
    :param sigma_rad: the noise's sigma (Gaussian) or scale (Student-t), radians.
    :param reference: :data:`TRUE_NORTH` or :data:`RELATIVE`.
    """

    time_s: float
    contact_id: str
    bearing_rad: float
    sigma_rad: float
    reference: int


@dataclass(frozen=True)
class TruthEvent:
    """The true state of one contact at a scan time.

    :param time_s: stamp, s.
    :param contact_id: the contact.
    :param state: absolute target state ``[x, vx, y, vy]`` (ENU metres, m/s).
    """

    time_s: float
    contact_id: str
    state: State4


SimEvent = OdometryEvent | BearingEvent | TruthEvent


def _as_state(row: np.ndarray) -> State4:
    return (float(row[0]), float(row[1]), float(row[2]), float(row[3]))


class Simulation:
    """The scenario objects behind a :class:`SimConfig` (presets loaded and validated).

    :param config: the simulation's configuration.
    :raises ValueError: for an unknown preset (also a contact's).
    """

    def __init__(self, config: SimConfig) -> None:
        self.config = config
        presets = load_presets(Path(config.presets_file) if config.presets_file else None)
        if config.preset not in presets:
            raise ValueError(f"preset: unknown {config.preset!r}; known: {', '.join(presets)}")
        self.scenario: Scenario = presets[config.preset]
        self.targets: dict[str, Target] = {}
        self.scenarios: dict[str, Scenario] = {}
        for index, spec in enumerate(config.contact_specs):
            name = spec.preset or config.preset
            if name not in presets:
                raise ValueError(
                    f"contacts: unknown preset {name!r} for {spec.contact_id!r}; "
                    f"known: {', '.join(presets)}"
                )
            self.scenarios[spec.contact_id] = presets[name]
            self.targets[spec.contact_id] = self._varied_target(
                presets[name].target, index * config.contact_spread_deg
            )
        sigma_deg = (
            config.sigma_deg if config.sigma_deg is not None else (self.scenario.bearing_sigma_deg)
        )
        nu = math.inf if config.noise == "gaussian" else config.nu
        self.noise = BearingNoise(math.radians(sigma_deg), nu)

    def _varied_target(self, target: Target, angle_deg: float) -> Target:
        """Rotate the target's start about the ownship's start, and its course, clockwise."""
        if angle_deg == 0.0:
            return target
        own = self.scenario.ownship
        de, dn = target.east_m - own.east_m, target.north_m - own.north_m
        a = math.radians(angle_deg)
        east = own.east_m + de * math.cos(a) + dn * math.sin(a)
        north = own.north_m - de * math.sin(a) + dn * math.cos(a)
        course = (target.course_deg + angle_deg) % 360.0
        return Target(east_m=east, north_m=north, speed_kn=target.speed_kn, course_deg=course)

    @property
    def duration_s(self) -> float:
        """Scenario time of the last scan."""
        return float(self.scenario.scan_times[-1])

    @property
    def period_s(self) -> float:
        """Stamp offset between two loop cycles: duration plus ``loop_gap_s``."""
        return self.duration_s + self.config.loop_gap_s

    def odometry_times(self) -> np.ndarray:
        """Scenario times of the odometry events, from 0 to the last scan time included."""
        step = 1.0 / self.config.odom_rate_hz
        count = math.floor(self.duration_s / step + 1e-9) + 1
        times = np.arange(count) * step
        if self.duration_s - times[-1] > 1e-9:
            times = np.append(times, self.duration_s)
        return times

    def contact_truth_and_bearings(self, index: int, cycle: int) -> tuple[np.ndarray, np.ndarray]:
        """True target states ``(K, 4)`` and bearings ``(K,)`` of contact *index* in *cycle*.

        :param index: position of the contact in ``contacts``.
        :param cycle: loop cycle (0 for a single run).
        """
        spec = self.config.contact_specs[index]
        seq = np.random.SeedSequence(self.config.seed, spawn_key=(index, cycle))
        noise_seq, truth_seq = seq.spawn(2)
        times = self.scenario.scan_times
        scenario = self.scenarios[spec.contact_id]
        target = self.targets[spec.contact_id]
        states = target.state(times)
        if scenario.truth_process_noise > 0.0:
            states = _with_process_noise(
                states, times, scenario.truth_process_noise, np.random.default_rng(truth_seq)
            )
        own = self.scenario.ownship.state(times)
        true_bearings = bearing_of(states - own)
        noisy = wrap_angle(
            true_bearings + self.noise.sample(np.random.default_rng(noise_seq), times.shape)
        )
        if self.config.bearing_reference == "relative":
            noisy = wrap_angle(noisy - np.arctan2(own[:, 1], own[:, 3]))
        return states, noisy

    def events(self, cycle: int = 0) -> Iterator[SimEvent]:
        """The time-ordered events of one cycle (see the module doc for the order).

        :param cycle: loop cycle, >= 0.
        """
        if cycle < 0:
            raise ValueError(f"cycle must be >= 0, got {cycle!r}")
        offset = self.config.start_time_s + cycle * self.period_s
        keyed: list[tuple[float, int, int, SimEvent]] = []
        odom_t = self.odometry_times()
        own = self.scenario.ownship.state(odom_t)
        for t, row in zip(odom_t, own, strict=True):
            heading = float(wrap_angle(math.atan2(row[1], row[3])))
            keyed.append(
                (float(t), 0, 0, OdometryEvent(offset + float(t), _as_state(row), heading))
            )
        scan_t = self.scenario.scan_times
        reference = RELATIVE if self.config.bearing_reference == "relative" else TRUE_NORTH
        for index, contact_id in enumerate(self.config.contact_ids):
            states, bearings = self.contact_truth_and_bearings(index, cycle)
            for t, state, z in zip(scan_t, states, bearings, strict=True):
                stamp = offset + float(t)
                keyed.append((float(t), 1, index, TruthEvent(stamp, contact_id, _as_state(state))))
                keyed.append(
                    (
                        float(t),
                        2,
                        index,
                        BearingEvent(stamp, contact_id, float(z), self.noise.sigma_rad, reference),
                    )
                )
        keyed.sort(key=lambda item: item[:3])
        for item in keyed:
            yield item[3]


def _with_process_noise(
    states: np.ndarray, times: np.ndarray, q: float, rng: np.random.Generator
) -> np.ndarray:
    """A nearly-constant-velocity truth with intensity *q*, started from ``states[0]``."""
    out = np.array(states, dtype=np.float64)
    for k in range(1, times.shape[0]):
        dt = float(times[k] - times[k - 1])
        chol = np.linalg.cholesky(process_noise_cov(dt, q))
        out[k] = propagate_cv(out[k - 1], dt) + chol @ rng.standard_normal(4)
    return out


def sim_events(config: SimConfig, cycle: int = 0) -> Iterator[SimEvent]:
    """The simulator's events for *config*, in time order (odometry, truth, bearings).

    :param config: the simulation.
    :param cycle: loop cycle (stamps shifted by ``cycle`` periods, fresh noise).
    :returns: an iterator of :class:`OdometryEvent`, :class:`TruthEvent` and
        :class:`BearingEvent`.
    """
    return Simulation(config).events(cycle)

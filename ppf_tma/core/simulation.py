"""The simulator's deterministic event stream (ROS-free): odometry, bearings and truth.

The live ``sim`` node and the bag tool ``record-sim`` both iterate :func:`sim_events`, so the
content they publish is identical for a given :class:`~ppf_tma.core.sim_config.SimConfig`
(same seed, same numbers).  The truth and the bearings of every contact come from
:func:`ppf_tma.core.runs.simulate_contact`, the same simulation as the Monte Carlo runs'.

Contacts
--------
``SimConfig.contacts`` lists the contacts as ``"id"`` or ``"id:preset"``.  Every contact is
seen from the ownship of ``SimConfig.preset``, at that preset's scan times.  Its target is
the target of its own preset (``id:preset``) or of ``SimConfig.preset`` (plain ``id``),
with the turns of ``SimConfig.target_turns`` instead of the preset's when that is given,
then *varied deterministically by its index* ``i`` in the list: the target's initial
position is rotated about the ownship's initial position by ``i * contact_spread_deg``
(clockwise, degrees) and its course is turned by the same angle (its turns, if any, keep
their times and rates, so the whole path is rotated).  Contact 0 is therefore
exactly the preset's target; with the default spread of 40 degrees, three contacts on the
``paper`` preset start at bearings of about 80, 120 and 160 degrees, all near 10 km.

Seeds
-----
Contact ``i`` of ``n`` in loop cycle ``c`` is Monte Carlo run ``c * n + i`` of ``seed``
(:func:`ppf_tma.core.runs.run_seed`): in the first cycle, contact ``i`` has exactly the
truth and bearing noise of the Monte Carlo's run ``i`` with the same seed and noise (and its
bearings are identical when its target is the preset's, as contact 0's always is).  A
contact's numbers in a cycle do not depend on the order in which the events are consumed.

Times
-----
Event times are message stamps in seconds: ``origin + cycle * period_s + t`` with ``t`` the
scenario time and ``origin = SimConfig.stamp_origin_s``.  At one instant the order is
odometry, then truth, then bearings (contacts in list order), so that a tracker has the
ownship state when a bearing arrives.  Odometry comes every ``1 / odom_rate_hz`` s from
``t = 0`` up to and including the last scan time.  A clock tick is due at every odometry event
(``publish_clock``).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Iterator
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ppf_tma.core.conical import array_axes
from ppf_tma.core.models import CONICAL, RELATIVE, TRUE_NORTH, BearingNoise, wrap_angle
from ppf_tma.core.presets import load_presets
from ppf_tma.core.runs import run_seed, simulate_contact
from ppf_tma.core.scenario import Ownship, Scenario, Target
from ppf_tma.core.sim_config import SimConfig

State4 = tuple[float, float, float, float]
REFERENCE_CODES = {"true_north": TRUE_NORTH, "relative": RELATIVE, "conical": CONICAL}
"""The ``Bearing.reference`` code of each ``bearing_reference``."""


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
        self.ownship: Ownship = self.scenario.ownship
        """The ownship the events follow: the preset's, or a leg flown from ``advise_at_s``
        (:meth:`with_ownship`)."""
        if config.ownship_mode == "advised" and not 0.0 < config.advise_at_s < self.duration_s:
            raise ValueError(
                f"advise_at_s must be in (0, {self.duration_s:g}) s, the scenario's scans, "
                f"got {config.advise_at_s!r}"
            )
        self.targets: dict[str, Target] = {}
        self.scenarios: dict[str, Scenario] = {}
        turns = config.turns()
        for index, spec in enumerate(config.contact_specs):
            name = spec.preset or config.preset
            if name not in presets:
                raise ValueError(
                    f"contacts: unknown preset {name!r} for {spec.contact_id!r}; "
                    f"known: {', '.join(presets)}"
                )
            self.scenarios[spec.contact_id] = presets[name]
            target = presets[name].target
            if turns is not None:
                target = replace(target, turns=turns)
            self.targets[spec.contact_id] = self._varied_target(
                target, index * config.contact_spread_deg
            )
        sigma_deg = config.sigma_deg or self.scenario.bearing_sigma_deg
        self.noise = BearingNoise.named(
            config.noise,
            math.radians(sigma_deg),
            config.nu,
            config.outlier_fraction,
            config.detection_probability,
        )

    def _varied_target(self, target: Target, angle_deg: float) -> Target:
        """Rotate the target's start about the ownship's start, and its course, clockwise."""
        if angle_deg == 0.0:
            return target
        own = self.scenario.ownship  # the preset's start (an advised ownship starts there)
        de, dn = target.east_m - own.east_m, target.north_m - own.north_m
        a = math.radians(angle_deg)
        east = own.east_m + de * math.cos(a) + dn * math.sin(a)
        north = own.north_m - de * math.sin(a) + dn * math.cos(a)
        course = (target.course_deg + angle_deg) % 360.0
        return replace(target, east_m=east, north_m=north, course_deg=course)

    def with_ownship(self, ownship: Ownship) -> Simulation:
        """The same simulation with another ownship (the contacts, their seeds and noise
        unchanged: a run's noise draws do not depend on the geometry, so bearings before the
        ownship's paths part are the same).

        :param ownship: the ownship.
        """
        other = copy.copy(self)
        other.ownship = ownship
        return other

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
        """True target states ``(K, 4)`` and bearings ``(K,)`` of contact *index* in *cycle*
        (:meth:`contact_scans` without the detections).

        :param index: position of the contact in ``contacts``.
        :param cycle: loop cycle (0 for a single run).
        """
        truth, bearings, _ = self.contact_scans(index, cycle)
        return truth, bearings

    def contact_scans(self, index: int, cycle: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """True states ``(K, 4)``, bearings ``(K,)`` and detections ``(K,)`` of a contact.

        The contact is Monte Carlo run ``cycle * len(contacts) + index`` of the seed (see the
        module doc); bearings are relative to the bow when ``bearing_reference`` says so, or a
        towed array's cone angles about the ownship's heading (``conical``,
        :mod:`ppf_tma.core.conical`: the same noise draws, in the direction cosine); a scan
        whose detection is False publishes no bearing.

        :param index: position of the contact in ``contacts``.
        :param cycle: loop cycle (0 for a single run).
        """
        spec = self.config.contact_specs[index]
        run = cycle * len(self.config.contacts) + index
        axis = None
        if self.config.bearing_reference == "conical":
            axis = array_axes(self.scenario.ownship.state(self.scenario.scan_times))
        contact = simulate_contact(
            self.ownship,
            self.targets[spec.contact_id],
            self.scenario.scan_times,
            self.noise,
            run_seed(self.config.seed, run),
            self.scenarios[spec.contact_id].truth_process_noise,
            axis,
        )
        noisy = contact.bearings
        if self.config.bearing_reference == "relative":
            own = contact.ownship
            noisy = wrap_angle(noisy - np.arctan2(own[:, 1], own[:, 3]))
        return contact.truth, noisy, contact.detected

    def events(self, cycle: int = 0, after_s: float = -math.inf) -> Iterator[SimEvent]:
        """The time-ordered events of one cycle (see the module doc for the order).

        :param cycle: loop cycle, >= 0.
        :param after_s: only the events after this scenario time, s.
        """
        if cycle < 0:
            raise ValueError(f"cycle must be >= 0, got {cycle!r}")
        offset = self.config.stamp_origin_s + cycle * self.period_s
        keyed: list[tuple[float, int, int, SimEvent]] = []
        odom_t = self.odometry_times()
        own = self.ownship.state(odom_t)
        for t, row in zip(odom_t, own, strict=True):
            heading = float(wrap_angle(math.atan2(row[1], row[3])))
            keyed.append(
                (float(t), 0, 0, OdometryEvent(offset + float(t), _as_state(row), heading))
            )
        scan_t = self.scenario.scan_times
        reference = REFERENCE_CODES[self.config.bearing_reference]
        for index, contact_id in enumerate(self.config.contact_ids):
            states, bearings, detected = self.contact_scans(index, cycle)
            for t, state, z, seen in zip(scan_t, states, bearings, detected, strict=True):
                stamp = offset + float(t)
                keyed.append((float(t), 1, index, TruthEvent(stamp, contact_id, _as_state(state))))
                if not seen:
                    continue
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
            if item[0] > after_s:
                yield item[3]


def sim_events(config: SimConfig, cycle: int = 0) -> Iterator[SimEvent]:
    """The simulator's events for *config*, in time order (odometry, truth, bearings).

    :param config: the simulation.
    :param cycle: loop cycle (stamps shifted by ``cycle`` periods, fresh noise).
    :returns: an iterator of :class:`OdometryEvent`, :class:`TruthEvent` and
        :class:`BearingEvent`.
    """
    return Simulation(config).events(cycle)

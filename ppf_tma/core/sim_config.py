"""The simulator's configuration: which contacts, which noise, which seed, which frames.

Each field is declared once (:mod:`ppf_tma.core.settings`); the ``sim`` node's parameters,
``config/sim.yaml`` and the docs/ros.md table are generated from these declarations together with
the node-only settings of :mod:`ppf_tma.interface.params.sim`.
"""

from __future__ import annotations

from dataclasses import dataclass

from ppf_tma.core.datum import GeoPoint
from ppf_tma.core.models import BEARING_NOISES, GAUSSIAN_NOISE, MAX_SEED
from ppf_tma.core.paths import Turn, turn_problem
from ppf_tma.core.settings import check_settings, setting

NOISES: tuple[str, ...] = BEARING_NOISES
"""Bearing noise models of the simulator (``contaminated``: Gaussian with a fraction of
spurious bearings uniform on the circle; :meth:`~ppf_tma.core.models.BearingNoise.named`)."""
REFERENCE_NAMES: tuple[str, ...] = ("true_north", "relative", "conical")
"""Names of the bearing references (codes :data:`ppf_tma.core.models.TRUE_NORTH`,
:data:`~ppf_tma.core.models.RELATIVE` and :data:`~ppf_tma.core.models.CONICAL`: a towed
line array along the ownship's heading, :mod:`ppf_tma.core.conical`)."""
OWNSHIP_MODES: tuple[str, ...] = ("preset", "advised")
"""How the simulated ownship moves: the preset's path, or the preset's until ``advise_at_s``
and then the leg the leg advice ranks best (:mod:`ppf_tma.core.advice`)."""
DEFAULT_EPOCH_S = 1.0e9
"""Stamp of scenario time 0 when ``start_time_s`` is 0 offline (2001-09-09 01:46:40 UTC); the
live node uses the wall clock instead."""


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
    """Everything that defines a simulation (see each field's description)."""

    preset: str = setting(
        "paper", "Scenario preset (ownship, scan times, target).", read_only=True, non_empty=True
    )
    contacts: tuple[str, ...] = setting(
        ("target",),
        "Contacts, 'id' or 'id:preset'; contact i's target is rotated by i*contact_spread_deg.",
        read_only=True,
        non_empty=True,
    )
    noise: str = setting(GAUSSIAN_NOISE, "Bearing noise.", choices=NOISES, read_only=True)
    nu: float = setting(3.0, "Student-t degrees of freedom.", low=1e-3, high=1e6, read_only=True)
    outlier_fraction: float = setting(
        0.05,
        "Contaminated noise: probability that a bearing is spurious, uniform on the circle.",
        low=0.0,
        high=1.0,
        read_only=True,
    )
    detection_probability: float = setting(
        1.0,
        "Probability that a scan has a bearing (a missed scan publishes none; the first "
        "scan always has one).",
        low=0.01,
        high=1.0,
        read_only=True,
    )
    sigma_deg: float = setting(
        0.0,
        "Bearing noise sigma (scale for Student-t), degrees; 0: the preset's.",
        low=0.0,
        high=179.0,
        read_only=True,
    )
    seed: int = setting(0, "Seed of every random number.", low=0, high=MAX_SEED, read_only=True)
    odom_rate_hz: float = setting(
        1.0, "Ownship odometry rate (scenario time), Hz.", low=1e-3, high=1000.0, read_only=True
    )
    publish_clock: bool = setting(False, "Publish /clock (scenario stamps).", read_only=True)
    world_frame: str = setting(
        "map", "Frame of odometry and truth poses (ENU).", read_only=True, non_empty=True
    )
    datum: str = setting(
        "",
        "Publish ownship/fix (sensor_msgs/NavSatFix, WGS84) with each odometry sample, the "
        "world frame's origin at this 'LAT, LON[, ALT]' (degrees north and east; m); empty: "
        "no fixes.",
        read_only=True,
    )
    publish_odometry: bool = setting(
        True,
        "Publish ownship/odom (false with a datum: an ownship known by its fixes only, as "
        "with a GPS and no odometry).",
        read_only=True,
    )
    ownship_frame: str = setting(
        "base_link", "Child frame of ownship/odom.", read_only=True, non_empty=True
    )
    bearing_reference: str = setting(
        "true_north",
        "Reference of the published bearings (conical: a towed line array along the "
        "ownship's heading, cone angles in [0, pi] with the noise in their cosine; sigma is "
        "the broadside one).",
        choices=REFERENCE_NAMES,
        read_only=True,
    )
    contact_spread_deg: float = setting(
        40.0,
        "Rotation between consecutive contacts' targets, degrees.",
        low=-360.0,
        high=360.0,
        read_only=True,
    )
    start_time_s: float = setting(
        0.0,
        "Stamp of scenario time 0, s; 0: the wall clock at start-up (whole seconds) in the "
        "node, 1e9 s offline (bags).",
        low=0.0,
        high=1e11,
        read_only=True,
    )
    loop_gap_s: float = setting(
        600.0,
        "Scenario seconds between two loop cycles (more than the tracker's contact_timeout "
        "makes it drop the old tracks).",
        low=1e-3,
        high=1e7,
        read_only=True,
    )
    time_scale: float = setting(
        1.0, "Scenario seconds per wall second (changeable at run time).", low=1e-3, high=1e4
    )
    loop: bool = setting(
        False, "Restart the scenario at its end instead of exiting.", read_only=True
    )
    presets_file: str = setting("", "Preset TOML file; empty: the package's.", read_only=True)
    ownship_mode: str = setting(
        "preset",
        "Ownship path: the preset's, or (advised) the preset's until advise_at_s, then the "
        "best leg of the leg advice (the tracker's ~/advise_leg, or the sim's own; "
        "docs/ros.md#leg-advice).",
        choices=OWNSHIP_MODES,
        read_only=True,
    )
    advise_at_s: float = setting(
        600.0,
        "Scenario time the advised ownship asks for its leg and starts it, s (ownship_mode "
        "advised; within the preset's scans).",
        low=0.0,
        high=1e7,
        read_only=True,
    )
    advise_horizon_s: float = setting(
        0.0,
        "Horizon of the advised legs, s; 0: to the preset's last scan.",
        low=0.0,
        high=1e7,
        read_only=True,
    )
    advise_turn_rate_deg_s: float = setting(
        0.5, "Turn rate of the advised legs, deg/s.", low=1e-3, high=30.0, read_only=True
    )
    advise_courses: int = setting(
        12,
        "Courses of the advised legs' grid (0, 360/n, ... degrees).",
        low=1,
        high=360,
        read_only=True,
    )
    target_turns: tuple[float, ...] = setting(
        (),
        "Turns of every contact's target instead of its preset's: flat start_s, end_s, "
        "rate_deg_s triples in time order (s, s, deg/s; positive = starboard), e.g. "
        "[2400.0, 2520.0, 0.5]; empty: the presets' own turns.",
        low=-1e7,
        high=1e7,
        read_only=True,
        items=float,
    )

    def __post_init__(self) -> None:
        check_settings(self)
        if GeoPoint.parse(self.datum) is None and not self.publish_odometry:
            raise ValueError("publish_odometry is false and datum is empty: no ownship at all")
        ids = [ContactSpec.parse(c).contact_id for c in self.contacts]
        if len(set(ids)) != len(ids):
            raise ValueError(f"contacts: duplicate contact ids in {list(self.contacts)!r}")
        self.turns()  # checks target_turns

    def turns(self) -> tuple[Turn, ...] | None:
        """The turns of ``target_turns`` (None when it is empty: the presets' turns).

        :raises ValueError: for a length that is not a multiple of 3 or an invalid turn,
            naming ``target_turns``, the triple and the value.
        """
        flat = self.target_turns
        if not flat:
            return None
        if len(flat) % 3:
            raise ValueError(
                f"target_turns must hold start_s, end_s, rate_deg_s triples: {len(flat)} "
                f"values is not a multiple of 3, got {list(flat)!r}"
            )
        turns = tuple(Turn(*flat[i : i + 3]) for i in range(0, len(flat), 3))
        problem = turn_problem(turns)
        if problem is not None:  # "turns[i].field: why" -> "target_turns triple i, field: why"
            where, _, why = problem.partition(": ")
            index, _, name = where.removeprefix("turns[").partition("].")
            raise ValueError(f"target_turns triple {index}, {name}: {why}")
        return turns

    @property
    def contact_specs(self) -> tuple[ContactSpec, ...]:
        """The parsed contacts."""
        return tuple(ContactSpec.parse(c) for c in self.contacts)

    @property
    def contact_ids(self) -> tuple[str, ...]:
        """The contact ids, in list order."""
        return tuple(c.contact_id for c in self.contact_specs)

    @property
    def datum_point(self) -> GeoPoint | None:
        """The parsed :attr:`datum` (None: no fixes)."""
        return GeoPoint.parse(self.datum)

    @property
    def stamp_origin_s(self) -> float:
        """The stamp of scenario time 0: ``start_time_s``, or :data:`DEFAULT_EPOCH_S` for 0."""
        return self.start_time_s if self.start_time_s > 0.0 else DEFAULT_EPOCH_S

"""A Monte Carlo cell: what is run (:class:`CellSpec`; what came out is in
:mod:`ppf_tma.core.cell_results`).

A cell is one filter (with its likelihood, innovation gate, particle count and PPF variant)
under one bearing noise (Gaussian, Student-t, contaminated, with or without missed scans) on
one scenario.  Its result keeps every run's errors, so every figure of a report (divergence,
RMS against the CRLB, NEES) is computed from the same arrays, each with its interval.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
from dataclasses import dataclass
from typing import Any

from ppf_tma.core.ambiguity_rule import (
    DEFAULT_MIN_TURN_DEG,
    DEFAULT_THRESHOLD_NATS,
    AmbiguityConfig,
)
from ppf_tma.core.filters import FILTERS, FilterConfig, LegOptions, MLEOptions, ppf_variant
from ppf_tma.core.filters.config import (
    DEFAULT_LIKELIHOOD,
    GATE_GUARD,
    GATE_MAX_CONSECUTIVE,
    STUDENT_T_NU,
    VB_ITERATIONS,
    flat_options,
)
from ppf_tma.core.initiation import check_init_scans
from ppf_tma.core.models import BearingNoise
from ppf_tma.core.noise import likelihood_suffix, likelihood_type
from ppf_tma.core.scenario import Scenario

PARTICLE_FILTERS = ("pf", "ppf")
"""The filters whose cost grows with the particle count."""
GATED_FILTERS = ("ekf", "mpekf", "rpekf", "ukf", "imm")
"""The filters with an innovation gate (the Kalman filters)."""
KALMAN_WORK = 200
"""Relative cost of one run of a Kalman filter, in particles (for scheduling only)."""
MLE_WORK = 400
"""Relative cost of one run of the batch estimator ``mle``, in particles (measured on the
paper scenario: 0.08-0.12 ms of CPU per run-step in a chunk of 50 runs, what a PF of about
400 particles costs)."""
MLE_MEMORY = 250
"""Working memory of one run of ``mle`` in particles (``BYTES_PER_PARTICLE_RUN`` each): its
history and the temporaries of three starts over 49 scans, about 40 kB."""
NOT_FILTER_FIELDS = frozenset(
    {"nu", "outlier_fraction", "detection_probability", "run_offset", "alias", "bearings"}
)
"""The :class:`CellSpec` fields of the noise and the runs, not of the filter."""
BEARING_KINDS: tuple[str, ...] = ("true", "conical", "conical-known")
"""What a cell's filter is given (:mod:`ppf_tma.core.conical_runs`): true bearings, a towed
array's cone angles with the left/right ambiguity, or the same with the side known."""
CONICAL_WORK = 10
"""A conical cell's run costs about this many runs of the batched cell (its runs are one
filter each)."""
BOOTSTRAP_SEED = 20_191_213
"""Root seed of the bootstrap intervals (each cell's generator is keyed by the cell)."""


@dataclass(frozen=True)
class CellSpec:
    """One cell: a filter under a noise.

    :param filter: a filter name of :data:`ppf_tma.core.filters.FILTERS`.
    :param particles: number of particles (>= 1 for ``pf``/``ppf``; 0 for a Kalman filter).
    :param nu: Student-t degrees of freedom of the bearing noise (``inf``: Gaussian).
    :param ppf_variant: named PPF variant (ignored by the other filters).
    :param likelihood: bearing likelihood of the filter (``gaussian``, ``student-t``,
        ``huber``; the Kalman filters' robust updates).
    :param likelihood_nu: degrees of freedom of the ``student-t`` likelihood.
    :param outlier_fraction: probability of a spurious bearing, uniform on the circle.
    :param detection_probability: probability that a scan has a bearing.
    :param run_offset: the cell's run ``r`` is run ``run_offset + r`` of the study's seed.
    :param gate_sigma: the Kalman filters' innovation gate in standard deviations (0: off).
    :param gate_max_consecutive: gated scans in a row before the gate's guard takes the next
        bearing (0: a hard gate).
    :param gate_guard: how the guard takes that bearing, ``inflate`` or ``restart``.
    :param vb_iterations: variational-Bayes iterations of the Kalman ``student-t`` update.
    :param init_scans: bearings the track is initiated from (:mod:`ppf_tma.core.initiation`;
        1: the filter's own initialisation on the first bearing).
    :param regularise: the particle filters' shrinkage kernel after each resampling
        (``FilterConfig.regularise``; ignored by the other filters).
    :param mle_window_scans: ``mle``'s options, each the field of :class:`MLEOptions` it is
        named after (``mle_window_s``: ``MLEOptions.window_s``), with its default; likewise
        ``mle_restarts``, ``mle_iterations``, ``mle_window_s``, ``mle_restart_s``,
        ``mle_restart_converged_s``, ``mle_covariance``, ``mle_fold_noise``.
    :param leg_threshold: the leg-change options, each the field of :class:`LegOptions` it is
        named after, with its default (``leg_threshold`` 0: no detection); likewise
        ``leg_min_scans``, ``leg_test_s``, ``leg_search_s``, ``leg_turn_rate_deg_s``,
        ``leg_test_nu``.
    :param alias: the cell's label instead of the one its options make (``default``: the
        tracker's default configuration resolved into this cell); empty: none.
    :param bearings: what the filter is given, one of :data:`BEARING_KINDS` (a data
        condition, like the noise).
    :param ambiguity_threshold: ``conical`` cells: the log likelihood ratio, nats, that
        resolves the ambiguity (:mod:`ppf_tma.core.ambiguity_rule`).
    :param ambiguity_min_turn_deg: ``conical`` cells: the axis turn, degrees, needed before.
    """

    filter: str
    particles: int
    nu: float = math.inf
    ppf_variant: str = "default"
    likelihood: str = DEFAULT_LIKELIHOOD
    likelihood_nu: float = STUDENT_T_NU
    outlier_fraction: float = 0.0
    detection_probability: float = 1.0
    run_offset: int = 0
    gate_sigma: float = 0.0
    gate_max_consecutive: int = GATE_MAX_CONSECUTIVE
    gate_guard: str = GATE_GUARD
    vb_iterations: int = VB_ITERATIONS
    init_scans: int = 1
    regularise: bool = False
    mle_window_scans: int = MLEOptions.window_scans
    mle_restarts: int = MLEOptions.restarts
    mle_iterations: int = MLEOptions.iterations
    mle_window_s: float = MLEOptions.window_s
    mle_restart_s: float = MLEOptions.restart_s
    mle_restart_converged_s: float = MLEOptions.restart_converged_s
    mle_covariance: str = MLEOptions.covariance
    mle_fold_noise: float = MLEOptions.fold_noise
    leg_threshold: float = LegOptions.threshold
    leg_min_scans: int = LegOptions.min_scans
    leg_test_s: float = LegOptions.test_s
    leg_search_s: float = LegOptions.search_s
    leg_turn_rate_deg_s: float = LegOptions.turn_rate_deg_s
    leg_test_nu: float = LegOptions.test_nu
    alias: str = ""
    bearings: str = "true"
    ambiguity_threshold: float = DEFAULT_THRESHOLD_NATS
    ambiguity_min_turn_deg: float = DEFAULT_MIN_TURN_DEG

    def __post_init__(self) -> None:
        if self.bearings not in BEARING_KINDS:
            raise ValueError(
                f"bearings must be one of {', '.join(BEARING_KINDS)}, got {self.bearings!r}"
            )
        self.ambiguity_config()
        if self.filter not in FILTERS:
            raise ValueError(f"filter must be one of {sorted(FILTERS)}, got {self.filter!r}")
        low = 1 if self.filter in PARTICLE_FILTERS else 0
        if isinstance(self.particles, bool) or self.particles < low:
            raise ValueError(f"particles must be >= {low}, got {self.particles!r}")
        if math.isnan(self.nu) or self.nu <= 0:
            raise ValueError(f"nu must be > 0 or inf, got {self.nu!r}")
        likelihood_type(self.likelihood)
        if self.run_offset < 0:
            raise ValueError(f"run_offset must be >= 0, got {self.run_offset!r}")
        ppf_variant(self.ppf_variant)
        self.filter_config(None)  # the gate's and the robust update's settings
        check_init_scans(self.init_scans)
        BearingNoise(1.0, self.nu, self.outlier_fraction, self.detection_probability)

    @property
    def conical(self) -> bool:
        """Whether the filter is given a towed array's cone angles."""
        return self.bearings != "true"

    def ambiguity_config(self) -> AmbiguityConfig:
        """When a ``conical`` cell's pairs resolve."""
        return AmbiguityConfig(self.ambiguity_threshold, math.radians(self.ambiguity_min_turn_deg))

    @property
    def is_particle_filter(self) -> bool:
        """Whether the filter's cost grows with the particles."""
        return self.filter in PARTICLE_FILTERS

    @property
    def label(self) -> str:
        """The filter's label ``{filter}[variant]+{likelihood}``, then one suffix per option
        away from its default, each `` name=value``: `` gate={G}`` when the gate is on,
        `` guard={how}:{K}`` when its guard is not the default one (`` guard=off`` for a hard
        gate), `` init={M}``, `` reg=on`` for a regularised particle filter, `` legs={H}``
        when leg changes are detected, `` legrate={R}`` for an assumed turn rate between legs
        away from its default, `` legnu={NU}`` for the leg-change test's loss away from its
        default, ``mle``'s
        `` window={S}`` away from its default: ``ekf``, ``pf+student-t``, ``ppf[alg1]``,
        ``ekf+huber gate=4 init=5``, ``ukf gate=3 guard=inflate:5``, ``mle+student-t
        legs=16``, ...; or the cell's :attr:`alias`."""
        if self.alias:
            return self.alias
        label = self.filter
        if self.filter == "ppf" and self.ppf_variant != "default":
            label = f"ppf[{self.ppf_variant}]"
        label += likelihood_suffix(self.likelihood)
        return label + "".join(f" {name}={value}" for name, value in self.label_options())

    def filter_options(self) -> dict[str, Any]:
        """What the cell runs, noise and runs aside: ``filter``, ``particles``, ``likelihood``,
        ``init_scans``, ... (every field of the filter's side, a new one included)."""
        values = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        return {k: v for k, v in values.items() if k not in NOT_FILTER_FIELDS}

    def label_options(self) -> list[tuple[str, object]]:
        """The `` name=value`` suffixes of :attr:`label`, in order (add an option here)."""
        options: list[tuple[str, object]] = []
        if self.gates:
            options.append(("gate", f"{self.gate_sigma:g}"))
            if self.gate_max_consecutive == 0:
                options.append(("guard", "off"))
            elif (self.gate_guard, self.gate_max_consecutive) != (
                GATE_GUARD,
                GATE_MAX_CONSECUTIVE,
            ):
                options.append(("guard", f"{self.gate_guard}:{self.gate_max_consecutive}"))
        if self.init_scans > 1:
            options.append(("init", self.init_scans))
        if self.regularise and self.is_particle_filter:
            options.append(("reg", "on"))
        if self.ambiguity_threshold != DEFAULT_THRESHOLD_NATS:
            options.append(("lr", f"{self.ambiguity_threshold:g}"))
        if self.ambiguity_min_turn_deg != DEFAULT_MIN_TURN_DEG:
            options.append(("turn", f"{self.ambiguity_min_turn_deg:g}"))
        if self.leg_threshold > 0.0:
            options.append(("legs", f"{self.leg_threshold:g}"))
        if self.leg_turn_rate_deg_s != LegOptions.turn_rate_deg_s:
            options.append(("legrate", f"{self.leg_turn_rate_deg_s:g}"))
        if self.leg_test_nu != LegOptions.test_nu:
            options.append(("legnu", f"{self.leg_test_nu:g}"))
        if self.filter == "mle" and self.mle_window_s != MLEOptions.window_s:
            options.append(("window", f"{self.mle_window_s:g}"))
        return options

    def computed(self) -> CellSpec:
        """The cell as far as its numbers go: the label's alias dropped, and the settings its
        filter does not have at their defaults: the gate's when it does not gate, the
        shrinkage kernel's when it is no particle filter (the shipped tracker's ``mle`` has
        ``gate_sigma`` 4 and ``regularise`` on, and computes what ``mle`` computes without
        them), so two cells that compute the same numbers are equal
        (:func:`~ppf_tma.core.montecarlo.twin_cells`)."""
        ignored: dict[str, Any] = {}
        if not self.gates:
            ignored.update(
                gate_sigma=0.0, gate_max_consecutive=GATE_MAX_CONSECUTIVE, gate_guard=GATE_GUARD
            )
        if not self.is_particle_filter:
            ignored["regularise"] = False
        return dataclasses.replace(self, alias="", **ignored)

    @property
    def gates(self) -> bool:
        """Whether the filter gates its innovations (a Kalman filter with a gate)."""
        return self.gate_sigma > 0.0 and self.filter in GATED_FILTERS

    @property
    def noise_label(self) -> str:
        """The noise's label: ``gaussian``, ``student-t ν=3``, ``contaminated 5%``, ...
        (with `` pd=0.8`` when scans are missed)."""
        text = "gaussian" if math.isinf(self.nu) else f"student-t ν={self.nu:g}"
        if self.outlier_fraction > 0.0:
            core = "" if math.isinf(self.nu) else f" (t ν={self.nu:g})"
            text = f"contaminated {100 * self.outlier_fraction:g}%{core}"
        if self.detection_probability < 1.0:
            text += f" pd={self.detection_probability:g}"
        if self.conical:
            text += f" {self.bearings}"
        return text

    @property
    def memory_particles(self) -> int:
        """Particles that size a chunk's memory (a Kalman bank counts as one)."""
        if self.filter == "mle":
            return MLE_MEMORY
        return self.particles if self.is_particle_filter else 1

    @property
    def work_per_run(self) -> int:
        """Relative cost of one run, for scheduling."""
        if self.filter == "mle":
            work = MLE_WORK
        else:
            work = self.particles if self.is_particle_filter else KALMAN_WORK
        return work * (CONICAL_WORK if self.conical else 1)

    def noise(self, scenario: Scenario) -> BearingNoise:
        """The bearing noise of this cell on *scenario* (its sigma).

        :param scenario: the scenario.
        """
        return BearingNoise(
            scenario.bearing_sigma_rad, self.nu, self.outlier_fraction, self.detection_probability
        )

    def filter_config(self, scenario: Scenario | None) -> FilterConfig:
        """The filter's configuration on *scenario*.

        :param scenario: the scenario (sigma, q, prior); None: the defaults (to check the
            cell's own settings).
        """
        settings: dict[str, Any] = {
            "ppf": ppf_variant(self.ppf_variant),
            "likelihood": self.likelihood,
            "likelihood_nu": self.likelihood_nu,
            "gate_sigma": self.gate_sigma,
            "gate_max_consecutive": self.gate_max_consecutive,
            "gate_guard": self.gate_guard,
            "vb_iterations": self.vb_iterations,
            "regularise": self.regularise,
            "mle": flat_options(MLEOptions, self, "mle_"),
            "legs": flat_options(LegOptions, self, "leg_"),
        }
        if scenario is None:
            return FilterConfig(particles=max(self.particles, 1), **settings)
        return scenario.filter_config(max(self.particles, 1), **settings)

    def key(self) -> tuple[int, ...]:
        """A stable key of the cell (for its bootstrap generator)."""
        text = repr((self.label, self.particles, self.noise_label, self.run_offset))
        digest = hashlib.sha256(text.encode()).digest()
        return tuple(int.from_bytes(digest[i : i + 4], "little") for i in range(0, 16, 4))

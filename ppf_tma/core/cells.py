"""A Monte Carlo cell: what is run (:class:`CellSpec`) and what came out (:class:`CellResult`).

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

import numpy as np
import numpy.typing as npt

from ppf_tma.core.crlb import noise_bound, scenario_bound
from ppf_tma.core.filters import FILTERS, FilterConfig, ppf_variant
from ppf_tma.core.filters.config import (
    GATE_GUARD,
    GATE_MAX_CONSECUTIVE,
    LIKELIHOODS,
    VB_ITERATIONS,
)
from ppf_tma.core.initiation import check_init_scans
from ppf_tma.core.metrics import diverged, rms
from ppf_tma.core.models import BearingNoise
from ppf_tma.core.scenario import Scenario
from ppf_tma.core.statistics import bootstrap_interval, wilson_interval

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

PARTICLE_FILTERS = ("pf", "ppf")
"""The filters whose cost grows with the particle count."""
GATED_FILTERS = ("ekf", "mpekf", "rpekf", "ukf")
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
    {"nu", "outlier_fraction", "detection_probability", "run_offset", "alias"}
)
"""The :class:`CellSpec` fields of the noise and the runs, not of the filter."""
BOOTSTRAP_SEED = 20_191_213
"""Root seed of the bootstrap intervals (each cell's generator is keyed by the cell)."""


def _nu_value(nu: float) -> float | str:
    return "inf" if math.isinf(nu) else nu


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
    :param alias: the cell's label instead of the one its options make (``default``: the
        tracker's default configuration resolved into this cell); empty: none.
    """

    filter: str
    particles: int
    nu: float = math.inf
    ppf_variant: str = "default"
    likelihood: str = "gaussian"
    likelihood_nu: float = 3.0
    outlier_fraction: float = 0.0
    detection_probability: float = 1.0
    run_offset: int = 0
    gate_sigma: float = 0.0
    gate_max_consecutive: int = GATE_MAX_CONSECUTIVE
    gate_guard: str = GATE_GUARD
    vb_iterations: int = VB_ITERATIONS
    init_scans: int = 1
    alias: str = ""

    def __post_init__(self) -> None:
        if self.filter not in FILTERS:
            raise ValueError(f"filter must be one of {sorted(FILTERS)}, got {self.filter!r}")
        low = 1 if self.filter in PARTICLE_FILTERS else 0
        if isinstance(self.particles, bool) or self.particles < low:
            raise ValueError(f"particles must be >= {low}, got {self.particles!r}")
        if math.isnan(self.nu) or self.nu <= 0:
            raise ValueError(f"nu must be > 0 or inf, got {self.nu!r}")
        if self.likelihood not in LIKELIHOODS:
            raise ValueError(
                f"likelihood must be one of {', '.join(LIKELIHOODS)}, got {self.likelihood!r}"
            )
        if self.run_offset < 0:
            raise ValueError(f"run_offset must be >= 0, got {self.run_offset!r}")
        ppf_variant(self.ppf_variant)
        self.filter_config(None)  # the gate's and the robust update's settings
        check_init_scans(self.init_scans)
        BearingNoise(1.0, self.nu, self.outlier_fraction, self.detection_probability)

    @property
    def is_particle_filter(self) -> bool:
        """Whether the filter's cost grows with the particles."""
        return self.filter in PARTICLE_FILTERS

    @property
    def label(self) -> str:
        """The filter's label ``{filter}[variant]+{likelihood}``, then one suffix per option
        away from its default, each `` name=value``: `` gate={G}`` when the gate is on,
        `` guard={how}:{K}`` when its guard is not the default one (`` guard=off`` for a hard
        gate), `` init={M}``: ``ekf``, ``pf+student-t``, ``ppf[alg1]``,
        ``ekf+huber gate=4 init=5``, ``ukf gate=3 guard=inflate:5``, ...; or the cell's
        :attr:`alias`."""
        if self.alias:
            return self.alias
        label = self.filter
        if self.filter == "ppf" and self.ppf_variant != "default":
            label = f"ppf[{self.ppf_variant}]"
        if self.likelihood != "gaussian":
            label += f"+{self.likelihood}"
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
        return options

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
            return MLE_WORK
        return self.particles if self.is_particle_filter else KALMAN_WORK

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
        }
        if scenario is None:
            return FilterConfig(particles=max(self.particles, 1), **settings)
        return scenario.filter_config(max(self.particles, 1), **settings)

    def key(self) -> tuple[int, ...]:
        """A stable key of the cell (for its bootstrap generator)."""
        text = repr((self.label, self.particles, self.noise_label, self.run_offset))
        digest = hashlib.sha256(text.encode()).digest()
        return tuple(int.from_bytes(digest[i : i + 4], "little") for i in range(0, 16, 4))


@dataclass(frozen=True)
class ChunkOutput:
    """What one chunk of runs gives back.

    :param errors_m: position errors of the estimate ``(R, K)``.
    :param map_errors_m: position errors of the MAP estimate ``(R, K)``.
    :param nees: NEES of the estimate ``(R, K)`` (NaN when not computed).
    :param filter_seconds: wall time inside the filter's steps.
    :param seconds: wall time of the chunk (simulation, filter, metrics).
    :param gated_scans: scans whose bearing the innovation gate refused, per run ``(R,)``
        (None: zeros).
    """

    errors_m: FloatArray
    map_errors_m: FloatArray
    nees: FloatArray
    filter_seconds: float
    seconds: float
    gated_scans: IntArray | None = None


@dataclass
class CellResult:
    """Every run of one cell, and the figures computed from them.

    :param spec: the cell.
    :param errors_m: position error per run and scan ``(R, K)`` of the filter's estimate.
    :param map_errors_m: the same for the MAP estimate ``(R, K)``.
    :param threshold_m: divergence threshold (final error above it: diverged).
    :param nees: NEES per run and scan ``(R, K)`` (NaN when not computed).
    :param crlb_m: the RMS position CRLB per scan ``(K,)`` of the noise that made the
        cell's bearings (:func:`~ppf_tma.core.crlb.noise_bound`), or None.
    :param seconds: wall time spent on this cell's chunks (summed over workers).
    :param filter_seconds: of which inside the filter's steps.
    :param gated_scans: scans whose bearing the innovation gate refused, per run ``(R,)``.
    :param gaussian_crlb_m: the Gaussian-sigma bound per scan ``(K,)``
        (:func:`~ppf_tma.core.crlb.scenario_bound`), or None.
    """

    spec: CellSpec
    errors_m: FloatArray
    map_errors_m: FloatArray
    threshold_m: float
    nees: FloatArray | None = None
    crlb_m: FloatArray | None = None
    seconds: float = 0.0
    filter_seconds: float = 0.0
    gated_scans: IntArray | None = None
    gaussian_crlb_m: FloatArray | None = None

    @classmethod
    def empty(
        cls, spec: CellSpec, runs: int, scenario: Scenario, threshold_m: float | None = None
    ) -> CellResult:
        """A result to fill chunk by chunk (:meth:`store`).

        :param spec: the cell.
        :param runs: runs of the cell.
        :param scenario: its scenario (scans, divergence threshold, the CRLB of the cell's
            noise and the Gaussian one).
        :param threshold_m: divergence threshold (default: the scenario's).
        """
        shape = (runs, scenario.scans)
        return cls(
            spec,
            np.full(shape, math.nan),
            np.full(shape, math.nan),
            scenario.divergence_threshold_m if threshold_m is None else threshold_m,
            np.full(shape, math.nan),
            noise_bound(scenario, spec.noise(scenario)),
            gated_scans=np.zeros(runs, dtype=np.int64),
            gaussian_crlb_m=scenario_bound(scenario),
        )

    def store(self, rows: tuple[int, ...], output: ChunkOutput) -> None:
        """Put a chunk's output into its rows.

        :param rows: the chunk's runs.
        :param output: what it gave back.
        """
        index = list(rows)
        self.errors_m[index], self.map_errors_m[index] = output.errors_m, output.map_errors_m
        if self.nees is not None:
            self.nees[index] = output.nees
        if self.gated_scans is not None and output.gated_scans is not None:
            self.gated_scans[index] = output.gated_scans
        self.seconds += output.seconds
        self.filter_seconds += output.filter_seconds

    @property
    def runs(self) -> int:
        """Number of runs."""
        return int(self.errors_m.shape[0])

    @property
    def final_error_m(self) -> FloatArray:
        """Final position error per run ``(R,)``."""
        return self.errors_m[:, -1]

    @property
    def diverged(self) -> npt.NDArray[np.bool_]:
        """Divergence flag per run."""
        return diverged(self.final_error_m, self.threshold_m)

    @property
    def divergence_pct(self) -> float:
        """Percentage of divergent runs."""
        return 100.0 * float(np.mean(self.diverged))

    @property
    def rms_m(self) -> FloatArray:
        """RMS position error per scan over all runs ``(K,)``."""
        return rms(self.errors_m)

    @property
    def gated_total(self) -> int:
        """Scans of all runs whose bearing the gate refused."""
        return 0 if self.gated_scans is None else int(self.gated_scans.sum())

    @property
    def map_divergence_pct(self) -> float:
        """Percentage of runs whose MAP estimate ends more than the threshold away."""
        return 100.0 * float(np.mean(diverged(self.map_errors_m[:, -1], self.threshold_m)))

    def summary(self, detail: bool = False) -> dict[str, Any]:
        """The cell as JSON-ready data (``nu = inf`` written as ``"inf"``).

        :param detail: add the intervals, the RMS over the last third, the NEES and the
            timings (:meth:`details`).
        """
        converged = ~self.diverged
        final = self.final_error_m
        out: dict[str, Any] = {
            "filter": self.spec.label,
            "particles": self.spec.particles,
            "nu": _nu_value(self.spec.nu),
            "ppf_variant": self.spec.ppf_variant if self.spec.filter == "ppf" else None,
            "likelihood": self.spec.likelihood,
            "init_scans": self.spec.init_scans,
            "outlier_fraction": self.spec.outlier_fraction,
            "detection_probability": self.spec.detection_probability,
            "noise": self.spec.noise_label,
            "runs": self.runs,
            "divergence_pct": self.divergence_pct,
            "final_rms_m": float(rms(final)),
            "final_rms_converged_m": float(rms(final[converged])) if converged.any() else None,
            "rms_m": self.rms_m.tolist(),
            "map_divergence_pct": self.map_divergence_pct,
            "map_final_rms_m": float(rms(self.map_errors_m[:, -1])),
            "map_rms_m": rms(self.map_errors_m).tolist(),
            "seconds": self.seconds,
            "gate_sigma": self.spec.gate_sigma if self.spec.gates else None,
            "gate_max_consecutive": self.spec.gate_max_consecutive if self.spec.gates else None,
            "gate_guard": self.spec.gate_guard if self.spec.gates else None,
            "gated_scans": self.gated_total,
            "gated_pct": 100.0
            * self.gated_total
            / (self.runs * max(self.errors_m.shape[1] - 1, 1)),
            **({"resolved": self.spec.filter_options()} if self.spec.alias else {}),
            "crlb_m": None if self.crlb_m is None else self.crlb_m.tolist(),
            "final_crlb_m": _final(self.crlb_m),
            "final_gaussian_crlb_m": _final(self.gaussian_crlb_m),
        }
        if detail:
            out.update(self.details())
        return out

    def details(self) -> dict[str, Any]:
        """Intervals and consistency figures (see the study report for their meaning)."""
        seq = np.random.SeedSequence(BOOTSTRAP_SEED, spawn_key=self.spec.key())
        rng = np.random.default_rng(seq)
        converged = ~self.diverged
        lo, hi = wilson_interval(int(self.diverged.sum()), self.runs)
        final_crlb = _final(self.crlb_m)
        gaussian = _final(self.gaussian_crlb_m)
        last_third = self.errors_m[:, -max(1, self.errors_m.shape[1] // 3) :]
        good_final = self.final_error_m[converged]
        final_rms = float(rms(self.final_error_m))
        good_rms = float(rms(good_final)) if good_final.size else None
        final_ci = _rms_ci(self.final_error_m, final_crlb, rng)
        good_ci = _rms_ci(good_final, final_crlb, rng)
        out: dict[str, Any] = {
            "threshold_m": self.threshold_m,
            "divergence_ci_pct": [100.0 * lo, 100.0 * hi],
            "final_crlb_m": final_crlb,
            "final_rms_over_crlb": final_rms / final_crlb,
            "final_rms_over_crlb_ci": _over(final_ci, final_crlb),
            "converged_final_rms_over_crlb": (
                good_rms / final_crlb if good_rms is not None else None
            ),
            "converged_final_rms_over_crlb_ci": _over(good_ci, final_crlb),
            "final_gaussian_crlb_m": gaussian,
            "final_rms_over_gaussian_crlb": final_rms / gaussian,
            "final_rms_over_gaussian_crlb_ci": _over(final_ci, gaussian),
            "converged_final_rms_over_gaussian_crlb": (
                good_rms / gaussian if good_rms is not None else None
            ),
            "converged_final_rms_over_gaussian_crlb_ci": _over(good_ci, gaussian),
            "last_third_rms_m": _pooled_rms(last_third[converged]) if converged.any() else None,
            "filter_seconds": self.filter_seconds,
            "ms_per_step": 1e3 * self.filter_seconds / (self.runs * self.errors_m.shape[1]),
            "seconds_per_500_runs": self.seconds * 500.0 / self.runs,
            "diverged_runs": np.flatnonzero(self.diverged).tolist(),
        }
        out.update(self._nees_details(rng))
        # Drawn after the other intervals, so that adding it changed none of them.
        out["last_third_rms_ci_m"] = (
            list(bootstrap_interval(last_third[converged], _pooled_rms, rng))
            if converged.any()
            else None
        )
        return out

    def _nees_details(self, rng: np.random.Generator) -> dict[str, Any]:
        if self.nees is None or np.isnan(self.nees).all():
            return {"nees_mean": None, "nees_ci": None, "nees_converged_mean": None}
        third = max(1, self.nees.shape[1] // 3)
        per_run = np.mean(self.nees[:, -third:], axis=1)
        converged = per_run[~self.diverged]
        return {
            "nees_mean": float(np.mean(per_run)),
            "nees_ci": list(bootstrap_interval(per_run, np.mean, rng)),
            "nees_converged_mean": float(np.mean(converged)) if converged.size else None,
            "nees_converged_ci": list(bootstrap_interval(converged, np.mean, rng))
            if converged.size
            else None,
            "nees_scans": third,
        }


def _pooled_rms(errors_m: FloatArray) -> float:
    """RMS of every error of a ``(runs, scans)`` block (``last_third_rms_m``'s statistic)."""
    return math.sqrt(float(np.mean(errors_m**2)))


def _final(bound_m: FloatArray | None) -> float:
    """The last scan's bound (NaN without one)."""
    return float(bound_m[-1]) if bound_m is not None else math.nan


def _rms_ci(
    errors_m: FloatArray, crlb_m: float, rng: np.random.Generator
) -> tuple[float, float] | None:
    """Bootstrap interval of ``rms(errors)`` (None, drawing nothing, without errors or a
    finite bound to divide it by)."""
    if errors_m.size == 0 or not math.isfinite(crlb_m):
        return None
    return bootstrap_interval(errors_m, lambda e: float(rms(e)), rng)


def _over(interval: tuple[float, float] | None, crlb_m: float) -> list[float] | None:
    """An RMS interval over a bound (None without either)."""
    if interval is None or not math.isfinite(crlb_m):
        return None
    lo, hi = interval
    return [lo / crlb_m, hi / crlb_m]

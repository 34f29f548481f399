"""What a Monte Carlo cell gave back: one chunk of runs (:class:`ChunkOutput`) and every run
of the cell with the figures computed from them (:class:`CellResult`): divergence, RMS against
the CRLB of the cell's noise and the Gaussian one, NEES, each with its interval.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from ppf_tma.core.arrays import FloatArray, IntArray
from ppf_tma.core.cells import BOOTSTRAP_SEED, CellSpec
from ppf_tma.core.crlb import conical_bound, noise_bound, scenario_bound
from ppf_tma.core.metrics import diverged, rms
from ppf_tma.core.scenario import Scenario
from ppf_tma.core.statistics import bootstrap_interval, wilson_interval


def _nu_value(nu: float) -> float | str:
    return "inf" if math.isinf(nu) else nu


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
    :param legs: leg changes the filter accepted, per run ``(R,)`` (None: zeros).
    :param first_leg_scan: the scan whose step accepted each run's first leg change ``(R,)``
        (-1: none; None: all -1).
    """

    errors_m: FloatArray
    map_errors_m: FloatArray
    nees: FloatArray
    filter_seconds: float
    seconds: float
    gated_scans: IntArray | None = None
    legs: IntArray | None = None
    first_leg_scan: IntArray | None = None


@dataclass
class CellResult:
    """Every run of one cell, and the figures computed from them.

    :param spec: the cell.
    :param errors_m: position error per run and scan ``(R, K)`` of the filter's estimate.
    :param map_errors_m: the same for the MAP estimate ``(R, K)``.
    :param threshold_m: divergence threshold (final error above it: diverged).
    :param nees: NEES per run and scan ``(R, K)`` (NaN when not computed).
    :param crlb_m: the RMS position CRLB per scan ``(K,)`` of the noise that made the
        cell's bearings (:func:`~ppf_tma.core.crlb.noise_bound`; a towed array's with its
        side known, :func:`~ppf_tma.core.crlb.conical_bound`), or None.
    :param seconds: wall time spent on this cell's chunks (summed over workers).
    :param filter_seconds: of which inside the filter's steps.
    :param gated_scans: scans whose bearing the innovation gate refused, per run ``(R,)``.
    :param gaussian_crlb_m: the Gaussian-sigma bound per scan ``(K,)``
        (:func:`~ppf_tma.core.crlb.scenario_bound`), or None.
    :param legs: leg changes the filter accepted, per run ``(R,)``.
    :param first_leg_scan: the scan that accepted each run's first leg change ``(R,)``
        (-1: none).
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
    legs: IntArray | None = None
    first_leg_scan: IntArray | None = None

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
            (conical_bound if spec.conical else noise_bound)(scenario, spec.noise(scenario)),
            gated_scans=np.zeros(runs, dtype=np.int64),
            gaussian_crlb_m=scenario_bound(scenario),
            legs=np.zeros(runs, dtype=np.int64),
            first_leg_scan=np.full(runs, -1, dtype=np.int64),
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
        if self.legs is not None and output.legs is not None:
            self.legs[index] = output.legs
        if self.first_leg_scan is not None and output.first_leg_scan is not None:
            self.first_leg_scan[index] = output.first_leg_scan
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
            **self._legs_summary(),
            **({"resolved": self.spec.filter_options()} if self.spec.alias else {}),
            "crlb_m": None if self.crlb_m is None else self.crlb_m.tolist(),
            "final_crlb_m": _final(self.crlb_m),
            "final_gaussian_crlb_m": _final(self.gaussian_crlb_m),
        }
        if detail:
            out.update(self.details())
        return out

    def _legs_summary(self) -> dict[str, Any]:
        """The leg changes: how many per run on average, in how many runs, and the scan that
        accepted each run's first (the runs without one: -1)."""
        legs = np.zeros(self.runs, dtype=np.int64) if self.legs is None else self.legs
        first = self.first_leg_scan
        return {
            "legs_mean": float(np.mean(legs)),
            "leg_change_pct": 100.0 * float(np.mean(legs > 0)),
            "first_leg_scans": None if first is None else first.tolist(),
        }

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
        out.update(self._nees_median_details(rng))  # drawn last, for the same reason
        return out

    @property
    def nees_per_run(self) -> FloatArray | None:
        """Each run's NEES averaged over the last third of the scans ``(R,)`` (the statistic
        every NEES figure of a cell summarises), or None without a NEES."""
        if self.nees is None or np.isnan(self.nees).all():
            return None
        third = max(1, self.nees.shape[1] // 3)
        return np.asarray(np.mean(self.nees[:, -third:], axis=1))

    def nees_summary(self) -> dict[str, float | None]:
        """``nees_mean`` and ``nees_median``: the mean and the median over the runs of
        :attr:`nees_per_run` (None without a NEES).  A consistent filter has both near the
        state dimension 4 (the mean of each run's chi-square(4) values; their median is a
        little below 4, more so the fewer scans the last third holds); the mean is what the
        few runs whose covariance collapsed make it, the median what a typical run's
        covariance says."""
        per_run = self.nees_per_run
        if per_run is None:
            return {"nees_mean": None, "nees_median": None}
        return {"nees_mean": float(np.mean(per_run)), "nees_median": float(np.median(per_run))}

    def _nees_details(self, rng: np.random.Generator) -> dict[str, Any]:
        per_run = self.nees_per_run
        if per_run is None:
            return {
                **self.nees_summary(),
                "nees_ci": None,
                "nees_converged_mean": None,
                "nees_converged_median": None,
            }
        converged = per_run[~self.diverged]
        return {
            **self.nees_summary(),
            "nees_ci": list(bootstrap_interval(per_run, np.mean, rng)),
            "nees_converged_mean": float(np.mean(converged)) if converged.size else None,
            "nees_converged_median": float(np.median(converged)) if converged.size else None,
            "nees_converged_ci": list(bootstrap_interval(converged, np.mean, rng))
            if converged.size
            else None,
            "nees_scans": max(1, self.errors_m.shape[1] // 3),
        }

    def _nees_median_details(self, rng: np.random.Generator) -> dict[str, Any]:
        """The bootstrap interval of the median NEES (a typical run's consistency: the mean
        is dominated by the few runs whose covariance collapsed)."""
        per_run = self.nees_per_run
        if per_run is None:
            return {"nees_median_ci": None}
        return {"nees_median_ci": list(bootstrap_interval(per_run, _median, rng))}


def _median(values: FloatArray) -> float:
    """The median of a sample (the bootstrap's statistic of :attr:`CellResult.nees_median`)."""
    return float(np.median(values))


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

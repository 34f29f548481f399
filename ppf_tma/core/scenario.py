"""Scenarios: ownship and target trajectories, scan times, noise and the filters' tuning.

Trajectories are exact: the ownship and the target are :class:`~ppf_tma.core.paths.Path` objects
(constant course and speed between constant-rate turns, optional speed changes), so their
states can be queried at any time (the simulator publishes odometry between scans).  When the
scenario's truth has process noise, the target's truth is its path plus nearly-constant-
velocity deviations (:func:`with_process_noise`, the one home of that physics).  Presets are
read from TOML by :mod:`ppf_tma.core.presets`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from ppf_tma.core.arrays import FloatArray
from ppf_tma.core.filters.config import FilterConfig, PriorConfig
from ppf_tma.core.models import STATE_DIM, BearingNoise, process_noise_cov, propagate_cv
from ppf_tma.core.paths import Path, Turn

__all__ = [
    "TARGET_MOTIONS",
    "Ownship",
    "Scenario",
    "Target",
    "Turn",
    "ncv_deviations",
    "with_process_noise",
]

TARGET_MOTIONS = ("cv", "turn", "ncv")
"""How a scenario's target moves (:attr:`Scenario.target_motion`): constant velocity, a path
with turns, nearly constant velocity (process noise in the truth)."""


@dataclass(frozen=True)
class Ownship(Path):
    """The ownship: a :class:`~ppf_tma.core.paths.Path` (constant speed and course between
    constant-rate turns, optional speed changes), exact at any time."""


@dataclass(frozen=True)
class Target(Path):
    """A target: a :class:`~ppf_tma.core.paths.Path` like the ownship's (constant velocity
    without turns, the truth of the paper scenario), exact at any time; the scenario's truth
    adds nearly-constant-velocity deviations to it when it has process noise
    (:func:`with_process_noise`)."""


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
    def target_motion(self) -> str:
        """``cv``, ``turn`` (the target's path turns), ``ncv`` (the truth has process noise)
        or ``turn+ncv`` (both): :data:`TARGET_MOTIONS`."""
        motions = [
            name
            for name, present in (
                ("turn", bool(self.target.turns)),
                ("ncv", self.truth_process_noise > 0.0),
            )
            if present
        ]
        return "+".join(motions) or "cv"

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

        With ``truth_process_noise > 0`` the truth is the target's path plus deviations of the
        nearly-constant-velocity model with that ``q`` (:func:`with_process_noise`), drawn
        from ``rng`` (required then).

        :param rng: generator for the truth's process noise.
        :param times: times to use instead of the scan times (increasing).
        """
        t = self.scan_times if times is None else np.asarray(times, dtype=np.float64)
        states = self.target.state(t)
        if self.truth_process_noise <= 0.0:
            return states
        if rng is None:
            raise ValueError("a generator is needed for a truth with process noise")
        return with_process_noise(states, t, self.truth_process_noise, rng)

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
            "target_motion": self.target_motion,
            "process_noise": self.process_noise,
            "ownship": self.ownship.summary(),
            "target": self.target.summary(),
            "prior": vars(self.prior),
        }


def with_process_noise(
    states: npt.ArrayLike, times: npt.ArrayLike, q: float, rng: np.random.Generator
) -> FloatArray:
    """A nearly-constant-velocity truth of intensity *q* about a deterministic path.

    The truth is ``x_k = s_k + d_k``: the path's states ``s_k`` (constant velocity, turns
    and all) plus the deviations of :func:`ncv_deviations`.  On a constant-velocity path this
    is ``x_k = F(T_k) x_{k-1} + v_k`` from ``x_0 = s_0`` (eq. 2 without the ownship term); on
    a turning one the turn is the motion's known input.

    :param states: ``(K, 4)`` states of the path at *times*.
    :param times: ``(K,)`` increasing times, s.
    :param q: process noise intensity, m^2/s^3.
    :param rng: the truth's generator.
    :returns: ``(K, 4)`` states.
    """
    path = np.asarray(states, dtype=np.float64)
    return path + ncv_deviations(times, q, rng, 1)[0]


def ncv_deviations(
    times: npt.ArrayLike, q: float, rng: np.random.Generator, samples: int
) -> FloatArray:
    """Deviations of a nearly-constant-velocity truth from its path, *samples* at once.

    ``d_0 = 0``, ``d_k = F(T_k) d_{k-1} + v_k`` with ``v_k ~ N(0, Q(T_k, q))`` and
    ``T_k = t_k - t_{k-1}``: ``(samples, 4)`` standard normals per step from *rng* (one
    sample draws what :func:`with_process_noise` does).

    :param times: ``(K,)`` increasing times, s.
    :param q: process noise intensity, m^2/s^3.
    :param rng: the generator.
    :param samples: number of independent deviations.
    :returns: ``(samples, K, 4)``.
    """
    t = np.asarray(times, dtype=np.float64)
    out = np.zeros((samples, t.shape[0], STATE_DIM))
    for k in range(1, t.shape[0]):
        dt = float(t[k] - t[k - 1])
        chol = np.linalg.cholesky(process_noise_cov(dt, q))
        normals = rng.standard_normal((samples, STATE_DIM))
        # row by row (not a BLAS product), so a sample's numbers do not depend on the batch
        noise = np.sum(normals[:, None, :] * chol[None, :, :], axis=-1)
        out[:, k] = propagate_cv(out[:, k - 1], dt) + noise
    return out

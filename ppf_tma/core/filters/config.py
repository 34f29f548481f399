"""Frozen configuration of the filters (paper Section 5 defaults)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

Sampling = Literal["gaussian", "max_entropy"]
EstimateKind = Literal["map", "mean"]
SAMPLINGS: tuple[str, ...] = ("gaussian", "max_entropy")
ESTIMATES: tuple[str, ...] = ("map", "mean")


def _positive(name: str, value: float) -> None:
    if not isinstance(value, int | float) or not math.isfinite(value) or value <= 0.0:
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")


@dataclass(frozen=True)
class PriorConfig:
    """Initialisation from the first bearing (Section 5, eq. 13).

    :param range_m: prior range ``R̄`` (10 km).
    :param range_sigma_m: prior range standard deviation ``sigma_R`` (3.5 km).
    :param bearing_sigma_rad: bearing standard deviation of the prior ``sigma`` (1 degree).
    :param velocity_sigma_mps: prior standard deviation of each velocity component (2 m/s).
    """

    range_m: float = 10_000.0
    range_sigma_m: float = 3_500.0
    bearing_sigma_rad: float = math.radians(1.0)
    velocity_sigma_mps: float = 2.0

    def __post_init__(self) -> None:
        _positive("prior range_m", self.range_m)
        _positive("prior range_sigma_m", self.range_sigma_m)
        _positive("prior bearing_sigma_rad", self.bearing_sigma_rad)
        _positive("prior velocity_sigma_mps", self.velocity_sigma_mps)


@dataclass(frozen=True)
class PPFOptions:
    """Readings of Algorithm 1 that the paper leaves open.

    :param transition_weighting: multiply the weight by ``phi(x_k | x_{k-1})`` of the sampled
        process noise (Alg. 1 line 6, literal reading).  It adds ``-chi^2_4 / 2`` of noise per
        scan to the log-weights; off by default (see the report's measurements).
    :param init_sampling: draw the initial particles from the Gaussian ``N(mu, P_1)`` or from
        ``P*`` of the prior possibility (Alg. 1 line 1, literal).
    :param prediction_sampling: draw the process noise from ``N(0, Q)`` or from ``P*`` of the
        transition possibility (Alg. 1 line 5).  With ``Q`` in metres the two coincide whenever
        ``int N̄(0, Q) <= 1``.
    :param estimate: ``map`` is the particle of largest weight (Alg. 1 line 9-10); ``mean``
        is the mean under the water-poured probabilities.
    """

    transition_weighting: bool = False
    init_sampling: Sampling = "gaussian"
    prediction_sampling: Sampling = "gaussian"
    estimate: EstimateKind = "mean"

    def __post_init__(self) -> None:
        if self.init_sampling not in SAMPLINGS:
            raise ValueError(
                f"init_sampling must be one of {SAMPLINGS}, got {self.init_sampling!r}"
            )
        if self.prediction_sampling not in SAMPLINGS:
            raise ValueError(
                f"prediction_sampling must be one of {SAMPLINGS}, got {self.prediction_sampling!r}"
            )
        if self.estimate not in ESTIMATES:
            raise ValueError(f"estimate must be one of {ESTIMATES}, got {self.estimate!r}")


PPF_VARIANTS: dict[str, PPFOptions] = {
    "default": PPFOptions(),
    "map": PPFOptions(estimate="map"),
    "transition": PPFOptions(transition_weighting=True),
    "max_entropy_init": PPFOptions(init_sampling="max_entropy"),
    "alg1": PPFOptions(
        transition_weighting=True,
        init_sampling="max_entropy",
        prediction_sampling="max_entropy",
        estimate="map",
    ),
}
"""Named PPF variants: ``default`` is the measured choice, ``alg1`` the literal Algorithm 1,
the others change one option of ``default``."""


def ppf_variant(name: str) -> PPFOptions:
    """Look up a named PPF variant.

    :param name: one of :data:`PPF_VARIANTS`.
    :raises ValueError: for an unknown name.
    """
    try:
        return PPF_VARIANTS[name]
    except KeyError:
        raise ValueError(
            f"unknown PPF variant {name!r}; choose one of {sorted(PPF_VARIANTS)}"
        ) from None


@dataclass(frozen=True)
class FilterConfig:
    """Configuration shared by the PPF and the PF.

    :param particles: number of particles ``N`` (>= 1).
    :param bearing_sigma_rad: bearing noise ``sigma`` of the likelihood (1 degree).
    :param process_noise: ``q`` of the filter's ``Q`` in m^2/s^3 (a tuning value).
    :param prior: initialisation from the first bearing.
    :param ppf: options of the PPF (ignored by the PF).
    """

    particles: int = 5000
    bearing_sigma_rad: float = math.radians(1.0)
    process_noise: float = 5e-5
    prior: PriorConfig = field(default_factory=PriorConfig)
    ppf: PPFOptions = field(default_factory=PPFOptions)

    def __post_init__(self) -> None:
        if isinstance(self.particles, bool) or not isinstance(self.particles, int):
            raise ValueError(f"particles must be an integer >= 1, got {self.particles!r}")
        if self.particles < 1:
            raise ValueError(f"particles must be an integer >= 1, got {self.particles!r}")
        _positive("bearing_sigma_rad", self.bearing_sigma_rad)
        _positive("process_noise", self.process_noise)

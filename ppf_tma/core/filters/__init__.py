"""Filters for TMA: the possibility particle filter, the standard PF and the Kalman-family
baselines (Cartesian EKF, modified-polar EKF, range-parameterised EKF bank, UKF, the
interacting-multiple-model filter of a quiet and a manoeuvre model) and the batch
maximum-likelihood estimator, all with the :class:`BearingFilter` contract."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal, overload

import numpy as np

from ppf_tma.core.filters.base import BearingFilter
from ppf_tma.core.filters.config import (
    PPF_VARIANTS,
    FilterConfig,
    IMMOptions,
    LegOptions,
    MLEOptions,
    PPFOptions,
    PriorConfig,
    RangeBankOptions,
    UKFOptions,
    ppf_variant,
)
from ppf_tma.core.filters.ekf import ExtendedKalmanFilter
from ppf_tma.core.filters.imm import InteractingMultipleModelFilter
from ppf_tma.core.filters.kalman_base import KalmanFilterBase
from ppf_tma.core.filters.mle import MaximumLikelihoodFilter
from ppf_tma.core.filters.moments import Estimate, check_detections, prior_moments
from ppf_tma.core.filters.mpekf import ModifiedPolarEKF
from ppf_tma.core.filters.particle_base import ParticleFilterBase
from ppf_tma.core.filters.pf import ParticleFilter
from ppf_tma.core.filters.ppf import PossibilityParticleFilter
from ppf_tma.core.filters.rpekf import RangeParameterisedEKF
from ppf_tma.core.filters.ukf import UnscentedKalmanFilter

FILTERS: dict[str, type[BearingFilter]] = {
    "ppf": PossibilityParticleFilter,
    "pf": ParticleFilter,
    "ekf": ExtendedKalmanFilter,
    "mpekf": ModifiedPolarEKF,
    "rpekf": RangeParameterisedEKF,
    "ukf": UnscentedKalmanFilter,
    "imm": InteractingMultipleModelFilter,
    "mle": MaximumLikelihoodFilter,
}
"""Every filter by name."""

Generators = np.random.Generator | Sequence[np.random.Generator]


@overload
def make_filter(
    name: Literal["ppf", "pf"], config: FilterConfig, rng: Generators
) -> ParticleFilterBase: ...


@overload
def make_filter(
    name: Literal["ekf", "mpekf", "rpekf", "ukf", "imm"], config: FilterConfig, rng: Generators
) -> KalmanFilterBase: ...


@overload
def make_filter(
    name: Literal["mle"], config: FilterConfig, rng: Generators
) -> MaximumLikelihoodFilter: ...


@overload
def make_filter(name: str, config: FilterConfig, rng: Generators) -> BearingFilter: ...


def make_filter(name: str, config: FilterConfig, rng: Generators) -> BearingFilter:
    """Create a filter by name (a literal name gives the precise type).

    :param name: one of :data:`FILTERS`: ``ppf``, ``pf``, ``ekf``, ``mpekf``, ``rpekf``,
        ``ukf``, ``imm``, ``mle``.
    :param config: its configuration.
    :param rng: one generator or one per run (their number fixes the runs ``R``).
    :raises ValueError: for an unknown name.
    """
    try:
        cls = FILTERS[name]
    except KeyError:
        raise ValueError(f"unknown filter {name!r}; choose one of {sorted(FILTERS)}") from None
    return cls(config, rng)


__all__ = [
    "FILTERS",
    "PPF_VARIANTS",
    "BearingFilter",
    "Estimate",
    "ExtendedKalmanFilter",
    "FilterConfig",
    "IMMOptions",
    "InteractingMultipleModelFilter",
    "KalmanFilterBase",
    "LegOptions",
    "MLEOptions",
    "MaximumLikelihoodFilter",
    "ModifiedPolarEKF",
    "PPFOptions",
    "ParticleFilter",
    "ParticleFilterBase",
    "PossibilityParticleFilter",
    "PriorConfig",
    "RangeBankOptions",
    "RangeParameterisedEKF",
    "UKFOptions",
    "UnscentedKalmanFilter",
    "check_detections",
    "make_filter",
    "ppf_variant",
    "prior_moments",
]

"""Particle filters for TMA: the possibility particle filter and the standard PF."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ppf_tma.core.filters.base import Estimate, ParticleFilterBase, prior_moments
from ppf_tma.core.filters.config import (
    PPF_VARIANTS,
    FilterConfig,
    PPFOptions,
    PriorConfig,
    ppf_variant,
)
from ppf_tma.core.filters.pf import ParticleFilter
from ppf_tma.core.filters.ppf import PossibilityParticleFilter

FILTERS: dict[str, type[ParticleFilterBase]] = {
    "ppf": PossibilityParticleFilter,
    "pf": ParticleFilter,
}


def make_filter(
    name: str, config: FilterConfig, rng: np.random.Generator | Sequence[np.random.Generator]
) -> ParticleFilterBase:
    """Create a filter by name.

    :param name: ``ppf`` or ``pf``.
    :param config: its configuration.
    :param rng: one generator or one per run.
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
    "Estimate",
    "FilterConfig",
    "PPFOptions",
    "ParticleFilter",
    "ParticleFilterBase",
    "PossibilityParticleFilter",
    "PriorConfig",
    "make_filter",
    "ppf_variant",
    "prior_moments",
]

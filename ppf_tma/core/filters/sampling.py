"""How the particle filters draw their standardised noise: from ``N(0, I)`` (``gaussian``)
or, for the PPF's literal reading of Algorithm 1 (lines 1 and 5), from ``P*`` of the Gaussian
possibility of a covariance (``max_entropy``,
:class:`~ppf_tma.core.possibility.MaxEntropyGaussian`).

Each way is one object of :data:`SAMPLINGS_BY_NAME`, which ``PPFOptions.init_sampling`` and
``prediction_sampling`` name (and the tracker's parameters of those names offer); a filter asks
the object, it compares no names.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from ppf_tma.core.arrays import FloatArray
from ppf_tma.core.possibility import MaxEntropyGaussian

Generators = Sequence[np.random.Generator]
"""One generator per run."""
Covariance = Callable[[], FloatArray]
"""The covariance a draw is shaped by, computed when a sampling asks for it: ``(4, 4)`` for
every run or ``(R, 4, 4)`` one each."""


def standard_normal(rngs: Generators, out: FloatArray) -> FloatArray:
    """``N(0, I)`` noise of every run into *out*, each run from its own generator.

    :param rngs: one generator per run.
    :param out: ``(R, 4, N)``, filled and returned.
    """
    for r, rng in enumerate(rngs):
        rng.standard_normal(out=out[r])
    return out


class Sampling:
    """Standardised noise from ``N(0, I)``, whatever the covariance (``gaussian``): the
    particles are the Gaussian's draws."""

    name = "gaussian"

    def draw(self, rngs: Generators, out: FloatArray, covariance: Covariance) -> FloatArray:
        """Every run's standardised noise into *out* (and returned).

        :param rngs: one generator per run.
        :param out: ``(R, 4, N)``.
        :param covariance: the covariance the noise is shaped by (:data:`Covariance`; called
            only by a sampling that needs it).
        """
        return standard_normal(rngs, out)


class MaxEntropySampling(Sampling):
    """Standardised noise from ``P*`` of the Gaussian possibility of the covariance
    (``max_entropy``; Alg. 1 lines 1 and 5 read literally)."""

    name = "max_entropy"

    def draw(self, rngs: Generators, out: FloatArray, covariance: Covariance) -> FloatArray:
        cov = covariance()
        shared = MaxEntropyGaussian.from_cov(cov) if cov.ndim == 2 else None
        for r, rng in enumerate(rngs):
            sampler = MaxEntropyGaussian.from_cov(cov[r]) if shared is None else shared
            out[r] = sampler.sample_standard(rng, (out.shape[-1],)).T
        return out


SAMPLINGS_BY_NAME: dict[str, Sampling] = {s.name: s for s in (Sampling(), MaxEntropySampling())}
"""The samplings by name (``PPFOptions.init_sampling``, ``prediction_sampling``)."""

__all__ = ["SAMPLINGS_BY_NAME", "MaxEntropySampling", "Sampling", "standard_normal"]

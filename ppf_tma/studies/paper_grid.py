"""The grid of the paper reproduction and the paper's published Table 1."""

from __future__ import annotations

import math

from ppf_tma.core.montecarlo import CellSpec
from ppf_tma.core.noise import Gaussian, StudentT
from ppf_tma.core.spelling import label_of
from ppf_tma.interface.default_tracker import DEFAULT_FILTER
from ppf_tma.studies.robust_grid import (
    NOISES,
    TUNED_KALMAN_FILTERS,
    TUNED_PARTICLE_FILTERS,
    Noise,
    specs_for,
)

PAPER_PARTICLES = (2000, 5000)
PAPER_NUS = (3.0, 5.0, 8.0, math.inf)
FIG2B_PARTICLES = 20000
PAPER_TABLE1: dict[str, dict[int, tuple[float, ...]]] = {
    "pf": {2000: (45.2, 23.4, 16.4, 7.2), 5000: (33.4, 13.2, 7.0, 1.0)},
    "ppf": {2000: (25.0, 5.4, 2.0, 0.0), 5000: (19.0, 4.2, 0.8, 0.0)},
}
"""Percentage of divergent runs published in the paper's Table 1 (500 runs per cell)."""
ABLATION_VARIANTS = ("transition", "max_entropy_init", "alg1")
KALMAN_BASELINES = ("ekf", "mpekf", "rpekf", "ukf")
"""The Kalman-family filters added to Table 1's grid."""
ROBUST_LIKELIHOOD = StudentT.name
"""The particle filters told the noise is heavy-tailed (nu = 3) on Table 1's grid."""
BATCH_LIKELIHOODS = (Gaussian.name, ROBUST_LIKELIHOOD)
"""The batch maximum-likelihood estimator ``mle`` on Table 1's grid: Gaussian and Student-t
(nu = 3)."""


TUNED_BASELINES: tuple[str, ...] = (
    *TUNED_KALMAN_FILTERS,
    "mle+huber",
    *TUNED_PARTICLE_FILTERS,
    DEFAULT_FILTER,
)
"""The tuned baselines on Table 1's grid (the study's spellings; the particle filters at
N = 5000 only) and ``default``, the tracker's shipped configuration."""
ROBUST_DEFAULT_FILTERS: tuple[str, ...] = (
    DEFAULT_FILTER,
    "ppf+student-t:init=5",
    "ppf+student-t",
    "ekf+student-t:gate=4:init=5",
    "ekf+huber:gate=4:init=5",
    "mle+student-t",
    "ppf",
)
"""The section "the robust default on the paper scenario": ``default``, the tuned and the
untuned ``ppf+student-t``, the robust EKFs, the robust batch estimator and the paper's PPF."""
ROBUST_DEFAULT_NOISES: tuple[str, ...] = ("gaussian", "t3", "contaminated5", "contaminated10")
"""Its noise conditions (names of :data:`ppf_tma.studies.robust_grid.NOISES`)."""
ROBUST_PARTICLES = max(PAPER_PARTICLES)
"""Particles of its particle filters, and of the tuned particle filters on Table 1's grid."""
DEFAULT_GOALS_PCT: dict[str, float] = {
    "gaussian": 0.5,
    "t3": 0.5,
    "contaminated5": 0.5,
    "contaminated10": 2.0,
}
"""Issue 14's goals for the tracker's default on the paper scenario: divergence at most this
percentage under each condition."""


def baseline_cells() -> list[CellSpec]:
    """Table 1's grid for the baselines: the Kalman filters, the Student-t particle filters,
    the batch estimator (Gaussian and Student-t), then the tuned baselines and ``default``
    (:data:`TUNED_BASELINES`)."""
    cells = [CellSpec(f, 0, nu) for f in KALMAN_BASELINES for nu in PAPER_NUS]
    cells += [
        CellSpec(f, n, nu, likelihood=ROBUST_LIKELIHOOD)
        for f in ("pf", "ppf")
        for n in PAPER_PARTICLES
        for nu in PAPER_NUS
    ]
    cells += [
        CellSpec("mle", 0, nu, likelihood=lik) for lik in BATCH_LIKELIHOODS for nu in PAPER_NUS
    ]
    cells += [c for text in TUNED_BASELINES for c in _spelled(text, PAPER_NUS)]
    return cells


def _spelled(text: str, nus: tuple[float, ...]) -> list[CellSpec]:
    return [specs_for([text], [ROBUST_PARTICLES], Noise("", nu=nu), 0)[0] for nu in nus]


def baseline_labels() -> list[str]:
    """The labels of the baselines' rows, in the report's order (the paper's two filters
    first; each label with every particle count the results have)."""
    labels = ["pf", "ppf", f"pf+{ROBUST_LIKELIHOOD}", f"ppf+{ROBUST_LIKELIHOOD}"]
    labels += list(KALMAN_BASELINES)
    labels += [CellSpec("mle", 0, likelihood=lik).label for lik in BATCH_LIKELIHOODS]
    return labels + [label_of(t) if t != DEFAULT_FILTER else t for t in TUNED_BASELINES]


def robust_default_cells() -> list[tuple[str, CellSpec]]:
    """The cells of "the robust default on the paper scenario", each with its noise
    condition's name."""
    return [
        (noise, specs_for([text], [ROBUST_PARTICLES], NOISES[noise], 0)[0])
        for text in ROBUST_DEFAULT_FILTERS
        for noise in ROBUST_DEFAULT_NOISES
    ]


def paper_cells(ablation: bool, baselines: bool = True) -> list[CellSpec]:
    """The cells of the reproduction: Table 1, Fig. 2b, the ablation of Alg. 1 options and
    the baselines on Table 1's grid.

    :param ablation: include the literal-Algorithm-1 variants on Table 1's grid.
    :param baselines: include :func:`baseline_cells`.
    """
    cells = [
        CellSpec(f, n, nu) for f in ("pf", "ppf") for n in PAPER_PARTICLES for nu in PAPER_NUS
    ]
    cells += [CellSpec(f, FIG2B_PARTICLES, math.inf) for f in ("pf", "ppf")]
    if ablation:
        cells += [
            CellSpec("ppf", n, nu, v)
            for v in ABLATION_VARIANTS
            for n in PAPER_PARTICLES
            for nu in PAPER_NUS
        ]
    if baselines:
        cells += baseline_cells()
    return cells

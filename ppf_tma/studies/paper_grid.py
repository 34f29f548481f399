"""The grid of the paper reproduction and the paper's published Table 1."""

from __future__ import annotations

import math

from ppf_tma.core.montecarlo import CellSpec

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
ROBUST_LIKELIHOOD = "student-t"
"""The particle filters told the noise is heavy-tailed (nu = 3) on Table 1's grid."""
BATCH_LIKELIHOODS = ("gaussian", ROBUST_LIKELIHOOD)
"""The batch maximum-likelihood estimator ``mle`` on Table 1's grid: Gaussian and Student-t
(nu = 3)."""


def baseline_cells() -> list[CellSpec]:
    """Table 1's grid for the baselines: the Kalman filters, the Student-t particle filters
    and the batch estimator (Gaussian and Student-t)."""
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
    return cells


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

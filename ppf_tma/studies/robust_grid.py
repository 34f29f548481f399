"""The grid of the robust-TMA study: its filters, particle counts and noise conditions."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from ppf_tma.core.cells import GATED_FILTERS, PARTICLE_FILTERS, CellSpec
from ppf_tma.core.filters.config import LIKELIHOODS
from ppf_tma.interface.default_tracker import DEFAULT_FILTER, default_cell

RUNS_PER_GEOMETRY = 1_000_000
"""Run offset between geometries (a study has fewer runs per cell than this)."""
FILTER_NAMES: tuple[str, ...] = (
    "ekf",
    "mpekf",
    "rpekf",
    "ukf",
    "pf",
    "pf+student-t",
    "ppf",
    "ppf+student-t",
    "mle",
    "mle+student-t",
)
"""The study's filters: ``name`` or ``name+student-t`` (the Student-t likelihood, nu = 3, of the
particle filters and the batch estimator ``mle``)."""
PARTICLES: tuple[int, ...] = (2000, 5000)


@dataclass(frozen=True)
class Noise:
    """A noise condition of the study.

    :param name: the condition's name on the command line.
    :param nu: Student-t degrees of freedom (``inf``: Gaussian).
    :param outlier_fraction: fraction of spurious bearings.
    :param detection_probability: probability that a scan has a bearing.
    """

    name: str
    nu: float = math.inf
    outlier_fraction: float = 0.0
    detection_probability: float = 1.0


NOISES: dict[str, Noise] = {
    n.name: n
    for n in (
        Noise("gaussian"),
        Noise("t3", nu=3.0),
        Noise("t5", nu=5.0),
        Noise("t8", nu=8.0),
        Noise("contaminated5", outlier_fraction=0.05),
        Noise("contaminated10", outlier_fraction=0.10),
        Noise("pd0.8", detection_probability=0.8),
    )
}
"""The study's noise conditions (all with the scenario's sigma = 1 degree)."""

DEFAULT_RUNS = 100
DEFAULT_GEOMETRIES = 5
DEFAULT_SEED = 2026
"""The default study: 6 geometries x 7 noise conditions x 12 filter cells = 504 cells of 100
runs, sized to run in under 15 minutes on a 2-core machine (measured: 504 cells x 20 runs in
124 s, two workers; a run of every cell costs about 6 s of wall time).  The two ``mle`` cells
per condition add 84 cells (measured: ``--filters mle,mle+student-t --runs 50`` in 134 s, two
workers on a machine loaded 4x; about 0.1 ms of CPU per run-step)."""


def parse_filter(text: str) -> tuple[str, str]:
    """``"pf+student-t"`` -> ``("pf", "student-t")``; ``"ekf"`` -> ``("ekf", "gaussian")``.

    Every filter takes a ``+likelihood`` (:data:`~ppf_tma.core.filters.config.LIKELIHOODS`):
    the particle filters' likelihood, the Kalman filters' robust update.

    :param text: a study filter name.
    :raises ValueError: for an unknown filter or likelihood.
    """
    if text == DEFAULT_FILTER:
        return default_cell().filter, default_cell().likelihood
    name, plus, likelihood = text.partition("+")
    if plus and not likelihood:
        raise ValueError(
            f"filter {text!r}: name a likelihood after '+' ({', '.join(LIKELIHOODS)})"
        )
    if likelihood and likelihood not in LIKELIHOODS:
        raise ValueError(
            f"filter {text!r}: likelihood must be one of {', '.join(LIKELIHOODS)}, "
            f"got {likelihood!r}"
        )
    spec = CellSpec(
        name, 1 if name in PARTICLE_FILTERS else 0, likelihood=likelihood or "gaussian"
    )
    return name, spec.likelihood


def specs_for(
    filters: Sequence[str],
    particles: Sequence[int],
    noise: Noise,
    run_offset: int,
    gate_sigmas: Sequence[float] = (0.0,),
    init_scans: Sequence[int] = (1,),
    **filter_settings: Any,
) -> list[CellSpec]:
    """The cells of one noise condition on one geometry.

    :param filters: study filter names.
    :param particles: particle counts of the particle filters.
    :param noise: the noise condition.
    :param run_offset: the geometry's run offset.
    :param gate_sigmas: innovation gates of the Kalman filters, one cell each (0: no gate).
    :param init_scans: the initiation windows (one cell per filter and window).
    :param filter_settings: other :class:`CellSpec` fields of every cell (``likelihood_nu``,
        ``gate_max_consecutive``, ``gate_guard``).
    """
    out = []
    for text in filters:
        if text == DEFAULT_FILTER:
            out.append(
                default_cell(
                    nu=noise.nu,
                    outlier_fraction=noise.outlier_fraction,
                    detection_probability=noise.detection_probability,
                    run_offset=run_offset,
                )
            )
            continue
        name, likelihood = parse_filter(text)
        for gate in gate_sigmas if name in GATED_FILTERS else (0.0,):
            for n in particles if name in PARTICLE_FILTERS else (0,):
                for m in init_scans:
                    out.append(
                        CellSpec(
                            name,
                            n,
                            noise.nu,
                            likelihood=likelihood,
                            outlier_fraction=noise.outlier_fraction,
                            detection_probability=noise.detection_probability,
                            run_offset=run_offset,
                            gate_sigma=gate,
                            init_scans=m,
                            **filter_settings,
                        )
                    )
    return list(dict.fromkeys(out))

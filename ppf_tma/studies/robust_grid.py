"""The grid of the robust-TMA study: its filters, particle counts and noise conditions."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from ppf_tma.core.cells import GATED_FILTERS, PARTICLE_FILTERS, CellSpec
from ppf_tma.core.spelling import Spelling, parse_spelling
from ppf_tma.interface.default_tracker import DEFAULT_FILTER, default_cell

RUNS_PER_GEOMETRY = 1_000_000
"""Run offset between geometries (a study has fewer runs per cell than this)."""
UNTUNED_FILTERS: tuple[str, ...] = ("ekf", "mpekf", "rpekf", "ukf", "ppf", "ppf+student-t")
"""The references: each Kalman filter as the textbook gives it (Gaussian update, no gate, the
prior on the first bearing), the paper's PPF, and the PPF told the noise is Student-t."""
TUNED_KALMAN_FILTERS: tuple[str, ...] = (
    "ekf+huber:gate=4:init=5",
    "ekf+student-t:gate=4:init=5",
    "mpekf:gate=4:init=5",
    "mpekf+student-t:gate=4:init=5",
    "rpekf+student-t:gate=4:init=5",
    "ukf+huber:gate=4:init=5",
    "ukf+student-t:gate=4:init=5",
    "imm+huber:gate=4:init=5",
    "imm+student-t:gate=4:init=5",
)
"""The Kalman filters as a TMA engineer fields them (docs/studies.md, "Why this grid", has the
measurements): a robust update (Huber or variational-Bayes Student-t, nu = 3; the MP-EKF also
with its Gaussian update), a 4-sigma innovation gate with the restart guard, and the track
initiated from its first 5 bearings; the IMM with its shipped models (docs/filters.md, "The
interacting multiple model filter")."""
BATCH_FILTERS: tuple[str, ...] = ("mle", "mle+student-t", "mle+huber", "mle+student-t:legs=16")
"""The batch maximum-likelihood estimator, Gaussian and robust, over one constant-velocity
leg; and the robust one that detects leg changes (``legs=16``: the shipped tracker's
threshold), so that the tracker's default is a configuration the rule can choose."""
TUNED_PARTICLE_FILTERS: tuple[str, ...] = ("pf+student-t:init=5", "ppf+student-t:init=5")
"""The particle filters told the noise is Student-t (nu = 3), initiated from 5 bearings (the
paper's baselines, :mod:`ppf_tma.studies.paper_grid`)."""
STUDY_PARTICLE_FILTERS: tuple[str, ...] = tuple(f"{f}:reg=on" for f in TUNED_PARTICLE_FILTERS)
"""The study's tuned particle filters, as the tracker fields them (``regularise`` on): also
regularised, the shrinkage kernel after each resampling, whose covariance tells the truth
where the unregularised cloud's collapses (docs/filters.md)."""
FILTER_NAMES: tuple[str, ...] = (
    *UNTUNED_FILTERS,
    *TUNED_KALMAN_FILTERS,
    *BATCH_FILTERS,
    *STUDY_PARTICLE_FILTERS,
    DEFAULT_FILTER,
)
"""The study's filters (spellings of :mod:`ppf_tma.core.spelling`), ``default`` last: the
tracker's shipped configuration, which costs nothing when it is one of the others (its cells
are their twins, :func:`ppf_tma.core.montecarlo.twin_cells`)."""
PARTICLES: tuple[int, ...] = (5000,)
"""The particle filters at N = 5000 only (the N = 2000 cells of earlier studies are dropped:
they added a worse copy of each particle filter and a third of the study's time)."""


@dataclass(frozen=True)
class Noise:
    """A noise condition of the study.

    :param name: the condition's name on the command line.
    :param nu: Student-t degrees of freedom (``inf``: Gaussian).
    :param outlier_fraction: fraction of spurious bearings.
    :param detection_probability: probability that a scan has a bearing.
    :param bearings: what the filters are given (:data:`~ppf_tma.core.cells.BEARING_KINDS`;
        ``conical``: a towed array's cone angles with their left/right ambiguity).
    """

    name: str
    nu: float = math.inf
    outlier_fraction: float = 0.0
    detection_probability: float = 1.0
    bearings: str = "true"

    def record(self) -> dict[str, Any]:
        """The condition as the study's results record it (``bearings`` only when not
        ``true``, so the results of the conditions that had none stay as they were)."""
        fields = dict(vars(self))
        if fields["bearings"] == "true":
            del fields["bearings"]
        return fields


GAUSSIAN = Noise("gaussian")
"""The Gaussian condition: the bearings the paper's figures and the Cramér-Rao bound are of
(the report's RMS figure is drawn on it)."""
NOISES: dict[str, Noise] = {
    n.name: n
    for n in (
        GAUSSIAN,
        Noise("t3", nu=3.0),
        Noise("t5", nu=5.0),
        Noise("t8", nu=8.0),
        Noise("contaminated5", outlier_fraction=0.05),
        Noise("contaminated10", outlier_fraction=0.10),
        Noise("pd0.8", detection_probability=0.8),
    )
}
"""The study's noise conditions (all with the scenario's sigma = 1 degree)."""
OPTIONAL_NOISES: dict[str, Noise] = {n.name: n for n in (Noise("conical", bearings="conical"),)}
"""Conditions ``--noise`` takes besides :data:`NOISES` but does not run by default:
``conical``, a towed array's Gaussian cone angles through the tracker's mirror pairs (every
geometry has an ownship turn to resolve them; a conical cell's runs are one filter each,
about ten times a cell's cost)."""
ALL_NOISES: dict[str, Noise] = {**NOISES, **OPTIONAL_NOISES}
"""Every condition ``--noise`` takes."""

DEFAULT_RUNS = 100
DEFAULT_GEOMETRIES = 12
DEFAULT_SEED = 2026
"""The default study (issue 19): the paper's scenario and 12 random geometries, 4 of each
target motion (``cv``: geometries 1, 4, 7, 10 and the paper's; ``turn``: 2, 5, 8, 11, their
turns stratified over 30-150 deg and both sides, +59, -85, +111, -137 deg; ``ncv``: 3, 6, 9,
12) x 7 noise conditions x 22 configurations (``default`` free while it equals one of them):
2002 cells of 100 runs.  Each condition of the selection rule, a noise condition on one
motion's geometries, pools 400 runs (500 for ``cv``), so a configuration lost in 1 % of the
turning runs is told from one lost in none (Wilson 95 % interval of 4/400: 0.4-2.5 %), and
each turning cell, which the goals check one by one, has its own 100 runs.

Why not fewer: with 6 geometries two turn (both large, both to starboard in the uniform
draws), and the manoeuvring conditions pool 200 runs.  Why not more runs for fewer
geometries: the turns a default must follow differ by geometry more than by run.  The
particle filters (N = 5000) stay at 100 runs on the 120-scan geometries: every paired
comparison with ``default`` (McNemar) and every pooled interval uses the same runs for every
configuration, and at 50 runs their turning conditions would pool 200 runs (0/200: up to
1.9 %) -- they are a third of the cost, not the bulk of it any more.

Measured on a slice (``ppf-tma study --runs 20 --geometries 3 --workers 1``: the paper's
scenario and one geometry of each motion, 588 cells; the 2-core machine shared with the other
developers, load average 6-7, our process getting about 0.4 of a core): 445 s of chunk time,
189 s of CPU.  Per geometry at 20 runs (chunk s): paper 75, cv 77, turn 179, ncv 110; on the
turning geometry the four particle-filter configurations take 88 s, the four ``mle`` (default
then computed twice) 71 s, the 13 Kalman 21 s.  Scaled to 100 runs and 12 geometries (the
particle filters and ``mle`` by the runs, the Kalman filters, which batch 250 runs a call, by
about 3) that is about 6600 s of chunk time at that load, about 2800 s of CPU: about 25 min
with two workers on an idle machine (the dry run's wall time is in docs/studies.md)."""


def filter_spelling(text: str) -> Spelling | None:
    """The spelling of a study filter (:func:`~ppf_tma.core.spelling.parse_spelling`), or
    None for ``default``, the tracker's shipped configuration (which takes no options).

    :param text: a study filter: ``ekf``, ``ukf+student-t:gate=4:init=5``, ``default``, ...
    :raises ValueError: for an unknown filter, likelihood, option or value, naming it.
    """
    if text.strip() == DEFAULT_FILTER:
        return None
    if text.strip().startswith((f"{DEFAULT_FILTER}:", f"{DEFAULT_FILTER}+")):
        raise ValueError(
            f"filter {text!r}: {DEFAULT_FILTER} is the tracker's shipped configuration "
            "(config/tracker.yaml) and takes no likelihood or options"
        )
    return parse_spelling(text, others=(DEFAULT_FILTER,))


def parse_filter(text: str) -> tuple[str, str]:
    """``"pf+student-t"`` -> ``("pf", "student-t")``; ``"ekf:gate=4"`` -> ``("ekf",
    "gaussian")``; ``default`` -> the tracker's filter and likelihood.

    Every filter takes a ``+likelihood`` (:data:`~ppf_tma.core.filters.config.LIKELIHOODS`):
    the particle filters' likelihood, the Kalman filters' robust update; and the options of
    :mod:`ppf_tma.core.spelling`.

    :param text: a study filter name.
    :raises ValueError: for an unknown filter, likelihood or option.
    """
    spelling = filter_spelling(text)
    if spelling is None:
        return default_cell().filter, default_cell().likelihood
    return spelling.filter, spelling.likelihood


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

    :param filters: study filter spellings (an option in a spelling wins over the lists
        below: ``ukf:gate=4`` makes one gate's cells whatever *gate_sigmas*).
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
                    bearings=noise.bearings,
                )
            )
            continue
        spelling = filter_spelling(text)
        assert spelling is not None
        name = spelling.filter
        for gate in spelling.values("gate_sigma", gate_sigmas if name in GATED_FILTERS else [0]):
            for n in particles if name in PARTICLE_FILTERS else (0,):
                for m in spelling.values("init_scans", init_scans):
                    out.append(
                        spelling.cell(
                            n,
                            nu=noise.nu,
                            outlier_fraction=noise.outlier_fraction,
                            detection_probability=noise.detection_probability,
                            run_offset=run_offset,
                            bearings=noise.bearings,
                            gate_sigma=float(gate),
                            init_scans=m,
                            **filter_settings,
                        )
                    )
    return list(dict.fromkeys(out))

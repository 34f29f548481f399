"""The conditions of the leg-advice study that are not the geometry: each run's prior range,
and a target that turns after the advised leg has begun.

**The prior range.**  With the scenario's one prior (``R̄`` = 10 km, ``sigma_R`` = 3.5 km on
every run) the prior sits near the truth on some geometries by chance, and there the leg that
adds the least range information keeps a lucky solution and flies best (docs/studies.md, the
ceiling of a Fisher criterion): the study then punishes an advice that seeks information, and
on the geometries where the prior is far off it flatters none.  :func:`draw_priors` gives each
run a prior of its own, drawn so that the truth is a draw from the prior as the tracker states
it: the range prior is log-normal (:mod:`ppf_tma.core.filters.mle_cost`, ``log(r / R̄) /
s`` with ``s = sigma_R / R̄``), and run ``r`` gets

    ``R̄_r = R_0 exp(s eps_r)``,  ``sigma_R,r = s R̄_r``,

with ``R_0`` the start's true range at the first scan (its noise-free paths), ``s`` the
scenario prior's relative sigma (0.35) and ``eps_r`` drawn from a normal discretised to
:data:`PRIOR_STRATA` equally likely values, the midpoints ``Phi^-1((j + 1/2) / S)`` of its
``S`` quantile strata (their standard deviation is 0.94 at ``S`` = 10).  The discretisation
lets the runs that drew the same stratum share one batched filter (a prior is one number per
filter); each run draws its stratum with its own generator, from :func:`prior_seed`.

**The late target turn.**  :func:`late_turn_start` adds one target turn to a start whose
target does not turn: it begins a fraction :data:`LATE_TURN_FRACTION` of the way from the
advice to the last scan (drawn per start), its size is drawn in
:data:`LATE_TURN_SIZE_DEG`, to port or starboard equally likely, at
:data:`LATE_TURN_RATE_DEG_S` (the study geometries' target turns: presets.toml
``[geometries]``).  The advice plans on the constant-velocity solution and cannot foresee it;
the condition measures what that costs.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from scipy.stats import norm

from ppf_tma.core.filters.config import PriorConfig
from ppf_tma.core.paths import Turn
from ppf_tma.core.scenario import Scenario

PRIOR_MODES = ("drawn", "fixed")
"""How the study's runs get their prior: ``drawn`` per run (:func:`draw_priors`) or
``fixed``, the scenario's one prior on every run (the study before the draw)."""
PRIOR_STRATA = 10
"""``S``: the values of the discretised normal the prior's ``eps_r`` is drawn from."""
PRIOR_STREAM = 5
"""The prior's child of a run's seed sequence: after the five of
:class:`~ppf_tma.core.runs.RunSeeds`, so drawing it moves no other number of the run."""
LATE_TURN_FRACTION = (0.2, 0.4)
"""The late turn's start, as a fraction of the time from the advice to the last scan."""
LATE_TURN_SIZE_DEG = (30.0, 150.0)
"""The late turn's size, degrees (port or starboard, equally likely)."""
LATE_TURN_RATE_DEG_S = 0.5
"""The late turn's rate, degrees per second."""
LATE_TURN_STREAM = 7
"""The late turn's child of the study seed's sequence (per start: ``(7, start index)``)."""


def prior_seed(seed: int, run: int) -> np.random.SeedSequence:
    """The seed sequence of run *run*'s prior: the run's child :data:`PRIOR_STREAM` (its
    sequence is :func:`~ppf_tma.core.runs.run_seed`'s).

    :param seed: the study's seed, >= 0.
    :param run: the run's index (with the start's offset), >= 0.
    """
    if run < 0:
        raise ValueError(f"run must be >= 0, got {run!r}")
    return np.random.SeedSequence(seed, spawn_key=(int(run), PRIOR_STREAM))


def prior_strata_values(strata: int = PRIOR_STRATA) -> np.ndarray:
    """The ``S`` equally likely values of the discretised standard normal (module doc).

    :param strata: ``S`` >= 1.
    """
    if strata < 1:
        raise ValueError(f"prior strata must be >= 1, got {strata!r}")
    return np.asarray(norm.ppf((np.arange(strata) + 0.5) / strata), dtype=np.float64)


def initial_range_m(start: Scenario) -> float:
    """The start's true range at its first scan (the noise-free paths), m.

    :param start: the start.
    """
    t0 = start.scan_times[:1]
    relative = start.target.state(t0)[0] - start.ownship.state(t0)[0]
    return float(math.hypot(relative[0], relative[2]))


def prior_with_range(prior: PriorConfig, range_m: float) -> PriorConfig:
    """*prior* moved to range *range_m*, its relative range sigma kept.

    :param prior: the scenario's prior.
    :param range_m: the new ``R̄``, m (> 0).
    """
    relative = prior.range_sigma_m / prior.range_m
    return replace(prior, range_m=range_m, range_sigma_m=relative * range_m)


def draw_priors(
    start: Scenario, seed: int, run_offset: int, runs: int, strata: int = PRIOR_STRATA
) -> list[PriorConfig]:
    """Each run's prior (module doc): run ``r`` draws its stratum with the generator of
    :func:`prior_seed` ``(seed, run_offset + r)``.

    :param start: the start (its prior's relative sigma, its true initial range).
    :param seed: the study's seed.
    :param run_offset: the start's run offset.
    :param runs: runs.
    :param strata: ``S``.
    """
    values = prior_strata_values(strata)
    r0 = initial_range_m(start)
    s = start.prior.range_sigma_m / start.prior.range_m
    priors = []
    for r in range(runs):
        rng = np.random.default_rng(prior_seed(seed, run_offset + r))
        eps = float(values[int(rng.integers(strata))])
        priors.append(prior_with_range(start.prior, r0 * math.exp(s * eps)))
    return priors


def late_turn_start(start: Scenario, at_s: float, seed: int, index: int) -> Scenario:
    """*start* with its target turning once after the advice (module doc).

    :param start: a start whose target does not turn.
    :param at_s: the advice's time, s.
    :param seed: the study's seed.
    :param index: the start's index (its draw's key).
    :raises ValueError: when the target turns already, or the turn would not end before the
        last scan.
    """
    if start.target.turns:
        raise ValueError(f"{start.name}: its target turns already; a late turn is for cv ones")
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(LATE_TURN_STREAM, index)))
    end = float(start.scan_times[-1])
    begin = at_s + float(rng.uniform(*LATE_TURN_FRACTION)) * (end - at_s)
    size = float(rng.uniform(*LATE_TURN_SIZE_DEG))
    sign = 1.0 if rng.random() < 0.5 else -1.0
    finish = begin + size / LATE_TURN_RATE_DEG_S
    if finish >= end:
        raise ValueError(f"{start.name}: a late turn of {size:.0f} deg would end after {end:g} s")
    turn = Turn(begin, finish, sign * LATE_TURN_RATE_DEG_S)
    description = (
        f"{start.description}; late target turn {sign * size:+.0f} deg from {begin:.0f} s"
    )
    return replace(start, description=description, target=replace(start.target, turns=(turn,)))

"""Issue 19's manoeuvring encounter and the shipped ``mle`` run over it, shared by the leg
tests (``test_core_mle_legs.py``, ``test_core_mle_mean_change.py``)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ppf_tma.core.filters import (
    FilterConfig,
    LegOptions,
    MaximumLikelihoodFilter,
    MLEOptions,
    make_filter,
)
from ppf_tma.core.manoeuvre import LEG_THRESHOLD_TRACKER
from ppf_tma.core.models import BearingNoise, measure_bearings
from ppf_tma.core.presets import load_scenario
from ppf_tma.core.scenario import Turn

PAPER = load_scenario("paper")
SIGMA = PAPER.bearing_sigma_rad
TURN_S = 2400.0
"""The turn of :func:`encounter` starts here (scan 60)."""


def encounter(turn_deg: float, interval_s: float = 40.0, duration_s: float = 4800.0) -> tuple:
    """Issue 19's manoeuvring encounter (preset ``manoeuvre_cv``: the ownship turns at 1000 s
    and 3300 s, the target is 10 km off at 6.5 kn on course 110) with the target turning
    ``turn_deg`` at 0.5 deg/s from 2400 s (``manoeuvre60``: 60).  Returns times, ownship
    states, target states."""
    base = load_scenario("manoeuvre_cv")
    rate = math.copysign(0.5, turn_deg)
    turns = (Turn(TURN_S, TURN_S + abs(turn_deg) / 0.5, rate),) if turn_deg else ()
    target = replace(base.target, turns=turns)
    times = np.arange(0.0, duration_s, interval_s)
    return times, base.ownship.state(times), target.state(times)


def bearings(relative: np.ndarray, runs: int, seed: int, noise: BearingNoise) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.stack(
        [noise.outliers(rng, measure_bearings(relative, noise, rng)) for _ in range(runs)]
    )


def mle(
    runs: int,
    likelihood: str = "student-t",
    threshold: float = LEG_THRESHOLD_TRACKER,
    legs: dict[str, float] | None = None,
    **mle: object,
) -> MaximumLikelihoodFilter:
    """The shipped ``mle`` over ``runs`` runs, its likelihood, leg threshold and options
    given (for the leg tests' variants)."""
    config = FilterConfig(
        particles=1,
        bearing_sigma_rad=SIGMA,
        prior=PAPER.prior,
        likelihood=likelihood,
        mle=MLEOptions(**mle),  # type: ignore[arg-type]
        legs=LegOptions(threshold=threshold, **(legs or {})),  # type: ignore[arg-type]
    )
    flt = make_filter("mle", config, [np.random.default_rng(r) for r in range(runs)])
    assert isinstance(flt, MaximumLikelihoodFilter)
    return flt


def run(flt: MaximumLikelihoodFilter, z: np.ndarray, times: np.ndarray, own: np.ndarray) -> list:
    """Every scan's estimate and the legs after it."""
    out = [(flt.initialise(z[:, 0], own[0], float(times[0])), flt.legs.copy())]
    for k in range(1, times.size):
        out.append((flt.step(z[:, k], own[k], float(times[k])), flt.legs.copy()))
    return out

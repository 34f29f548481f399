"""A leg change must be found from the previous scan's solution too
(:func:`~ppf_tma.core.filters.mle_legs.confirmed_from_previous`): the paper scenario's false
leg changes on spurious bearings (seed 1; the run that diverged and one that did not) and the
confirmation's same-basin rule."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ppf_tma.core.batch_runs import run_chunk
from ppf_tma.core.filters import mle_legs
from ppf_tma.core.filters.mle_history import History
from ppf_tma.core.filters.mle_leg_search import FitSettings
from ppf_tma.core.filters.mle_legs import (
    LegTest,
    confirmed_from_previous,
    leg_candidates,
)
from ppf_tma.core.filters.mle_segments import Legs
from ppf_tma.core.filters.mle_solver import levenberg_marquardt
from ppf_tma.core.filters.mle_window import solver_window
from ppf_tma.core.noise import StudentT
from ppf_tma.core.presets import load_scenario
from ppf_tma.interface.default_tracker import default_cell

PAPER = load_scenario("paper")


@pytest.mark.parametrize(("run", "outliers"), [(334, 0.05), (445, 0.10)])
def test_a_spurious_bearing_on_a_young_track_adds_no_leg(run: int, outliers: float) -> None:
    """``ppf-tma montecarlo --filters default --outlier-fraction 0.05,0.1 --runs 500``, seed 1:
    before the confirmation these two runs accepted a leg change (run 334 at scan 25, with two
    spurious bearings in a row at the end of the ownship's only turn: the newest moved the
    one-leg solution to a basin near the ownship, the two-leg fit there explained it with a
    change inside the turn, and the track, two legs each seen from one ownship leg, never
    became observable again: final error 1258 m, diverged; run 445 at scan 8, before the
    turn).  The shipped tracker now keeps one leg and ends within the divergence threshold."""
    spec = default_cell(nu=math.inf, outlier_fraction=outliers)
    out = run_chunk(PAPER, spec, 1, [run])
    assert out.legs is not None and out.first_leg_scan is not None
    assert int(out.legs[0]) == 0, f"a false leg change at scan {int(out.first_leg_scan[0])}"
    assert out.errors_m[0, -1] < PAPER.divergence_threshold_m
    assert out.errors_m[0, -10:].max() < 500.0  # converged (run 334 had been 1.2-1.5 km off)


def test_a_change_found_in_the_previous_solutions_basin_is_confirmed_without_a_fit(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A previous solution whose one-leg fit ends in the basin of the solution the change was
    found at confirms it as it is: no two-leg fit (so a run whose solve kept its basin has the
    numbers it had before the confirmation)."""
    scans = 30
    times = PAPER.scan_times[:scans]
    own = PAPER.ownship.state(times)
    rel = PAPER.target_states()[:scans] - own
    rng = np.random.default_rng(3)
    z = np.arctan2(rel[:, 0], rel[:, 2]) + rng.normal(0.0, PAPER.bearing_sigma_rad, scans)
    history = History.empty(1, float(times[0]))
    for k in range(scans):
        history = history.append(
            float(times[k]),
            PAPER.bearing_sigma_rad,
            z[k : k + 1],
            own[k : k + 1],
            np.ones(1, dtype=bool),
        )
    legs = Legs.first(1, float(times[0]))
    window = solver_window(history, float(times[-1]), None, None, legs, PAPER.prior)
    candidates, valid = leg_candidates(
        history.present, history.times_s, legs.start_s, np.ones(1, dtype=bool), 3
    )
    settings = FitSettings(StudentT(3.0), PAPER.prior.velocity_sigma_mps, 20)
    truth = (rel[-1] + own[-1])[None, :]
    states = levenberg_marquardt(window, settings.loss, truth, 50).states
    fits: list[int] = []
    monkeypatch.setattr(mle_legs, "best_two_leg", lambda *a, **k: fits.append(1))
    test = LegTest(np.full(1, 100.0), np.ones(1))
    confirmed = confirmed_from_previous(
        window,
        states,
        states + np.array([[30.0, 0.0, -30.0, 0.0]]),
        candidates,
        valid,
        16.0,
        test,
        settings,
    )
    assert bool(confirmed[0]) and not fits

"""Statistical sanity of the Kalman filters on the paper scenario, and their speed.

Over 100 seeded Gaussian runs (the Monte Carlo's own seeding) each filter must end with a
finite final RMS position error below 1 km and a mean NEES (4-dof, averaged over runs and
scans 2-49) in the broad band [0.5, 12].  A consistent filter gives 4.  Measured (seed
2024): final RMS ekf 200 m, mpekf 186 m, rpekf 185 m, ukf 189 m; mean NEES ekf 2.48,
mpekf 2.61, rpekf 2.43, ukf 2.49: pessimistic, because the paper's prior range (10 km)
happens to match the true 9.99 km while claiming sigma_R = 3.5 km.  With a prior range off
the truth the Cartesian EKF turns optimistic before the ownship's turn; that depends on the
geometry and is not tested here.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from ppf_tma.core.filters import make_filter
from ppf_tma.core.montecarlo import simulate_runs
from ppf_tma.core.presets import load_scenario

SCENARIO = load_scenario("paper")
KALMAN = ["ekf", "mpekf", "rpekf", "ukf", "imm"]
RUNS = 100


def _run(name: str, runs: int, seed: int) -> tuple[np.ndarray, np.ndarray, float]:
    """Position errors ``(R, K)``, NEES ``(R, K)`` and the seconds spent in the filter."""
    truth, bearings = simulate_runs(SCENARIO, np.inf, seed, range(runs))
    times = SCENARIO.scan_times
    own = SCENARIO.ownship.state(times)
    flt = make_filter(
        name, SCENARIO.filter_config(1), [np.random.default_rng(r) for r in range(runs)]
    )
    errors = np.empty(bearings.shape)
    nees = np.empty(bearings.shape)
    spent = 0.0
    for k, t in enumerate(times):
        start = time.perf_counter()
        if k == 0:
            est = flt.initialise(bearings[:, 0], own[0], float(t))
        else:
            est = flt.step(bearings[:, k], own[k], float(t))
        spent += time.perf_counter() - start
        assert est.covariance is not None
        err = est.state - truth[:, k]
        errors[:, k] = np.hypot(err[:, 0], err[:, 2])
        nees[:, k] = np.einsum(
            "ri,ri->r", err, np.linalg.solve(est.covariance, err[..., None])[..., 0]
        )
    return errors, nees, spent


@pytest.mark.parametrize("name", KALMAN)
def test_final_rms_and_mean_nees_on_the_paper_scenario(name: str) -> None:
    errors, nees, _ = _run(name, RUNS, 2024)
    final_rms = float(np.sqrt(np.mean(errors[:, -1] ** 2)))
    mean_nees = float(nees[:, 1:].mean())
    before_turn = float(nees[:, 1:18].mean())  # scans up to t = 680 s, before the turn
    print(
        f"{name}: final RMS {final_rms:.1f} m, mean NEES {mean_nees:.2f} "
        f"(before the turn {before_turn:.2f}, last scan {nees[:, -1].mean():.2f})"
    )
    assert np.isfinite(errors).all() and np.isfinite(nees).all()
    assert final_rms < 1000.0
    assert 0.5 < mean_nees < 12.0


@pytest.mark.parametrize("name", KALMAN)
def test_timing_of_a_500_run_cell(name: str) -> None:
    """Prints the time of 500 runs x 49 scans of the filter alone (no assertion on time:
    it depends on the machine)."""
    _, _, spent = _run(name, 500, 7)
    print(f"{name}: 500 runs x 49 scans in {spent:.3f} s")

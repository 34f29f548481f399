"""With the Gaussian likelihood and the gate off (the defaults), the Kalman filters give, bit
for bit, the numbers of the implementation before gating and robust updates (a frozen copy in
``helpers/frozen_kalman``).

Compared exactly at every scan: the estimate (state, covariance, MAP) and the filter's own
state arrays (the reference's published covariance through the one publishing rule added
since, :func:`~ppf_tma.core.filters.kalman_common.representable_covariance`: the mpekf
covariance of a ``1 / r`` held at its floor, whose small eigenvalues are lost to rounding),
over every Kalman filter, batches of one and several runs, missed scans, a per-scan sigma and
contaminated bearings (180-degree outliers, which the robust updates would treat differently).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers.frozen_kalman import FROZEN

from ppf_tma.core.filters import FilterConfig, KalmanFilterBase, make_filter
from ppf_tma.core.filters.kalman_common import representable_covariance
from ppf_tma.core.models import bearing_of
from ppf_tma.core.presets import load_scenario

SCENARIO = load_scenario("paper")
KALMAN = sorted(FROZEN)
SCANS = 30


def _inputs(runs: int, seed: int, outliers: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    times = SCENARIO.scan_times[:SCANS]
    own = SCENARIO.ownship.state(times)
    rel = SCENARIO.relative_states(SCENARIO.target_states())[:SCANS]
    rng = np.random.default_rng(seed)
    z = bearing_of(rel) + rng.normal(0.0, SCENARIO.bearing_sigma_rad, (runs, SCANS))
    spurious = rng.random((runs, SCANS)) < outliers
    spurious[:, 0] = False
    return times, own, np.where(spurious, z + math.pi, z)


def _state_arrays(flt: object) -> list[np.ndarray]:
    names = ("mean", "cov", "mp_mean", "mp_cov", "means", "covs", "log_weights")
    return [getattr(flt, n) for n in names if hasattr(flt, n)]


def _run_both(
    name: str,
    config: FilterConfig,
    runs: int,
    seed: int,
    outliers: float = 0.0,
    detections: np.ndarray | None = None,
    sigmas: list[float | None] | None = None,
) -> None:
    rngs = [np.random.default_rng([seed, r]) for r in range(runs)]
    new = make_filter(name, config, rngs)
    old = FROZEN[name](config, rngs)
    assert isinstance(new, KalmanFilterBase)
    times, own, z = _inputs(runs, seed, outliers)
    for k in range(SCANS):
        if k == 0:
            est = new.initialise(z[:, 0], own[0], float(times[0]))
            ref = old.initialise(z[:, 0], own[0], float(times[0]))
        else:
            mask = None if detections is None else detections[:, k]
            sigma = None if sigmas is None else sigmas[k]
            est = new.step(z[:, k], own[k], float(times[k]), sigma, detected=mask)
            ref = old.step(z[:, k], own[k], float(times[k]), sigma, detected=mask)
        assert ref.covariance is not None
        published = representable_covariance(ref.covariance)  # the one rule added since
        for got, want in ((est.state, ref.state), (est.covariance, published)):
            np.testing.assert_array_equal(got, want, strict=True)
        np.testing.assert_array_equal(est.map_state, ref.map_state, strict=True)
        for got, want in zip(_state_arrays(new), _state_arrays(old), strict=True):
            np.testing.assert_array_equal(got, want, strict=True)
    assert not new.gated_scans.any() and not new.guarded_scans.any()


@pytest.mark.parametrize("runs", [1, 4])
@pytest.mark.parametrize("name", KALMAN)
def test_gaussian_and_no_gate_equal_the_frozen_implementation(name: str, runs: int) -> None:
    _run_both(name, SCENARIO.filter_config(1), runs, seed=runs)


@pytest.mark.parametrize("name", KALMAN)
def test_spurious_bearings_missed_scans_and_sigmas_equal_the_frozen_implementation(
    name: str,
) -> None:
    detections = np.random.default_rng(3).random((3, SCANS)) < 0.7
    detections[:, 0] = True
    sigmas: list[float | None] = [None if k % 4 else math.radians(1.5) for k in range(SCANS)]
    config = SCENARIO.filter_config(1, gate_sigma=0.0, likelihood="gaussian")
    _run_both(name, config, 3, seed=5, outliers=0.1, detections=detections, sigmas=sigmas)


@pytest.mark.parametrize("name", KALMAN)
def test_the_gate_settings_do_nothing_while_the_gate_is_off(name: str) -> None:
    """``gate_max_consecutive``, ``gate_guard`` and ``vb_iterations`` are inert with the
    Gaussian likelihood and ``gate_sigma = 0``."""
    config = SCENARIO.filter_config(
        1, gate_max_consecutive=0, gate_guard="inflate", vb_iterations=2, huber_c=0.5
    )
    _run_both(name, config, 2, seed=7, outliers=0.2)

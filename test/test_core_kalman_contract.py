"""Every Kalman-family filter honours the particle filters' contract: construction,
attributes, shapes, validation messages, batch-independent numbers, Monte Carlo driving,
and no silent NaN on hostile input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers.step_contract import BAD_STEP_INPUTS

from ppf_tma.core.filters import (
    FILTERS,
    BearingFilter,
    FilterConfig,
    KalmanFilterBase,
    ParticleFilterBase,
    PriorConfig,
    RangeParameterisedEKF,
    make_filter,
    ppf_variant,
    prior_moments,
)
from ppf_tma.core.filters.mpekf import MAX_RANGE_M, S
from ppf_tma.core.models import bearing_of, measure_bearings
from ppf_tma.core.montecarlo import CellSpec, run_chunk
from ppf_tma.core.presets import load_scenario

SCENARIO = load_scenario("paper")
KALMAN = ["ekf", "mpekf", "rpekf", "ukf", "imm"]
TIMES = SCENARIO.scan_times
OWNSHIP = SCENARIO.ownship.state(TIMES)
TRUTH = SCENARIO.relative_states(SCENARIO.target_states())


def _kalman(name: str, runs: int = 1, **kwargs: object) -> KalmanFilterBase:
    flt = make_filter(name, SCENARIO.filter_config(1, **kwargs), _rngs(runs))
    assert isinstance(flt, KalmanFilterBase)
    return flt


def _rngs(runs: int) -> list[np.random.Generator]:
    return [np.random.default_rng(r) for r in range(runs)]


def _noisy_bearings(runs: int, seed: int = 0) -> np.ndarray:
    noise = SCENARIO.noise()
    return np.stack(
        [measure_bearings(TRUTH, noise, np.random.default_rng([seed, r])) for r in range(runs)]
    )


def test_every_filter_is_registered_and_follows_the_contract() -> None:
    assert set(FILTERS) == {"ppf", "pf", *KALMAN, "mle"}  # mle: test_core_mle
    for name, cls in FILTERS.items():
        assert issubclass(cls, BearingFilter), name
        assert cls.name == name
    assert issubclass(ParticleFilterBase, BearingFilter)


@pytest.mark.parametrize("name", [*KALMAN, "pf", "ppf"])
def test_attributes_and_estimate_shapes(name: str) -> None:
    runs = 3
    flt = make_filter(name, SCENARIO.filter_config(50), _rngs(runs))
    assert flt.runs == runs and flt.scans == 0 and not flt.initialised
    assert math.isnan(flt.time_s)
    expected_n = 0 if name in KALMAN else 50
    assert flt.particle_count == expected_n
    z = bearing_of(TRUTH[:2])
    for k, t in enumerate(TIMES[:2]):
        if k == 0:
            est = flt.initialise(z[0], OWNSHIP[0], float(t), with_covariance=True)
        else:
            est = flt.step(z[1], OWNSHIP[1], float(t), with_covariance=True)
        assert flt.initialised and flt.scans == k + 1 and flt.time_s == t
        assert est.scans == k + 1 and est.time_s == t
        assert est.state.shape == (runs, 4)
        assert est.covariance is not None and est.covariance.shape == (runs, 4, 4)
        assert est.map_state is not None and est.map_state.shape == (runs, 4)
        assert flt.particles.shape == (runs, expected_n, 4)
        transposed = np.swapaxes(est.covariance, 1, 2)
        if name in KALMAN:  # symmetrised every step; the particle cloud's only to round-off
            np.testing.assert_array_equal(est.covariance, transposed)
        np.testing.assert_allclose(est.covariance, transposed, rtol=1e-12)
        assert (np.linalg.eigvalsh(est.covariance) > 0).all()


@pytest.mark.parametrize("name", KALMAN)
def test_kalman_filters_always_give_the_covariance(name: str) -> None:
    flt = _kalman(name)
    est = flt.initialise(1.0, OWNSHIP[0], 0.0)
    assert est.covariance is not None
    est = flt.step(1.0, OWNSHIP[1], 40.0)
    assert est.covariance is not None


@pytest.mark.parametrize("name", ["ekf", "ukf"])
def test_gaussian_filters_start_from_the_particle_filters_prior(name: str) -> None:
    flt = _kalman(name, 2)
    z = np.array([0.3, -2.0])
    est = flt.initialise(z, OWNSHIP[0], 0.0)
    mean, cov = prior_moments(z, np.tile(OWNSHIP[0, [1, 3]], (2, 1)), SCENARIO.prior)
    np.testing.assert_array_equal(est.state, mean)
    np.testing.assert_array_equal(est.covariance, cov)  # type: ignore[arg-type]
    np.testing.assert_array_equal(est.map_state, est.state)  # type: ignore[arg-type]


def test_mpekf_start_maps_the_prior_to_mp_and_back() -> None:
    """The Jacobians of the two maps are inverse at the prior mean: the reported Cartesian
    prior is ``prior_moments``'s up to round-off."""
    flt = _kalman("mpekf", 2)
    z = np.array([1.4, -3.0])
    est = flt.initialise(z, OWNSHIP[0], 0.0)
    mean, cov = prior_moments(z, np.tile(OWNSHIP[0, [1, 3]], (2, 1)), SCENARIO.prior)
    np.testing.assert_allclose(est.state, mean, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(est.covariance, cov, rtol=1e-9, atol=1e-9)  # type: ignore[arg-type]
    np.testing.assert_allclose(flt.mp_mean[:, 2], z, atol=1e-15)
    np.testing.assert_allclose(flt.mp_mean[:, S], 1.0 / SCENARIO.prior.range_m)


def _track(flt: BearingFilter, z: np.ndarray, own: np.ndarray, scans: int) -> list[np.ndarray]:
    """Run ``scans`` bearings; every third uses a per-bearing sigma.  Returns the state,
    covariance and MAP state of every scan."""
    out = []
    for k in range(scans):
        if k == 0:
            est = flt.initialise(z[..., 0], own[..., 0, :], float(TIMES[0]))
        else:
            sigma = math.radians(1.5) if k % 3 == 0 else None
            est = flt.step(z[..., k], own[..., k, :], float(TIMES[k]), sigma_rad=sigma)
        assert est.covariance is not None and est.map_state is not None
        out += [est.state, est.covariance, est.map_state]
    return out


@pytest.mark.parametrize("name", KALMAN)
def test_batched_runs_are_bit_identical_to_runs_alone(name: str) -> None:
    """Run r's numbers do not depend on how many runs share its batch (np.array_equal)."""
    runs = 7
    z = _noisy_bearings(runs, seed=5)
    own = OWNSHIP[None] + np.arange(runs)[:, None, None] * np.array([3.0, 0.01, -2.0, 0.02])
    batched = _track(_kalman(name, runs), z, own, 49)
    for r in range(runs):
        alone = _track(_kalman(name, 1), z[r : r + 1], own[r : r + 1], 49)
        for got, want in zip(alone, batched, strict=True):
            assert np.array_equal(got[0], want[r]), (name, r)


@pytest.mark.parametrize("name", KALMAN)
def test_monte_carlo_drives_every_kalman_filter(name: str) -> None:
    spec = CellSpec(name, 1)
    out = run_chunk(SCENARIO, spec, 7, [0, 1, 2])
    errors, map_errors = out.errors_m, out.map_errors_m
    assert errors.shape == (3, 49) and np.isfinite(errors).all()
    assert np.isfinite(map_errors).all()
    single = run_chunk(SCENARIO, spec, 7, [1]).errors_m
    np.testing.assert_array_equal(single[0], errors[1])
    if name not in ("rpekf", "imm"):  # the bank, the IMM: MAP = the most probable one
        np.testing.assert_array_equal(errors, map_errors)  # Gaussian: MAP = mean


@pytest.mark.parametrize(("kwargs", "message"), BAD_STEP_INPUTS)
@pytest.mark.parametrize("name", KALMAN)
def test_bad_step_inputs_raise_the_particle_filters_errors(
    name: str, kwargs: dict[str, object], message: str
) -> None:
    flt = _kalman(name)
    flt.initialise(1.0, OWNSHIP[0], 0.0)
    args: dict[str, object] = {"bearing_rad": 1.0, "ownship": OWNSHIP[1], "time_s": 40.0}
    args.update(kwargs)
    with pytest.raises(ValueError, match=message):
        flt.step(**args)  # type: ignore[arg-type]
    assert flt.scans == 1 and flt.time_s == 0.0


@pytest.mark.parametrize("name", KALMAN)
def test_bad_initialise_inputs_and_order(name: str) -> None:
    flt = _kalman(name, 2)
    with pytest.raises(RuntimeError, match="initialise"):
        flt.step(0.0, OWNSHIP[1], 40.0)
    with pytest.raises(ValueError, match=r"bearing_rad must be a scalar or have shape \(2,\)"):
        flt.initialise(np.zeros(3), OWNSHIP[0])
    with pytest.raises(ValueError, match="ownship must have shape"):
        flt.initialise(0.0, np.zeros((3, 4)))
    with pytest.raises(ValueError, match="time_s must be finite"):
        flt.initialise(0.0, OWNSHIP[0], math.inf)
    with pytest.raises(ValueError, match="Generator"):
        FILTERS[name](FilterConfig(), [])
    with pytest.raises(ValueError, match="config must be a FilterConfig"):
        FILTERS[name](object(), np.random.default_rng(0))  # type: ignore[arg-type]
    assert not flt.initialised


@pytest.mark.parametrize("name", KALMAN)
def test_a_bearing_180_degrees_off_gives_no_nan(name: str) -> None:
    """No gating: a reciprocal bearing wrecks the estimate, but every number stays finite
    and every covariance positive definite, and later bearings are still processed."""
    flt = _kalman(name)
    z = bearing_of(TRUTH)
    for k in range(49):
        zk = z[k] + (math.pi if k in (5, 30) else 0.0)
        est = flt.initialise(zk, OWNSHIP[0]) if k == 0 else flt.step(zk, OWNSHIP[k], TIMES[k])
        assert np.isfinite(est.state).all() and np.isfinite(est.covariance).all()  # type: ignore[arg-type]
        assert (np.linalg.eigvalsh(est.covariance) > 0).all()  # type: ignore[arg-type]
    assert flt.scans == 49


def test_mpekf_repairs_a_range_pushed_past_infinity() -> None:
    """The reciprocal bearing at scan 30 drives ``1/r`` below zero: it is held at
    ``1/MAX_RANGE_M`` (a 1000 km range) and the filter goes on."""
    flt = _kalman("mpekf")
    z = bearing_of(TRUTH)
    flt.initialise(z[0], OWNSHIP[0])
    for k in range(1, 31):
        flt.step(z[k] + (math.pi if k in (5, 30) else 0.0), OWNSHIP[k], TIMES[k])
    assert flt.mp_mean[0, S] == 1.0 / MAX_RANGE_M


@pytest.mark.parametrize("name", ["ekf", "mpekf", "ukf"])
def test_a_collapsed_range_raises_and_leaves_the_filter_unchanged(name: str) -> None:
    """The ownship jumps onto the predicted target: the predicted range is ~0 (EKF, MP-EKF)
    or the sigma points straddle the ownship (UKF, which still updates finitely); the first
    two refuse the bearing with a ValueError naming the run."""
    flt = _kalman(name, 2)
    est = flt.initialise([1.0, 1.0], OWNSHIP[0])
    before = (est.state.copy(), flt.time_s, flt.scans)
    own = np.tile(OWNSHIP[0], (2, 1))
    jump = own.copy()
    jump[1, 0] += est.state[1, 0] + 40.0 * est.state[1, 1]
    jump[1, 2] += est.state[1, 2] + 40.0 * est.state[1, 3]
    jump[:, 0] += 40.0 * own[:, 1]
    jump[:, 2] += 40.0 * own[:, 3]
    if name == "ukf":
        est = flt.step([1.0, 1.0], jump, 40.0)
        assert np.isfinite(est.state).all()
        return
    with pytest.raises(ValueError, match=r"predicted range below 1.0 m in run\(s\) \[1\]"):
        flt.step([1.0, 1.0], jump, 40.0)
    after = flt._moments()[0]
    np.testing.assert_array_equal(after, before[0])
    assert (flt.time_s, flt.scans) == before[1:]


def test_rpekf_prunes_a_failed_component_and_keeps_the_others() -> None:
    """The ownship jumps onto component 0's predicted position: that component is dropped
    (weight 0, state frozen), the bank goes on with the others."""
    flt = _kalman("rpekf")
    flt.initialise(1.0, OWNSHIP[0])
    first = flt.means[0, 0].copy()
    jump = OWNSHIP[0].copy()
    jump[0] += first[0] + 40.0 * first[1] + 40.0 * OWNSHIP[0, 1]
    jump[2] += first[2] + 40.0 * first[3] + 40.0 * OWNSHIP[0, 3]
    est = flt.step(1.0, jump, 40.0)
    assert flt.log_weights[0, 0] == -np.inf
    np.testing.assert_array_equal(flt.means[0, 0], first)
    assert np.isfinite(flt.log_weights[0, 1:]).all() and np.isfinite(est.state).all()
    np.testing.assert_allclose(np.exp(flt.log_weights).sum(), 1.0)


def test_kalman_filters_ignore_the_particle_settings() -> None:
    """``particles`` and ``ppf`` do not change a Kalman filter's numbers (the likelihood
    does: test_core_kalman_robust)."""
    z = _noisy_bearings(2)
    for name in KALMAN:
        a = _track(_kalman(name, 2), z, np.broadcast_to(OWNSHIP, (2, 49, 4)), 10)
        config = SCENARIO.filter_config(77, ppf=ppf_variant("alg1"))
        b = _track(
            make_filter(name, config, _rngs(2)), z, np.broadcast_to(OWNSHIP, (2, 49, 4)), 10
        )
        for x, y in zip(a, b, strict=True):
            np.testing.assert_array_equal(x, y)


def test_prior_config_reaches_every_kalman_filter() -> None:
    prior = PriorConfig(range_m=6000.0, range_sigma_m=2000.0)
    for name in KALMAN:
        flt = make_filter(name, FilterConfig(prior=prior), _rngs(1))
        est = flt.initialise(0.5, OWNSHIP[0])
        if isinstance(flt, RangeParameterisedEKF):  # equal weights over [1 km, R̄ + 3 sigma_R]
            assert flt.ranges[0] > 1000.0 and flt.ranges[-1] < 12000.0
            continue
        assert abs(np.hypot(est.state[0, 0], est.state[0, 2]) - 6000.0) < 1.0, name

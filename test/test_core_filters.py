"""The PPF and the PF: tracking on the paper scenario, batching, determinism, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers.step_contract import BAD_STEP_INPUTS

from ppf_tma.core.filters import (
    FilterConfig,
    ParticleFilter,
    PossibilityParticleFilter,
    PPFOptions,
    PriorConfig,
    make_filter,
    ppf_variant,
    prior_moments,
)
from ppf_tma.core.metrics import position_error
from ppf_tma.core.montecarlo import CellSpec, run_chunk, run_study, simulate_runs
from ppf_tma.core.presets import load_scenario
from ppf_tma.core.runs import run_seeds

SCENARIO = load_scenario("paper")


@pytest.mark.parametrize("name", ["ppf", "pf"])
def test_filters_track_the_paper_scenario(name: str) -> None:
    """Within 1 km at the end for at least 9 of 10 seeds (N = 5000, Gaussian noise)."""
    final = []
    for seed in range(10):
        errors = run_chunk(SCENARIO, CellSpec(name, 5000), seed, [0]).errors_m
        final.append(errors[0, -1])
    assert sum(e < 1000.0 for e in final) >= 9, final


def test_batched_runs_equal_runs_one_by_one() -> None:
    spec = CellSpec("ppf", 500, 5.0)
    out = run_chunk(SCENARIO, spec, 3, [0, 1, 2, 3])
    batched, batched_map = out.errors_m, out.map_errors_m
    for r in range(4):
        one = run_chunk(SCENARIO, spec, 3, [r])
        single, single_map = one.errors_m, one.map_errors_m
        np.testing.assert_array_equal(batched[r], single[0])
        np.testing.assert_array_equal(batched_map[r], single_map[0])


@pytest.mark.parametrize("name", ["ppf", "pf"])
def test_a_regularised_run_is_the_same_whatever_its_batch_and_groups(name: str) -> None:
    """The kernel draws from each run's own generator and computes row by row (its
    Cholesky factor, the degenerate runs' floor), so a run's numbers do not depend on the
    other runs of its batch or on the groups the batch is stepped in; missed scans are
    left out of it."""
    spec = CellSpec(name, 600, 3.0, regularise=True, detection_probability=0.7)
    out = run_chunk(SCENARIO, spec, 3, [0, 1, 2, 3, 4], with_nees=True)
    for r in range(5):
        one = run_chunk(SCENARIO, spec, 3, [r], with_nees=True)
        np.testing.assert_array_equal(out.errors_m[r], one.errors_m[0])
        np.testing.assert_array_equal(out.nees[r], one.nees[0])
    plain = run_chunk(SCENARIO, CellSpec(name, 600, 3.0, detection_probability=0.7), 3, [0])
    assert not np.array_equal(plain.errors_m[0], out.errors_m[0])


def test_the_kernel_keeps_the_clouds_mean_and_covariance() -> None:
    """Liu and West's shrinkage: ``a x + (1 - a) m + h L e`` keeps the mean and the
    covariance of the cloud it moves (up to the noise's sampling error over 20000
    particles), so the kernel spreads the resampled copies without widening the posterior."""
    config = FilterConfig(particles=20_000, regularise=True)
    flt = make_filter("pf", config, np.random.default_rng(2))
    truth = SCENARIO.relative_states(SCENARIO.target_states())
    own = SCENARIO.ownship.state(SCENARIO.scan_times)
    flt.initialise(float(np.arctan2(truth[0, 0], truth[0, 2])), own[0])
    est = flt.step(float(np.arctan2(truth[1, 0], truth[1, 2])), own[1], 40.0, with_covariance=True)
    assert est.covariance is not None
    cloud = flt.cloud[0]
    moved_mean = cloud.mean(axis=1)
    moved_cov = np.cov(cloud)
    sd = np.sqrt(np.diag(est.covariance[0]))
    assert np.all(np.abs(moved_mean - est.state[0]) < 0.05 * sd)
    np.testing.assert_allclose(np.sqrt(np.diag(moved_cov)), sd, rtol=0.05)


def test_study_is_independent_of_chunking_and_workers() -> None:
    specs = [CellSpec("ppf", 300, 3.0), CellSpec("pf", 300, math.inf)]
    a = run_study(SCENARIO, specs, runs=6, seed=9, workers=1, chunk_runs=6)
    b = run_study(SCENARIO, specs, runs=6, seed=9, workers=2, chunk_runs=1)
    c = run_study(SCENARIO, specs, runs=6, seed=10, workers=1)
    for x, y, z in zip(a, b, c, strict=True):
        np.testing.assert_array_equal(x.errors_m, y.errors_m)
        assert not np.array_equal(x.errors_m, z.errors_m)


def test_cells_with_the_same_nu_see_the_same_bearings() -> None:
    _, z_a = simulate_runs(SCENARIO, 5.0, 4, [0, 1])
    _, z_b = simulate_runs(SCENARIO, 5.0, 4, [1])
    np.testing.assert_array_equal(z_a[1], z_b[0])
    seeds = run_seeds(4, 2)
    assert len(seeds) == 2 and len(seeds[0]) == 5  # truth, noise, filter, outliers, detections


def _one_pass(flt: object, seed: int) -> np.ndarray:
    times = SCENARIO.scan_times[:10]
    own = SCENARIO.ownship.state(times)
    rel = SCENARIO.relative_states(SCENARIO.target_states())[:10]
    z = np.arctan2(rel[:, 0], rel[:, 2]) + np.random.default_rng(seed).normal(0, 0.01, 10)
    out = [flt.initialise(z[0], own[0], 0.0).state]  # type: ignore[attr-defined]
    for k in range(1, 10):
        out.append(flt.step(z[k], own[k], times[k]).state)  # type: ignore[attr-defined]
    return np.concatenate(out)


@pytest.mark.parametrize("name", ["ppf", "pf"])
def test_same_seed_same_numbers(name: str) -> None:
    config = SCENARIO.filter_config(400)
    a = _one_pass(make_filter(name, config, np.random.default_rng(1)), 0)
    b = _one_pass(make_filter(name, config, np.random.default_rng(1)), 0)
    c = _one_pass(make_filter(name, config, np.random.default_rng(2)), 0)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


@pytest.mark.parametrize("variant", ["default", "map", "transition", "max_entropy_init", "alg1"])
def test_every_ppf_variant_runs_and_stays_finite(variant: str) -> None:
    config = SCENARIO.filter_config(300, ppf=ppf_variant(variant))
    flt = PossibilityParticleFilter(config, np.random.default_rng(0))
    states = _one_pass(flt, 1)
    assert np.isfinite(states).all()
    assert np.isclose(flt.log_w.max(axis=1), 0.0).all()  # normalised by the max
    np.testing.assert_allclose(flt.probabilities().sum(axis=1), 1.0)


def test_pf_weights_are_normalised_by_their_sum() -> None:
    flt = ParticleFilter(SCENARIO.filter_config(300), np.random.default_rng(0))
    _one_pass(flt, 1)
    np.testing.assert_allclose(np.exp(flt.log_w).sum(axis=1), 1.0)


def test_ppf_keeps_ancestor_weights_through_resampling() -> None:
    """Alg. 1 line 17: the resampled particle carries its ancestor's possibility weight."""
    flt = PossibilityParticleFilter(SCENARIO.filter_config(2000), np.random.default_rng(3))
    _one_pass(flt, 2)
    assert flt.log_w.min() < -1.0  # weights survive resampling instead of being reset


def test_prior_mean_and_covariance_follow_the_first_bearing() -> None:
    z = np.array([math.radians(80.0)])
    mean, cov = prior_moments(z, np.array([[1.0, -2.0]]), PriorConfig())
    np.testing.assert_allclose(
        mean[0], [10000 * math.sin(z[0]), -1.0, 10000 * math.cos(z[0]), 2.0]
    )
    # the range direction (sin z, cos z) carries sigma_R, the cross direction R̄ sigma
    los = np.array([math.sin(z[0]), 0, math.cos(z[0]), 0])
    cross = np.array([math.cos(z[0]), 0, -math.sin(z[0]), 0])
    assert los @ cov[0] @ los == pytest.approx(3500.0**2)
    assert cross @ cov[0] @ cross == pytest.approx((10000 * math.radians(1.0)) ** 2)
    assert cov[0, 1, 1] == cov[0, 3, 3] == 4.0


def test_covariance_and_map_outputs() -> None:
    flt = PossibilityParticleFilter(SCENARIO.filter_config(500), np.random.default_rng(0))
    own = SCENARIO.ownship.state(0.0)
    est = flt.initialise(1.4, own, 0.0, with_covariance=True)
    assert est.covariance is not None and est.covariance.shape == (1, 4, 4)
    np.testing.assert_allclose(est.covariance[0], est.covariance[0].T)
    assert np.linalg.eigvalsh(est.covariance[0]).min() > 0
    assert est.map_state is not None
    assert position_error(est.map_state, flt.particles[0, np.argmax(flt.log_w[0])]) == 0.0


def test_all_likelihoods_underflow_without_nan() -> None:
    """A bearing opposite to every particle: weights stay finite, estimates finite."""
    for cls in (PossibilityParticleFilter, ParticleFilter):
        config = FilterConfig(particles=200, bearing_sigma_rad=1e-6)
        flt = cls(config, np.random.default_rng(0))
        own = np.zeros(4)
        flt.initialise(0.0, own, 0.0)
        est = flt.step(math.pi, own, 40.0)
        assert np.isfinite(est.state).all()
        assert np.isfinite(flt.log_w).all()


def _ready_filter() -> PossibilityParticleFilter:
    flt = PossibilityParticleFilter(SCENARIO.filter_config(100), np.random.default_rng(0))
    flt.initialise(1.0, SCENARIO.ownship.state(0.0), 0.0)
    return flt


@pytest.mark.parametrize(("kwargs", "message"), BAD_STEP_INPUTS)
def test_bad_step_inputs_raise_clear_errors(kwargs: dict[str, object], message: str) -> None:
    args: dict[str, object] = {
        "bearing_rad": 1.0,
        "ownship": SCENARIO.ownship.state(40.0),
        "time_s": 40.0,
    }
    args.update(kwargs)
    with pytest.raises(ValueError, match=message):
        _ready_filter().step(**args)  # type: ignore[arg-type]


def test_step_before_initialise() -> None:
    flt = ParticleFilter(FilterConfig(particles=10), np.random.default_rng(0))
    with pytest.raises(RuntimeError, match="initialise"):
        flt.step(0.0, np.zeros(4), 1.0)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"particles": 0}, "particles must be an integer >= 1"),
        ({"particles": 2.5}, "particles must be an integer >= 1"),
        ({"bearing_sigma_rad": 0.0}, "bearing_sigma_rad must be a finite number > 0"),
        ({"bearing_sigma_rad": -1.0}, "bearing_sigma_rad must be a finite number > 0"),
        ({"process_noise": math.nan}, "process_noise must be a finite number > 0"),
    ],
)
def test_bad_configuration_raises_clear_errors(kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        FilterConfig(**kwargs)  # type: ignore[arg-type]


def test_bad_options_and_names() -> None:
    with pytest.raises(ValueError, match="init_sampling"):
        PPFOptions(init_sampling="uniform")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="estimate"):
        PPFOptions(estimate="median")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="unknown PPF variant 'x'"):
        ppf_variant("x")
    with pytest.raises(ValueError, match="unknown filter 'kf'"):
        make_filter("kf", FilterConfig(), np.random.default_rng(0))
    with pytest.raises(ValueError, match="prior range_sigma_m"):
        PriorConfig(range_sigma_m=-1.0)
    with pytest.raises(ValueError, match="Generator"):
        ParticleFilter(FilterConfig(), [])
    with pytest.raises(ValueError, match="particles must be >= 1"):
        CellSpec("pf", 0)
    with pytest.raises(ValueError, match="nu must be > 0"):
        CellSpec("pf", 10, -1.0)

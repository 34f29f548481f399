"""Water pouring and the maximum-entropy Gaussian sampler."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from scipy import integrate, optimize, stats

from ppf_tma.core.possibility import (
    MaxEntropyGaussian,
    log_possibility_integral,
    possibility_weights,
    water_level,
    water_level_sorted,
    water_pour,
)

log_weights = hnp.arrays(
    np.float64,
    st.tuples(st.integers(1, 4), st.integers(1, 60)),
    elements=st.floats(-50.0, 0.0, allow_nan=False),
)


@given(log_weights)
@settings(max_examples=200, deadline=None)
def test_water_pour_sums_to_one_and_stays_under_the_weights(log_w: np.ndarray) -> None:
    p = water_pour(log_w)
    w = possibility_weights(log_w)
    np.testing.assert_allclose(p.sum(axis=-1), 1.0, rtol=0, atol=1e-12)
    assert (p <= w + 1e-15).all()
    assert (p >= 0).all()


@given(log_weights)
@settings(max_examples=200, deadline=None)
def test_newton_level_equals_sorting_level(log_w: np.ndarray) -> None:
    w = possibility_weights(log_w)
    np.testing.assert_allclose(water_level(w), water_level_sorted(w), rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("seed", range(5))
def test_water_pour_equals_brute_force_maximum_entropy(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 8))
    w = rng.random(n)
    w /= w.max()

    def neg_entropy(p: np.ndarray) -> float:
        q = np.clip(p, 1e-300, None)
        return float(np.sum(q * np.log(q)))

    res = optimize.minimize(
        neg_entropy,
        np.minimum(w, 1.0 / n) / np.minimum(w, 1.0 / n).sum() * 0.999,
        method="SLSQP",
        bounds=[(0.0, wi) for wi in w],
        constraints=[{"type": "eq", "fun": lambda p: p.sum() - 1.0}],
        options={"ftol": 1e-14, "maxiter": 500},
    )
    assert res.success
    np.testing.assert_allclose(water_pour(np.log(w)), res.x, atol=1e-6)


def test_level_is_one_when_only_one_weight_is_non_zero() -> None:
    log_w = np.array([[-np.inf, 0.0, -np.inf, -np.inf]])
    w = possibility_weights(log_w)
    assert water_level(w)[0, 0] == 1.0
    np.testing.assert_array_equal(water_pour(log_w), [[0.0, 1.0, 0.0, 0.0]])


def test_all_weights_minus_inf_gives_uniform_not_nan() -> None:
    p = water_pour(np.full((2, 4), -np.inf))
    np.testing.assert_array_equal(p, np.full((2, 4), 0.25))


def test_underflowing_weights_give_no_nan() -> None:
    log_w = np.array([[-1e308, -2e308 / 3, -1e5, -7e307]])
    p = water_pour(log_w)
    assert np.isfinite(p).all()
    np.testing.assert_allclose(p.sum(), 1.0)


@pytest.mark.parametrize("bad", [[np.nan, 0.0], [np.inf, 0.0]])
def test_water_pour_rejects_nan_and_plus_inf(bad: list[float]) -> None:
    with pytest.raises(ValueError, match="log_w"):
        water_pour(np.array(bad))


def test_water_pour_rejects_empty() -> None:
    with pytest.raises(ValueError, match="non-empty"):
        water_pour(np.zeros((3, 0)))


def test_water_pour_is_vectorised_over_runs() -> None:
    rng = np.random.default_rng(3)
    log_w = -rng.random((5, 7, 100)) * 20
    batched = water_pour(log_w)
    for i in range(5):
        for j in range(7):
            np.testing.assert_allclose(batched[i, j], water_pour(log_w[i, j]), atol=1e-15)


def _radial_cdf_by_quadrature(sampler: MaxEntropyGaussian, r: float) -> float:
    """CDF of |z| under min(N̄, c) with unit integral, by direct numerical integration."""
    d = sampler.dim
    surface = 2 * math.pi ** (d / 2) / math.gamma(d / 2)
    scale = math.exp(sampler.log_integral) / (2 * math.pi) ** (d / 2)  # |L|

    def density(s: float) -> float:
        return scale * surface * s ** (d - 1) * min(math.exp(-0.5 * s * s), sampler.level)

    rc = sampler.radius
    if r <= rc:
        return float(integrate.quad(density, 0.0, r)[0])
    return float(integrate.quad(density, 0.0, rc)[0] + integrate.quad(density, rc, r)[0])


def test_flat_top_density_integrates_to_one() -> None:
    sampler = MaxEntropyGaussian(dim=4, log_integral=18.0)
    assert sampler.flat
    assert 0.0 < sampler.level < 1.0
    assert _radial_cdf_by_quadrature(sampler, 60.0) == pytest.approx(1.0, abs=1e-9)


@pytest.mark.parametrize("log_integral", [0.5, 5.0, 18.0])
def test_flat_top_radius_follows_its_law(log_integral: float) -> None:
    sampler = MaxEntropyGaussian(dim=4, log_integral=log_integral)
    radius = sampler.sample_radius(np.random.default_rng(11), (20000,))
    grid = np.linspace(0.05, radius.max(), 40)
    cdf_grid = np.array([_radial_cdf_by_quadrature(sampler, r) for r in grid])
    result = stats.kstest(radius, lambda r: np.interp(r, grid, cdf_grid, left=0.0, right=1.0))
    assert result.pvalue > 1e-3


def test_flat_top_samples_are_uniform_in_direction() -> None:
    sampler = MaxEntropyGaussian(dim=4, log_integral=10.0)
    z = sampler.sample_standard(np.random.default_rng(2), (40000,))
    np.testing.assert_allclose(z.mean(axis=0), 0.0, atol=0.06)
    cov = np.cov(z.T)
    np.testing.assert_allclose(cov, np.eye(4) * cov.trace() / 4, atol=0.15)


def test_gaussian_case_when_integral_at_most_one() -> None:
    cov = np.diag([1e-2, 1e-3, 1e-2, 1e-3])
    assert log_possibility_integral(cov) < 0
    sampler = MaxEntropyGaussian.from_cov(cov)
    assert not sampler.flat and sampler.level == 1.0
    z = sampler.sample_standard(np.random.default_rng(5), (20000,))
    assert stats.kstest((z**2).sum(axis=1), stats.chi2(4).cdf).pvalue > 1e-3


def test_possibility_integral_formula() -> None:
    cov = np.diag([4.0, 9.0])
    assert log_possibility_integral(cov) == pytest.approx(math.log(2 * math.pi * 6.0))
    with pytest.raises(ValueError, match="positive definite"):
        log_possibility_integral(-np.eye(2))

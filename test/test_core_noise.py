"""The noise models (``core/noise``): the registry every filter resolves its likelihood
through, each model's quantities against each other, and a likelihood added by one class and
one registry entry running through a particle filter, a Kalman filter and ``mle``."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import ClassVar

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ppf_tma.core import noise
from ppf_tma.core.cells import CellSpec
from ppf_tma.core.contaminated import Contaminated, mixture_information
from ppf_tma.core.filters import FilterConfig, make_filter
from ppf_tma.core.filters.config import LIKELIHOODS
from ppf_tma.core.filters.kalman_robust import UpdateRule
from ppf_tma.core.models import BearingNoise, measure_bearings
from ppf_tma.core.noise import (
    LIKELIHOOD_MODELS,
    Gaussian,
    Huber,
    LikelihoodModel,
    LikelihoodSettings,
    StudentT,
    likelihood_model,
)
from ppf_tma.core.presets import load_scenario

MODELS: tuple[LikelihoodModel, ...] = (Gaussian(), StudentT(3.0), StudentT(1.5), Huber(1.345))


def test_the_registry_names_every_likelihood_and_resolves_the_settings() -> None:
    assert tuple(LIKELIHOOD_MODELS) == LIKELIHOODS == ("gaussian", "student-t", "huber")
    settings = LikelihoodSettings(likelihood_nu=5.0, huber_c=2.0, vb_iterations=4)
    assert likelihood_model("student-t", settings) == StudentT(5.0, 4)
    assert likelihood_model("huber", settings) == Huber(2.0)
    assert likelihood_model("gaussian", settings) == Gaussian()
    config = FilterConfig(likelihood="student-t", likelihood_nu=4.0, vb_iterations=7)
    assert config.likelihood_model == StudentT(4.0, 7)
    assert UpdateRule.of(config).model == config.likelihood_model
    with pytest.raises(ValueError, match="likelihood must be one of gaussian, student-t, huber"):
        likelihood_model("cauchy")


@pytest.mark.parametrize("model", MODELS, ids=repr)
@given(u=st.floats(-50.0, 50.0))
def test_log_likelihood_is_minus_the_loss_and_the_weight_its_slope(
    model: LikelihoodModel, u: float
) -> None:
    rho, weight = model.rho_and_weight(np.array([u]))
    assert model.log_likelihood(np.array([u]))[0] == pytest.approx(-rho[0], rel=1e-12, abs=1e-300)
    if abs(u) > 1e-3:
        h = 1e-6 * max(1.0, abs(u))
        slope = (
            model.rho_and_weight(np.array([u + h]))[0] - model.rho_and_weight(np.array([u - h]))[0]
        ) / (2 * h)
        assert slope[0] / u == pytest.approx(weight[0], rel=1e-5, abs=1e-9)


@pytest.mark.parametrize("model", MODELS, ids=repr)
def test_information_is_the_mean_squared_score_of_the_density(model: LikelihoodModel) -> None:
    """``E[rho'(u)^2]`` under the density ``exp(-rho) / Z``, by quadrature on a fine grid."""
    u = np.linspace(-2000.0, 2000.0, 4_000_001)
    rho, weight = model.rho_and_weight(u)
    density = np.exp(-rho)
    score = weight * u
    expected = np.sum(score * score * density) / np.sum(density)
    assert model.information() == pytest.approx(expected, rel=2e-3)
    assert model.information(0.5) == pytest.approx(model.information() / 0.25, rel=1e-15)


def test_the_bound_asks_the_data_model() -> None:
    sigma = math.radians(1.0)
    assert BearingNoise(sigma).model == Gaussian()
    assert BearingNoise(sigma, 3.0).model == StudentT(3.0)
    contaminated = BearingNoise(sigma, 3.0, 0.1).model
    assert contaminated == Contaminated(3.0, 0.1)
    assert contaminated.information(sigma) == mixture_information(sigma, 3.0, 0.1)
    assert BearingNoise(sigma, 3.0).fisher_information() == StudentT(3.0).information(sigma)


@pytest.mark.parametrize(("name", "text"), [("gaussian", ""), ("student-t", "nu = 3")])
def test_summary_and_label(name: str, text: str) -> None:
    assert likelihood_model(name).summary() == text
    assert CellSpec("ekf", 0, likelihood=name).label == "ekf" + noise.likelihood_suffix(name)


# -- a likelihood added by one class and one registry entry --------------------------------


@dataclass(frozen=True)
class WideGaussian(LikelihoodModel):
    """The Gaussian of twice the variance: ``log g = -u^2 / 4`` (the test's toy)."""

    name: ClassVar[str] = "wide"

    @classmethod
    def of(cls, settings: LikelihoodSettings) -> WideGaussian:
        return cls()

    def information(self, sigma_rad: float = 1.0) -> float:
        return 0.5 / sigma_rad**2

    def log_likelihood(self, u: np.ndarray) -> np.ndarray:
        u *= u
        u *= -0.25
        return u

    def rho_and_weight(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return 0.25 * u * u, np.full(u.shape, 0.5)

    def kalman_variance(
        self, innovation: np.ndarray, prior_var: np.ndarray, var: float
    ) -> np.ndarray:
        return np.full(innovation.shape, 2.0 * var)

    def predictive_log_likelihood(
        self, innovation: np.ndarray, innovation_var: np.ndarray
    ) -> np.ndarray:
        return np.asarray(-0.25 * innovation * innovation / innovation_var)


SCENARIO = load_scenario("paper")
SCANS = 30


def _track(name: str, config: FilterConfig) -> tuple[np.ndarray, np.ndarray]:
    """The last state and covariance (the particle filters: MAP state) of filter *name* over
    the paper scenario's first scans."""
    times = SCENARIO.scan_times[:SCANS]
    ownship = SCENARIO.ownship.state(times)
    truth = SCENARIO.relative_states(SCENARIO.target_states())[:SCANS]
    z = measure_bearings(truth, BearingNoise(SCENARIO.bearing_sigma_rad), np.random.default_rng(3))
    flt = make_filter(name, config, [np.random.default_rng(7)])
    est = flt.initialise(z[:1], ownship[0], float(times[0]))
    for k in range(1, SCANS):
        est = flt.step(z[k : k + 1], ownship[k], float(times[k]))
    second = est.covariance if est.covariance is not None else est.map_state
    assert second is not None
    return est.state[0], second[0]


@pytest.mark.parametrize("name", ["pf", "ekf", "ukf", "mle"])
def test_a_registered_likelihood_runs_through_every_kind_of_filter(
    name: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The toy likelihood weighs bearings as the Gaussian of ``sqrt(2) sigma`` does, so each
    filter told to use it follows the Gaussian filter of that sigma (to rounding: the
    arithmetic differs)."""
    monkeypatch.setitem(LIKELIHOOD_MODELS, WideGaussian.name, WideGaussian)
    config = SCENARIO.filter_config(500, likelihood="wide")
    assert isinstance(config.likelihood_model, WideGaussian)
    sigma = math.sqrt(2.0) * config.bearing_sigma_rad
    reference = replace(config, likelihood="gaussian", bearing_sigma_rad=sigma)
    if name == "mle":  # the first bearing is weighed with the prior's sigma
        prior = replace(
            config.prior, bearing_sigma_rad=math.sqrt(2.0) * config.prior.bearing_sigma_rad
        )
        reference = replace(reference, prior=prior)
    state, cov = _track(name, config)
    expected_state, expected_cov = _track(name, reference)
    np.testing.assert_allclose(state, expected_state, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(cov, expected_cov, rtol=1e-5, atol=1e-6)
    assert CellSpec(name, 500 if name == "pf" else 0, likelihood="wide").label == f"{name}+wide"

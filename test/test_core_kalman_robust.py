"""Robust measurement updates of the Kalman filters (Student-t variational Bayes, Huber):
their limits, their fixed points and their bounded influence."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ppf_tma.core.filters import FilterConfig, KalmanFilterBase, PriorConfig, make_filter
from ppf_tma.core.filters.ekf import bearing_gradient
from ppf_tma.core.filters.kalman_common import matvec
from ppf_tma.core.filters.kalman_robust import UpdateRule, robust_variance
from ppf_tma.core.filters.mpekf import B
from ppf_tma.core.filters.ukf import unscented_bearing
from ppf_tma.core.models import bearing_of, measure_bearings, wrap_angle
from ppf_tma.core.noise import STUDENT_T_NU, Huber, StudentT
from ppf_tma.core.presets import load_scenario

SCENARIO = load_scenario("paper")
KALMAN = ["ekf", "mpekf", "rpekf", "ukf", "imm"]
TIMES = SCENARIO.scan_times
OWNSHIP = SCENARIO.ownship.state(TIMES)
TRUTH = SCENARIO.relative_states(SCENARIO.target_states())


def _track(config: FilterConfig, name: str, z: np.ndarray, scans: int) -> list[np.ndarray]:
    flt = make_filter(name, config, [np.random.default_rng(r) for r in range(z.shape[0])])
    est = flt.initialise(z[:, 0], OWNSHIP[0], float(TIMES[0]))
    out = [est.state, est.covariance]
    for k in range(1, scans):
        est = flt.step(z[:, k], OWNSHIP[k], float(TIMES[k]))
        out += [est.state, est.covariance]
    return out


def _bearings(runs: int, seed: int, nu: float = math.inf) -> np.ndarray:
    noise = SCENARIO.noise(nu)
    rows = [measure_bearings(TRUTH, noise, np.random.default_rng([seed, r])) for r in range(runs)]
    return np.stack(rows)


@pytest.mark.parametrize("name", KALMAN)
def test_student_t_at_infinite_nu_and_huber_at_infinite_c_are_the_gaussian_update(
    name: str,
) -> None:
    z = _bearings(3, 1, nu=3.0)  # heavy-tailed data: residuals of many sigmas
    gaussian = _track(SCENARIO.filter_config(1), name, z, 49)
    for robust in (
        SCENARIO.filter_config(1, likelihood="student-t", likelihood_nu=1e12),
        SCENARIO.filter_config(1, likelihood="huber", huber_c=1e12),
    ):
        for got, want in zip(_track(robust, name, z, 49), gaussian, strict=True):
            np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9 * np.abs(want).max())


def test_huber_weight_is_the_fixed_point_of_irls() -> None:
    """The closed form is where iteratively reweighted least squares on the updated residual
    ``r = nu (sigma^2 / w) / (a + sigma^2 / w)`` settles."""
    rng = np.random.default_rng(0)
    u = rng.uniform(-300.0, 300.0, 2000)
    k = 10.0 ** rng.uniform(-4.0, 0.5, 2000)
    c = 1.345
    weight = 1.0 / robust_variance(UpdateRule(Huber(c)), u, k, 1.0)
    w = np.ones_like(u)
    for _ in range(20_000):
        residual = u / (1.0 + k * w)
        w = np.minimum(1.0, c / np.maximum(np.abs(residual), 1e-300))
    np.testing.assert_allclose(weight, w, rtol=1e-9)


def test_student_t_scale_solves_the_variational_fixed_point() -> None:
    """``E[lambda] = (nu + 1) / (nu + E[(z - h x)^2] / sigma^2)`` at the returned scale."""
    rng = np.random.default_rng(1)
    u = rng.uniform(-300.0, 300.0, 2000)
    k = 10.0 ** rng.uniform(-4.0, 0.0, 2000)  # the prior bearing variance up to sigma^2
    nu = 3.0
    scale = 1.0 / robust_variance(UpdateRule(StudentT(nu, vb_iterations=10)), u, k, 1.0)
    shrink = 1.0 / (1.0 + k * scale)
    expected = u * u * shrink * shrink + k * shrink
    np.testing.assert_allclose(scale, (nu + 1.0) / (nu + expected), rtol=1e-6)


@pytest.mark.parametrize(
    ("likelihood", "floor"),
    [("student-t", (3.0 + 3.0) / (3.0 + 1.0)), ("huber", 1.0 / Huber().information())],
)
@pytest.mark.parametrize("name", ["ekf", "mpekf", "ukf"])
def test_a_robust_update_claims_at_most_a_bearings_fisher_information(
    name: str, likelihood: str, floor: float
) -> None:
    """On a converged track an inlying bearing (innovation 0.3 sigma) shrinks the predicted
    bearing variance ``a`` to ``a v / (a + v)`` with ``v = 1 / I``, the variance of one
    bearing's information under the likelihood's own density (``sigma^2 (nu + 3) / (nu + 1)``
    for Student-t ``nu = 3``, ``sigma^2 / 0.774`` for Huber at ``c = 1.345``), not the
    ``v = sigma^2 / lambda`` of its weight: the variational-Bayes Student-t update claimed
    about ``lambda = 1.3`` times a Gaussian bearing's information here, twice what a
    Student-t bearing holds."""
    sigma = SCENARIO.bearing_sigma_rad
    flt = _filter(name, likelihood)
    flt.initialise(float(bearing_of(TRUTH[0])), OWNSHIP[0])
    for k in range(1, 40):  # a converged track: noise-free bearings
        flt.step(float(bearing_of(TRUTH[k])), OWNSHIP[k], float(TIMES[k]))
    predictor = copy.deepcopy(flt)
    before = predictor.step(0.0, OWNSHIP[40], float(TIMES[40]), detected=np.array([False]))
    est = flt.step(float(bearing_of(TRUTH[40])) + 0.3 * sigma, OWNSHIP[40], float(TIMES[40]))
    v = floor * sigma**2
    if name == "ukf":  # the sigma points' bearing variance and cross-covariance
        _, s_nominal, cross, _ = unscented_bearing(
            before.state, before.covariance, sigma, flt.config.ukf
        )
        a = float(s_nominal[0]) - sigma**2
        want = before.covariance[0] - np.outer(cross[0], cross[0]) / (a + v)
        np.testing.assert_allclose(est.covariance[0], want, rtol=1e-9, atol=1e-12)
        return
    if name == "mpekf":  # the bearing is a state: its variance in the MP covariance
        a, after = float(predictor.mp_cov[0, B, B]), float(flt.mp_cov[0, B, B])
    else:
        h = bearing_gradient(before.state[0])  # the update's linearisation point
        a = float(h @ before.covariance[0] @ h)
        after = float(h @ est.covariance[0] @ h)
    assert after == pytest.approx(a * v / (a + v), rel=1e-3)


def _filter(name: str, likelihood: str) -> KalmanFilterBase:
    config = SCENARIO.filter_config(1, likelihood=likelihood)
    flt = make_filter(name, config, [np.random.default_rng(0)])
    assert isinstance(flt, KalmanFilterBase)
    return flt


@pytest.mark.parametrize("name", KALMAN)
def test_likelihood_nu_and_huber_c_reach_every_kalman_filter(name: str) -> None:
    z = _bearings(2, 2, nu=2.0)
    for field, values in (("likelihood_nu", (2.0, 8.0)), ("huber_c", (1.0, 2.0))):
        kind = "student-t" if field == "likelihood_nu" else "huber"
        a, b = (
            _track(SCENARIO.filter_config(1, likelihood=kind, **{field: v}), name, z, 20)[-2]
            for v in values
        )
        assert not np.array_equal(a, b), field


# -- bounded influence ----------------------------------------------------------------------


def _influence_bound(rule: UpdateRule, p_h: np.ndarray, sigma: float) -> np.ndarray:
    """The largest state change one bearing can cause: ``|P h| psi_max / sigma`` with
    ``psi_max = c`` (Huber) or ``(nu + 1) / (2 sqrt(nu))`` (Student-t, the maximum of
    ``u (nu + 1) / (nu + u^2)``)."""
    model = rule.model
    if isinstance(model, Huber):
        psi = model.c
    else:  # a Gaussian rule's bound is not used (it has none): Student-t's default nu
        nu = model.nu if isinstance(model, StudentT) else STUDENT_T_NU
        psi = (nu + 1.0) / (2 * math.sqrt(nu))
    return np.asarray(np.linalg.norm(p_h, axis=-1) * psi / sigma)


def _predicted_gain_vectors(flt: KalmanFilterBase, sigma: float) -> np.ndarray:
    """``P h^T`` of each run (each bank component) at the filter's current (predicted) state,
    in the coordinates of its state."""
    if flt.name == "ekf":
        return matvec(flt.cov, bearing_gradient(flt.mean))
    if flt.name == "mpekf":
        return np.asarray(flt.mp_cov[..., B])
    if flt.name == "rpekf" or (flt.name == "imm" and flt.coordinates.name == "cartesian"):
        return matvec(flt.covs, bearing_gradient(flt.means))
    if flt.name == "imm":  # modified polar: h = b
        return np.asarray(flt.covs[..., B])
    _, _, cross, _ = unscented_bearing(flt.mean, flt.cov, sigma, flt.config.ukf)
    return np.asarray(cross)


def _state_of(flt: KalmanFilterBase) -> np.ndarray:
    if flt.name == "mpekf":
        return np.array(flt.mp_mean)
    return np.array(flt.means if flt.name in ("rpekf", "imm") else flt.mean)


def _change(flt: KalmanFilterBase, before: np.ndarray) -> np.ndarray:
    delta = _state_of(flt) - before
    if flt.name == "mpekf" or (flt.name == "imm" and flt.coordinates.name == "mp"):
        delta[..., B] = wrap_angle(delta[..., B])
    return np.asarray(np.linalg.norm(delta, axis=-1))


def _outlier_step(
    name: str, config: FilterConfig, warmup: int, bearing_rad: float
) -> tuple[np.ndarray, np.ndarray]:
    """The state change caused by a bearing 180 degrees from the truth after *warmup* clean
    scans, and the influence bound at the prediction."""
    z = bearing_of(TRUTH)
    flt = make_filter(name, config, np.random.default_rng(0))
    assert isinstance(flt, KalmanFilterBase)
    flt.initialise(z[0] + bearing_rad, OWNSHIP[0], float(TIMES[0]))
    for k in range(1, warmup + 1):
        flt.step(z[k] + bearing_rad, OWNSHIP[k], float(TIMES[k]))
    k = warmup + 1
    predicted = copy.deepcopy(flt)
    predicted.step(z[k], OWNSHIP[k], float(TIMES[k]), detected=np.array([False]))
    before = _state_of(predicted)
    sigma = config.bearing_sigma_rad
    bound = _influence_bound(flt.rule, _predicted_gain_vectors(predicted, sigma), sigma)
    flt.step(z[k] + bearing_rad + math.pi, OWNSHIP[k], float(TIMES[k]))
    return _change(flt, before), bound


@settings(max_examples=25, deadline=None)
@given(
    name=st.sampled_from(KALMAN),
    likelihood=st.sampled_from(["student-t", "huber"]),
    warmup=st.integers(0, 40),
    bias=st.floats(-0.2, 0.2),
    range_m=st.floats(3_000.0, 30_000.0),
    sigma_deg=st.floats(0.3, 3.0),
    nu=st.floats(1.0, 30.0),
    c=st.floats(0.5, 3.0),
)
def test_one_180_degree_outlier_moves_a_robust_kalman_filter_a_bounded_distance(
    name: str,
    likelihood: str,
    warmup: int,
    bias: float,
    range_m: float,
    sigma_deg: float,
    nu: float,
    c: float,
) -> None:
    """Whatever the geometry and the track's age, the change is at most the influence bound
    ``|P h| psi_max / sigma`` of the predicted state (for a bank: of every component).  The
    bearings carry a constant *bias*, so the track is in any state of disagreement with its
    prior."""
    sigma = math.radians(sigma_deg)
    config = FilterConfig(
        bearing_sigma_rad=sigma,
        process_noise=SCENARIO.process_noise,
        prior=PriorConfig(range_m=range_m, range_sigma_m=0.35 * range_m, bearing_sigma_rad=sigma),
        likelihood=likelihood,  # type: ignore[arg-type]
        likelihood_nu=nu,
        huber_c=c,
    )
    change, bound = _outlier_step(name, config, warmup, bias)
    assert np.all(change <= bound * (1.0 + 1e-9) + 1e-9), (change, bound)


@pytest.mark.parametrize("name", KALMAN)
def test_the_gaussian_update_is_not_bounded(name: str) -> None:
    """The yardstick: the same outlier moves the Gaussian filter far beyond the bound."""
    config = SCENARIO.filter_config(1, likelihood="huber")
    robust, bound = _outlier_step(name, config, 30, 0.0)
    gaussian, _ = _outlier_step(name, SCENARIO.filter_config(1), 30, 0.0)
    assert np.all(robust <= bound * (1 + 1e-9))
    assert gaussian.max() > 10.0 * bound.max()

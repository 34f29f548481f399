"""Our Cartesian ``imm`` against an IMM assembled from Stone Soup 1.9's parts on identical data.

Stone Soup 1.9 ships no IMM predictor or updater, so the oracle is the textbook cycle
(Bar-Shalom, Li and Kirubarajan 2001, sec. 11.6.6) with every Gaussian step done by Stone
Soup: its ``ExtendedKalmanPredictor`` per model (``ConstantVelocity(q_j)`` on both axes), its
``ExtendedKalmanUpdater`` in Joseph form with the analytic-Jacobian bearing of
``helpers/stonesoup_oracle`` (the frames and conventions are explained there), its
measurement prediction's innovation variance for each model's likelihood, and its
``gm_reduce_single`` for the mixing and for the output.  The transition matrix is
``scipy.linalg.expm`` of the chain's generator (ours is the closed form).  What this checks:
our mixing, model-matched prediction and update, model probabilities and mixture moments,
on issue 19's encounter with a target turn (preset ``manoeuvre60``), as it is and turned so
that its bearings cross +-180 degrees.
"""

from __future__ import annotations

import datetime as dt

import numpy as np
import pytest
import scipy.linalg

from ppf_tma.core.filters import IMMOptions, make_filter, prior_moments
from ppf_tma.core.filters.config import FilterConfig
from ppf_tma.core.filters.imm import stationary_probabilities
from ppf_tma.core.models import measure_bearings
from ppf_tma.core.presets import load_scenario

stonesoup = pytest.importorskip("stonesoup")

from helpers.stonesoup_oracle import (  # noqa: E402
    EPOCH,
    AnalyticBearing,
    relative_difference,
    rotate,
)
from stonesoup.functions import gm_reduce_single  # noqa: E402
from stonesoup.models.transition.linear import (  # noqa: E402
    CombinedLinearGaussianTransitionModel,
    ConstantVelocity,
)
from stonesoup.predictor.kalman import ExtendedKalmanPredictor  # noqa: E402
from stonesoup.types.angle import Bearing  # noqa: E402
from stonesoup.types.array import StateVectors  # noqa: E402
from stonesoup.types.detection import Detection  # noqa: E402
from stonesoup.types.hypothesis import SingleHypothesis  # noqa: E402
from stonesoup.types.state import GaussianState  # noqa: E402
from stonesoup.updater.kalman import ExtendedKalmanUpdater  # noqa: E402

SCENARIO = load_scenario("manoeuvre60")

OPTIONS = IMMOptions(
    coordinates="cartesian",
    manoeuvre_noise=1e-3,
    quiet_sojourn_s=1800.0,
    manoeuvre_sojourn_s=200.0,
)
RTOL = 1e-6


def _data(seed: int, rotation_deg: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Issue 19's encounter with a +60 degree target turn (preset ``manoeuvre60``), turned
    by ``rotation_deg``, with seeded Gaussian bearing noise."""
    times = SCENARIO.scan_times
    own = rotate(SCENARIO.ownship.state(times), rotation_deg)
    truth = rotate(SCENARIO.relative_states(SCENARIO.target_states()), rotation_deg)
    bearings = measure_bearings(truth, SCENARIO.noise(), np.random.default_rng(seed))
    return times, own, bearings


def _ours(config: FilterConfig, seed: int, rotation_deg: float) -> tuple[np.ndarray, ...]:
    times, own, z = _data(seed, rotation_deg)
    flt = make_filter("imm", config, np.random.default_rng(0))
    means, covs, probs = [], [], []
    for k, t in enumerate(times):
        est = flt.initialise(z[k], own[k], t) if k == 0 else flt.step(z[k], own[k], t)
        assert est.covariance is not None
        means.append(est.state[0] + own[k])
        covs.append(est.covariance[0])
        probs.append(np.exp(flt.log_probs[0]))
    return np.array(means), np.array(covs), np.array(probs)


def _stone_soup(config: FilterConfig, seed: int, rotation_deg: float) -> tuple[np.ndarray, ...]:
    times, own, z = _data(seed, rotation_deg)
    noises = (config.process_noise, config.imm.manoeuvre_noise)
    predictors = [
        ExtendedKalmanPredictor(
            CombinedLinearGaussianTransitionModel([ConstantVelocity(q), ConstantVelocity(q)])
        )
        for q in noises
    ]
    updater = ExtendedKalmanUpdater(measurement_model=None, use_joseph_cov=True)
    tau_0, tau_1 = config.imm.quiet_sojourn_s, config.imm.manoeuvre_sojourn_s
    generator = np.array([[-1.0 / tau_0, 1.0 / tau_0], [1.0 / tau_1, -1.0 / tau_1]])
    mean, cov = prior_moments(z[:1], own[:1, [1, 3]], config.prior)
    states = [GaussianState(mean[0] + own[0], cov[0], timestamp=EPOCH) for _ in noises]
    mu = np.array([tau_0, tau_1]) / (tau_0 + tau_1)
    means, covs, probs = [mean[0] + own[0]], [cov[0]], [mu]
    noise = np.array([[config.bearing_sigma_rad**2]])
    for k in range(1, times.shape[0]):
        stamp = EPOCH + dt.timedelta(seconds=float(times[k]))
        p = scipy.linalg.expm((times[k] - times[k - 1]) * generator)
        predicted = p.T @ mu  # c_j
        weights = p * mu[:, None] / predicted[None, :]  # mu_(i|j)
        vectors = StateVectors([s.state_vector for s in states])
        covars = np.stack([s.covar for s in states], axis=-1)
        model = AnalyticBearing(
            ndim_state=4,
            mapping=(2, 0),
            noise_covar=noise,
            translation_offset=np.array([[own[k, 2]], [own[k, 0]]]),
        )
        detection = Detection(
            np.array([[Bearing(z[k])]]), timestamp=stamp, measurement_model=model
        )
        updated, likelihood = [], np.empty(len(noises))
        for j, predictor in enumerate(predictors):
            mixed_mean, mixed_cov = gm_reduce_single(vectors, covars, weights[:, j])
            prediction = predictor.predict(
                GaussianState(mixed_mean, mixed_cov, timestamp=states[j].timestamp),
                timestamp=stamp,
            )
            hypothesis = SingleHypothesis(prediction, detection)
            update = updater.update(hypothesis)
            measured = update.hypothesis.measurement_prediction
            innovation = float(np.angle(np.exp(1j * (z[k] - float(measured.state_vector[0, 0])))))
            s = float(measured.covar[0, 0])
            likelihood[j] = np.exp(-0.5 * innovation**2 / s) / np.sqrt(2 * np.pi * s)
            updated.append(update)
        mu = predicted * likelihood / (predicted * likelihood).sum()
        states = updated
        out_mean, out_cov = gm_reduce_single(
            StateVectors([s.state_vector for s in states]),
            np.stack([s.covar for s in states], axis=-1),
            mu,
        )
        means.append(np.asarray(out_mean, float).ravel())
        covs.append(np.asarray(out_cov, float))
        probs.append(mu)
    return np.array(means), np.array(covs), np.array(probs)


@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("rotation_deg", [0.0, 100.0])
def test_cartesian_imm_agrees_with_an_imm_of_stone_soup_parts(
    seed: int, rotation_deg: float
) -> None:
    config = SCENARIO.filter_config(1, imm=OPTIONS)
    ours_m, ours_p, ours_mu = _ours(config, seed, rotation_deg)
    ref_m, ref_p, ref_mu = _stone_soup(config, seed, rotation_deg)
    mean_diff, cov_diff = relative_difference(ours_m, ref_m), relative_difference(ours_p, ref_p)
    print(
        f"imm seed {seed} rot {rotation_deg:g}: max rel diff mean {mean_diff:.2e}, "
        f"cov {cov_diff:.2e}, probabilities {np.abs(ours_mu - ref_mu).max():.2e}"
    )
    assert mean_diff < RTOL and cov_diff < RTOL
    np.testing.assert_allclose(ours_mu, ref_mu, atol=1e-7)
    np.testing.assert_allclose(ours_mu[0], stationary_probabilities(OPTIONS))
    assert ours_mu[:, 1].max() > 1.5 * ours_mu[0, 1]  # the turn moves the probabilities

"""Our ``ekf`` and ``ukf`` against Stone Soup 1.9's EKF and UKF on identical data.

How the comparison is made exact:

* Stone Soup runs on the ABSOLUTE target state ``[x, vx, y, vy]`` (east, north), with
  ``CombinedLinearGaussianTransitionModel([ConstantVelocity(q), ConstantVelocity(q)])``:
  its ``F`` and ``Q`` are ours, and a constant-velocity target needs no control term, since
  ``x_rel' + o' = F (x_rel + o)`` is our ``x_rel' = F x_rel - U`` with ``U = o' - F o``.
  Our relative estimates are compared after adding the ownship state.
* Its ``Cartesian2DToBearing`` measures ``atan2(s[m1] - o1, s[m0] - o0)`` (mathematical,
  counter-clockwise from its first mapped axis).  With ``mapping = (2, 0)`` and
  ``translation_offset = [o_north, o_east]`` that is ``atan2(east - o_e, north - o_n)``:
  exactly our nautical ``h(x) = atan2(x, y)`` of the relative state, a state permutation
  inside the model and no custom code.  The offset moves with the ownship, so a model is
  built per scan.
* The prior is our ``prior_moments`` (mean shifted by the ownship); the sigma points use
  the same ``alpha, beta, kappa``; Stone Soup averages the sigma-point bearings with the
  weighted circular mean and wraps every angle difference, as our ``ukf`` does.
* Stone Soup's EKF differentiates the bearing by forward differences (step ``1e8`` ulp,
  then ``mod_bearing`` of the difference): about 2e-7 relative error in ``H``, which the
  poorly observable geometry amplifies to ~1e-3 in the estimate after the ownship's turn.
  The exact comparison therefore gives Stone Soup's own bearing model an analytic Jacobian
  (:class:`AnalyticBearing`, derived in Stone Soup's frame and conventions); the model as
  shipped is also compared, to a tolerance that allows for its finite differences.  The
  updater uses the Joseph form (``use_joseph_cov=True``), as ours always does.
"""

from __future__ import annotations

import datetime as dt

import numpy as np
import pytest

from ppf_tma.core.filters import FilterConfig, UKFOptions, make_filter, prior_moments
from ppf_tma.core.models import measure_bearings
from ppf_tma.core.presets import load_scenario

stonesoup = pytest.importorskip("stonesoup")

from helpers.stonesoup_oracle import (  # noqa: E402
    EPOCH,
    AnalyticBearing,
    relative_difference,
    rotate,
)
from stonesoup.models.measurement.nonlinear import Cartesian2DToBearing  # noqa: E402
from stonesoup.models.transition.linear import (  # noqa: E402
    CombinedLinearGaussianTransitionModel,
    ConstantVelocity,
)
from stonesoup.predictor.kalman import (  # noqa: E402
    ExtendedKalmanPredictor,
    UnscentedKalmanPredictor,
)
from stonesoup.types.angle import Bearing  # noqa: E402
from stonesoup.types.detection import Detection  # noqa: E402
from stonesoup.types.hypothesis import SingleHypothesis  # noqa: E402
from stonesoup.types.state import GaussianState  # noqa: E402
from stonesoup.updater.kalman import (  # noqa: E402
    ExtendedKalmanUpdater,
    UnscentedKalmanUpdater,
)

SCENARIO = load_scenario("paper")


RTOL = 1e-6


def _data(seed: int, rotation_deg: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The paper scenario turned by ``rotation_deg`` (100: the target starts due south, so
    the bearings wrap through +-180 degrees), with seeded Gaussian bearing noise."""
    times = SCENARIO.scan_times
    own = rotate(SCENARIO.ownship.state(times), rotation_deg)
    truth = rotate(SCENARIO.relative_states(SCENARIO.target_states()), rotation_deg)
    bearings = measure_bearings(truth, SCENARIO.noise(), np.random.default_rng(seed))
    return times, own, bearings


def _ours(
    name: str, config: FilterConfig, seed: int, rotation_deg: float
) -> tuple[np.ndarray, np.ndarray]:
    times, own, z = _data(seed, rotation_deg)
    flt = make_filter(name, config, np.random.default_rng(0))
    means, covs = [], []
    for k, t in enumerate(times):
        est = flt.initialise(z[k], own[k], t) if k == 0 else flt.step(z[k], own[k], t)
        assert est.covariance is not None
        means.append(est.state[0] + own[k])  # absolute, as Stone Soup's
        covs.append(est.covariance[0])
    return np.array(means), np.array(covs)


def _stone_soup(
    kind: str,
    config: FilterConfig,
    seed: int,
    rotation_deg: float,
    model_class: type = AnalyticBearing,
) -> tuple[np.ndarray, np.ndarray]:
    times, own, z = _data(seed, rotation_deg)
    q = config.process_noise
    motion = CombinedLinearGaussianTransitionModel([ConstantVelocity(q), ConstantVelocity(q)])
    noise = np.array([[config.bearing_sigma_rad**2]])
    opts = config.ukf
    if kind == "ekf":
        predictor = ExtendedKalmanPredictor(motion)
        updater = ExtendedKalmanUpdater(measurement_model=None, use_joseph_cov=True)
    else:
        predictor = UnscentedKalmanPredictor(
            motion, alpha=opts.alpha, beta=opts.beta, kappa=opts.kappa
        )
        updater = UnscentedKalmanUpdater(
            measurement_model=None, alpha=opts.alpha, beta=opts.beta, kappa=opts.kappa
        )
    mean, cov = prior_moments(z[:1], own[:1, [1, 3]], config.prior)
    state = GaussianState(mean[0] + own[0], cov[0], timestamp=EPOCH)
    means, covs = [np.asarray(state.state_vector, float).ravel()], [np.asarray(state.covar)]
    for k in range(1, times.shape[0]):
        stamp = EPOCH + dt.timedelta(seconds=float(times[k]))
        model = model_class(
            ndim_state=4,
            mapping=(2, 0),
            noise_covar=noise,
            translation_offset=np.array([[own[k, 2]], [own[k, 0]]]),
        )
        detection = Detection(
            np.array([[Bearing(z[k])]]), timestamp=stamp, measurement_model=model
        )
        prediction = predictor.predict(state, timestamp=stamp)
        state = updater.update(SingleHypothesis(prediction, detection))
        means.append(np.asarray(state.state_vector, float).ravel())
        covs.append(np.asarray(state.covar, float))
    return np.array(means), np.array(covs)


CONFIGS = {
    "paper": SCENARIO.filter_config(1),
    "julier": SCENARIO.filter_config(1, ukf=UKFOptions(alpha=1.0, beta=0.0, kappa=-1.0)),
    "scaled": SCENARIO.filter_config(1, ukf=UKFOptions(alpha=0.5, beta=2.0, kappa=0.0)),
}


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("rotation_deg", [0.0, 100.0])
def test_ekf_agrees_with_stone_soup(seed: int, rotation_deg: float) -> None:
    config = CONFIGS["paper"]
    ours_m, ours_p = _ours("ekf", config, seed, rotation_deg)
    ref_m, ref_p = _stone_soup("ekf", config, seed, rotation_deg)
    mean_diff, cov_diff = relative_difference(ours_m, ref_m), relative_difference(ours_p, ref_p)
    print(
        f"ekf seed {seed} rot {rotation_deg:g}: max rel diff mean {mean_diff:.2e}, "
        f"cov {cov_diff:.2e}"
    )
    assert mean_diff < RTOL and cov_diff < RTOL


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_ekf_is_close_to_stone_soup_with_its_numerical_jacobian(seed: int) -> None:
    """The shipped model's forward-difference ``H`` (~2e-7 relative error) alone moves the
    estimates by up to a few 1e-3 relative; before the ownship's turn far less."""
    config = CONFIGS["paper"]
    ours_m, ours_p = _ours("ekf", config, seed, 0.0)
    ref_m, ref_p = _stone_soup("ekf", config, seed, 0.0, Cartesian2DToBearing)
    mean_diff, cov_diff = relative_difference(ours_m, ref_m), relative_difference(ours_p, ref_p)
    print(f"ekf (numerical H) seed {seed}: max rel diff mean {mean_diff:.2e}, cov {cov_diff:.2e}")
    assert mean_diff < 2e-2 and cov_diff < 2e-2


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("params", sorted(CONFIGS))
@pytest.mark.parametrize("rotation_deg", [0.0, 100.0])
def test_ukf_agrees_with_stone_soup(seed: int, params: str, rotation_deg: float) -> None:
    config = CONFIGS[params]
    ours_m, ours_p = _ours("ukf", config, seed, rotation_deg)
    ref_m, ref_p = _stone_soup("ukf", config, seed, rotation_deg)
    mean_diff, cov_diff = relative_difference(ours_m, ref_m), relative_difference(ours_p, ref_p)
    print(
        f"ukf[{params}] seed {seed} rot {rotation_deg:g}: max rel diff mean {mean_diff:.2e}, "
        f"cov {cov_diff:.2e}"
    )
    assert mean_diff < RTOL and cov_diff < RTOL


def test_the_turned_scenario_crosses_the_bearing_cut() -> None:
    """The 100-degree case really exercises the wrapping: bearings on both sides of +-pi."""
    _, _, z = _data(0, 100.0)
    assert (z > 3.0).any() and (z < -3.0).any()

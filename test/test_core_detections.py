"""Missed detections: ``step(..., detected=mask)`` in every filter and ``run_chunk``'s
``detections``.  A run without a bearing is predicted and not updated (nor resampled); its
numbers do not depend on the other runs of its batch, and no mask gives today's numbers."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from ppf_tma.core.cell_results import ChunkOutput
from ppf_tma.core.filters import (
    FILTERS,
    BearingFilter,
    Estimate,
    KalmanFilterBase,
    ParticleFilterBase,
    PossibilityParticleFilter,
    RangeParameterisedEKF,
    check_detections,
    make_filter,
    ppf_variant,
)
from ppf_tma.core.filters.kalman_common import cv_predict
from ppf_tma.core.filters.moments import weighted_mean
from ppf_tma.core.models import ownship_term, process_noise_cov, propagate_cv, transition_matrix
from ppf_tma.core.montecarlo import CellSpec, run_chunk, simulate_runs
from ppf_tma.core.presets import load_scenario

SCENARIO = load_scenario("paper")
TIMES = SCENARIO.scan_times
OWNSHIP = SCENARIO.ownship.state(TIMES)
KALMAN = ["ekf", "mpekf", "rpekf", "ukf", "imm"]
CASES = [(name, "default") for name in FILTERS] + [("ppf", "transition"), ("ppf", "alg1")]
"""Every filter, and the PPF variants whose prediction changes the weights or the noise."""
RUNS = 7


def _filter(name: str, variant: str, seeds: list[int], particles: int = 200) -> BearingFilter:
    config = SCENARIO.filter_config(particles, ppf=ppf_variant(variant))
    return make_filter(name, config, [np.random.default_rng([17, s]) for s in seeds])


def _outputs(est: Estimate) -> list[np.ndarray]:
    assert est.covariance is not None and est.map_state is not None
    return [est.state, est.covariance, est.map_state]


def _drive(
    flt: BearingFilter, bearings: np.ndarray, mask: np.ndarray | None, pass_mask: bool = True
) -> list[np.ndarray]:
    """Every scan's state, covariance and MAP state, then the final particles (and weights).

    ``mask`` None with ``pass_mask`` False calls ``step`` without the argument."""
    out = _outputs(flt.initialise(bearings[:, 0], OWNSHIP[0], float(TIMES[0]), True))
    for k in range(1, bearings.shape[1]):
        sigma = math.radians(1.5) if k % 4 == 0 else None
        args = (bearings[:, k], OWNSHIP[k], float(TIMES[k]), sigma, True)
        if pass_mask:
            est = flt.step(*args, detected=None if mask is None else mask[:, k])
        else:
            est = flt.step(*args)
        out += _outputs(est)
    out.append(flt.particles)
    if isinstance(flt, ParticleFilterBase):
        out.append(flt.log_w)
    if isinstance(flt, RangeParameterisedEKF):
        out.append(flt.log_weights)
    return out


def _random_mask(runs: int, scans: int, seed: int = 8) -> np.ndarray:
    """About 30 % misses, a scan every run misses, one every run sees, a long gap in run 3."""
    mask = np.random.default_rng(seed).random((runs, scans)) < 0.7
    mask[:, 0] = True
    mask[:, 5] = False
    mask[:, 6] = True
    mask[3, 20:30] = False
    return mask


@pytest.mark.parametrize(("name", "variant"), CASES)
def test_a_masked_batch_gives_each_run_what_it_gives_alone(name: str, variant: str) -> None:
    """np.array_equal for every output of every scan; a missed run's bearing may be NaN."""
    _, bearings = simulate_runs(SCENARIO, math.inf, 5, range(RUNS))
    mask = _random_mask(RUNS, SCENARIO.scans)
    bearings[~mask] = np.nan
    batched = _drive(_filter(name, variant, list(range(RUNS))), bearings, mask)
    for r in range(RUNS):
        alone = _drive(_filter(name, variant, [r]), bearings[r : r + 1], mask[r : r + 1])
        for got, want in zip(alone, batched, strict=True):
            assert np.array_equal(got[0], want[r]), (name, variant, r)


@pytest.mark.parametrize(("name", "variant"), CASES)
def test_no_mask_equals_an_all_true_mask(name: str, variant: str) -> None:
    """No argument, ``detected=None``, an all-true array and an all-true list: the same
    numbers (the one-off check against the commit before the mask was added is in the
    commit message)."""
    _, bearings = simulate_runs(SCENARIO, 5.0, 6, range(3))
    without = _drive(_filter(name, variant, [0, 1, 2]), bearings, None, pass_mask=False)
    none = _drive(_filter(name, variant, [0, 1, 2]), bearings, None)
    ones = _drive(_filter(name, variant, [0, 1, 2]), bearings, np.ones((3, 49), bool))
    flt = _filter(name, variant, [0, 1, 2])
    listed = _outputs(flt.initialise(bearings[:, 0], OWNSHIP[0], 0.0, True))
    for k in range(1, 49):
        sigma = math.radians(1.5) if k % 4 == 0 else None
        est = flt.step(bearings[:, k], OWNSHIP[k], float(TIMES[k]), sigma, True, [True] * 3)
        listed += _outputs(est)
    for a, b, c, d in zip(without, none, ones, listed, strict=False):
        assert np.array_equal(a, b) and np.array_equal(a, c) and np.array_equal(a, d), name


@pytest.mark.parametrize("name", list(FILTERS))
@pytest.mark.parametrize(
    ("detected", "got"),
    [
        (np.ones(4, bool), "dtype bool and shape (4,)"),
        (np.ones((3, 1), bool), "dtype bool and shape (3, 1)"),
        (True, "dtype bool and shape ()"),
        (np.ones(3, int), "dtype int64 and shape (3,)"),
        ([1.0, 0.0, 1.0], "dtype float64 and shape (3,)"),
    ],
)
def test_a_bad_mask_raises_naming_detected_and_its_shape(
    name: str, detected: object, got: str
) -> None:
    flt = _filter(name, "default", [0, 1, 2], particles=20)
    flt.initialise(1.4, OWNSHIP[0], 0.0)
    message = f"detected must be None or a bool array of shape (3,), got {got}"
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        flt.step(1.4, OWNSHIP[1], 40.0, detected=detected)  # type: ignore[arg-type]
    assert flt.scans == 1 and flt.time_s == 0.0


@pytest.mark.parametrize("name", list(FILTERS))
def test_only_the_detected_runs_bearings_must_be_finite(name: str) -> None:
    flt = _filter(name, "default", [0, 1, 2], particles=20)
    flt.initialise(1.4, OWNSHIP[0], 0.0)
    est = flt.step([1.4, math.nan, math.inf], OWNSHIP[1], 40.0, detected=[True, False, False])
    assert np.isfinite(est.state).all() and est.scans == 2 and flt.scans == 2
    with pytest.raises(
        ValueError, match=r"bearing_rad must be finite in the detected runs.*\[1\]"
    ):
        flt.step([1.4, math.nan, 1.4], OWNSHIP[2], 80.0, detected=np.array([True, True, False]))
    with pytest.raises(ValueError, match="bearing_rad must be finite"):
        flt.step(math.nan, OWNSHIP[2], 80.0, detected=np.ones(3, bool))
    assert flt.scans == 2 and flt.time_s == 40.0


def test_a_failed_kalman_update_names_the_batch_run_and_changes_nothing() -> None:
    """The EKF refuses a bearing at a predicted range below 1 m in run 2 (detected), while
    run 0 (missed) and run 1 (detected) are fine: the message names run 2, not its row
    among the detected runs, and the filter is unchanged."""
    flt = _filter("ekf", "default", [0, 1, 2])
    assert isinstance(flt, KalmanFilterBase)
    est = flt.initialise(1.0, OWNSHIP[0], 0.0)
    jump = np.tile(OWNSHIP[0], (3, 1))
    jump[:, 0] += 40.0 * OWNSHIP[0, 1]
    jump[:, 2] += 40.0 * OWNSHIP[0, 3]
    jump[2, 0] += est.state[2, 0] + 40.0 * est.state[2, 1]  # onto run 2's predicted target
    jump[2, 2] += est.state[2, 2] + 40.0 * est.state[2, 3]
    before = [a.copy() for a in flt._state()]
    with pytest.raises(ValueError, match=r"predicted range below 1.0 m in run\(s\) \[2\]"):
        flt.step(1.0, jump, 40.0, detected=[False, True, True])
    assert all(np.array_equal(a, b) for a, b in zip(before, flt._state(), strict=True))
    assert flt.scans == 1
    # missed there, the same run is simply predicted
    est = flt.step(1.0, jump, 40.0, detected=[False, True, False])
    assert np.isfinite(est.state).all()


# -- a run that misses every later scan follows the constant-velocity prediction -----------


def _missed_from(k0: int, flt: BearingFilter, bearings: np.ndarray) -> list[Estimate]:
    """Run 0 misses every scan from ``k0`` on, run 1 sees them all."""
    ests = [flt.initialise(bearings[:, 0], OWNSHIP[0], 0.0, True)]
    for k in range(1, bearings.shape[1]):
        mask = np.array([k < k0, True])
        ests.append(flt.step(bearings[:, k], OWNSHIP[k], float(TIMES[k]), None, True, mask))
    return ests


def _cv(state: np.ndarray, k: int) -> np.ndarray:
    """``F x - U`` from scan ``k - 1`` to scan ``k``."""
    dt = float(TIMES[k] - TIMES[k - 1])
    return propagate_cv(state, dt) - ownship_term(OWNSHIP[k - 1], OWNSHIP[k], dt)


@pytest.mark.parametrize("name", ["ekf", "ukf"])
def test_a_kalman_run_without_bearings_is_the_cv_prediction(name: str) -> None:
    """Mean ``F x - U`` exactly, covariance ``F P F^T + Q`` (to round-off)."""
    _, bearings = simulate_runs(SCENARIO, math.inf, 3, range(2))
    ests = _missed_from(12, _filter(name, "default", [0, 1]), bearings)
    f = transition_matrix(40.0)
    q = process_noise_cov(40.0, SCENARIO.process_noise)
    for k in range(12, 49):
        prev, now = ests[k - 1], ests[k]
        assert np.array_equal(now.state[0], _cv(prev.state[0], k)), k
        assert prev.covariance is not None and now.covariance is not None
        want = f @ prev.covariance[0] @ f.T + q
        np.testing.assert_allclose(now.covariance[0], want, rtol=1e-12, atol=1e-9)
        assert not np.array_equal(now.state[1], _cv(prev.state[1], k))  # run 1 is updated


def test_an_mpekf_run_without_bearings_is_the_cv_prediction() -> None:
    """The exact MP transition: ``F x - U`` up to the round-off of the MP maps."""
    _, bearings = simulate_runs(SCENARIO, math.inf, 3, range(2))
    ests = _missed_from(12, _filter("mpekf", "default", [0, 1]), bearings)
    for k in range(12, 49):
        want = _cv(ests[k - 1].state[0], k)
        np.testing.assert_allclose(ests[k].state[0], want, rtol=1e-9, atol=1e-6)


def test_an_rpekf_run_without_bearings_predicts_its_components_and_keeps_its_weights() -> None:
    _, bearings = simulate_runs(SCENARIO, math.inf, 3, range(2))
    flt = _filter("rpekf", "default", [0, 1])
    assert isinstance(flt, RangeParameterisedEKF)
    ests = [flt.initialise(bearings[:, 0], OWNSHIP[0], 0.0)]
    for k in range(1, 49):
        means, covs, log_w = (a.copy() for a in flt._state())
        detected = [k < 12, True]
        ests.append(flt.step(bearings[:, k], OWNSHIP[k], float(TIMES[k]), detected=detected))
        if k < 12:
            continue
        dt = float(TIMES[k] - TIMES[k - 1])
        u = ownship_term(OWNSHIP[k - 1], OWNSHIP[k], dt)[None]
        want_mean, want_cov = cv_predict(means[:1], covs[:1], dt, u, SCENARIO.process_noise)
        assert np.array_equal(flt.means[0], want_mean[0])
        assert np.array_equal(flt.covs[0], want_cov[0])
        assert np.array_equal(flt.log_weights[0], log_w[0])
        assert not np.array_equal(flt.log_weights[1], log_w[1])
        np.testing.assert_allclose(ests[k].state[0], _cv(ests[k - 1].state[0], k), atol=1e-6)


def _accumulated_noise_cov(scans: int) -> np.ndarray:
    """Covariance of the process noise a particle picks up over ``scans`` predictions."""
    f = transition_matrix(40.0)
    q = process_noise_cov(40.0, SCENARIO.process_noise)
    cov = np.zeros((4, 4))
    for _ in range(scans):
        cov = f @ cov @ f.T + q
    return cov


@pytest.mark.parametrize("name", ["pf", "ppf"])
def test_a_particle_run_without_bearings_drifts_only_by_process_noise(name: str) -> None:
    """From scan 12 on every run misses: no weight changes, no resampling (each particle
    moves by ``F x - U`` plus its own noise, metres, not a jump to another ancestor), and the
    weighted mean departs from the CV prediction of the mean at scan 11 only by the weighted
    process noise, ``delta ~ N(0, sum p_i^2 Q_acc)``: the Mahalanobis distances of 100 runs
    are chi^2(4) (Kolmogorov-Smirnov)."""
    runs, k0 = 100, 12
    _, bearings = simulate_runs(SCENARIO, math.inf, 4, range(runs))
    flt = _filter(name, "default", list(range(runs)), particles=300)
    assert isinstance(flt, ParticleFilterBase)
    est = flt.initialise(bearings[:, 0], OWNSHIP[0], 0.0)
    for k in range(1, k0):
        est = flt.step(bearings[:, k], OWNSHIP[k], float(TIMES[k]))
    probabilities, log_w = flt.probabilities(), flt.log_w.copy()
    mean = weighted_mean(probabilities, flt.cloud)  # of the resampled cloud
    for k in range(k0, 49):
        before = flt.cloud.copy()
        est = flt.step(np.nan, OWNSHIP[k], float(TIMES[k]), detected=np.zeros(runs, bool))
        assert np.array_equal(flt.log_w, log_w)
        moved = flt.particles - _cv(np.swapaxes(before, 1, 2), k)
        assert np.abs(moved[..., [0, 2]]).max() < 20.0  # process noise: ~1 m a scan
        mean = _cv(mean, k)
    np.testing.assert_array_equal(flt.probabilities(), probabilities)
    cov = _accumulated_noise_cov(49 - k0)
    delta = est.state - mean
    scale = (probabilities**2).sum(axis=1)
    d2 = np.einsum("ri,ij,rj->r", delta, np.linalg.inv(cov), delta) / scale
    assert d2.max() < stats.chi2.ppf(1.0 - 1e-6, 4), d2
    assert stats.kstest(d2, stats.chi2(4).cdf).pvalue > 1e-3, d2
    assert 2.9 < d2.mean() < 5.1, d2  # 4 +- 4 standard errors of the mean of 100
    assert np.hypot(delta[:, 0], delta[:, 2]).max() < 100.0  # metres, against km of spread


def test_ppf_transition_weighting_still_applies_to_a_missed_scan() -> None:
    """Alg. 1 line 6 is part of the prediction: ``w = phi w``, renormalised by the max."""
    flt = _filter("ppf", "transition", [0])
    assert isinstance(flt, PossibilityParticleFilter)
    flt.initialise(1.4, OWNSHIP[0], 0.0)
    before = flt.log_w.copy()
    flt.step(np.nan, OWNSHIP[1], 40.0, detected=[False])
    want = before - 0.5 * (flt._noise * flt._noise).sum(axis=1)
    np.testing.assert_allclose(flt.log_w, want - want.max(axis=1, keepdims=True), atol=1e-12)
    assert flt.log_w.max() == 0.0


# -- convergence after a gap on the paper scenario ------------------------------------------

GAP = slice(25, 33)
"""Scans 25-32 (t = 1000-1280 s, just after the ownship's turn) are missed in every run."""
ALLOWED_DIVERGENCES = {
    "ppf": 3,
    "pf": 3,
    "ekf": 20,
    "mpekf": 5,
    "rpekf": 5,
    "ukf": 5,
    "imm": 20,
    "mle": 5,
}
"""Runs of ``RUNS_OF`` allowed to end more than 1 km off.  Measured (seed 1): 0 of 30 for
the PPF, 1 of 30 for the PF (N = 3000), 0 of 100 for the MP-EKF, RP-EKF and UKF; the Cartesian
EKF 11 of 100 (7 with seed 2, 0 without the gap): its prediction stays consistent through the
gap (NEES about 2.4 at its end), but its first update about a mean km off the truth, with a
range uncertainty of km, linearises badly and turns it optimistic; the IMM, whose models are
that EKF's, 14 of 100.  The batch ``mle``: 0 of 100 (RMS 199 m)."""
RUNS_OF = {
    "ppf": 30,
    "pf": 30,
    "ekf": 100,
    "mpekf": 100,
    "rpekf": 100,
    "ukf": 100,
    "imm": 100,
    "mle": 100,
}


@pytest.mark.parametrize("name", list(FILTERS))
def test_the_filters_converge_after_a_gap_of_missed_scans(name: str) -> None:
    runs = RUNS_OF[name]
    detections = np.ones((runs, SCENARIO.scans), bool)
    detections[:, GAP] = False
    particles = 3000 if name in ("pf", "ppf") else 1
    spec = CellSpec(name, particles)
    errors = run_chunk(SCENARIO, spec, 1, list(range(runs)), detections).errors_m
    final = errors[:, -1]
    converged = final < SCENARIO.divergence_threshold_m
    final_rms = float(np.sqrt(np.mean(final[converged] ** 2)))
    print(f"{name}: {np.sum(~converged)} of {runs} diverged, the others' RMS {final_rms:.0f} m")
    assert np.isfinite(errors).all()
    assert np.sum(~converged) <= ALLOWED_DIVERGENCES[name]
    assert final_rms < 600.0
    assert np.median(errors[:, GAP.stop - 1]) > np.median(errors[:, GAP.start - 1])  # drifted


# -- the Monte Carlo runner -----------------------------------------------------------------


def test_run_chunk_with_detections_is_batch_independent_and_all_true_is_none() -> None:
    spec = CellSpec("ppf", 200, 5.0)
    mask = _random_mask(4, SCENARIO.scans, seed=2)

    def errors(out: ChunkOutput) -> tuple[np.ndarray, np.ndarray]:
        return out.errors_m, out.map_errors_m

    batched = errors(run_chunk(SCENARIO, spec, 3, [0, 1, 2, 3], mask))
    for r in range(4):
        alone = errors(run_chunk(SCENARIO, spec, 3, [r], mask[r : r + 1]))
        for got, want in zip(alone, batched, strict=True):
            assert np.array_equal(got[0], want[r])
    plain = errors(run_chunk(SCENARIO, spec, 3, [0, 1]))
    ones = errors(run_chunk(SCENARIO, spec, 3, [0, 1], np.ones((2, SCENARIO.scans), bool)))
    assert all(np.array_equal(a, b) for a, b in zip(plain, ones, strict=True))
    assert not np.array_equal(batched[0][:2], plain[0])


@pytest.mark.parametrize(
    ("detections", "message"),
    [
        (np.ones((2, 48), bool), r"shape \(2, 49\), got dtype bool and shape \(2, 48\)"),
        (np.ones((3, 49), bool), r"shape \(2, 49\), got dtype bool and shape \(3, 49\)"),
        (np.ones((2, 49), int), r"got dtype int64 and shape \(2, 49\)"),
        ([[True] * 49] * 2, r"got dtype bool and shape \(2, 49\)"),  # not an array
    ],
)
def test_run_chunk_validates_its_detections(detections: object, message: str) -> None:
    if isinstance(detections, list):  # check_detections takes array-likes; run_chunk arrays
        assert check_detections(detections, 2, 49) is not None
        with pytest.raises(ValueError, match=message):
            check_detections(detections, 3, 49)
        return
    with pytest.raises(ValueError, match=message):
        run_chunk(SCENARIO, CellSpec("ekf", 1), 0, [0, 1], detections)  # type: ignore[arg-type]

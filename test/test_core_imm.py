"""The interacting-multiple-model filter ``imm``: its Markov chain, the mixing (property
tests), its reduction to the ``ekf`` and ``mpekf`` when both models are the same, the leg
detector, consistency on constant-velocity runs and a target that turns.  The cross-check
against Stone Soup is in ``test_core_imm_stonesoup``."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st

from ppf_tma.core.filters import IMMOptions, make_filter
from ppf_tma.core.filters.imm import (
    InteractingMultipleModelFilter,
    detect_legs,
    mix,
    mixing_weights,
    model_transitions,
    stationary_probabilities,
)
from ppf_tma.core.filters.imm_coordinates import CARTESIAN, MODIFIED_POLAR
from ppf_tma.core.filters.kalman_common import cholesky
from ppf_tma.core.filters.mpekf import B
from ppf_tma.core.initiation import initiate
from ppf_tma.core.metrics import position_error
from ppf_tma.core.models import measure_bearings, process_noise_cov, propagate_cv
from ppf_tma.core.montecarlo import CellSpec, simulate_batch
from ppf_tma.core.presets import load_scenario
from ppf_tma.core.runs import run_seed
from ppf_tma.core.statistics import chi2_band, nees

SCENARIO = load_scenario("paper")
TIMES = SCENARIO.scan_times
OWNSHIP = SCENARIO.ownship.state(TIMES)
TRUTH = SCENARIO.relative_states(SCENARIO.target_states())

sojourns = st.floats(1.0, 1e5)


# -- the Markov chain -----------------------------------------------------------------------


@settings(max_examples=60, deadline=None)
@given(tau_0=sojourns, tau_1=sojourns, dt=st.floats(0.01, 1e4), dt2=st.floats(0.01, 1e4))
def test_the_transitions_are_the_continuous_chain(
    tau_0: float, tau_1: float, dt: float, dt2: float
) -> None:
    """``p(T)`` is ``expm(T Lambda)`` of the generator with rates ``1/tau_0`` and
    ``1/tau_1``: rows sum to 1, the stationary distribution stays, and ``p(T1 + T2) =
    p(T1) p(T2)`` (so the scan rate does not change the model)."""
    options = IMMOptions(quiet_sojourn_s=tau_0, manoeuvre_sojourn_s=tau_1)
    generator = np.array([[-1.0 / tau_0, 1.0 / tau_0], [1.0 / tau_1, -1.0 / tau_1]])
    p = model_transitions(dt, options)
    np.testing.assert_allclose(p, scipy.linalg.expm(dt * generator), atol=1e-12)
    np.testing.assert_allclose(p.sum(axis=1), 1.0, atol=1e-15)
    assert (p >= 0.0).all()
    pi = stationary_probabilities(options)
    np.testing.assert_allclose(pi @ p, pi, atol=1e-12)
    np.testing.assert_allclose(
        model_transitions(dt + dt2, options), p @ model_transitions(dt2, options), atol=1e-12
    )


# -- the mixing -----------------------------------------------------------------------------


def _gaussians(rng: np.random.Generator, runs: int, models: int) -> tuple[np.ndarray, ...]:
    means = rng.normal(0.0, 1.0, (runs, models, 4)) * np.array([1e4, 3.0, 1e4, 3.0])
    factors = rng.normal(0.0, 1.0, (runs, models, 4, 4)) * np.array([1e3, 1.0, 1e3, 1.0])
    covs = factors @ np.swapaxes(factors, -1, -2) + 1e-6 * np.eye(4)
    return means, covs


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    log_quiet=st.floats(-700.0, -1e-9),
    tau_0=sojourns,
    tau_1=sojourns,
    dt=st.floats(0.1, 1e4),
)
def test_mixing_keeps_probabilities_and_positive_definite_covariances(
    seed: int, log_quiet: float, tau_0: float, tau_1: float, dt: float
) -> None:
    """Whatever the model probabilities (down to ``e^-700``) and the chain: the predicted
    probabilities sum to 1, each model's mixing probabilities sum to 1, and every mixed
    covariance is symmetric positive definite (a convex combination of PD matrices and
    spreads), in Cartesian and in modified-polar coordinates."""
    rng = np.random.default_rng(seed)
    quiet = math.exp(log_quiet)
    log_probs = np.log(np.array([[quiet, 1.0 - quiet], [1.0 - quiet, quiet], [0.5, 0.5]]))
    transitions = model_transitions(
        dt, IMMOptions(quiet_sojourn_s=tau_0, manoeuvre_sojourn_s=tau_1)
    )
    log_predicted, weights = mixing_weights(log_probs, transitions)
    np.testing.assert_allclose(np.exp(log_predicted).sum(axis=1), 1.0, rtol=1e-12)
    np.testing.assert_allclose(weights.sum(axis=1), 1.0, rtol=1e-12)
    assert (weights >= 0.0).all()
    means, covs = _gaussians(rng, 3, 2)
    for coordinates in (CARTESIAN, MODIFIED_POLAR):
        mixed_means, mixed_covs = mix(weights, means, covs, coordinates.deviation)
        assert np.isfinite(mixed_means).all()
        np.testing.assert_array_equal(mixed_covs, np.swapaxes(mixed_covs, -1, -2))
        _, positive = cholesky(mixed_covs)
        assert positive.all()


def test_mixing_in_modified_polar_averages_the_bearing_on_the_circle() -> None:
    """Two models at bearings +-179 degrees mix to 180, not to 0."""
    means = np.zeros((1, 2, 4))
    means[0, :, B] = np.radians([179.0, -179.0])
    covs = np.tile(np.eye(4) * 1e-6, (1, 2, 1, 1))
    weights = np.full((1, 2, 2), 0.5)
    mixed, cov = mix(weights, means, covs, MODIFIED_POLAR.deviation)
    np.testing.assert_allclose(np.abs(np.degrees(mixed[0, :, B])), 180.0, atol=1e-9)
    assert cov[0, 0, B, B] < 1e-3  # the spread of 1 degree, not of 358


# -- equal models: the IMM is its base filter -------------------------------------------------


@pytest.mark.parametrize(("coordinates", "base"), [("mp", "mpekf"), ("cartesian", "ekf")])
@pytest.mark.parametrize("likelihood", ["gaussian", "student-t", "huber"])
def test_with_equal_models_the_imm_is_its_base_filter(
    coordinates: str, base: str, likelihood: str
) -> None:
    """Mixing copies of one Gaussian changes nothing and the probabilities stay stationary:
    every estimate and covariance equals the ``mpekf``'s (MP) or the ``ekf``'s (Cartesian)
    to round-off, gate and robust updates included."""
    runs = 3
    z = np.stack(
        [measure_bearings(TRUTH, SCENARIO.noise(3.0), np.random.default_rng(r)) for r in range(3)]
    )
    options = IMMOptions(coordinates=coordinates, manoeuvre_noise=SCENARIO.process_noise)
    config = SCENARIO.filter_config(1, likelihood=likelihood, gate_sigma=4.0, imm=options)
    imm = make_filter("imm", config, [np.random.default_rng(r) for r in range(runs)])
    other = make_filter(base, config, [np.random.default_rng(r) for r in range(runs)])
    # the IMM keeps its robust updates' own covariance (imm.covariance_floor is False:
    # docs/filters.md); its base filter is compared with the same update
    other.rule = dataclasses.replace(other.rule, covariance_floor=False)
    for k, t in enumerate(TIMES):
        if k == 0:
            a, b = imm.initialise(z[:, 0], OWNSHIP[0], t), other.initialise(z[:, 0], OWNSHIP[0], t)
        else:
            a, b = imm.step(z[:, k], OWNSHIP[k], t), other.step(z[:, k], OWNSHIP[k], t)
        assert a.covariance is not None and b.covariance is not None
        np.testing.assert_allclose(a.state, b.state, rtol=1e-9, atol=1e-6)
        np.testing.assert_allclose(
            a.covariance, b.covariance, rtol=1e-8, atol=1e-8 * np.abs(b.covariance).max()
        )
    np.testing.assert_array_equal(imm.gated_scans, other.gated_scans)
    assert isinstance(imm, InteractingMultipleModelFilter)
    np.testing.assert_allclose(
        imm.model_probabilities, np.tile(stationary_probabilities(options), (runs, 1))
    )


# -- the leg detector -----------------------------------------------------------------------


def test_the_leg_detector_declares_once_per_excursion_with_hysteresis() -> None:
    """A probability that crosses leg_on twice without falling to leg_off is one leg
    change; its start is when it first rose above leg_off; after a fall to leg_off the
    next crossing is a new leg change."""
    options = IMMOptions(leg_on=0.6, leg_off=0.2)
    trace = [0.05, 0.1, 0.3, 0.5, 0.7, 0.4, 0.65, 0.25, 0.15, 0.3, 0.8, 0.9]
    armed, onset = np.ones(1, bool), np.full(1, math.nan)
    legs, starts = [], []
    for k, p in enumerate(trace):
        decision = detect_legs(np.array([p]), armed, onset, 10.0 * k, options)
        armed, onset = decision.armed, decision.onset_s
        if decision.new_leg[0]:
            legs.append(k)
            starts.append(float(decision.onset_s[0]))
    assert legs == [4, 10] and starts == [20.0, 90.0]


def test_the_filter_reports_its_legs() -> None:
    """The filter's legs grow with the detector and leg_start_s is the onset; the first
    leg starts at the first bearing."""
    options = IMMOptions(coordinates="cartesian", leg_on=0.5, leg_off=0.2)
    flt = make_filter("imm", SCENARIO.filter_config(1, imm=options), np.random.default_rng(0))
    assert isinstance(flt, InteractingMultipleModelFilter)
    flt.initialise(float(TRUTH[0, 0]), OWNSHIP[0], 7.0)
    np.testing.assert_array_equal(flt.leg_start_s, [7.0])
    np.testing.assert_array_equal(flt.legs, [0])


# -- consistency and a turning target --------------------------------------------------------


def _switching_truths(runs: int, seed: int) -> np.ndarray:
    """Relative truths of the paper scenario drawn from the IMM's own model: the target starts
    as the preset's, then each scan's model follows the chain (the shipped sojourn times)
    and its velocity walks with that model's ``q`` (the quiet ``process_noise``, the
    manoeuvre model's ``manoeuvre_noise``)."""
    config = SCENARIO.filter_config(1)
    options = config.imm
    noises = (config.process_noise, options.manoeuvre_noise)
    rng = np.random.default_rng(seed)
    truths = np.empty((runs, TIMES.size, 4))
    for r in range(runs):
        state = SCENARIO.target_states()[0]
        model = int(rng.random() < stationary_probabilities(options)[1])
        truths[r, 0] = state
        for k in range(1, TIMES.size):
            dt = float(TIMES[k] - TIMES[k - 1])
            model = int(rng.random() < model_transitions(dt, options)[model, 1])
            chol = np.linalg.cholesky(process_noise_cov(dt, noises[model]))
            state = propagate_cv(state, dt) + chol @ rng.standard_normal(4)
            truths[r, k] = state
    return truths - OWNSHIP[None]


def test_nees_on_the_imms_own_model_is_inside_the_chi_square_band() -> None:
    """Consistency of the mixture's covariance: on truths drawn from the IMM's own switching
    model (quiet and manoeuvre legs), the mean NEES over 200 runs and the last third of the
    scans is not optimistic (at most the upper edge of the 99 % chi-square band of 4-dof NEES
    averaged over the runs) and at most 25 % conservative (the truth starts at the prior's
    mean, which leaves part of the prior's range variance unspent; measured 3.3-3.9 over
    five seeds, 3.6 with this one).  On a truth that never manoeuvres the mixture stays
    conservative by the manoeuvre model's share (docs/filters.md)."""
    runs = 200
    truths = _switching_truths(runs, 2)
    noise = SCENARIO.noise()
    rng = np.random.default_rng(7)
    z = np.stack([measure_bearings(truths[r], noise, rng) for r in range(runs)])
    flt = make_filter(
        "imm", SCENARIO.filter_config(1), [np.random.default_rng(r) for r in range(runs)]
    )
    values = np.empty((runs, TIMES.size))
    for k, t in enumerate(TIMES):
        est = (
            flt.initialise(z[:, 0], OWNSHIP[0], t) if k == 0 else flt.step(z[:, k], OWNSHIP[k], t)
        )
        assert est.covariance is not None
        values[:, k] = nees(est.state, est.covariance, truths[:, k])
    mean = float(values[:, -(TIMES.size // 3) :].mean())
    _, high = chi2_band(runs, level=0.99)
    assert 0.75 * 4.0 <= mean <= high, mean


def test_a_60_degree_turn_is_followed_and_detected() -> None:
    """The shipped IMM (``imm+student-t:gate=4:init=5``) on issue 19's +60 degree turn
    (preset ``manoeuvre60``, 100 runs, seed 1) within its stated bound (docs/filters.md):
    at most 3 runs lost (measured 1), the final RMS at most 4x the manoeuvring bound of 119 m
    (measured 431 m, 3.6x; the gated EKF's 954 m), the median NEES of the last 30 scans
    in [2, 8] (3.6; the gated EKF's 30), a leg change declared after the turn's start in at
    least half the runs (61 %) and at most 2 before it."""
    scenario = load_scenario("manoeuvre60")
    spec = CellSpec("imm", 0, likelihood="student-t", gate_sigma=4.0, init_scans=5)
    runs = 100
    batch = simulate_batch(scenario, spec, 1, range(runs))
    flt = make_filter(
        "imm",
        spec.filter_config(scenario),
        [np.random.default_rng(run_seed(1, r).filter) for r in range(runs)],
    )
    times, own = scenario.scan_times, scenario.ownship.state(scenario.scan_times)
    list(initiate(flt, batch.bearings[:, :5], times[:5], own, 5))
    legs_before = np.zeros(runs, dtype=np.int64)
    tail = []
    for k in range(5, scenario.scans):
        est = flt.step(batch.bearings[:, k], own[k], float(times[k]))
        assert est.covariance is not None
        if times[k] < 2400.0:
            legs_before = flt.legs.copy()
        if k >= scenario.scans - 30:
            tail.append(nees(est.state, est.covariance, batch.relative[:, k]))
    final = position_error(est.state, batch.relative[:, -1])
    assert (final > 1000.0).sum() <= 3
    assert float(np.sqrt(np.mean(final**2))) <= 4.0 * 119.0
    assert 2.0 <= float(np.median(tail)) <= 8.0
    assert (flt.legs > legs_before).mean() >= 0.5
    assert legs_before.sum() <= 2

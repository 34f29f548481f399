"""The bound of the truth that made the bearings (ppf_tma.core.crlb.truth_bound): a turning
target with its turns as unknown parameters (core/crlb_manoeuvre.py, core/path_jacobian.py),
cross-checked against finite differences, equal to the constant-velocity bound without a
turn; and the posterior bound of a truth with process noise (Tichavský et al. 1998) with its
measurement term averaged over the truth's trajectories."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ppf_tma.core.crlb import (
    expected_jacobian_outer,
    information_matrices,
    noise_bound,
    position_bound,
    scenario_bound,
)
from ppf_tma.core.crlb_manoeuvre import (
    bearing_parameter_jacobian,
    columns,
    estimable_turns,
    manoeuvre_bound,
)
from ppf_tma.core.filters.moments import prior_moments
from ppf_tma.core.models import BearingNoise, bearing_of
from ppf_tma.core.path_jacobian import parameter_names, parameters_of, path_of, position_jacobian
from ppf_tma.core.paths import Path, Turn
from ppf_tma.core.presets import load_presets
from ppf_tma.core.scenario import Scenario

PRESETS = load_presets()
TURN60 = PRESETS["manoeuvre60"]
SIGMA = math.radians(1.0)


def _prior_information(scenario: Scenario) -> np.ndarray:
    times = scenario.scan_times
    rel = scenario.target.state(times[:1]) - scenario.ownship.state(times[:1])
    own = scenario.ownship.state(times[:1])
    _, p1 = prior_moments(bearing_of(rel), own[:, [1, 3]], scenario.prior)
    return np.linalg.inv(p1[0])


def _recursion(scenario: Scenario) -> np.ndarray:
    """The constant-velocity recursion as it was (H on the noise-free path)."""
    times = scenario.scan_times
    rel = scenario.target.state(times) - scenario.ownship.state(times)
    own0 = scenario.ownship.state(times[:1])[0]
    return position_bound(
        information_matrices(
            times,
            rel,
            own0[[1, 3]],
            scenario.noise(),
            scenario.prior,
            scenario.truth_process_noise,
        )
    )


def _fd_position_jacobian(path: Path, times: np.ndarray) -> np.ndarray:
    theta = parameters_of(path)
    out = np.zeros((times.shape[0], 2, theta.shape[0]))
    for i in range(theta.shape[0]):
        step = 1e-6 * max(1.0, abs(theta[i]))
        up, down = theta.copy(), theta.copy()
        up[i] += step
        down[i] -= step
        diff = path_of(path, up).state(times) - path_of(path, down).state(times)
        out[:, :, i] = diff[:, [0, 2]] / (2.0 * step)
    return out


MULTI = Path(
    -9100.0,
    4200.0,
    6.5,
    110.0,
    (Turn(810.0, 930.0, 0.5), Turn(1510.0, 1750.0, -0.5, 9.0), Turn(2615.0, 2625.0, 6.0, 4.0)),
)


def test_the_parameters_round_trip_and_are_named() -> None:
    theta = parameters_of(MULTI)
    t = np.linspace(-100.0, 4000.0, 300)
    np.testing.assert_allclose(path_of(MULTI, theta).state(t), MULTI.state(t), atol=1e-9)
    assert parameter_names(MULTI)[:5] == ["x", "vx", "y", "vy", "turns[0].start_s"]
    assert len(parameter_names(MULTI)) == theta.shape[0] == 4 + 3 * 3


def test_position_jacobian_matches_finite_differences() -> None:
    # away from the turn boundaries, where dp/ds_j has a kink
    times = np.array([0.0, 300.0, 850.0, 1000.0, 1600.0, 1900.0, 2620.0, 3000.0, 4000.0])
    analytic = position_jacobian(MULTI, times)
    numeric = _fd_position_jacobian(MULTI, times)
    np.testing.assert_allclose(analytic, numeric, rtol=1e-6, atol=1e-6)


def test_fisher_matrix_matches_a_finite_difference_fisher_matrix() -> None:
    """J = P_1^-1 (+) sum_k H_k^T H_k / sigma^2 with H_k from the analytic Jacobian, against
    H_k from central differences of the bearings themselves (turns off the scan times: at a
    turn's ends dp/ds_j has a kink central differences do not resolve)."""
    shifted = replace(TURN60.target, turns=(Turn(2410.0, 2530.0, 0.5),))
    for target in (shifted, replace(MULTI, turns=MULTI.turns[:2])):
        scenario = replace(TURN60, target=target)
        times = scenario.scan_times
        own = scenario.ownship.state(times)
        analytic = bearing_parameter_jacobian(target, times, own)
        theta = parameters_of(target)
        numeric = np.zeros_like(analytic)
        for i in range(theta.shape[0]):
            step = 1e-6 * max(1.0, abs(theta[i]))
            up, down = theta.copy(), theta.copy()
            up[i] += step
            down[i] -= step
            z_up = bearing_of(path_of(target, up).state(times) - own)
            z_down = bearing_of(path_of(target, down).state(times) - own)
            numeric[:, i] = np.angle(np.exp(1j * (z_up - z_down))) / (2.0 * step)
        prior = np.zeros((theta.shape[0],) * 2)
        prior[:4, :4] = _prior_information(scenario)

        def fisher(h: np.ndarray, prior: np.ndarray = prior) -> np.ndarray:
            return prior + h[1:].T @ h[1:] / SIGMA**2

        a, b = fisher(analytic), fisher(numeric)
        scale = np.sqrt(np.outer(np.diag(a), np.diag(a)))
        np.testing.assert_allclose(a / scale, b / scale, atol=1e-6)


def test_without_a_turn_the_bound_is_the_constant_velocity_bound() -> None:
    cv = PRESETS["manoeuvre_cv"]
    # number for number: a target without turns takes the recursion it always took
    np.testing.assert_array_equal(scenario_bound(cv), _recursion(cv))
    np.testing.assert_array_equal(scenario_bound(PRESETS["paper"]), _recursion(PRESETS["paper"]))
    # and the batch form of the manoeuvring bound is the same bound within rounding
    batch = manoeuvre_bound(
        cv.target,
        cv.scan_times,
        cv.ownship.state(cv.scan_times),
        _prior_information(cv),
        1 / SIGMA**2,
    )
    np.testing.assert_allclose(batch, _recursion(cv), rtol=1e-9)


def test_presets_bounds_are_the_documented_ones() -> None:
    finals = {name: scenario_bound(PRESETS[name])[-1] for name in PRESETS if name != "paper"}
    assert finals["manoeuvre60"] == pytest.approx(120.4, abs=0.5)
    assert finals["manoeuvre30"] == pytest.approx(216.8, abs=0.5)
    assert finals["manoeuvre_cv"] == pytest.approx(211.5, abs=0.5)


def test_an_unknown_turn_costs_information() -> None:
    """Taking the turn as known (its columns left out) can only lower the bound, and the
    bound of the unknown turn is far above the recursion that ignores it."""
    times = TURN60.scan_times
    own = TURN60.ownship.state(times)
    jac = bearing_parameter_jacobian(TURN60.target, times, own)
    info = np.zeros((7, 7))
    info[:4, :4] = _prior_information(TURN60)
    info += jac[1:].T @ jac[1:] / SIGMA**2
    grad = position_jacobian(TURN60.target, times[-1:])[0]
    unknown = math.sqrt(np.trace(grad @ np.linalg.solve(info, grad.T)))
    known = columns([])
    block = info[np.ix_(known, known)]
    g = grad[:, known]
    known_bound = math.sqrt(np.trace(g @ np.linalg.solve(block, g.T)))
    assert scenario_bound(TURN60)[-1] == pytest.approx(unknown, rel=1e-12)
    assert known_bound < unknown


def test_a_turn_enters_the_bound_once_the_bearings_can_tell_it() -> None:
    times = TURN60.scan_times
    turn = TURN60.target.turns[0]  # 2400 .. 2520 s: scans 60 .. 63
    assert estimable_turns(TURN60.target, times, 62) == []  # still turning
    assert estimable_turns(TURN60.target, times, 63) == [0]  # ended, 3 bearings after start
    bound = scenario_bound(TURN60)
    assert np.all(np.isfinite(bound)) and np.all(bound > 0)
    # before the turn the bound is the constant-velocity one of the same encounter
    cv = scenario_bound(PRESETS["manoeuvre_cv"])
    np.testing.assert_allclose(bound[:60], cv[:60], rtol=1e-9)
    # when the turn becomes unknown the bound jumps up, then falls as the new leg is seen
    assert bound[63] > 5 * bound[62] and bound[-1] < bound[63] / 10
    assert times[63] >= turn.end_s


def test_a_leg_change_in_no_time_is_the_limit_of_short_turns() -> None:
    def final(duration: float) -> float:
        target = replace(TURN60.target, turns=(Turn(2400.0, 2400.0 + duration, 60.0 / duration),))
        return float(scenario_bound(replace(TURN60, target=target))[-1])

    assert final(1.0) == pytest.approx(final(0.01), rel=1e-3)


def test_noise_bound_scales_the_turning_bound_by_the_noise_information() -> None:
    student = BearingNoise(SIGMA, 3.0)
    scaled = noise_bound(TURN60, student)
    # the information scales every term but the prior's, so the bound lies between the
    # Gaussian bound and the Gaussian bound times sqrt(1 / (J_t sigma^2)) = sqrt(2)
    gaussian = scenario_bound(TURN60)
    assert np.all(scaled[1:] > gaussian[1:])
    assert np.all(scaled <= gaussian * math.sqrt(2.0) * (1 + 1e-9))


def test_posterior_bound_averages_the_measurement_term_over_truths() -> None:
    noisy = replace(PRESETS["paper"], truth_process_noise=1e-5)
    first = scenario_bound(noisy)
    np.testing.assert_array_equal(first, scenario_bound(noisy))  # seeded: one number
    # the expectation differs from H H^T on the noise-free path, more so late in the track
    times = noisy.scan_times
    rel = noisy.target.state(times) - noisy.ownship.state(times)
    h = np.stack([rel[:, 2], 0 * rel[:, 0], -rel[:, 0], 0 * rel[:, 0]], axis=-1)
    h /= (rel[:, 0] ** 2 + rel[:, 2] ** 2)[:, None]
    outer = expected_jacobian_outer(noisy)
    at_path = np.einsum("ki,kj->kij", h, h)
    np.testing.assert_allclose(outer[0], at_path[0], rtol=1e-12)
    late = np.abs(outer[-1] - at_path[-1]).max() / np.abs(at_path[-1]).max()
    assert late > 1e-3
    # converged: four times the trajectories move the final bound by under 1 %
    more = expected_jacobian_outer(noisy, samples=8000)
    np.testing.assert_allclose(more[-1], outer[-1], rtol=0.02)
    # process noise can only make the bound worse than the deterministic truth's
    assert first[-1] > scenario_bound(PRESETS["paper"])[-1]
    # and the tiniest q gives back the deterministic bound
    tiny = scenario_bound(replace(noisy, truth_process_noise=1e-14))
    np.testing.assert_allclose(tiny, scenario_bound(PRESETS["paper"]), rtol=1e-5)


def test_posterior_bound_rides_on_a_turning_path() -> None:
    noisy = replace(TURN60, truth_process_noise=1e-5)
    bound = scenario_bound(noisy)
    assert np.all(np.isfinite(bound))
    # the turn is the motion's known input there: the bound is the recursion with Q along
    # the turning truth, not the unknown-turn bound
    assert bound[-1] < scenario_bound(TURN60)[63]


def test_a_turning_target_at_rest_has_no_course_to_estimate() -> None:
    resting = replace(TURN60.target, speed_kn=0.0)
    with pytest.raises(ValueError, match="speed > 0 on every leg"):
        position_jacobian(resting, TURN60.scan_times)


@st.composite
def turning_paths(draw: st.DrawFn) -> Path:
    turns, t = [], 0.0
    for _ in range(draw(st.integers(1, 3))):
        start = t + draw(st.floats(20.0, 600.0))
        duration = draw(st.floats(5.0, 300.0))
        rate = draw(st.floats(-1.0, 1.0).filter(lambda r: abs(r) > 1e-3))
        speed = draw(st.none() | st.floats(1.0, 15.0))
        turns.append(Turn(start, start + duration, rate, speed))
        t = start + duration
    return Path(
        draw(st.floats(-2e4, 2e4)),
        draw(st.floats(-2e4, 2e4)),
        draw(st.floats(1.0, 15.0)),
        draw(st.floats(0.0, 360.0)),
        tuple(turns),
    )


@settings(max_examples=40, deadline=None)
@given(turning_paths(), st.floats(0.0, 1.0))
def test_any_turning_paths_jacobian_matches_finite_differences(path: Path, u: float) -> None:
    boundaries = np.array([b for turn in path.turns for b in (turn.start_s, turn.end_s)])
    end = float(boundaries[-1]) + 500.0
    times = np.linspace(0.0, end, 9) + u * end / 9.0
    times = times[np.min(np.abs(times[:, None] - boundaries[None, :]), axis=1) > 1.0]
    analytic = position_jacobian(path, times)
    numeric = _fd_position_jacobian(path, times)
    np.testing.assert_allclose(analytic, numeric, rtol=1e-5, atol=1e-5)

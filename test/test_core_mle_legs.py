"""The batch estimator's legs: the bearing history's buffer, the score statistic against the
two-leg likelihood ratio and its chi-square calibration, the two-leg model's derivatives,
the turn's offset against the corner, detection and re-segmentation on a turning target, a
misplaced change moved rather than followed by a second leg, no false leg change on
constant-velocity tracks, the window in seconds, batch independence with leg changes, and
the NEES of the sandwich covariance (chi-square interval on constant velocity, its stated
bound on a turn)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from helpers.mle_encounter import PAPER, SIGMA, TURN_S, bearings, encounter, mle, run
from scipy import stats

from ppf_tma.core.filters import (
    FilterConfig,
    LegOptions,
    MaximumLikelihoodFilter,
    MLEOptions,
    make_filter,
)
from ppf_tma.core.filters.mle_cost import evaluate, evaluate_split
from ppf_tma.core.filters.mle_history import History
from ppf_tma.core.filters.mle_leg_search import FitSettings
from ppf_tma.core.filters.mle_legs import (
    leg_candidates,
    leg_scores,
    leg_test,
)
from ppf_tma.core.filters.mle_two_leg import (
    old_states,
    split_window,
    turn_offset,
    two_leg_evaluate,
)
from ppf_tma.core.geometries import draw_geometries
from ppf_tma.core.manoeuvre import LEG_TURN_RATE_DEG_S as TURN_RATE_DEG_S
from ppf_tma.core.models import BearingNoise
from ppf_tma.core.noise import Gaussian, StudentT
from ppf_tma.core.presets import load_scenario
from ppf_tma.core.scenario import Turn
from ppf_tma.core.statistics import nees

TEST_NU = 10.0
"""The leg test's Student-t loss the tests try (``leg_test_nu``; the default is the filter's)."""
MANOEUVRE_NEES_BOUND = 8.0
"""mle's stated NEES bound on a turning target: the median over runs of the mean NEES over
the last 30 scans (docs/filters.md)."""


# -- the history ----------------------------------------------------------------------------


def test_appends_write_in_place_and_earlier_histories_keep_their_views() -> None:
    rng = np.random.default_rng(1)
    history = History.empty(3, 0.0)
    kept, oracle = [], []
    for k in range(100):
        z, own = rng.normal(size=3), rng.normal(size=(3, 4))
        seen = rng.random(3) < 0.8
        history = history.append(float(k), 0.01 + k * 1e-4, z, own, seen)
        if k == 60:
            history = history.drop(20)
            oracle = oracle[20:]
        oracle.append((k, 1.0 / (0.01 + k * 1e-4), np.where(seen, np.sin(z), 0.0), own[:, 0]))
        kept.append((history, [o[0] for o in oracle]))
    assert history.buffer.capacity < 200  # grew by doubling, not one column at a time
    for h, times in kept:  # every history still views what it viewed
        assert h.times_s.tolist() == times
    np.testing.assert_array_equal(history.inv_sigma, [o[1] for o in oracle])
    np.testing.assert_array_equal(history.sin_z, np.stack([o[2] for o in oracle], axis=1))
    np.testing.assert_array_equal(history.own_x, np.stack([o[3] for o in oracle], axis=1))
    # a failed step's column is overwritten by the next append from the kept history
    before = kept[-2][0]
    before.append(1e9, 1.0, np.zeros(3), np.zeros((3, 4)), np.ones(3, bool))
    again = before.append(99.0, 0.01, np.zeros(3), np.zeros((3, 4)), np.ones(3, bool))
    assert again.times_s[-1] == 99.0 and kept[-1][0].times_s[-1] == 99.0


# -- the score statistic and the two-leg model -----------------------------------------------


def _window_at(flt: MaximumLikelihoodFilter):
    assert flt._history is not None
    return flt._window(flt._history, flt.time_s, flt._prior, None)


@pytest.mark.parametrize("turn_deg", [5.0, 10.0])
def test_the_score_statistic_is_the_two_leg_likelihood_ratio_for_a_small_change(
    turn_deg: float,
) -> None:
    """Small turns, noise-free bearings: at the turn, Rao's score statistic and the
    generalised likelihood ratio of the bearings, ``2 (C_one - C_two)`` of the fitted two-leg
    model without its new leg's velocity prior ``|v|^2 / (2 sigma_v^2)``, agree."""
    times, own, target = encounter(turn_deg)
    z = np.arctan2(target[:, 0] - own[:, 0], target[:, 2] - own[:, 2])[None]
    flt = mle(1, "gaussian", threshold=0.0)
    run(flt, z, times, own)
    window = _window_at(flt)
    k = int(np.searchsorted(times, TURN_S))
    score = leg_scores(window, flt.loss, flt._state, np.array([k]), np.ones((1, 1), bool))
    two = split_window(window, np.array([k]), PAPER.prior.velocity_sigma_mps)
    from ppf_tma.core.filters.mle_solver import levenberg_marquardt

    start = np.concatenate([flt._state, np.zeros((1, 2))], axis=1)
    fit = levenberg_marquardt(two, flt.loss, start, 50, objective=two_leg_evaluate)
    velocity_prior = 0.5 * np.sum(fit.states[0, [1, 3]] ** 2) / PAPER.prior.velocity_sigma_mps**2
    ratio = 2.0 * (evaluate(window, flt.loss, flt._state).cost - fit.cost + velocity_prior)
    assert score.statistic[0, 0] > 8.0
    np.testing.assert_allclose(score.statistic[0, 0], ratio[0], rtol=0.05)


def test_the_score_statistic_is_chi_square_2_without_a_change() -> None:
    """200 constant-velocity runs of the paper scenario, Gaussian: the statistic at one
    candidate (scan 30 of 49) has mean 2 and chi-square 2's upper tail."""
    times, own = PAPER.scan_times, PAPER.ownship.state(PAPER.scan_times)
    rel = PAPER.target_states() - own
    z = bearings(rel, 200, 3, BearingNoise(SIGMA))
    flt = mle(200, "gaussian", threshold=0.0)
    run(flt, z, times, own)
    window = _window_at(flt)
    t = leg_scores(window, flt.loss, flt._state, np.array([30]), np.ones((200, 1), bool))
    values = t.statistic[:, 0]
    assert 1.6 < values.mean() < 2.4
    assert 0.02 < np.mean(values > stats.chi2.ppf(0.9, 2)) < 0.2


@pytest.mark.parametrize(("nu", "spurious"), [(math.inf, 0.0), (3.0, 0.0), (math.inf, 0.05)])
def test_the_leg_test_is_chi_square_2_without_a_change_whatever_the_noise(
    nu: float, spurious: float
) -> None:
    """The leg-change test under a loss of its own (Student-t nu = 10, ``test_nu``) at the
    filter's Student-t nu = 3 solution, 200 constant-velocity runs of the paper scenario,
    Gaussian, Student-t nu = 3 and 5 % spurious bearings: mean 2 (at most) and chi-square 2's
    upper tail at one candidate (scan 30 of 49), because it is normalised by the window's
    ``E[psi^2]``, not by the loss's model information."""
    times, own = PAPER.scan_times, PAPER.ownship.state(PAPER.scan_times)
    rel = PAPER.target_states() - own
    z = bearings(rel, 200, 3, BearingNoise(SIGMA, nu=nu, outlier_fraction=spurious))
    flt = mle(200, threshold=0.0)
    run(flt, z, times, own)
    window = _window_at(flt)
    test_loss = StudentT(TEST_NU)
    settings = FitSettings(flt.loss, PAPER.prior.velocity_sigma_mps, 20, test_loss=test_loss)
    one = (np.array([30]), np.ones((200, 1), bool))
    values = leg_test(window, flt._state, *one, settings).statistic
    assert 1.4 < values.mean() < 2.4
    assert 0.01 < np.mean(values > stats.chi2.ppf(0.9, 2)) < 0.2


def test_the_leg_test_loss_detects_a_turn_sooner_than_the_filters_own() -> None:
    """+60 degrees mid-track, 30 runs, Gaussian bearings, the tracker's threshold: the test
    under a Student-t loss of nu = 10 (``test_nu``) changes leg sooner than under the filter's
    nu = 3 (``test_nu`` 0, the default), in mean by half a scan at least, and neither before
    the turn (benchmarks/mle_legs.py, 100 runs: median 11 against 12 scans)."""
    runs = 30
    times, own, target = encounter(60.0)
    z = bearings(target - own, runs, 5, BearingNoise(SIGMA))
    k_turn = int(np.searchsorted(times, TURN_S))
    delays = []
    for nu in (TEST_NU, 0.0):
        legs = np.stack([o[1] for o in run(mle(runs, legs={"test_nu": nu}), z, times, own)], 1)
        assert (legs[:, -1] >= 1).all() and (legs[:, :k_turn] == 0).all()
        delays.append(np.argmax(legs > 0, axis=1) - k_turn)
    assert delays[0].mean() <= delays[1].mean() - 0.5 and np.median(delays[0]) <= 11.0


def test_the_two_leg_gradient_and_gauss_newton_matrix_match_finite_differences() -> None:
    times, own, target = encounter(60.0, duration_s=3600.0)
    rel = target - own
    z = bearings(rel, 2, 4, BearingNoise(SIGMA))
    flt = mle(2, "gaussian", threshold=0.0)
    run(flt, z, times, own)
    window = _window_at(flt)
    two = split_window(window, np.array([60, 70]), 2.0)
    loss = Gaussian()
    u = np.concatenate([flt._state, np.array([[0.3, -0.2], [-0.1, 0.4]])], axis=1)
    ev = two_leg_evaluate(two, loss, u)
    steps = np.array([1.0, 1e-3, 1.0, 1e-3, 1e-3, 1e-3])
    for i in range(6):
        e = np.zeros(6)
        e[i] = steps[i]
        up, down = two_leg_evaluate(two, loss, u + e), two_leg_evaluate(two, loss, u - e)
        np.testing.assert_allclose(
            ev.gradient[:, i], (up.cost - down.cost) / (2 * steps[i]), rtol=1e-4, atol=1e-6
        )
    assert np.all(np.linalg.eigvalsh(ev.normal) > 0)


def test_the_split_evaluation_and_the_rows_taken_are_the_one_part_numbers_bit_for_bit() -> None:
    """The two-leg cost's shortcuts change no number: its two parts' evaluation
    (``evaluate_split``) is each part's own ``evaluate``, and the rows taken of a window
    whose cached arrays are made evaluate as those rows split afresh."""
    times, own, target = encounter(60.0, duration_s=3600.0)
    z = bearings(target - own, 3, 4, BearingNoise(SIGMA))
    flt = mle(3, "student-t", threshold=0.0)
    run(flt, z, times, own)
    window = _window_at(flt)
    change = np.array([60, 70, 40])
    two = split_window(window, change, 2.0, math.radians(TURN_RATE_DEG_S))
    loss = StudentT(3.0)
    u = np.concatenate([flt._state, np.array([[0.3, -0.2], [-0.1, 0.4], [1.0, 2.0]])], axis=1)
    s_old = old_states(two, u)
    parts = evaluate_split(two.old, two.new, two.before, loss, s_old, u[:, :4])
    for ev, alone in zip(
        parts, (evaluate(two.old, loss, s_old), evaluate(two.new, loss, u[:, :4])), strict=True
    ):
        for a, b in ((ev.cost, alone.cost), (ev.gradient, alone.gradient)):
            assert np.array_equal(a, b)
        assert np.array_equal(ev.normal, alone.normal)
    two_leg_evaluate(two, loss, u)  # makes the cached arrays
    rows = np.array([2, 0])
    taken = two_leg_evaluate(two.take(rows), loss, u[rows])
    fresh = split_window(window.take(rows), change[rows], 2.0, math.radians(TURN_RATE_DEG_S))
    alone = two_leg_evaluate(fresh, loss, u[rows])
    for a, b in zip(
        (taken.cost, taken.gradient, taken.normal),
        (alone.cost, alone.gradient, alone.normal),
        strict=True,
    ):
        assert np.array_equal(a, b)


@pytest.mark.parametrize("turn_deg", [30.0, 90.0, 120.0, -120.0])
def test_the_turn_offset_puts_the_old_leg_where_the_arc_began(turn_deg: float) -> None:
    """A constant-rate turn: the new leg's line at the turn's middle, moved back along the
    old velocity, plus ``turn_offset``, is the target where the turn began (to a millimetre;
    the corner alone is 4 m off for 30 degrees, 260 m for 120)."""
    start, end = TURN_S, TURN_S + abs(turn_deg) / TURN_RATE_DEG_S
    middle = 0.5 * (start + end)
    target = replace(
        load_scenario("manoeuvre_cv").target,
        turns=(Turn(start, end, math.copysign(TURN_RATE_DEG_S, turn_deg)),),
    )
    before, at_start, at_end = target.state(np.array([start - 400.0, start, end]))
    v_old, v_new = before[[1, 3]], at_end[[1, 3]]
    new_line = at_end[[0, 2]] - v_new * (end - middle)
    delta = turn_offset(v_new[None], (v_old - v_new)[None], math.radians(TURN_RATE_DEG_S))[0]
    corner = new_line + v_old * (start - middle)
    np.testing.assert_allclose(corner + delta, at_start[[0, 2]], atol=1e-3)
    assert np.hypot(*(corner - at_start[[0, 2]])) > (3.0 if abs(turn_deg) < 60 else 100.0)
    assert np.all(turn_offset(v_new[None], np.zeros((1, 2)), 0.0) == 0.0)


@pytest.mark.parametrize("rate_deg_s", [0.0, 0.5, 2.0])
def test_the_assumed_turn_rate_sets_the_offset_by_the_closed_form(rate_deg_s: float) -> None:
    """``leg_turn_rate_deg_s`` reaches the two-leg model: 0 is the corner (no offset for a
    90-degree turn), any other rate ``omega`` the closed form
    ``-(v_old + v) (tan(theta / 2) - theta / 2) / omega`` (module doc, *the turn*): at
    2 deg/s a quarter of the default 0.5 deg/s's."""
    config = FilterConfig(
        likelihood="student-t", legs=LegOptions(threshold=16.0, turn_rate_deg_s=rate_deg_s)
    )
    mle = make_filter("mle", config, np.random.default_rng(0))
    assert isinstance(mle, MaximumLikelihoodFilter)
    rate = mle._fit_settings.turn_rate_rad_s
    assert rate == math.radians(rate_deg_s)
    v_new, v_old = np.array([[3.0, 0.0]]), np.array([[0.0, 3.0]])  # a 90-degree turn, 3 m/s
    delta = turn_offset(v_new, v_old - v_new, rate)[0]
    if rate_deg_s == 0.0:
        assert np.all(delta == 0.0)
        return
    theta = math.pi / 2
    expected = -(v_old + v_new)[0] * (math.tan(theta / 2) - theta / 2) / math.radians(rate_deg_s)
    np.testing.assert_allclose(delta, expected, rtol=1e-12)
    default = turn_offset(v_new, v_old - v_new, math.radians(TURN_RATE_DEG_S))[0]
    np.testing.assert_allclose(delta, default * TURN_RATE_DEG_S / rate_deg_s, rtol=1e-12)


def test_the_turn_rate_option_has_one_range() -> None:
    """``leg_turn_rate_deg_s`` outside [0, 10] is refused by name (options, spelling)."""
    for bad in (-0.5, 10.5, math.nan):
        with pytest.raises(ValueError, match="turn_rate_deg_s"):
            LegOptions(threshold=16.0, turn_rate_deg_s=bad)


def test_the_test_loss_option_has_one_range() -> None:
    """``leg_test_nu`` outside [0, 1e6] is refused by name."""
    for bad in (-1.0, 2e6, math.nan):
        with pytest.raises(ValueError, match="test_nu"):
            LegOptions(threshold=16.0, test_nu=bad)


# -- detection and re-segmentation ------------------------------------------------------------


def test_a_turn_is_detected_and_the_track_re_segmented() -> None:
    """+60 degrees mid-track, 10 runs, Gaussian bearings, the tracker's threshold: every run
    changes leg within 20 scans of the turn (not before), its leg starts within 200 s of the
    turn, and the final estimate is within 400 m (the bound is 120 m; without detection the
    runs end 1-2 km off)."""
    times, own, target = encounter(60.0)
    rel = target - own
    z = bearings(rel, 10, 5, BearingNoise(SIGMA))
    flt = mle(10)
    out = run(flt, z, times, own)
    legs = np.stack([o[1] for o in out], axis=1)
    first = np.argmax(legs > 0, axis=1)
    k_turn = int(np.searchsorted(times, TURN_S))
    assert (legs[:, -1] >= 1).all() and (first > k_turn).all() and (first < k_turn + 20).all()
    assert np.abs(flt.leg_start_s - TURN_S).max() < 200.0
    final = out[-1][0].state
    error = np.hypot(final[:, 0] - rel[-1, 0], final[:, 2] - rel[-1, 2])
    assert np.median(error) < 250.0 and error.max() < 400.0
    off = mle(10, threshold=0.0)
    final_off = run(off, z, times, own)[-1][0].state
    assert np.median(np.hypot(final_off[:, 0] - rel[-1, 0], final_off[:, 2] - rel[-1, 2])) > 800


def test_re_segmentation_finds_the_change_time_of_a_noise_free_turn() -> None:
    """Noise-free bearings, a 90-degree turn: the change time within two scans of the turn's
    middle (the two-leg model's change is instantaneous, the turn lasts 180 s) and the
    new leg's velocity within 0.2 m/s."""
    times, own, target = encounter(90.0)
    z = np.arctan2(target[:, 0] - own[:, 0], target[:, 2] - own[:, 2])[None]
    flt = mle(1, "gaussian")
    run(flt, z, times, own)
    assert flt.legs[0] == 1
    assert abs(flt.leg_start_s[0] - (TURN_S + 90.0)) <= 80.0
    velocity = flt.target_state[0, [1, 3]]
    assert np.hypot(*(velocity - target[-1, [1, 3]])) < 0.2


def test_a_change_put_before_the_turn_is_moved_not_followed_by_a_second_leg() -> None:
    """Issue 19's study geometry 5 (-85 degrees while the ownship holds its leg, its next
    turn 10 scans later), 20 runs: the changes accepted in the ownship's turn were put up to
    15 scans before the target's, and the test then added a second, wrong, leg (9 of 20
    runs, median final error 200 m, worst 814 m before); now the test's alarm on the young
    leg fits the first change again over both legs (``mle_leg_steps.LegSteps._moves``): at
    most 2 runs with a second leg, median under 120 m, worst under 400 m (the bound is
    81 m)."""
    scenario = draw_geometries(12, None)[4]
    assert scenario.name == "geometry-5" and scenario.target_motion == "turn"
    times = scenario.scan_times
    own = scenario.ownship.state(times)
    rel = scenario.target.state(times) - own
    z = bearings(rel, 20, 7, BearingNoise(SIGMA))
    flt = mle(20)
    final = run(flt, z, times, own)[-1][0].state
    error = np.hypot(final[:, 0] - rel[-1, 0], final[:, 2] - rel[-1, 2])
    assert (flt.legs >= 1).all() and np.count_nonzero(flt.legs > 1) <= 2
    assert np.median(error) < 120.0 and error.max() < 400.0


@pytest.mark.parametrize(("nu", "outliers"), [(math.inf, 0.0), (3.0, 0.0), (math.inf, 0.05)])
def test_no_leg_change_on_constant_velocity_tracks(nu: float, outliers: float) -> None:
    """30 runs x 120 scans at 40 s (40 h of track) of the encounter without its turn, under
    Gaussian, Student-t nu=3 and 5 % spurious bearings: at most one false leg change (the
    goal is one per 10 h; measured over 133 h: 0, 1 and 0)."""
    times, own, target = encounter(0.0)
    z = bearings(target - own, 30, 6, BearingNoise(SIGMA, nu, outliers))
    flt = mle(30)
    run(flt, z, times, own)
    assert flt.legs.sum() <= 1


def test_detection_without_an_alarm_changes_no_number() -> None:
    """On constant-velocity runs that raise no alarm the estimates and covariances are those
    of the estimator without detection, bit for bit."""
    times, own = PAPER.scan_times, PAPER.ownship.state(PAPER.scan_times)
    z = bearings(PAPER.target_states() - own, 6, 7, BearingNoise(SIGMA, 3.0))
    on, off = run(mle(6), z, times, own), run(mle(6, threshold=0.0), z, times, own)
    assert on[-1][1].sum() == 0
    for (a, _), (b, _) in zip(on, off, strict=True):
        np.testing.assert_array_equal(a.state, b.state)
        np.testing.assert_array_equal(a.covariance, b.covariance)  # type: ignore[arg-type]


def test_batched_runs_with_leg_changes_are_bit_identical_to_runs_alone() -> None:
    times, own, target = encounter(60.0)
    z = bearings(target - own, 4, 8, BearingNoise(SIGMA, 3.0))
    z[1] = bearings(encounter(0.0)[2] - own, 1, 9, BearingNoise(SIGMA))[0]  # no turn in run 1
    batched = run(mle(4), z, times, own)
    assert batched[-1][1].tolist().count(0) == 1
    for r in range(4):
        alone = run(mle(1), z[r : r + 1], times, own)
        for (a, legs_a), (b, legs_b) in zip(alone, batched, strict=True):
            assert np.array_equal(a.state[0], b.state[r]) and legs_a[0] == legs_b[r]
            assert np.array_equal(a.covariance[0], b.covariance[r])  # type: ignore[index]


# -- the window in seconds ------------------------------------------------------------------


def test_the_window_is_counted_in_seconds() -> None:
    """1 Hz bearings for 900 s, a 300-s window: it spans 281-300 s (folded in blocks of
    300/16 s), whatever its scans' cap (1000)."""
    times = np.arange(0.0, 900.0, 1.0)
    own = PAPER.ownship.state(times)
    target = PAPER.target.state(times)
    z = bearings(target - own, 1, 10, BearingNoise(SIGMA))
    flt = mle(1, window_s=300.0, window_scans=1000)
    spans = []
    for k, (est, _) in enumerate(run(flt, z, times, own)):
        assert flt._history is not None
        spans.append(flt._history.times_s[-1] - flt._history.times_s[0])
        assert np.isfinite(est.state).all(), k
    assert max(spans) <= 300.0 and min(spans[400:]) >= 281.0


# -- the covariance -------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("nu", "likelihood"), [(math.inf, "gaussian"), (math.inf, "student-t"), (3.0, "student-t")]
)
def test_nees_on_constant_velocity_runs_is_inside_the_chi_square_interval(
    nu: float, likelihood: str
) -> None:
    """100 paper runs: the mean NEES at the last scan is inside the 99.9 % interval of the
    mean of 100 chi-square 4 draws (the sandwich covariance, also when the loss is not the
    noise's likelihood).  Measured over 200 runs it is 4.4-4.6 in every case, and 4.4 with
    the exact Fisher information of the Gaussian model: the batch ML's bias at this SNR
    (mean error -70 m east on a 10 km range; the position NEES is 2.6), not the covariance."""
    runs = 100
    times, own = PAPER.scan_times, PAPER.ownship.state(PAPER.scan_times)
    rel = PAPER.target_states() - own
    z = bearings(rel, runs, 11, BearingNoise(SIGMA, nu))
    est = run(mle(runs, likelihood), z, times, own)[-1][0]
    value = nees(est.state, est.covariance, rel[-1]).mean()
    low, high = stats.chi2.ppf([0.0005, 0.9995], 4 * runs) / runs
    assert low < value < high


def test_nees_on_a_turning_target_is_within_the_stated_bound() -> None:
    """+60 degrees, 40 runs, Student-t nu=3 bearings: the median over runs of the mean NEES
    over the last 30 scans is within :data:`MANOEUVRE_NEES_BOUND`."""
    times, own, target = encounter(60.0)
    rel = target - own
    z = bearings(rel, 40, 12, BearingNoise(SIGMA, 3.0))
    out = run(mle(40), z, times, own)
    values = np.stack([nees(e.state, e.covariance, rel[k]) for k, (e, _) in enumerate(out)], 1)
    assert np.median(values[:, -30:].mean(axis=1)) < MANOEUVRE_NEES_BOUND


def test_nees_after_a_leg_change_is_inside_the_chi_square_interval() -> None:
    """+60 degrees (``manoeuvre60``), 100 runs, Gaussian bearings: every run changes leg, and
    the mean NEES at the last scan, 40 scans after the turn, is inside the 99.9 % interval of
    the mean of 100 chi-square 4 draws.  The covariance's fold of the old leg takes the change
    time as a nuisance parameter (``mle_two_leg.junction_information``); conditioned on it (the
    fold's position prior, as before) the mean was 5.48, above the interval's 5.0."""
    runs = 100
    times, own, target = encounter(60.0)
    rel = target - own
    z = bearings(rel, runs, 12, BearingNoise(SIGMA, math.inf))
    est, legs = run(mle(runs), z, times, own)[-1]
    assert (legs >= 1).all()
    value = nees(est.state, est.covariance, rel[-1]).mean()
    low, high = stats.chi2.ppf([0.0005, 0.9995], 4 * runs) / runs
    assert low < value < high


def test_a_fast_sonar_folds_the_old_leg_out_of_the_window_and_stays_consistent() -> None:
    """+60 degrees at 10-s scans with a 60-scan window: the old leg's scans leave the window
    after the change, and the new leg's Fisher side, singular there (three directions), is
    aged in information form: no step fails (aged as a covariance, one did: "the folded prior
    is not positive definite"), and the mean NEES over the last 50 scans of 10 runs is inside
    the stated bound (3.7; 4.7 with the fold conditioned on the change time)."""
    times, own, target = encounter(60.0, interval_s=10.0)
    rel = target - own
    z = bearings(rel, 10, 3, BearingNoise(SIGMA, math.inf))
    out = run(mle(10, window_scans=60), z, times, own)
    assert (out[-1][1] >= 1).all()
    values = np.stack([nees(e.state, e.covariance, rel[k]) for k, (e, _) in enumerate(out)], 1)
    assert np.isfinite(values).all()
    assert values[:, -50:].mean() < MANOEUVRE_NEES_BOUND


def test_fisher_covariance_is_still_available() -> None:
    config = replace(mle(1).config, mle=MLEOptions(covariance="fisher"))
    assert config.mle.covariance == "fisher"
    with pytest.raises(ValueError, match="mle covariance must be one of"):
        MLEOptions(covariance="robust")


def test_leg_candidates_keep_min_scans_each_side_of_the_leg() -> None:
    present = np.ones((2, 10))
    present[1, 2] = 0.0
    times = np.arange(10.0)
    candidates, valid = leg_candidates(present, times, np.array([0.0, 1.0]), np.ones(2, bool), 3)
    # run 0: scans 3..7 (3 before, >= 3 from it on); run 1 leg starts at 1, scan 2 missed
    assert candidates.tolist() == [3, 4, 5, 6, 7]
    assert valid[0].tolist() == [True] * 5
    assert valid[1].tolist() == [False, False, True, True, True]  # 3 of the leg before scan 5


@pytest.mark.parametrize(("window", "runs"), [(60, 1), (60, 3), (300, 1)])
def test_the_memory_estimate_bounds_a_step_with_a_leg_change(window: int, runs: int) -> None:
    """A turn in a full, folding window: tracemalloc's peak over the track stays within
    ``memory_bytes`` (the two-leg searches come in calls of ``leg_fit_rows`` fits)."""
    import tracemalloc

    times, own, target = encounter(90.0)
    z = bearings(target - own, runs, 13, BearingNoise(SIGMA))
    warm = mle(runs, window_scans=window)
    run(warm, z[:, :10], times[:10], own[:10])  # numpy's caches
    tracemalloc.start()
    try:
        flt = mle(runs, window_scans=window)
        flt.initialise(z[:, 0], own[0], float(times[0]))
        for k in range(1, times.size):  # the estimates are not kept
            flt.step(z[:, k], own[k], float(times[k]))
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert (flt.legs >= 1).all()
    assert peak <= MaximumLikelihoodFilter.memory_bytes(flt.config, runs), peak


def test_the_fold_keeps_the_information_of_a_fast_sonar() -> None:
    """1 Hz for 1500 s with a 200-scan window (folded seven times): the final position sigma
    within 25 % of the full batch's (``mle.fold_noise`` 1e-9); aged with the filters' ``q``
    (5e-5) the folded scans were forgotten."""
    times = np.arange(0.0, 1500.0, 1.0)
    own = PAPER.ownship.state(times)
    z = bearings(PAPER.target.state(times) - own, 1, 14, BearingNoise(SIGMA))

    def sigma(**options: object) -> float:
        est = run(
            mle(1, "gaussian", threshold=0.0, covariance="fisher", **options), z, times, own
        )[-1][0]
        assert est.covariance is not None
        return float(np.sqrt(est.covariance[0, 0, 0] + est.covariance[0, 2, 2]))

    full = sigma(window_scans=10_000)
    folded = sigma(window_scans=200)
    aged = sigma(window_scans=200, fold_noise=5e-5)
    assert abs(folded / full - 1.0) < 0.25, (folded, full)
    assert aged > 1.5 * full, (aged, full)


def _search_after_turn(runs: int) -> tuple:
    """``runs`` runs of the +60 degree encounter 14 scans after the turn began, never changing
    leg (threshold 0): the filter, its window, the candidate scans, each run's, and the
    two-leg search's settings."""
    times, own, target = encounter(60.0)
    k = int(np.searchsorted(times, TURN_S)) + 14
    z = bearings(target - own, runs, 7, BearingNoise(SIGMA))
    flt = mle(runs, threshold=0.0)
    run(flt, z[:, : k + 1], times[: k + 1], own[: k + 1])
    assert flt._history is not None
    window = _window_at(flt)
    candidates, valid = leg_candidates(
        flt._history.present, flt._history.times_s, flt._legs.start_s, np.ones(runs, bool), 3
    )
    settings = FitSettings(flt.loss, PAPER.prior.velocity_sigma_mps, 20, 3)
    return flt, window, candidates, valid, settings


def test_a_search_fits_each_candidate_once_and_each_rows_fit_is_its_own(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The two-leg search (``best_two_leg``: the coarse grid, its refinements, the last
    neighbours) fits each row at each candidate once, and the fit it returns for a row is that
    row's two-leg fit at the chosen change made alone, to the bit (the refinements came back
    to candidates fitted before: 17-22 % of the study's two-leg fits)."""
    from ppf_tma.core.filters import mle_leg_search
    from ppf_tma.core.filters.mle_leg_search import (
        best_two_leg,
        two_leg_fits,
    )

    flt, window, candidates, valid, settings = _search_after_turn(4)
    seen: list[tuple[bytes, int]] = []

    def counted(sub, loss, states, change, *args):  # type: ignore[no-untyped-def]
        seen.extend((s.tobytes(), int(c)) for s, c in zip(states, change, strict=True))
        return two_leg_fits(sub, loss, states, change, *args)

    monkeypatch.setattr(mle_leg_search, "two_leg_fits", counted)
    fit = best_two_leg(window, flt._state, candidates, valid, settings)
    assert len(seen) == len(set(seen)) > 16 * 4
    for r in range(4):
        cost, solution, _ = two_leg_fits(
            window.take(np.array([r])),
            flt.loss,
            flt._state[[r]],
            fit.change[[r]],
            settings.velocity_sigma_mps,
            settings.iterations,
        )
        assert cost[0] == fit.cost[r] and np.array_equal(solution[0], fit.solution[r])


def test_a_search_from_a_hint_climbs_to_the_grids_best_with_fewer_fits(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A repeated alarm's search starts from the last one's best (``hint``): from the grid's
    own best it returns the grid's fit to the bit, from a candidate three away it climbs to
    the same change, either with under half the grid's fits; a row without a hint searches
    the grid whatever the others', and the climb of the others shares its solver calls (no
    more calls than the grid alone)."""
    from ppf_tma.core.filters import mle_leg_search
    from ppf_tma.core.filters.mle_leg_search import best_two_leg

    flt, window, candidates, valid, settings = _search_after_turn(3)
    fits, calls = [0], [0]
    fit_pairs = mle_leg_search._fit_pairs

    def counted(window, states, change, rows, settings, **options):  # type: ignore[no-untyped-def]
        fits[0] += rows.size
        calls[0] += 1
        return fit_pairs(window, states, change, rows, settings, **options)

    monkeypatch.setattr(mle_leg_search, "_fit_pairs", counted)
    grid = best_two_leg(window, flt._state, candidates, valid, settings)
    grid_fits, fits[0] = fits[0], 0
    at = np.searchsorted(candidates, grid.change)
    hinted = best_two_leg(window, flt._state, candidates, valid, settings, hint=at)
    assert fits[0] < grid_fits / 2
    np.testing.assert_array_equal(hinted.change, grid.change)
    np.testing.assert_array_equal(hinted.cost, grid.cost)
    np.testing.assert_array_equal(hinted.solution, grid.solution)
    fits[0] = 0
    near = best_two_leg(window, flt._state, candidates, valid, settings, hint=at - 3)
    assert fits[0] < grid_fits / 2
    np.testing.assert_array_equal(near.change, grid.change)
    one = np.where(np.arange(3) == 0, at, -1)  # a hint for row 0, the grid for the others
    calls[0] = 0
    best_two_leg(window, flt._state, candidates, valid, settings)
    grid_calls, calls[0] = calls[0], 0
    mixed = best_two_leg(window, flt._state, candidates, valid, settings, hint=one)
    np.testing.assert_array_equal(mixed.cost, grid.cost)
    assert calls[0] <= grid_calls  # the climb's fits share the grid's solver calls

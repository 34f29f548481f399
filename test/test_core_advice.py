"""Leg advice (:mod:`ppf_tma.core.advice`): the candidates' ownship paths against
:class:`~ppf_tma.core.scenario.Ownship`, the predicted information against the CRLB recursion
of :mod:`ppf_tma.core.crlb`, what a leg across the line of sight is worth against one along
it, the ranking rules, and advice from a real tracker on the paper's start."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from ppf_tma.core.advice import advise
from ppf_tma.core.advice_legs import (
    Leg,
    LegRequest,
    OwnshipNow,
    candidate_legs,
    leg_ownship,
    ownship_states,
)
from ppf_tma.core.advice_scores import (
    MAX_PREDICTED_SCANS,
    ContactSolution,
    leg_information,
    prediction_times,
    range_hypotheses,
    score_contact,
)
from ppf_tma.core.crlb import information_matrices
from ppf_tma.core.models import KNOT_MPS, transition_matrix
from ppf_tma.core.presets import load_scenario
from ppf_tma.core.runs import run_seed, simulate_contact
from ppf_tma.core.scenario import Ownship, Scenario
from ppf_tma.core.tracking import BearingInput, OdometrySample, Tracker, TrackerConfig
from ppf_tma.core.tracking.advice_inputs import advise_tracker

SIGMA = math.radians(1.0)


def _paper_start() -> Scenario:
    """The paper's scenario with the ownship holding 140 degrees (no turn)."""
    paper = load_scenario("paper")
    return dataclasses.replace(paper, ownship=dataclasses.replace(paper.ownship, turns=()))


def _now(ownship: Ownship, t: float) -> OwnshipNow:
    return OwnshipNow(t, ownship.state(np.array([t]))[0])


def test_candidates_turn_the_shorter_way_to_every_course_of_the_grid() -> None:
    own = _now(_paper_start().ownship, 600.0)  # course 140
    legs = candidate_legs(own, LegRequest(courses=12, turn_rate_deg_s=0.5, start_delay_s=30.0))
    assert [round(leg.course_deg) for leg in legs] == list(range(0, 360, 30))
    by_course = {round(leg.course_deg): leg for leg in legs}
    assert by_course[60].turn_rate_deg_s == pytest.approx(-0.5)  # 80 deg to port
    assert by_course[270].turn_rate_deg_s == pytest.approx(0.5)  # 130 deg to starboard
    assert by_course[60].turn_end_s - by_course[60].start_s == pytest.approx(160.0)
    assert all(leg.start_s == 630.0 for leg in legs)
    reversal = candidate_legs(
        OwnshipNow(0.0, np.array([0.0, 0.0, 0.0, 2.0])), LegRequest(courses=2)
    )
    assert reversal[1].turn_rate_deg_s > 0.0  # 180 deg: to starboard


def test_leg_paths_are_the_ownship_integration_of_the_same_turn() -> None:
    start = _paper_start()
    at = 600.0
    legs = candidate_legs(_now(start.ownship, at), LegRequest(start_delay_s=40.0))
    times = np.linspace(at, 1920.0, 67)
    paths = ownship_states(_now(start.ownship, at), legs, times)
    for leg, path in zip(legs, paths, strict=True):
        expected = leg_ownship(start.ownship, leg).state(times)
        np.testing.assert_allclose(path, expected, rtol=0, atol=1e-6)


def test_predicted_information_is_the_crlb_recursion_along_the_leg() -> None:
    """Without process noise J_K = F^-T (J_T + sum_k I (h_k F_k)^T (h_k F_k)) F^-1."""
    start = _paper_start()
    times = start.scan_times
    k_at = 15  # 600 s
    at = float(times[k_at])
    leg = candidate_legs(_now(start.ownship, at), LegRequest())[2]  # course 60
    flown = leg_ownship(start.ownship, leg)
    truth = start.target.state(times)
    rel = truth - flown.state(times)
    own0 = flown.state(times[:1])[0][[1, 3]]
    crlb = information_matrices(times, rel, own0, start.noise(), start.prior)
    solution = ContactSolution(
        "t", at, truth[k_at], np.linalg.inv(crlb[k_at]), 40.0, 1.0 / SIGMA**2
    )
    future = times[k_at + 1 :]
    own = ownship_states(_now(start.ownship, at), [leg], future)
    info, _ = leg_information(truth[k_at][None, :], at, own, future, 1.0 / SIGMA**2)
    f = transition_matrix(float(times[-1]) - at)
    f_inv = np.linalg.inv(f)
    predicted = f_inv.T @ (crlb[k_at] + info[0, 0]) @ f_inv
    np.testing.assert_allclose(predicted, crlb[-1], rtol=1e-8)
    # and the range sigma is the CRLB's at the end
    scores = score_contact(solution, _now(start.ownship, at), [leg], float(times[-1]))
    g = rel[-1] / math.hypot(rel[-1, 0], rel[-1, 2])
    g[[1, 3]] = 0.0
    expected = math.sqrt(g @ np.linalg.inv(crlb[-1]) @ g)
    assert float(scores.range_sigma_m[0]) == pytest.approx(expected, rel=1e-8)
    # and the position error is the root of the bound's position trace there
    bound = np.linalg.inv(crlb[-1])
    position = math.sqrt(bound[0, 0] + bound[2, 2])
    assert float(scores.position_error_m[0]) == pytest.approx(position, rel=1e-8)


def test_cubature_points_hold_the_solutions_mean_and_covariance() -> None:
    own = OwnshipNow(0.0, np.array([0.0, 0.0, 0.0, 2.0]))
    cov = np.array(
        [[4e5, 10.0, 1e5, 0.0], [10.0, 1.0, 0.0, 0.1], [1e5, 0.0, 9e5, 5.0], [0.0, 0.1, 5.0, 2.0]]
    )
    solution = ContactSolution("c", 0.0, np.array([3e3, 1.0, 1e4, -2.0]), cov, 30.0, 3e3)
    states, weights = range_hypotheses(solution, own, 8)
    assert states.shape == (8, 4) and weights.sum() == pytest.approx(1.0)
    mean = weights @ states
    np.testing.assert_allclose(mean, solution.state, rtol=0, atol=1e-9)
    dev = states - mean
    np.testing.assert_allclose((weights[:, None] * dev).T @ dev, cov, rtol=1e-9, atol=1e-9)
    # a covariance that reaches the ownship: no point comes closer than a fifth of the range
    wide = ContactSolution(
        "w", 0.0, np.array([0.0, 0.0, 1e4, 0.0]), np.diag([1, 1, 9e8, 1.0]), 30.0, 3e3
    )
    near, _ = range_hypotheses(wide, own, 8)
    assert np.hypot(near[:, 0], near[:, 2]).min() == pytest.approx(2e3)


def test_rollout_is_the_position_bound_where_the_problem_is_nearly_linear() -> None:
    """The refit's bias over the cubature points and the bearings' noise add up to the
    bound ``tr(J^-1)`` in a linear-Gaussian problem (module doc); a small covariance at long
    range is nearly one.  On the solution alone the rollout has no bias to find."""
    state = np.array([2000.0, 1.0, 20_000.0, -1.5])
    cov = np.diag([300.0, 0.05, 600.0, 0.05]) ** 2
    solution = ContactSolution("c", 0.0, state, cov, 30.0, 1.0 / SIGMA**2)
    own = OwnshipNow(0.0, np.array([0.0, 0.0, 0.0, 5.0 * KNOT_MPS]))
    legs = candidate_legs(own, LegRequest(courses=6))
    bound = score_contact(solution, own, legs, 1800.0, hypotheses=8)
    rollout = score_contact(solution, own, legs, 1800.0, hypotheses=8, rollout=True)
    np.testing.assert_allclose(rollout.position_error_m, bound.position_error_m, rtol=0.03)
    alone = score_contact(solution, own, legs, 1800.0, hypotheses=1, rollout=True)
    at_solution = score_contact(solution, own, legs, 1800.0, hypotheses=1)
    assert (alone.position_error_m < at_solution.position_error_m).all()  # noise share only


def test_each_criterion_ranks_by_its_own_prediction() -> None:
    start = _paper_start()
    at = 600.0
    own = _now(start.ownship, at)
    truth = start.target.state(np.array([at]))[0]
    cov = np.diag([2000.0, 1.0, 2000.0, 1.0]) ** 2
    solution = ContactSolution("t", at, truth, cov, 40.0, 1.0 / SIGMA**2)
    for criterion in ("position_error", "rollout"):
        advice = advise([solution], own, LegRequest(horizon_s=1320.0, criterion=criterion))
        errors = [c.position_error_m for c in advice.candidates]
        assert errors == sorted(errors) and advice.criterion == criterion
    assert LegRequest(criterion="rollout").hypothesis_count == 8
    assert LegRequest().hypothesis_count == 1
    assert LegRequest(criterion="rollout", hypotheses=3).hypothesis_count == 3


def test_a_leg_across_the_line_of_sight_beats_one_along_it() -> None:
    # a contact 10 km due north, at rest, known in bearing, not in range; the ownship heads
    # at it and turns (quickly, so that the turn itself brings little) either across the
    # line of sight or along it (opening)
    state = np.array([0.0, 0.0, 10_000.0, 0.0])
    cov = np.diag([100.0**2, 1.0, 3000.0**2, 1.0])
    solution = ContactSolution("c", 0.0, state, cov, 30.0, 1.0 / SIGMA**2)
    own = OwnshipNow(0.0, np.array([0.0, 0.0, 0.0, 5.0 * KNOT_MPS]))
    rate = math.radians(20.0)
    across = Leg(math.pi / 2.0, rate, 0.0, 4.5)
    along = Leg(math.pi, rate, 0.0, 9.0)
    scores = score_contact(solution, own, [across, along], 1800.0)
    assert scores.range_sigma_m[0] < 0.8 * scores.range_sigma_m[1]
    assert scores.mean_log_det[0] > scores.mean_log_det[1]


def test_ranking_worst_contact_and_too_close_last() -> None:
    start = _paper_start()
    at = 600.0
    own = _now(start.ownship, at)
    truth = start.target.state(np.array([at]))[0]
    cov = np.diag([2000.0, 1.0, 2000.0, 1.0]) ** 2
    far = ContactSolution("far", at, truth, cov, 40.0, 1.0 / SIGMA**2)
    advice = advise([far], own, LegRequest(horizon_s=1320.0))
    sigmas = [c.range_sigma_m for c in advice.candidates]
    assert sigmas == sorted(sigmas) and advice.best is advice.candidates[0]
    # a second contact: each leg is as good as its worse contact
    near_state = truth.copy()
    near_state[[0, 2]] = own.state[[0, 2]] + 0.5 * (truth[[0, 2]] - own.state[[0, 2]])
    near = ContactSolution("near", at, near_state, cov, 40.0, 1.0 / SIGMA**2)
    both = advise([far, near], own, LegRequest(horizon_s=1320.0, min_range_m=0.0))
    for c in both.candidates:
        assert c.range_sigma_m == max(c.contact_range_sigma_m)
    assert both.contacts == ("far", "near")
    # legs that pass within min_range_m of a contact's track are ranked after the others
    close = advise([near], own, LegRequest(horizon_s=1320.0, min_range_m=4000.0))
    flags = [c.too_close for c in close.candidates]
    assert any(flags) and flags == sorted(flags)
    # det_fim ranks by the worst log det J, largest first
    det = advise([far, near], own, LegRequest(horizon_s=1320.0, criterion="det_fim"))
    dets = [c.log_det_fim for c in det.candidates if not c.too_close]
    assert dets == sorted(dets, reverse=True)


def test_bad_requests_and_unusable_contacts_are_named() -> None:
    with pytest.raises(ValueError, match="turn_rate_deg_s must be in"):
        LegRequest(turn_rate_deg_s=0.0)
    with pytest.raises(ValueError, match="criterion must be one of range_sigma, det_fim"):
        LegRequest(criterion="fastest")
    with pytest.raises(ValueError, match="hypotheses must be 0 or one of 1, 3, 8, got 2"):
        LegRequest(hypotheses=2)
    with pytest.raises(ValueError, match="courses"):
        LegRequest(courses=0)
    own = OwnshipNow(0.0, np.array([0.0, 0.0, 0.0, 2.0]))
    good = ContactSolution("a", 0.0, np.array([0, 0, 9e3, 0.0]), np.eye(4) * 1e4, 30.0, 3e3)
    bad = ContactSolution("b", 0.0, np.array([0, 0, 9e3, 0.0]), -np.eye(4), 30.0, 3e3)
    advice = advise([good, bad], own)
    assert advice.contacts == ("a",) and advice.skipped[0][0] == "b"
    assert "positive definite" in advice.skipped[0][1]
    with pytest.raises(ValueError, match="no contact to advise on"):
        advise([bad], own)


def test_long_horizons_at_a_high_rate_are_summed_on_a_coarser_grid() -> None:
    solution = ContactSolution(
        "c", 0.0, np.array([3000.0, -1.0, 8000.0, 0.5]), np.eye(4), 1.0, 1.0 / SIGMA**2
    )
    times, scale = prediction_times(solution, 0.0, 1200.0)
    assert times.size <= MAX_PREDICTED_SCANS and scale == 5.0
    own = OwnshipNow(0.0, np.array([0.0, 2.0, 0.0, 0.0]))
    leg = candidate_legs(own, LegRequest(courses=4))[:2]
    full = np.arange(1.0, 1201.0)
    exact, _ = leg_information(
        solution.state[None], 0.0, ownship_states(own, leg, full), full, 1.0 / SIGMA**2
    )
    coarse, _ = leg_information(
        solution.state[None],
        0.0,
        ownship_states(own, leg, times),
        times,
        scale / SIGMA**2,
    )
    np.testing.assert_allclose(coarse, exact, rtol=0.02, atol=1e-12 * np.abs(exact).max())


def _tracker_on_paper_start(until_s: float) -> Tracker:
    start = _paper_start()
    tracker = Tracker(TrackerConfig())
    run = simulate_contact(
        start.ownship, start.target, start.scan_times, start.noise(), run_seed(0, 0)
    )
    for t in np.arange(0.0, until_s + 1.0, 10.0):
        o = start.ownship.state(np.array([t]))[0]
        tracker.add_odometry(OdometrySample(1e9 + t, tuple(o), math.atan2(o[1], o[3])))
        k = int(t // 40)
        if t == start.scan_times[k]:
            tracker.process_bearing(BearingInput(1e9 + t, "target", float(run.bearings[k])))
    return tracker


def test_advice_from_a_tracker_on_the_paper_start() -> None:
    tracker = _tracker_on_paper_start(600.0)
    advice = advise_tracker(tracker, LegRequest(horizon_s=1320.0))
    assert advice.time_s == pytest.approx(1e9 + 600.0)
    assert advice.contacts == ("target",) and len(advice.candidates) == 12
    # the Monte Carlo's best courses from 600 s are 0-60 deg (docs/advice/report.md)
    assert round(advice.best.leg.course_deg) in (0, 30, 60)
    assert advice.best.range_sigma_m < 0.2 * advice.candidates[-1].range_sigma_m
    with pytest.raises(ValueError, match="no odometry"):
        advise_tracker(Tracker(TrackerConfig()))
    with pytest.raises(ValueError, match="nobody: no estimate yet"):
        advise_tracker(tracker, contact_ids=["nobody"])

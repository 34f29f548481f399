"""Towed arrays in the core: the mirror geometry of a conical bearing, its noise and endfire
sigma, and the mirror pair that resolves the left/right ambiguity by the ownship's turns."""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np
import numpy.typing as npt
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ppf_tma.core.ambiguity import ConeBearing, MirrorPair, PairEstimate
from ppf_tma.core.ambiguity_rule import AmbiguityConfig, replay, resolves, same_contact
from ppf_tma.core.cells import CellSpec
from ppf_tma.core.cone_reading import bearing_prediction, read_cone
from ppf_tma.core.conical import (
    PORT,
    STARBOARD,
    array_axes,
    cone_angle,
    cone_problem,
    endfire_limit_rad,
    endfire_sigma,
    measure_cone_angles,
    mirror_bearings,
    side_of,
    true_bearing,
)
from ppf_tma.core.conical_runs import track_conical
from ppf_tma.core.crlb import conical_bound
from ppf_tma.core.filters import Estimate, FilterConfig, make_filter
from ppf_tma.core.models import BearingNoise, bearing_of, wrap_angle
from ppf_tma.core.noise import Gaussian
from ppf_tma.core.presets import load_presets
from ppf_tma.core.scenario import Ownship, Target, Turn
from ppf_tma.core.tracking import TrackerConfig
from ppf_tma.interface.default_tracker import default_cell
from ppf_tma.studies.robust_grid import RUNS_PER_GEOMETRY
from ppf_tma.studies.towed_study import towed_geometry

FloatArray = npt.NDArray[np.float64]
SIGMA = math.radians(1.0)
T = 40.0
LEG_SCANS = 20
"""Scans of the first leg (the turn starts at the 21st scan's time)."""
TURN_RATE = 0.5
DEFAULT_RULE = AmbiguityConfig()

angles = st.floats(-10.0, 10.0, allow_nan=False)


# -- geometry ---------------------------------------------------------------------------------


@given(angles, angles)
def test_a_true_bearing_and_its_cone_angle_and_side_are_inverses(
    bearing: float, axis: float
) -> None:
    theta = float(cone_angle(bearing, axis))
    side = int(side_of(bearing, axis))
    assert 0.0 <= theta <= math.pi
    back = float(true_bearing(theta, axis, side))
    assert abs(float(wrap_angle(back - bearing))) < 1e-9


@given(st.floats(0.0, math.pi), angles)
def test_the_two_bearings_of_a_cone_are_mirrors_about_the_axis(theta: float, axis: float) -> None:
    starboard, port = mirror_bearings(theta, axis)
    assert abs(float(wrap_angle(starboard - axis)) - theta) < 1e-9 or theta > math.pi - 1e-9
    assert abs(float(wrap_angle(starboard - axis) + wrap_angle(port - axis))) < 1e-9 or (
        theta > math.pi - 1e-9  # astern both are psi + pi, whose wrap is -pi
    )
    for z in (starboard, port):
        assert abs(float(cone_angle(z, axis)) - theta) < 1e-9


def test_the_sides_of_a_contact_abeam() -> None:
    axis = math.radians(30.0)
    assert side_of(math.radians(120.0), axis) == STARBOARD
    assert side_of(math.radians(-60.0), axis) == PORT
    starboard, port = mirror_bearings(math.radians(90.0), axis)
    assert math.degrees(starboard) == pytest.approx(120.0)
    assert math.degrees(port) == pytest.approx(-60.0)
    assert cone_problem(-0.1) is not None and cone_problem(math.pi + 0.1) is not None
    assert cone_problem(0.0) is None and cone_problem(math.pi) is None


def test_the_endfire_sigma_widens_as_one_over_sine_and_is_clamped() -> None:
    assert endfire_sigma(math.pi / 2, SIGMA) == pytest.approx(SIGMA)
    assert endfire_sigma(math.radians(30.0), SIGMA) == pytest.approx(2.0 * SIGMA)
    assert endfire_sigma(math.radians(150.0), SIGMA) == pytest.approx(2.0 * SIGMA)
    clamp = math.sqrt(2.0 * SIGMA)
    for theta in (0.0, 1e-6, math.radians(3.0), math.pi, math.pi - 1e-9):
        assert endfire_sigma(theta, SIGMA) == pytest.approx(clamp)
    limit = endfire_limit_rad(SIGMA)
    assert math.degrees(limit) == pytest.approx(5.36, abs=0.01)
    assert endfire_sigma(limit, SIGMA) == pytest.approx(clamp)
    thetas = np.linspace(0.0, math.pi / 2, 200)
    widened = endfire_sigma(thetas, SIGMA)
    assert np.all(np.diff(widened) <= 1e-15) and np.all(widened >= SIGMA)


def test_simulated_cone_angles_have_the_widened_noise_and_share_the_bearings_draws() -> None:
    noise = BearingNoise(SIGMA)
    runs = 20_000
    for theta_deg in (90.0, 30.0, 150.0):
        theta = math.radians(theta_deg)
        # a target at range 10 km on bearing theta from an axis heading north
        rel = np.tile(
            [10_000.0 * math.sin(theta), 0.0, 10_000.0 * math.cos(theta), 0.0], (runs, 1)
        )
        cones = measure_cone_angles(rel, 0.0, noise, np.random.default_rng(1))
        assert np.all((cones >= 0.0) & (cones <= math.pi))
        spread = float(np.std(cones - theta))
        assert spread == pytest.approx(float(endfire_sigma(theta, SIGMA)), rel=0.03)
    rel = np.array([[10_000.0, 0.0, 0.0, 0.0]] * 5)  # abeam: the cone angle moves with w
    cones = measure_cone_angles(rel, 0.0, noise, np.random.default_rng(7))
    w = noise.sample(np.random.default_rng(7), 5)
    assert np.allclose(cones, np.arccos(-w))
    assert np.allclose(cones - math.pi / 2, w, atol=1e-6)
    ahead = measure_cone_angles(
        np.array([[0.0, 0.0, 5_000.0, 0.0]] * 1000), 0.0, noise, np.random.default_rng(3)
    )
    assert np.all(ahead >= 0.0) and np.mean(ahead == 0.0) == pytest.approx(0.5, abs=0.06)
    assert array_axes(np.array([[0.0, 1.0, 0.0, 0.0]]))[0] == pytest.approx(math.pi / 2)


def test_a_reading_away_from_endfire_is_the_nearer_candidate_and_near_it_a_mixture() -> None:
    model = Gaussian()
    axis = 0.3
    theta = math.radians(60.0)
    starboard, port = mirror_bearings(theta, axis)
    far = read_cone(theta, axis, float(starboard) + 0.002, 1e-6, SIGMA, model)
    assert far.side == STARBOARD and far.bearing_rad == pytest.approx(float(starboard))
    assert far.sigma_rad == pytest.approx(SIGMA)
    other = read_cone(theta, axis, float(port) - 0.001, 1e-6, SIGMA, model)
    assert other.side == PORT and other.bearing_rad == pytest.approx(float(port))
    # the cone angle's likelihood is the same for the two mirrored predictions
    assert far.log_likelihood == pytest.approx(
        read_cone(theta, axis, float(port) - 0.002, 1e-6, SIGMA, model).log_likelihood
    )
    near = math.radians(1.0)  # 1 deg off the axis: the two candidates are 2 deg apart
    sigma = float(endfire_sigma(near, SIGMA))
    mixed = read_cone(near, axis, axis, 1e-6, sigma, model)  # predicted on the axis
    assert mixed.bearing_rad == pytest.approx(axis, abs=1e-9)  # their mean
    assert mixed.sigma_rad == pytest.approx(math.hypot(sigma, near))


def test_the_predicted_bearing_moves_with_the_ownship() -> None:
    relative = np.array([0.0, 0.0, 10_000.0, 0.0])  # ahead, at rest; the observer at rest
    own0 = np.zeros(4)
    own1 = np.array([1000.0, 0.0, 0.0, 0.0])  # the observer moved 1 km east
    bearing, variance = bearing_prediction(relative, np.eye(4), own0, own1, 10.0, 0.0)
    assert float(bearing) == pytest.approx(math.atan2(-1000.0, 10_000.0))
    assert float(variance) > 0.0


# -- the mirror pair --------------------------------------------------------------------------


def default_filter_config() -> tuple[str, FilterConfig]:
    """The tracker's configured filter (whatever the default is)."""
    config = TrackerConfig()
    return config.filter, config.filter_config()


def encounter(
    turn_deg: float,
    seed: int,
    scans: int = LEG_SCANS + 20,
    bearing_deg: float | None = None,
    course_deg: float | None = None,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Times, ownship states, true relative states and cone angles of a contact seen by an
    array along the ownship's heading: a first leg north, a starboard turn of *turn_deg*
    from the 21st scan at 0.5 deg/s, then a second leg."""
    rng = np.random.default_rng(seed)
    start = LEG_SCANS * T
    turns = (Turn(start, start + turn_deg / TURN_RATE, TURN_RATE),) if turn_deg > 0 else ()
    own = Ownship(0.0, 0.0, 5.0, 0.0, turns=turns)
    side = rng.choice([-1.0, 1.0])
    rel_bearing = bearing_deg if bearing_deg is not None else side * rng.uniform(30.0, 150.0)
    r = 1000.0 * rng.uniform(5.0, 12.0)
    b = math.radians(rel_bearing)
    course = course_deg if course_deg is not None else rng.uniform(0.0, 360.0)
    target = Target(r * math.sin(b), r * math.cos(b), rng.uniform(2.0, 7.0), course)
    times = np.arange(scans, dtype=np.float64) * T
    o = own.state(times)
    rel = target.state(times) - o
    cones = measure_cone_angles(rel, array_axes(o), BearingNoise(SIGMA), rng)
    return times, o, rel, cones


def run_pair(
    times: FloatArray,
    own: FloatArray,
    cones: FloatArray,
    name: str,
    config: FilterConfig,
    ambiguity: AmbiguityConfig = DEFAULT_RULE,
) -> tuple[MirrorPair, list[PairEstimate]]:
    axes = array_axes(own)
    cfg = replace(
        config,
        prior=replace(config.prior, bearing_sigma_rad=float(endfire_sigma(cones[0], SIGMA))),
    )
    filters = (
        make_filter(name, cfg, np.random.default_rng(5)),
        make_filter(name, cfg, np.random.default_rng(5)),
    )
    pair = MirrorPair(filters, ambiguity)
    out = [
        pair.initialise(
            ConeBearing(float(cones[0]), float(axes[0]), own[0], float(times[0]), SIGMA)
        )
    ]
    for k in range(1, times.size):
        out.append(
            pair.step(ConeBearing(float(cones[k]), float(axes[k]), own[k], float(times[k]), SIGMA))
        )
    return pair, out


def true_hypothesis(rel: FloatArray, own: FloatArray) -> int:
    return 0 if side_of(bearing_of(rel[0]), array_axes(own)[0]) == STARBOARD else 1


@pytest.mark.parametrize("name", ["default", "ekf", "ppf"])
def test_a_straight_leg_never_resolves_however_long(name: str) -> None:
    default, config = default_filter_config()
    name = default if name == "default" else name
    if name == "ppf":
        config = replace(config, particles=500)
    scans = 300 if name != "ppf" else 120
    for seed in (1, 2):
        times, own, _rel, cones = encounter(0.0, seed, scans)
        tight = AmbiguityConfig(threshold_nats=0.5)  # a ratio this small would resolve
        pair, out = run_pair(times, own, cones, name, config, tight)
        assert not any(o.resolved for o in out) and pair.winner is None
        assert all(o.leader == 0 for o in out)  # no turn: the starboard-born by convention
        assert all(o.mirror is not None for o in out)
        assert pair.turn_rad == pytest.approx(0.0, abs=1e-12)
        if name != "ppf":  # deterministic filters: the two are exact mirrors
            assert max(abs(o.log_ratio) for o in out) < 1e-6


@pytest.mark.parametrize("turn_deg", [30.0, 60.0, 90.0])
def test_a_turn_resolves_to_the_true_side_within_ten_scans(turn_deg: float) -> None:
    name, config = default_filter_config()
    for seed in range(4):
        times, own, rel, cones = encounter(turn_deg, seed)
        pair, out = run_pair(times, own, cones, name, config)
        assert not any(o.resolved for o in out[: LEG_SCANS + 1])
        assert pair.resolved and pair.resolved_after is not None
        assert pair.resolved_after - 1 <= LEG_SCANS + 10
        assert pair.winner == true_hypothesis(rel, own)
        assert pair.filters[1 - pair.winner] is None  # the loser is dropped
        after = out[pair.resolved_after - 1]
        assert after.just_resolved and after.mirror is None
        assert abs(after.log_ratio) >= AmbiguityConfig().threshold_nats


def test_the_turn_guard_holds_off_a_large_ratio_until_the_axis_has_turned() -> None:
    name, config = default_filter_config()
    times, own, rel, cones = encounter(60.0, 3)
    wide = AmbiguityConfig(min_turn_rad=math.radians(80.0))  # more than the turn
    pair, out = run_pair(times, own, cones, name, config, wide)
    assert not pair.resolved and abs(pair.log_ratio) > 20.0
    assert out[-1].leader == true_hypothesis(rel, own)  # the more likely is published
    assert out[-1].mirror is not None


def test_a_contact_crossing_the_axis_astern_keeps_its_hypothesis() -> None:
    name, config = default_filter_config()
    # the axis turns past the contact on the port quarter, which then stays near endfire
    times, own, rel, cones = encounter(60.0, 11, scans=70, bearing_deg=-150.0, course_deg=280.0)
    axes = array_axes(own)
    sides = side_of(bearing_of(rel), axes)
    assert len(set(sides.tolist())) == 2, "the geometry must cross the axis"
    assert np.degrees(cones).max() > 170.0
    pair, out = run_pair(times, own, cones, name, config)
    truth = true_hypothesis(rel, own)
    assert pair.winner == truth
    leader_side = np.array([o.side for o in out[pair.resolved_after :]])
    agree = np.mean(leader_side == sides[pair.resolved_after :])
    near_endfire = np.minimum(cones, math.pi - cones)[pair.resolved_after :] < math.radians(3.0)
    assert agree >= 1.0 - np.mean(near_endfire) - 0.05  # it follows the truth across
    final = np.hypot(*(out[-1].estimate.state[0] - rel[-1])[[0, 2]])
    assert final < 2000.0


def crossing_astern(seed: int, turn_deg: float = 90.0) -> tuple[FloatArray, ...]:
    """The towed study's geometry g17 (issue 23's misses): ownship 5 kn on 1 deg, a
    starboard turn from the 21st scan; the target 4.4 km on the port quarter (159 deg off
    the bow), 6.4 kn on 96 deg, crossing astern (endfire) before the turn and still within
    10 deg of it at the turn."""
    start = LEG_SCANS * T
    turns = (Turn(start, start + turn_deg / TURN_RATE, TURN_RATE),)
    own = Ownship(0.0, 0.0, 5.0, 1.0, turns=turns)
    b = math.radians(1.0 - 159.0)
    target = Target(4400.0 * math.sin(b), 4400.0 * math.cos(b), 6.4, 96.0)
    times = np.arange(LEG_SCANS + 20, dtype=np.float64) * T
    o = own.state(times)
    rel = target.state(times) - o
    rng = np.random.default_rng(seed)
    return times, o, rel, measure_cone_angles(rel, array_axes(o), BearingNoise(SIGMA), rng)


def test_a_contact_crossing_endfire_before_the_turn_resolves_to_its_side() -> None:
    """Sigmas widened at the measured cone angles pushed both hypotheses off the axis (they
    stopped short of it and turned back), or left both on it at the turn with a ratio that
    stopped short of the threshold: seeds 0 and 3 never resolved.  Widened at each
    hypothesis's prediction they follow the contact across, and a pair whose hypotheses
    have become one contact after the turn resolves to the more likely."""
    name, config = default_filter_config()
    turn_end = LEG_SCANS + math.ceil(90.0 / TURN_RATE / T)
    for seed in range(8):
        times, own, rel, cones = crossing_astern(seed)
        sides = side_of(bearing_of(rel), array_axes(own))
        assert sides[0] == PORT and sides[LEG_SCANS] == STARBOARD  # crossed before the turn
        pair, out = run_pair(times, own, cones, name, config)
        assert not any(o.resolved for o in out[: LEG_SCANS + 1]), seed
        assert pair.resolved and pair.resolved_after is not None, seed
        assert pair.resolved_after - 1 <= turn_end + 10, seed
        assert pair.winner == true_hypothesis(rel, own) == 1, seed
        assert out[-1].side == STARBOARD, seed


def test_a_reading_between_two_plausible_candidates_apart_is_a_crossing() -> None:
    """Near endfire both candidates plausible and apart: a crossing (the side is not told);
    read to one side, the filter is given that side's candidate with the update sigma."""
    axis, cone = 0.0, math.radians(170.0)
    sigma = float(endfire_sigma(cone, SIGMA))
    astern = math.radians(179.0)  # predicted 1 deg to starboard of the axis astern
    reading = read_cone(cone, axis, astern, math.radians(2.0) ** 2, sigma, Gaussian())
    assert reading.crossing and reading.side == STARBOARD
    port = read_cone(cone, axis, astern, math.radians(2.0) ** 2, sigma, Gaussian(), side=PORT)
    assert port.side == PORT and port.sigma_rad == sigma
    assert port.bearing_rad == pytest.approx(float(true_bearing(cone, axis, PORT)))
    assert port.log_likelihood == reading.log_likelihood
    abeam = read_cone(math.radians(90.0), axis, math.radians(91.0), 1e-4, SIGMA, Gaussian())
    assert not abeam.crossing  # away from endfire the far candidate has no weight
    spurious = read_cone(cone, axis, math.radians(120.0), 1e-4, sigma, Gaussian())
    assert not spurious.crossing  # far from both candidates: no side is plausible


@pytest.mark.parametrize(("turn_deg", "geometry", "run"), [(60.0, 6, 4), (30.0, 2, 3)])
def test_a_resolved_contact_crossing_endfire_after_the_turn_is_followed_across(
    turn_deg: float, geometry: int, run: int
) -> None:
    """The held-out towed study's divergences (``--seed 2024``, docs/towed/holdout.md): the
    pair resolves to the true side at the turn, then the contact crosses the axis (g6:
    astern, 12 scans after a 60 deg turn; g2: ahead, at the end of the run after a 30 deg
    turn) with a poor range; its hypothesis, predicting it short of the axis, read the
    mirror side (a bounce) and ended 7.1 km (g6) and 2.6 km (g2) off, while the same cone
    angles with the side known ended 0.9 and 0.2 km off.  With a crossing branch it follows
    the contact across."""
    scenario = towed_geometry(turn_deg, geometry, 2024)
    cell = replace(default_cell(), run_offset=geometry * RUNS_PER_GEOMETRY)
    pair = track_conical(scenario, replace(cell, bearings="conical"), 2024, [run])
    known = track_conical(scenario, replace(cell, bearings="conical-known"), 2024, [run])
    limit = max(1000.0, 5.0 * float(conical_bound(scenario, cell.noise(scenario))[-1]))
    assert pair.resolved_correct[0] and 0 < pair.resolved_scan[0] <= LEG_SCANS + 3
    assert known.errors_m[0, -1] < limit
    assert pair.errors_m[0, -1] < limit


def test_a_merged_pair_resolves_only_after_the_turn_and_with_a_leader() -> None:
    rule = AmbiguityConfig()
    turned = 2.0 * rule.min_turn_rad
    assert not resolves(-5.0, 0.0, rule, merged=True)  # the turn guard holds
    assert not resolves(-0.5, turned, rule, merged=True)  # no leader yet
    assert resolves(-5.0, turned, rule, merged=True)
    assert not resolves(-5.0, turned, rule, merged=False)
    assert not resolves(-5.0, turned, replace(rule, merge=False), merged=True)
    ratio = np.array([[0.0, -0.5, -2.0, -2.5]])
    turn = np.array([[0.0, turned, turned, turned]])
    joined = np.array([[True, True, False, True]])
    outcome = replay(ratio, turn, rule, joined)
    assert outcome.resolved_scan[0] == 3 and outcome.winner[0] == 1
    assert replay(ratio, turn, rule).resolved_scan[0] == -1


def test_hypotheses_are_one_contact_on_one_side_within_the_merge_bound() -> None:
    cov = np.eye(4)[None] * 100.0**2
    a = Estimate(np.array([[1000.0, 0.0, 5000.0, 0.0]]), 0.0, 1, cov)
    near = Estimate(np.array([[1100.0, 0.0, 5050.0, 0.0]]), 0.0, 1, cov)
    far = Estimate(np.array([[-1000.0, 0.0, 5000.0, 0.0]]), 0.0, 1, cov)
    assert same_contact([STARBOARD, STARBOARD], [a, near])
    assert not same_contact([STARBOARD, PORT], [a, near])
    assert not same_contact([STARBOARD, STARBOARD], [a, far])
    assert not same_contact([STARBOARD, STARBOARD], [a, None])


def test_a_first_bearing_at_endfire_starts_two_coinciding_hypotheses() -> None:
    name, config = default_filter_config()
    times, own, _rel, cones = encounter(60.0, 4, bearing_deg=0.5, course_deg=90.0)
    cones[0] = 0.0  # dead ahead
    _pair, out = run_pair(times, own, cones, name, config)
    first = out[0]
    assert first.mirror is not None
    assert np.allclose(first.estimate.state, first.mirror.state)
    assert all(np.isfinite(o.estimate.state).all() for o in out)


def test_a_hypothesis_whose_filter_fails_is_eliminated_but_the_turn_is_still_awaited() -> None:
    name, config = default_filter_config()
    times, own, _rel, cones = encounter(60.0, 2)
    axes = array_axes(own)
    failing = make_filter(name, config, np.random.default_rng(5))
    step = failing.step

    def refusing(*args: Any, **kwargs: Any) -> Estimate:
        if failing.scans >= 5:
            raise ValueError("refused")
        return step(*args, **kwargs)

    failing.step = refusing  # type: ignore[method-assign]
    pair = MirrorPair(
        (make_filter(name, config, np.random.default_rng(5)), failing), AmbiguityConfig()
    )
    outs = [pair.initialise(ConeBearing(float(cones[0]), float(axes[0]), own[0], 0.0, SIGMA))]
    for k in range(1, times.size):
        outs.append(
            pair.step(ConeBearing(float(cones[k]), float(axes[k]), own[k], float(times[k]), SIGMA))
        )
    assert pair.alive == [0] and pair.log_ratio == math.inf
    assert not any(o.resolved for o in outs[: LEG_SCANS + 1])  # no turn yet
    assert all(o.leader == 0 and o.mirror is None for o in outs[5:])
    assert pair.resolved and pair.winner == 0


def test_a_replay_of_a_recorded_pair_is_what_the_pair_did() -> None:
    """One recording (a threshold never reached) and the replay of the rule give the online
    pair's resolution scans, winners, published sides and errors."""
    scenario = load_presets()["paper"]
    name = TrackerConfig().filter
    online = CellSpec(name, 0, likelihood="student-t", bearings="conical")
    recorded = replace(online, ambiguity_threshold=1e9)
    runs = list(range(6))
    live = track_conical(scenario, online, 3, runs)
    tape = track_conical(scenario, recorded, 3, runs, recording=True)
    again = replay(tape.log_ratio, tape.turn_rad, online.ambiguity_config(), tape.merged)
    assert np.array_equal(again.resolved_scan, live.resolved_scan)
    assert np.all(again.resolved_scan > 0)
    assert np.array_equal(again.winner == tape.true_hypothesis, live.resolved_correct)
    assert np.array_equal(again.leader == tape.true_hypothesis[:, None], live.leader_correct)
    published = np.take_along_axis(tape.hypothesis_errors_m, again.leader[:, None, :], 1)[:, 0]
    assert np.allclose(published, live.errors_m, rtol=1e-12, atol=1e-9)
    assert np.all(np.isnan(live.hypothesis_errors_m[:, :, -1]).sum(axis=1) == 1)  # dropped
    assert not np.isnan(tape.hypothesis_errors_m).any()

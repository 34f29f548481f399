"""The one home of vessel motion (ppf_tma.core.paths): exact positions of turning and
accelerating paths against numerical integration of their velocity, continuity at every turn
boundary, the moments behind the closed form, the presets' target turns and the truth with
process noise about a turning path."""

from __future__ import annotations

import itertools
import math
import re
from pathlib import Path as FilePath

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import integrate

from ppf_tma.core.models import KNOT_MPS
from ppf_tma.core.paths import Path, Turn, exp_moments
from ppf_tma.core.presets import ScenarioError, load_presets, load_scenario
from ppf_tma.core.scenario import Ownship, Target, ncv_deviations, with_process_noise

PRESETS_TOML = FilePath(__file__).parents[1] / "ppf_tma/core/presets.toml"
MIXED = Path(
    100.0,
    -50.0,
    4.0,
    220.0,
    (
        Turn(300.0, 420.0, 0.5, 8.0),  # turn and speed up
        Turn(600.0, 601.0, -30.0),  # a leg change in one second
        Turn(900.0, 1500.0, 0.0, 2.0),  # slow down, no turn
        Turn(1600.0, 1700.0, 1e-7, 3.0),  # a rate so small the formulas must not cancel
    ),
)
BOUNDARIES = sorted({b for turn in MIXED.turns for b in (turn.start_s, turn.end_s)})


def _integrated(path: Path, t0: float, t1: float) -> tuple[float, float]:
    """East and north displacement from t0 to t1 by quadrature of the path's velocity."""
    points = [b for b in BOUNDARIES if t0 < b < t1] or None
    opts = {"points": points, "limit": 400, "epsabs": 1e-12, "epsrel": 1e-13}
    east = integrate.quad(lambda s: float(path.state(s)[1]), t0, t1, **opts)[0]  # type: ignore[arg-type]
    north = integrate.quad(lambda s: float(path.state(s)[3]), t0, t1, **opts)[0]  # type: ignore[arg-type]
    return east, north


@pytest.mark.parametrize("t_end", [0.0, 250.0, 360.0, 420.0, 600.5, 1200.0, 1650.0, 2500.0])
def test_positions_are_the_integral_of_the_velocity(t_end: float) -> None:
    east, north = _integrated(MIXED, 0.0, t_end)
    state = MIXED.state(t_end)
    assert state[0] - MIXED.east_m == pytest.approx(east, abs=1e-8)
    assert state[2] - MIXED.north_m == pytest.approx(north, abs=1e-8)


def test_course_and_speed_follow_the_turns() -> None:
    speed = np.hypot(MIXED.state(BOUNDARIES)[:, 1], MIXED.state(BOUNDARIES)[:, 3]) / KNOT_MPS
    np.testing.assert_allclose(speed, [4.0, 8.0, 8.0, 8.0, 8.0, 2.0, 2.0, 3.0], rtol=1e-12)
    mid = MIXED.state(360.0)  # half-way through the first turn: course 250, speed 6 kn
    assert math.degrees(math.atan2(mid[1], mid[3])) % 360.0 == pytest.approx(250.0)
    assert math.hypot(mid[1], mid[3]) == pytest.approx(6.0 * KNOT_MPS)
    courses = [math.degrees(c) for c, _ in MIXED.legs()]
    np.testing.assert_allclose(courses, [220.0, 280.0, 250.0, 250.0, 250.00001], atol=1e-9)


@pytest.mark.parametrize("boundary", BOUNDARIES)
def test_position_and_velocity_are_continuous_at_turn_boundaries(boundary: float) -> None:
    before, after = MIXED.state([boundary - 1e-7, boundary + 1e-7])
    np.testing.assert_allclose(before[[0, 2]], after[[0, 2]], atol=1e-5)  # |v| dt: 1e-6 m
    np.testing.assert_allclose(before[[1, 3]], after[[1, 3]], atol=1e-6)


def test_a_path_without_turns_is_the_constant_velocity_formula() -> None:
    target = Target(9840.0, 1700.0, 4.0, 220.0)
    t = np.arange(49) * 40.0
    speed, course = 4.0 * KNOT_MPS, math.radians(220.0)
    vx, vy = speed * math.sin(course), speed * math.cos(course)
    expected = np.stack(
        [9840.0 + vx * t, np.full(t.shape, vx), 1700.0 + vy * t, np.full(t.shape, vy)], axis=-1
    )
    np.testing.assert_array_equal(target.state(t), expected)
    # Before t = 0 the first leg is extrapolated backwards.
    np.testing.assert_allclose(target.state(-100.0), expected[0] - [100 * vx, 0, 100 * vy, 0])


def test_ownship_and_target_are_the_same_physics() -> None:
    turns = (Turn(100.0, 200.0, 0.3),)
    own = Ownship(1.0, 2.0, 5.0, 30.0, turns)
    tgt = Target(1.0, 2.0, 5.0, 30.0, turns)
    t = np.linspace(-50.0, 400.0, 91)
    np.testing.assert_array_equal(own.state(t), tgt.state(t))


@pytest.mark.parametrize("beta", [0.0, 1e-9, 1e-3, 0.02, 0.3, -2.0])
@pytest.mark.parametrize("tau", [0.0, 1.0, 24.0, 300.0, -5.0])
def test_moments_match_quadrature(beta: float, tau: float) -> None:
    moments = exp_moments(beta, np.array([tau]), 3)
    for m, value in enumerate(moments):
        re = integrate.quad(lambda s, m=m: s**m * math.cos(beta * s), 0.0, tau, limit=400)[0]
        im = integrate.quad(lambda s, m=m: s**m * math.sin(beta * s), 0.0, tau, limit=400)[0]
        assert abs(value[0] - complex(re, im)) <= 1e-12 * max(1.0, abs(complex(re, im)))


@st.composite
def paths(draw: st.DrawFn) -> Path:
    turns, t = [], 0.0
    for _ in range(draw(st.integers(0, 3))):
        start = t + draw(st.floats(0.0, 500.0))
        duration = draw(st.floats(1.0, 400.0))
        rate = draw(st.floats(-1.0, 1.0))
        speed = draw(st.none() | st.floats(0.0, 20.0))
        turns.append(Turn(start, start + duration, rate, speed))
        t = start + duration
    return Path(
        draw(st.floats(-2e4, 2e4)),
        draw(st.floats(-2e4, 2e4)),
        draw(st.floats(0.0, 20.0)),
        draw(st.floats(-360.0, 720.0)),
        tuple(turns),
    )


@settings(max_examples=60, deadline=None)
@given(paths())
def test_any_path_integrates_its_own_velocity(path: Path) -> None:
    """Gauss-Legendre quadrature of the path's own velocity, piece by piece between the turn
    boundaries (where it is smooth), gives its positions; position and velocity are
    continuous across every boundary."""
    boundaries = [b for turn in path.turns for b in (turn.start_s, turn.end_s)]
    edges = np.unique([0.0, *boundaries, (boundaries[-1] if boundaries else 0.0) + 300.0])
    nodes, weights = np.polynomial.legendre.leggauss(40)
    moved = np.zeros(2)
    for lo, hi in itertools.pairwise(edges):
        v = path.state(0.5 * (hi - lo) * nodes + 0.5 * (hi + lo))
        moved += 0.5 * (hi - lo) * (weights @ v[:, [1, 3]])
    states = path.state(edges[[0, -1]])
    np.testing.assert_allclose(states[1, [0, 2]] - states[0, [0, 2]], moved, atol=1e-6)
    if boundaries:
        before = path.state(np.asarray(boundaries) - 1e-6)
        after = path.state(np.asarray(boundaries) + 1e-6)
        np.testing.assert_allclose(before, after, atol=1e-4)


def test_invalid_turns_name_the_entry_and_the_field() -> None:
    with pytest.raises(ValueError, match=r"turns\[1\]\.start_s: must be >= 0 and after"):
        Path(0.0, 0.0, 1.0, 0.0, (Turn(0.0, 10.0, 1.0), Turn(5.0, 20.0, 1.0)))
    with pytest.raises(ValueError, match=r"turns\[0\]\.end_s: must be > start_s, got 3.0"):
        Path(0.0, 0.0, 1.0, 0.0, (Turn(4.0, 3.0, 1.0),))
    with pytest.raises(ValueError, match=r"turns\[0\]\.speed_kn: must be finite and >= 0"):
        Path(0.0, 0.0, 1.0, 0.0, (Turn(4.0, 5.0, 1.0, -2.0),))
    with pytest.raises(ValueError, match=r"turns\[0\]\.rate_deg_s: must be finite"):
        Path(0.0, 0.0, 1.0, 0.0, (Turn(4.0, 5.0, math.nan),))


def test_manoeuvre_presets_turn_once_mid_track() -> None:
    presets = load_presets()
    for name, degrees in (("manoeuvre60", 60.0), ("manoeuvre30", 30.0), ("manoeuvre_cv", 0.0)):
        scenario = presets[name]
        assert scenario.scans == 120 and scenario.scan_interval_s == 40.0
        assert len(scenario.ownship.turns) == 2
        turned = sum(t.rate_deg_s * t.duration_s for t in scenario.target.turns)
        assert turned == pytest.approx(degrees)
        for turn in scenario.target.turns:
            # mid-track, between the ownship's two turns (legs before and after)
            assert scenario.ownship.turns[0].end_s < turn.start_s == 2400.0
            assert turn.end_s < scenario.ownship.turns[1].start_s
    assert presets["paper"].target.turns == ()
    assert presets["manoeuvre60"].summary()["target"]["turns"] == [
        {"start_s": 2400.0, "end_s": 2520.0, "rate_deg_s": 0.5}
    ]


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        (
            "turns = [{ start_s = 2400.0, end_s = 2520.0, rate_deg_s = 0.5 }]",
            "turns = [{ start_s = 2400.0, end_s = 2300.0, rate_deg_s = 0.5 }]",
            "manoeuvre60.target.turns[0].end_s: must be > start_s, got 2300.0",
        ),
        (
            "turns = [{ start_s = 2400.0, end_s = 2520.0, rate_deg_s = 0.5 }]",
            "turns = [{ start_s = 2400.0, end_s = 2520.0, rate = 0.5 }]",
            "manoeuvre60.target.turns[0]: unknown field(s) rate",
        ),
        (
            "turns = [{ start_s = 2400.0, end_s = 2520.0, rate_deg_s = 0.5 }]",
            "turns = [{ start_s = 2400.0, end_s = 2520.0, rate_deg_s = 0.5, speed_kn = -1 }]",
            "manoeuvre60.target.turns[0].speed_kn: must be finite and >= 0, got -1.0",
        ),
        (
            "turns = [{ start_s = 2400.0, end_s = 2520.0, rate_deg_s = 0.5 }]",
            "turns = 3",
            "manoeuvre60.target.turns: expected list, got int 3",
        ),
    ],
)
def test_invalid_target_turns_name_the_field(
    tmp_path: FilePath, old: str, new: str, message: str
) -> None:
    text = PRESETS_TOML.read_text()
    assert old in text
    path = tmp_path / "bad.toml"
    path.write_text(text.replace(old, new, 1))
    with pytest.raises(ScenarioError, match=re.escape(message)):
        load_presets(path)


def test_a_target_speed_change_from_a_preset(tmp_path: FilePath) -> None:
    text = PRESETS_TOML.read_text().replace(
        "turns = [{ start_s = 2400.0, end_s = 2520.0, rate_deg_s = 0.5 }]",
        "turns = [{ start_s = 2400.0, end_s = 2520.0, rate_deg_s = 0.0, speed_kn = 10.0 }]",
        1,
    )
    path = tmp_path / "speed.toml"
    path.write_text(text)
    target = load_scenario("manoeuvre60", path).target
    v = target.state([2000.0, 2460.0, 3000.0])
    np.testing.assert_allclose(np.hypot(v[:, 1], v[:, 3]) / KNOT_MPS, [6.5, 8.25, 10.0])


def test_process_noise_rides_on_a_turning_path() -> None:
    scenario = load_scenario("manoeuvre60")
    t = scenario.scan_times
    path = scenario.target.state(t)
    a = with_process_noise(path, t, 1e-4, np.random.default_rng(4))
    b = with_process_noise(path, t, 1e-4, np.random.default_rng(4))
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a[0], path[0])
    # one sample of the batched deviations is what a single truth draws
    single = ncv_deviations(t, 1e-4, np.random.default_rng(4), 1)[0]
    np.testing.assert_array_equal(a, path + single)
    # the deviations have mean zero and the NCV model's spread: the turn survives the noise
    many = ncv_deviations(t, 1e-4, np.random.default_rng(5), 4000)
    final_sd = np.std(many[:, -1, 0])
    expected_sd = math.sqrt(1e-4 * t[-1] ** 3 / 3.0)
    assert final_sd == pytest.approx(expected_sd, rel=0.05)
    assert abs(np.mean(many[:, -1, 0])) < 4.0 * expected_sd / math.sqrt(4000)

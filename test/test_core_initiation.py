"""Robust track initiation (ppf_tma.core.initiation): the consensus, the driver shared by the
Monte Carlo runner and the tracker, and what it changes in a run."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ppf_tma.core.cells import CellSpec
from ppf_tma.core.filters import FILTERS, PriorConfig, make_filter
from ppf_tma.core.initiation import (
    INIT_TOLERANCE_SIGMA,
    MAX_INIT_SCANS,
    RatePrior,
    check_init_scans,
    initiate,
    initiation_consensus,
    window_scans,
)
from ppf_tma.core.models import wrap_angle
from ppf_tma.core.montecarlo import run_chunk, run_study, simulate_batch
from ppf_tma.core.presets import load_scenario

SCENARIO = load_scenario("paper")
SIGMA = SCENARIO.bearing_sigma_rad
TIMES = SCENARIO.scan_times
OWNSHIP = SCENARIO.ownship.state(TIMES)


def _particles(name: str) -> int:
    return 400 if name in ("pf", "ppf") else 1


def _config(name: str, particles: int | None = None):  # type: ignore[no-untyped-def]
    return SCENARIO.filter_config(particles or _particles(name))


def _rngs(runs: int, seed: int = 5) -> list[np.random.Generator]:
    return [np.random.default_rng([seed, r]) for r in range(runs)]


# -- M = 1 is the filters' own initialisation ------------------------------------------------


@pytest.mark.parametrize("name", list(FILTERS))
def test_one_bearing_is_the_filters_own_initialisation_bit_for_bit(name: str) -> None:
    batch = simulate_batch(
        SCENARIO, CellSpec("ekf", 0, 3.0, detection_probability=0.8), 2, [0, 1, 2]
    )
    plain = make_filter(name, _config(name), _rngs(3))
    want = [plain.initialise(batch.bearings[:, 0], OWNSHIP[0], float(TIMES[0]), True)]
    for k in range(1, 8):
        detected = batch.detected[:, k]
        want.append(
            plain.step(
                batch.bearings[:, k],
                OWNSHIP[k],
                float(TIMES[k]),
                with_covariance=True,
                detected=None if detected.all() else detected,
            )
        )
    flt = make_filter(name, _config(name), _rngs(3))
    got = [
        est
        for _, est, _ in initiate(
            flt, batch.bearings[:, :8], TIMES[:8], OWNSHIP, 1, batch.detected[:, :8], None, True
        )
    ]
    for a, b in zip(got, want, strict=True):
        assert np.array_equal(a.state, b.state) and np.array_equal(a.covariance, b.covariance)
        assert a.scans == b.scans and a.time_s == b.time_s


# -- the consensus -----------------------------------------------------------------------------


def _line(count: int, rate: float = math.radians(0.02), z0: float = 1.4) -> np.ndarray:
    return np.asarray(wrap_angle(z0 + rate * TIMES[:count]))


def test_a_spurious_first_bearing_is_rejected_and_the_prior_centred_on_the_others() -> None:
    rng = np.random.default_rng(3)
    z = _line(5) + SIGMA * rng.standard_normal(5)
    z[0] = wrap_angle(z[0] + math.radians(70.0))
    decision = initiation_consensus(z[None], TIMES[:5], SIGMA, 5)
    assert decision.rejected[0].tolist() == [True, False, False, False, False]
    assert decision.inliers.tolist() == [4]
    assert abs(float(wrap_angle(decision.centre_rad[0] - _line(1)[0]))) < 3 * SIGMA


def test_a_kept_first_bearing_is_the_centre_exactly_and_a_later_outlier_is_rejected() -> None:
    z = _line(4)
    z[2] += math.radians(30.0)
    decision = initiation_consensus(z[None], TIMES[:4], SIGMA, 4)
    assert decision.centre_rad[0] == z[0]  # the number itself: M = 1's prior
    assert decision.rejected[0].tolist() == [False, False, True, False]


def test_a_line_turning_a_whole_circle_does_not_make_a_consensus() -> None:
    """Found by the property test: the line through the first bearing and a near-antipodal
    outlier turns by 357 degrees over the window and, wrapped, meets the third bearing."""
    z = np.array([[0.0, -3.1220886, 0.03272492]])
    times = np.array([1.0e9, 1.0e9 + 20.0, 1.0e9 + 40.0])
    decision = initiation_consensus(z, times, np.full(3, SIGMA), 3)
    assert decision.rejected[0].tolist() == [False, True, False]


def test_two_bearings_cannot_outvote_each_other() -> None:
    z = _line(2)
    z[0] += math.radians(90.0)
    decision = initiation_consensus(z[None], TIMES[:2], SIGMA, 2)
    assert not decision.rejected.any() and decision.centre_rad[0] == z[0]


def test_missed_scans_in_the_window_and_a_missing_first_scan() -> None:
    z = np.tile(_line(7), (3, 1))
    z[:, 1] = wrap_angle(z[:, 1] + math.radians(100.0))  # spurious where detected
    detected = np.ones((3, 7), dtype=bool)
    detected[1, 2] = False  # a miss inside the window: its first 3 bearings are 0, 1, 3
    detected[2, 0] = False  # no first bearing: the window is 1, 2, 3
    z[detected == 0] = np.nan  # a missed scan's value is never read
    decision = initiation_consensus(z, TIMES[:7], SIGMA, 3, detected)
    assert np.flatnonzero(decision.rejected[0]).tolist() == [1]
    assert np.flatnonzero(decision.rejected[1]).tolist() == [1]
    assert np.flatnonzero(decision.rejected[2]).tolist() == [1]
    # Run 2 starts without a bearing: its prior is built on its first kept bearing, scan 2
    # (without a rate prior it is not moved), which the window then predicts across.
    assert decision.centre_rad[2] == z[2, 2] and decision.prior_scan.tolist() == [0, 0, 2]
    assert np.flatnonzero(decision.predicted_across[2]).tolist() == [1, 2]
    assert np.isfinite(decision.centre_rad).all()


def test_a_prior_built_on_a_later_bearing_is_carried_back_by_the_priors_rate() -> None:
    prior = PriorConfig(range_m=10_000.0, range_sigma_m=3_500.0, velocity_sigma_mps=2.0)
    rate = RatePrior(np.array([[3.0, 0.0]]), prior)  # ownship east at 3 m/s
    mean = float(rate.rate(np.zeros(1))[0])  # a target due north drifts west: it falls
    assert mean == pytest.approx(-3.0 / 10_000.0)
    z = np.array([[0.0, 0.0]])
    detected = np.array([[False, True]])  # one bearing, at the second scan
    plain = initiation_consensus(z, TIMES[:2], SIGMA, 2, detected)
    leaning = initiation_consensus(z, TIMES[:2], SIGMA, 2, detected, rate_prior=rate)
    assert plain.centre_rad[0] == 0.0
    assert leaning.centre_rad[0] == pytest.approx(-mean * TIMES[1])  # moved back by the rate
    # Three inliers: the prior is built on the first of them alone, moved back the same way.
    z3 = np.array([[0.0, 0.0, math.radians(1.0), math.radians(2.0)]])
    detected3 = np.array([[False, True, True, True]])
    three = initiation_consensus(z3, TIMES[:4], SIGMA, 4, detected3, rate_prior=rate)
    assert three.centre_rad[0] == leaning.centre_rad[0] and three.prior_scan.tolist() == [1]
    # Two bearings are no consensus: a window of two centres as one bearing does.
    two = initiation_consensus(z3[:, :3], TIMES[:3], SIGMA, 2, detected3[:, :3], rate_prior=rate)
    one = initiation_consensus(z3[:, :3], TIMES[:3], SIGMA, 1, detected3[:, :3], rate_prior=rate)
    assert two.centre_rad[0] == one.centre_rad[0] and not two.rejected.any()


@pytest.mark.parametrize("name", ["ekf", "mpekf", "ukf", "pf"])
def test_every_bearing_of_the_window_is_counted_once(name: str) -> None:
    """Five noise-free bearings a second apart (the prediction adds next to nothing), the
    first one spurious: the posterior holds the bearing information of the four kept ones,
    sigma^2 / 4, as a filter started on the second bearing does.  A prior centred on the
    kept bearings' line and then updated with them again held five bearings' worth
    (sigma^2 / 5: 0.80 of it)."""
    times = np.arange(5.0)
    own0 = OWNSHIP[0]
    ownship = own0 + times[:, None] * np.array([own0[1], 0.0, own0[3], 0.0])
    truth0 = SCENARIO.relative_states(SCENARIO.target_states())[0]
    truth = truth0 + times[:, None] * np.array([truth0[1], 0.0, truth0[3], 0.0])
    z = np.arctan2(truth[:, 0], truth[:, 2])
    z[0] += math.radians(90.0)
    flt = make_filter(name, _config(name, 20_000), _rngs(1))
    *_, (_, est, decision) = initiate(flt, z, times, ownship, 5, with_covariance=True)
    assert decision.rejected[0].tolist() == [True, False, False, False, False]
    reference = make_filter(name, _config(name, 20_000), _rngs(1))
    reference.initialise(z[1], ownship[1], times[1])
    for k in range(2, 5):
        ref = reference.step(z[k], ownship[k], times[k], with_covariance=True)

    def bearing_variance(state: np.ndarray, cov: np.ndarray) -> float:
        x, y = state[0], state[2]
        h = np.array([y, 0.0, -x, 0.0]) / (x * x + y * y)
        return float(h @ cov @ h)

    assert est.covariance is not None and ref.covariance is not None
    got = bearing_variance(est.state[0], est.covariance[0])
    want = bearing_variance(ref.state[0], ref.covariance[0])
    tolerance = 0.06 if name == "pf" else 0.01  # the cloud's sampling error
    assert got == pytest.approx(want, rel=tolerance)
    assert got * 4.0 / SIGMA**2 == pytest.approx(1.0, rel=tolerance)


def test_a_run_with_fewer_bearings_than_the_window_keeps_them() -> None:
    z = _line(3)[None]
    detected = np.array([[True, False, False]])
    decision = initiation_consensus(z, TIMES[:3], SIGMA, 3, detected)
    assert decision.centre_rad[0] == z[0, 0] and not decision.rejected.any()


def test_window_scans_and_init_scans_validation() -> None:
    assert window_scans(None, 49, 3) == 3
    detected = np.ones((2, 10), dtype=bool)
    detected[1, [1, 2]] = False
    assert window_scans(detected, 10, 3) == 5
    detected[1] = False
    detected[1, 0] = True
    assert window_scans(detected, 10, 3) == 10
    for bad in (0, MAX_INIT_SCANS + 1, 2.0, True):
        with pytest.raises(ValueError, match="init_scans must be an integer"):
            check_init_scans(bad)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="init_scans"):
        CellSpec("ekf", 0, init_scans=0)


@st.composite
def _windows(draw: st.DrawFn) -> tuple[np.ndarray, np.ndarray, np.ndarray, int, float]:
    """Bearings of a window of M >= 3 scans on a line (noise within half a sigma), one of them
    moved beyond the tolerance plus twice the line's drift over the window."""
    m = draw(st.integers(3, 7))
    gaps = np.array(draw(st.lists(st.floats(20.0, 40.0), min_size=m - 1, max_size=m - 1)))
    times = 1.0e9 + np.concatenate([[0.0], np.cumsum(gaps)])  # ROS stamps: large numbers
    sigma = math.radians(draw(st.floats(0.2, 2.0)))
    rate = math.radians(draw(st.floats(-0.05, 0.05)))
    z0 = draw(st.floats(-math.pi, math.pi))
    noise = np.array(draw(st.lists(st.floats(-0.5, 0.5), min_size=m, max_size=m))) * sigma
    z = z0 + rate * (times - times[0]) + noise
    outlier = draw(st.integers(0, m - 1))
    span, gap = times[-1] - times[0], float(gaps.min())
    # The line through two consistent bearings predicts another within k sd of this factor.
    factor = math.sqrt(1.0 + 2.0 * (span / gap) ** 2)
    reach = (
        INIT_TOLERANCE_SIGMA * sigma * factor + 2.0 * abs(rate) * span + 2.0 * sigma * span / gap
    )
    offset = draw(st.floats(1.05, 20.0)) * reach
    if offset >= math.pi:
        offset = math.pi * 0.999
        if offset < reach * 1.05:
            offset = reach * 1.05
    sign = draw(st.sampled_from([-1.0, 1.0]))
    z[outlier] += sign * offset
    return np.asarray(wrap_angle(z))[None], times, np.full(m, sigma), outlier, reach


@settings(max_examples=300, deadline=None)
@given(_windows())
def test_any_single_outlier_among_consistent_bearings_is_rejected(
    window: tuple[np.ndarray, np.ndarray, np.ndarray, int, float],
) -> None:
    z, times, sigma, outlier, reach = window
    if reach * 1.05 >= math.pi:  # no room on the circle for an outlier that far
        return
    decision = initiation_consensus(z, times, sigma, z.shape[1])
    assert np.flatnonzero(decision.rejected[0]).tolist() == [outlier]
    assert decision.inliers[0] == z.shape[1] - 1


# -- the Monte Carlo runner and what it changes ---------------------------------------------


def _spurious_first(name: str, runs: int) -> tuple[np.ndarray, np.ndarray]:
    """Gaussian runs whose first bearing is replaced by one 90 degrees off."""
    batch = simulate_batch(SCENARIO, CellSpec("ekf", 0), 11, list(range(runs)))
    bearings = batch.bearings.copy()
    bearings[:, 0] = wrap_angle(bearings[:, 0] + math.radians(90.0))
    return bearings, batch.relative


@pytest.mark.parametrize("name", list(FILTERS))
def test_a_spurious_first_bearing_diverges_with_one_bearing_and_holds_with_three(
    name: str,
) -> None:
    runs = 6 if name in ("pf", "ppf") else 20
    particles = 2000 if name in ("pf", "ppf") else 1
    bearings, relative = _spurious_first(name, runs)
    final = {}
    for m in (1, 3):
        flt = make_filter(name, _config(name, particles), _rngs(runs))
        *_, (_, est, decision) = initiate(flt, bearings, TIMES, OWNSHIP, m)
        final[m] = np.hypot(*(est.state - relative[:, -1])[:, [0, 2]].T)
        if m == 3:
            assert decision.rejected[:, 0].all() and not decision.rejected[:, 1:].any()
    threshold = SCENARIO.divergence_threshold_m
    print(name, np.round(final[1]), np.round(final[3]))
    assert np.mean(final[1] > threshold) >= 0.5
    assert np.all(final[3] < threshold)


def test_run_chunk_with_a_window_is_batch_independent_and_takes_a_late_first_bearing() -> None:
    spec = CellSpec("ekf", 0, outlier_fraction=0.1, detection_probability=0.7, init_scans=3)
    batched = run_chunk(SCENARIO, spec, 4, [0, 1, 2, 3]).errors_m
    for r in range(4):
        assert np.array_equal(run_chunk(SCENARIO, spec, 4, [r]).errors_m[0], batched[r])
    mask = simulate_batch(SCENARIO, spec, 4, [0, 1]).detected.copy()
    mask[:, :2] = False  # the first bearing comes at the third scan
    for m in (1, 3):
        late = run_chunk(SCENARIO, CellSpec("ukf", 0, init_scans=m), 4, [0, 1], mask)
        assert np.isfinite(late.errors_m).all()
        assert np.all(late.errors_m[:, -1] < SCENARIO.divergence_threshold_m)


def test_cell_label_and_summary_carry_the_window() -> None:
    spec = CellSpec("pf", 10, likelihood="student-t", init_scans=3)
    assert spec.label == "pf+student-t init=3"
    assert CellSpec("ekf", 0).label == "ekf"
    (result,) = run_study(SCENARIO, [CellSpec("ekf", 0, init_scans=3)], 2, 1, workers=1)
    summary = result.summary()
    assert summary["filter"] == "ekf init=3" and summary["init_scans"] == 3
    assert "resolved" not in summary

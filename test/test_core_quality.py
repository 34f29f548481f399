"""Solution quality (:mod:`ppf_tma.core.quality`): the delta-method sigmas against sampled
Gaussians, the bearing-rate residual on bearings that do and do not fit the solution, the
quality states at their thresholds, batching, and what the tracker, the messages, the
markers, ``/diagnostics`` and ``bag track`` carry."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from ppf_tma.core.models import bearing_of, bearing_residual
from ppf_tma.core.presets import load_scenario
from ppf_tma.core.quality import (
    QUALITY_CONVERGING,
    QUALITY_SOLID,
    QUALITY_UNOBSERVABLE,
    QualityThresholds,
    kinematic_sigmas,
    median_ignoring_nan,
    residual_tests,
    solution_quality,
    theil_sen_slope,
)
from ppf_tma.core.runs import run_seed, simulate_contact
from ppf_tma.core.tracking import BearingInput, OdometrySample, Tracker, TrackerConfig
from ppf_tma.interface import messages
from ppf_tma.interface.diagnostics import DiagnosticLimits, DiagnosticsReport
from ppf_tma.interface.feed_stats import FeedStats
from ppf_tma.interface.markers import QUALITY_COLORS, TacticalPicture

SIGMA = math.radians(1.0)


def _window(
    target: np.ndarray, ownship_vel: tuple[float, float], times: np.ndarray, noise: float = 0.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Bearings of a constant-velocity target (absolute state *target* at ``times[-1]``) from
    an ownship on a straight line through the origin at ``times[-1]``."""
    dt = times - times[-1]
    own = np.zeros((times.size, 4))
    own[:, 1], own[:, 3] = ownship_vel
    own[:, 0], own[:, 2] = ownship_vel[0] * dt, ownship_vel[1] * dt
    tgt = np.stack(
        [
            target[0] + target[1] * dt,
            np.full(dt.shape, target[1]),
            target[2] + target[3] * dt,
            np.full(dt.shape, target[3]),
        ],
        axis=-1,
    )
    rng = np.random.default_rng(5)
    z = bearing_of(tgt - own) + noise * rng.standard_normal(times.size)
    return z, own, tgt


def test_delta_method_sigmas_match_a_sampled_narrow_gaussian() -> None:
    rng = np.random.default_rng(0)
    rel = np.array([6000.0, 2.0, 4000.0, -1.5])
    a = rng.standard_normal((4, 4))
    cov = 1e-3 * (a @ a.T) * np.array([100.0**2, 0.05**2, 100.0**2, 0.05**2]) ** 0.5
    cov = np.diag([80.0, 0.03, 60.0, 0.04]) ** 2 + 0.5 * cov @ cov.T
    draws = rng.multivariate_normal(rel, cov, 200_000)
    sr, sc, ss = kinematic_sigmas(rel, cov)
    assert float(sr) == pytest.approx(np.std(np.hypot(draws[:, 0], draws[:, 2])), rel=0.02)
    courses = np.arctan2(draws[:, 1], draws[:, 3])
    assert float(sc) == pytest.approx(np.std(courses), rel=0.03)
    assert float(ss) == pytest.approx(np.std(np.hypot(draws[:, 1], draws[:, 3])), rel=0.02)


def test_course_sigma_is_capped_and_a_contact_at_rest_has_pi() -> None:
    rel = np.array([5000.0, 0.1, 0.0, 0.0])
    cov = np.diag([100.0, 4.0, 100.0, 4.0])
    _, sc, _ = kinematic_sigmas(rel, cov)
    assert float(sc) == math.pi
    at_rest = np.array([5000.0, 0.0, 0.0, 0.0])
    _, sc0, ss0 = kinematic_sigmas(at_rest, cov)
    assert float(sc0) == math.pi and float(ss0) == pytest.approx(math.sqrt(8.0))


def test_theil_sen_ignores_one_spurious_value_and_the_mask() -> None:
    t = np.arange(10.0)
    v = 0.5 * t
    v[3] = 100.0
    mask = np.ones(10, dtype=bool)
    assert float(theil_sen_slope(t, v, mask)) == pytest.approx(0.5)
    mask[7:] = False
    subset = theil_sen_slope(t[:7], v[:7], np.ones(7, dtype=bool))
    v[7:] = np.nan  # masked entries are never read
    assert float(theil_sen_slope(t, v, mask)) == float(subset) == pytest.approx(0.5)
    one = np.zeros(10, dtype=bool)
    one[0] = True
    assert math.isnan(float(theil_sen_slope(t, v, one)))


def _theil_sen_before(times_s: np.ndarray, values: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """The Theil-Sen slope as it was (every ordered pair, ``nanmedian`` over masked arrays):
    the reference the cheaper one must equal bit for bit."""
    t, v, m = (np.asarray(a) for a in (times_s, values, mask))
    dt = t[..., None, :] - t[..., :, None]
    dv = v[..., None, :] - v[..., :, None]
    upper = np.triu(np.ones((t.shape[-1],) * 2, dtype=bool), 1)
    pair = upper & m[..., None, :] & m[..., :, None] & (dt > 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        slopes = np.where(pair, dv / np.where(pair, dt, 1.0), np.nan)
    flat = slopes.reshape(*slopes.shape[:-2], -1)
    out = np.full(flat.shape[:-1], np.nan)
    some = pair.reshape(flat.shape).any(axis=-1)
    if some.any():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN slices: NaN, as now
            out[some] = np.nanmedian(flat[some], axis=-1)
    return out


def _bias_before(residuals: np.ndarray, mask: np.ndarray) -> np.ndarray:
    count = mask.sum(axis=-1)
    bias = np.full(count.shape, np.nan)
    some = count > 0
    if some.any():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            bias[some] = np.nanmedian(np.where(mask, residuals, np.nan)[some], axis=-1)
    return bias


def _random_windows(
    rng: np.random.Generator, shape: tuple[int, ...], width: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Windows with what the tracker and the study can send: gaps, repeated times (no pair),
    masked entries, NaN values, ties, odd and even pair counts."""
    times = np.cumsum(rng.choice([0.0, 1.0, 40.0], size=(*shape, width)), axis=-1)
    values = rng.standard_normal((*shape, width)) * 1e-2
    values = np.where(rng.random(values.shape) < 0.1, np.round(values, 2), values)  # ties
    values = np.where(rng.random(values.shape) < 0.05, np.nan, values)
    mask = rng.random((*shape, width)) < 0.8
    return times, values, mask


@pytest.mark.parametrize("width", [0, 1, 2, 3, 5, 16, 40])
@pytest.mark.parametrize("shape", [(), (7,), (3, 5)])
def test_the_theil_sen_slope_and_the_median_equal_the_old_ones(
    width: int, shape: tuple[int, ...]
) -> None:
    """The cheap Theil-Sen (upper pairs on plain arrays, one sort) gives the old numbers."""
    rng = np.random.default_rng(width * 100 + len(shape))
    for k in range(20):
        times, values, mask = _random_windows(rng, shape, width)
        if k % 2:  # every entry a bearing (the tracker's full window: no where)
            mask = np.ones_like(mask)
        if k % 4 == 1:  # and distinct times (every pair)
            times = np.cumsum(rng.choice([1.0, 40.0], size=times.shape), axis=-1)
        new, old = theil_sen_slope(times, values, mask), _theil_sen_before(times, values, mask)
        assert new.shape == old.shape == shape
        np.testing.assert_array_equal(new, old)  # NaN where NaN, the rest bit for bit
        np.testing.assert_array_equal(
            median_ignoring_nan(np.where(mask, values, np.nan)), _bias_before(values, mask)
        )
    assert median_ignoring_nan(np.array([np.inf, 1.0, np.nan])) == np.inf
    assert math.isnan(float(median_ignoring_nan(np.full(3, np.nan))))


def test_residual_tests_equal_the_old_ones_on_the_trackers_windows() -> None:
    """On noisy 16-scan windows of the paper's geometry (batched over runs): the rate and the
    bias of :func:`residual_tests` are the old implementation's, bit for bit."""
    target = np.array([7000.0, -1.0, 5000.0, -2.0])
    times = np.arange(16) * 40.0
    z, own, _ = _window(target, (2.0, -1.5), times)
    rng = np.random.default_rng(3)
    runs = 50
    bearings = z + SIGMA * rng.standard_normal((runs, times.size))
    mask = np.ones((runs, times.size), dtype=bool)
    mask[:10, :6] = False  # short windows: a new track
    states = target + rng.normal(0.0, [300.0, 0.5, 300.0, 0.5], (runs, 4))
    tests = residual_tests(states, np.full(runs, times[-1]), times, bearings, own, SIGMA, mask)
    dt = times - times[-1]
    east = states[:, None, 0] + states[:, None, 1] * dt - own[:, 0]
    north = states[:, None, 2] + states[:, None, 3] * dt - own[:, 2]
    residuals = bearing_residual(east, north, bearings)
    np.testing.assert_array_equal(
        tests.rate_rad_s, _theil_sen_before(np.broadcast_to(times, mask.shape), residuals, mask)
    )
    np.testing.assert_array_equal(tests.bias_rad, _bias_before(residuals, mask))
    full = np.ones_like(mask)
    tests = residual_tests(states, np.full(runs, times[-1]), times, bearings, own, SIGMA, full)
    np.testing.assert_array_equal(
        tests.rate_rad_s, _theil_sen_before(np.broadcast_to(times, full.shape), residuals, full)
    )
    np.testing.assert_array_equal(tests.bias_rad, _bias_before(residuals, full))
    for run in range(runs):  # one window, the tracker's path
        one = residual_tests(states[run], times[-1], times, bearings[run], own, SIGMA, full[0])
        assert one.rate_rad_s == tests.rate_rad_s[run] and one.bias_rad == tests.bias_rad[run]
        assert one.rate_sigma_rad_s == tests.rate_sigma_rad_s[run]
        assert one.bias_sigma_rad == tests.bias_sigma_rad[run]


def _quality(target, window_target, cov, noise=0.0):
    times = np.arange(16) * 40.0
    z, own, _ = _window(window_target, (2.0, -1.5), times, noise)
    return solution_quality(target, cov, own[-1], times[-1], times, z, own, SIGMA)


def test_states_follow_the_relative_range_sigma_and_the_residual() -> None:
    target = np.array([7000.0, -1.0, 5000.0, -2.0])  # 8.6 km
    small = np.diag([200.0, 0.05, 200.0, 0.05]) ** 2  # sigma_r / r ~ 2 %
    mid = np.diag([1500.0, 0.5, 1500.0, 0.5]) ** 2  # ~ 17 %
    big = np.diag([4000.0, 2.0, 4000.0, 2.0]) ** 2  # ~ 46 %
    assert int(_quality(target, target, small).quality) == QUALITY_SOLID
    assert int(_quality(target, target, mid).quality) == QUALITY_CONVERGING
    assert int(_quality(target, target, big).quality) == QUALITY_UNOBSERVABLE
    # the bearings came from a contact that moves otherwise: the solution is not solid
    other = np.array([7000.0, 2.0, 5000.0, 1.0])
    off = _quality(target, other, small)
    assert int(off.quality) == QUALITY_CONVERGING
    assert abs(float(off.bearing_rate_residual_rad_s)) > 3.0 * float(off.residual_sigma_rad_s)
    fits = _quality(target, target, small, noise=SIGMA)
    assert abs(float(fits.bearing_rate_residual_rad_s)) < 3.0 * float(fits.residual_sigma_rad_s)
    nan_cov = small.copy()
    nan_cov[0, 0] = math.nan
    assert int(_quality(target, target, nan_cov).quality) == QUALITY_UNOBSERVABLE


def test_the_residual_is_the_bearing_rate_difference() -> None:
    target = np.array([7000.0, -1.0, 5000.0, -2.0])
    times = np.arange(16) * 40.0
    z, own, _ = _window(target, (2.0, -1.5), times)
    slower = target.copy()
    slower[[1, 3]] *= 0.5
    q = solution_quality(slower, np.eye(4), own[-1], times[-1], times, z, own, SIGMA)

    # measured bearing rate minus the solution's, both at the end of the window (the window's
    # bearing rates are nearly constant over 10 minutes at 8 km)
    def rate(x: np.ndarray) -> float:
        r = x - own[-1]
        return float((r[2] * r[1] - r[0] * r[3]) / (r[0] ** 2 + r[2] ** 2))

    expected = rate(target) - rate(slower)
    assert float(q.bearing_rate_residual_rad_s) == pytest.approx(expected, rel=0.1)


def test_batched_equals_one_by_one_and_few_scans_are_not_solid() -> None:
    rng = np.random.default_rng(3)
    times = np.arange(16) * 40.0
    states, covs, owns, zs, own_ws = [], [], [], [], []
    for k in range(5):
        tgt = np.array([6000.0 + 500 * k, -1.0, 4000.0, 1.0 - 0.3 * k])
        z, own, _ = _window(tgt, (2.0, -1.5), times, SIGMA)
        states.append(tgt + rng.normal(0, [100, 0.1, 100, 0.1]))
        covs.append(np.diag([100.0 * (k + 1), 0.1, 300.0 * k + 50, 0.1]) ** 2)
        owns.append(own[-1])
        zs.append(z)
        own_ws.append(own)
    mask = np.ones((5, 16), dtype=bool)
    mask[2, :12] = False  # 4 scans: below min_scans
    batch = solution_quality(
        np.array(states),
        np.array(covs),
        np.array(owns),
        np.full(5, times[-1]),
        np.tile(times, (5, 1)),
        np.array(zs),
        np.array(own_ws),
        SIGMA,
        mask,
    )
    for k in range(5):
        one = solution_quality(
            states[k],
            covs[k],
            owns[k],
            times[-1],
            times[mask[k]],
            zs[k][mask[k]],
            own_ws[k][mask[k]],
            SIGMA,
        )
        for name in (
            "quality",
            "range_sigma_m",
            "course_sigma_rad",
            "bearing_rate_residual_rad_s",
        ):
            np.testing.assert_allclose(getattr(batch, name)[k], getattr(one, name), rtol=1e-12)
    assert batch.quality[2] != QUALITY_SOLID


def test_thresholds_are_checked() -> None:
    with pytest.raises(ValueError, match="solid"):
        QualityThresholds(unobservable=0.1, solid=0.2)
    with pytest.raises(ValueError, match="min_scans"):
        QualityThresholds(min_scans=1)


def _paper_outputs(seed: int = 0):
    sc = load_scenario("paper")
    tracker = Tracker(TrackerConfig())
    run = simulate_contact(sc.ownship, sc.target, sc.scan_times, sc.noise(), run_seed(seed, 0))
    outputs = []
    for k, t in enumerate(sc.scan_times):
        o = run.ownship[k]
        tracker.add_odometry(OdometrySample(1e9 + t, tuple(o), float(np.arctan2(o[1], o[3]))))
        outputs += tracker.process_bearing(BearingInput(1e9 + t, "a", float(run.bearings[k])))
    return tracker, outputs


def test_the_tracker_reports_quality_from_unobservable_to_solid() -> None:
    tracker, outputs = _paper_outputs()
    assert len(outputs) == 49
    assert outputs[0].quality == QUALITY_UNOBSERVABLE  # the prior: sigma_r / r = 35 %
    assert outputs[-1].quality == QUALITY_SOLID
    assert outputs[-1].range_sigma_m < outputs[0].range_sigma_m / 5.0
    assert all(math.isfinite(o.bearing_rate_residual_rad_s) for o in outputs[1:])
    assert tracker.latest_outputs()["a"] is outputs[-1]
    fields = messages.track_estimate_fields(outputs[-1], "map")
    assert fields["quality"] == QUALITY_SOLID
    assert fields["range_sigma"] == outputs[-1].range_sigma_m
    assert fields["bearing_rate_residual"] == outputs[-1].bearing_rate_residual_rad_s
    picture = TacticalPicture("map")
    assert {o.quality for o in outputs} == {
        QUALITY_UNOBSERVABLE,
        QUALITY_CONVERGING,
        QUALITY_SOLID,
    }  # the track passes through every state, and every ellipse shows its own
    for out in outputs:
        picture.record(out)
        (ellipse,) = [m for m in picture.markers(out)["markers"] if m["ns"] == "ellipse"]
        rgb = QUALITY_COLORS[out.quality]
        assert (ellipse["color"]["r"], ellipse["color"]["g"], ellipse["color"]["b"]) == rgb
    (label,) = [m for m in picture.markers(outputs[-1])["markers"] if m["ns"] == "label"]
    assert "solid" in label["text"]


def test_diagnostics_show_the_quality() -> None:
    _, outputs = _paper_outputs()
    stats = FeedStats()
    for out in outputs:
        stats.processed("a", 0.001, 10.0, out.covariance, out.valid, out)
    stats.last_odometry_s = 10.0
    report = DiagnosticsReport("tracker", DiagnosticLimits())
    _, contact = report(stats, {"a": 49}, 0, 10.5, 1.0)["status"]
    values = {kv["key"]: kv["value"] for kv in contact["values"]}
    assert values["quality"] == "solid"
    assert float(values["range sigma m"]) == pytest.approx(outputs[-1].range_sigma_m, rel=1e-5)
    assert contact["message"] == "solution solid" and contact["level"] == bytes([0])


def test_bearings_offset_from_the_solution_are_not_solid() -> None:
    target = np.array([7000.0, -1.0, 5000.0, -2.0])
    small = np.diag([200.0, 0.05, 200.0, 0.05]) ** 2
    times = np.arange(16) * 40.0
    z, own, _ = _window(target, (2.0, -1.5), times, SIGMA)
    args = (small, own[-1], times[-1], times)
    fits = solution_quality(target, *args, z, own, SIGMA)
    offset = solution_quality(target, *args, z + 3.0 * SIGMA, own, SIGMA)  # no rate change
    assert int(fits.quality) == QUALITY_SOLID
    assert abs(float(offset.bearing_rate_residual_rad_s)) < 3 * float(offset.residual_sigma_rad_s)
    assert int(offset.quality) == QUALITY_CONVERGING


def _bits(value: object) -> bytes:
    return np.asarray(value, dtype=np.float64).tobytes()


def test_one_estimates_scalar_path_equals_the_batched_arithmetic_bit_for_bit() -> None:
    """The tracker's path (one state: scalars) gives the batched code's numbers, bit for bit,
    on random states and covariances and at the edges: at rest, on the ownship, a NaN or
    infinite covariance, a NaN state, and residual tests that are NaN, on and off the
    thresholds."""
    from ppf_tma.core import quality

    rng = np.random.default_rng(19)
    cases = []
    for _ in range(500):
        state = rng.normal(0.0, [5000.0, 5.0, 5000.0, 5.0])
        root = rng.normal(size=(4, 4)) * [100.0, 0.5, 100.0, 0.5]
        cases.append((state, root @ root.T))
    base_cov = np.diag([1e4, 0.1, 1e4, 0.1])
    for speed in (0.761693179121179, 6.82439800366226, 3.1210704360815136):
        # speeds whose float64 pow(speed, 2) is not speed * speed (a 1-ulp course sigma)
        cases.append((np.array([3000.0, -speed, 4000.0, 0.0]), base_cov + 0.01))
    cases += [
        (np.array([3000.0, 0.0, 4000.0, 0.0]), base_cov),  # at rest
        (np.array([0.0, 1.0, 0.0, 2.0]), base_cov),  # on the ownship
        (np.array([3000.0, 1.0, 4000.0, 2.0]), np.full((4, 4), np.nan)),
        (np.array([3000.0, 1.0, 4000.0, 2.0]), np.diag([np.inf, 0.1, 1e4, 0.1])),
        (np.array([np.nan, 1.0, 4000.0, 2.0]), base_cov),
    ]
    for state, cov in cases:
        one = quality._one_kinematic_sigmas(state, cov)
        batched = quality._batched_kinematic_sigmas(state, cov)
        assert [_bits(v) for v in one] == [_bits(v) for v in batched]
    nan = np.asarray(np.nan)
    for state, cov in cases:
        sigmas = quality._batched_kinematic_sigmas(state, cov)
        with np.errstate(divide="ignore", invalid="ignore"):
            fraction = sigmas[0] / np.hypot(state[0], state[2])
        for rate, bias, count in ((1e-5, 1e-3, 16), (4e-4, 0.0, 16), (0.0, 0.0, 3), (nan, 0.0, 9)):
            tests = quality.ResidualTests(
                np.asarray(rate), np.asarray(1e-4), np.asarray(bias), np.asarray(1e-3)
            )
            mask = np.arange(16) < count
            one = quality._one_quality(
                state, cov, mask, fraction, sigmas, tests, quality.DEFAULT_THRESHOLDS
            )
            batched = quality._batched_quality(
                state, cov, mask, fraction, sigmas, tests, quality.DEFAULT_THRESHOLDS
            )
            assert int(one.quality) == int(batched.quality)
            for name in ("range_sigma_m", "course_sigma_rad", "speed_sigma_mps"):
                assert _bits(getattr(one, name)) == _bits(getattr(batched, name))

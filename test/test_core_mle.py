"""The batch maximum-likelihood estimator ``mle``: against independent scipy minimisations of
the same cost, batch independence, transactional steps, the covariance as the inverse Fisher
information, missed scans, the window's bounded cost and the errors of bad input."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.optimize import least_squares, minimize

from ppf_tma.core.crlb import bearing_jacobian
from ppf_tma.core.filters import (
    FILTERS,
    FilterConfig,
    MaximumLikelihoodFilter,
    MLEOptions,
    make_filter,
    prior_moments,
)
from ppf_tma.core.filters.mle_cost import evaluate
from ppf_tma.core.filters.mle_solver import WARM_STEP_SIGMAS, levenberg_marquardt
from ppf_tma.core.models import bearing_of, measure_bearings, propagate_cv, wrap_angle
from ppf_tma.core.montecarlo import CellSpec, run_chunk
from ppf_tma.core.presets import load_scenario
from ppf_tma.core.tracking import BearingInput, OdometrySample, Tracker, TrackerConfig

SCENARIO = load_scenario("paper")
TIMES = SCENARIO.scan_times
OWNSHIP = SCENARIO.ownship.state(TIMES)
TARGET = SCENARIO.target_states()
TRUTH = SCENARIO.relative_states(TARGET)
SIGMA = SCENARIO.bearing_sigma_rad
PRIOR = SCENARIO.prior


def _mle(runs: int = 1, **options: object) -> MaximumLikelihoodFilter:
    """An ``mle`` on the paper scenario; ``likelihood`` and ``process_noise`` go to the
    :class:`FilterConfig`, the other options to :class:`MLEOptions`."""
    config_options = {k: v for k, v in options.items() if k in ("likelihood", "process_noise")}
    mle_options = {k: v for k, v in options.items() if k not in config_options}
    config = replace(SCENARIO.filter_config(1), **config_options)  # type: ignore[arg-type]
    config = replace(config, mle=MLEOptions(**mle_options))  # type: ignore[arg-type]
    flt = make_filter("mle", config, [np.random.default_rng(r) for r in range(runs)])
    assert isinstance(flt, MaximumLikelihoodFilter)
    return flt


def _bearings(runs: int, seed: int = 0, nu: float = math.inf) -> np.ndarray:
    noise = SCENARIO.noise(nu)
    return np.stack(
        [measure_bearings(TRUTH, noise, np.random.default_rng([seed, r])) for r in range(runs)]
    )


def _run(
    flt: MaximumLikelihoodFilter, z: np.ndarray, scans: int = 49, vary_sigma: bool = False
) -> list[np.ndarray]:
    """Every scan's state, covariance and MAP state (``z`` ``(R, K)``); with ``vary_sigma``
    every fourth bearing has sigma 1.5 degrees."""
    out = []
    for k in range(scans):
        if k == 0:
            est = flt.initialise(z[:, 0], OWNSHIP[0], float(TIMES[0]))
        else:
            sigma = math.radians(1.5) if vary_sigma and k % 4 == 0 else None
            est = flt.step(z[:, k], OWNSHIP[k], float(TIMES[k]), sigma_rad=sigma)
        assert est.covariance is not None and est.map_state is not None
        out += [est.state, est.covariance, est.map_state]
    return out


# -- the independent oracle: the same cost written out, minimised by scipy ------------------


def _residuals(s: np.ndarray, z: np.ndarray, scans: int) -> tuple[np.ndarray, np.ndarray]:
    """Normalised bearing residuals ``(K,)`` and prior residuals ``(3,)`` of the absolute
    state ``s`` at the last scan's time (the cost the filter minimises, by its docstring)."""
    t_ref = TIMES[scans - 1]
    target = s[None, :] + np.outer(TIMES[:scans] - t_ref, [s[1], 0.0, s[3], 0.0])
    rel = target - OWNSHIP[:scans]
    bearing = wrap_angle(z[:scans] - bearing_of(rel)) / SIGMA
    range0 = math.hypot(rel[0, 0], rel[0, 2])
    log_sigma = PRIOR.range_sigma_m / PRIOR.range_m
    prior = np.array(
        [
            math.log(range0 / PRIOR.range_m) / log_sigma,
            s[1] / PRIOR.velocity_sigma_mps,
            s[3] / PRIOR.velocity_sigma_mps,
        ]
    )
    return bearing, prior


def _fisher(s: np.ndarray, scans: int, information: float) -> np.ndarray:
    """Fisher information of ``s`` from the CRLB module's bearing Jacobian and a numerical
    derivative of the prior residuals."""
    t_ref = TIMES[scans - 1]
    total = np.zeros((4, 4))
    for k in range(scans):
        f = np.eye(4)
        f[0, 1] = f[2, 3] = TIMES[k] - t_ref
        h = bearing_jacobian(f @ s - OWNSHIP[k]) @ f
        total += information / SIGMA**2 * np.outer(h, h)
    step = np.array([1e-3, 1e-6, 1e-3, 1e-6])
    jac = np.stack(
        [
            (
                _residuals(s + step[i] * e, np.zeros(49), scans)[1]
                - _residuals(s - step[i] * e, np.zeros(49), scans)[1]
            )
            / (2 * step[i])
            for i, e in enumerate(np.eye(4))
        ],
        axis=1,
    )
    return total + jac.T @ jac


def _mahalanobis(a: np.ndarray, b: np.ndarray, information: np.ndarray) -> float:
    d = a - b
    return float(math.sqrt(d @ information @ d))


def test_mle_is_registered_with_the_contract() -> None:
    assert FILTERS["mle"] is MaximumLikelihoodFilter and MaximumLikelihoodFilter.name == "mle"
    flt = _mle(3)
    assert flt.particle_count == 0 and flt.particles.shape == (3, 0, 4) and not flt.initialised
    est = flt.initialise(bearing_of(TRUTH[0]), OWNSHIP[0], 0.0)
    est = flt.step(bearing_of(TRUTH[1]), OWNSHIP[1], 40.0)
    assert est.state.shape == (3, 4) and est.scans == 2 and flt.scans == 2
    assert est.covariance is not None and est.covariance.shape == (3, 4, 4)
    np.testing.assert_array_equal(est.covariance, np.swapaxes(est.covariance, 1, 2))
    assert (np.linalg.eigvalsh(est.covariance) > 0).all()
    np.testing.assert_array_equal(est.map_state, est.state)  # type: ignore[arg-type]
    np.testing.assert_array_equal(est.state, flt.target_state - OWNSHIP[1])


def test_the_first_estimate_is_the_prior_of_eq_13() -> None:
    """Range R̄ along the first bearing, relative velocity -v_o, covariance P_1."""
    z = np.array([0.3, -2.0])
    est = _mle(2).initialise(z, OWNSHIP[0], 0.0)
    mean, cov = prior_moments(z, np.tile(OWNSHIP[0, [1, 3]], (2, 1)), PRIOR)
    np.testing.assert_allclose(est.state, mean, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(est.covariance, cov, rtol=1e-9)  # type: ignore[arg-type]


def test_gaussian_solution_equals_scipy_least_squares() -> None:
    z = _bearings(1, seed=3)[0]
    flt = _mle()
    _run(flt, z[None])
    got = flt.target_state[0]
    oracle = least_squares(
        lambda s: np.concatenate(_residuals(s, z, 49)),
        TARGET[-1],
        method="lm",
        x_scale=[100.0, 0.1, 100.0, 0.1],
        xtol=1e-14,
        ftol=1e-14,
        gtol=1e-14,
    )
    assert oracle.success
    info = _fisher(oracle.x, 49, 1.0)
    assert _mahalanobis(got, oracle.x, info) < 0.01  # within 1 % of a standard deviation


def test_student_t_solution_equals_a_direct_scipy_minimisation() -> None:
    """Student-t (nu = 3) noise, the filter told so; the oracle minimises the robust cost
    with BFGS in scaled coordinates, from the truth."""
    nu = 3.0
    z = _bearings(1, seed=4, nu=nu)[0]
    z[[7, 30]] += 2.0  # two spurious bearings
    flt = _mle(likelihood="student-t")
    _run(flt, z[None])
    got = flt.target_state[0]
    scale = np.array([100.0, 0.1, 100.0, 0.1])

    def cost(x: np.ndarray) -> float:
        bearing, prior = _residuals(x * scale, z, 49)
        return float(0.5 * (nu + 1) * np.log1p(bearing**2 / nu).sum() + 0.5 * prior @ prior)

    oracle = minimize(cost, TARGET[-1] / scale, method="BFGS", options={"gtol": 1e-9})
    found = oracle.x * scale
    info = _fisher(found, 49, (nu + 1) / (nu + 3))
    # the scan's solve stops within WARM_STEP_SIGMAS standard deviations of the minimum
    assert _mahalanobis(got, found, info) < WARM_STEP_SIGMAS
    assert cost(got / scale) <= oracle.fun + 0.5 * WARM_STEP_SIGMAS**2


def test_huber_solution_equals_scipy_least_squares_with_huber_loss() -> None:
    """scipy's ``loss="huber"`` with ``f_scale = c`` is Huber's rho; the prior residuals stay
    inside ``c`` at the solution, where the two costs coincide."""
    z = _bearings(1, seed=5)[0]
    z[[10, 40]] -= 1.5
    flt = _mle(likelihood="huber")
    _run(flt, z[None])
    got = flt.target_state[0]
    c = FilterConfig().huber_c
    oracle = least_squares(
        lambda s: np.concatenate(_residuals(s, z, 49)),
        TARGET[-1],
        loss="huber",
        f_scale=c,
        x_scale=[100.0, 0.1, 100.0, 0.1],
        xtol=1e-14,
        ftol=1e-14,
        gtol=1e-14,
    )
    assert np.abs(_residuals(oracle.x, z, 49)[1]).max() < c
    assert _mahalanobis(got, oracle.x, _fisher(oracle.x, 49, 1.0)) < 0.01


@pytest.mark.parametrize("likelihood", ["gaussian", "student-t", "huber"])
def test_covariance_is_the_inverse_fisher_information(likelihood: str) -> None:
    information = {"gaussian": 1.0, "student-t": 4.0 / 6.0}.get(likelihood)
    if information is None:  # Huber's density: P(|u| <= c) under exp(-rho)
        c = FilterConfig().huber_c
        inside = math.sqrt(2 * math.pi) * math.erf(c / math.sqrt(2))
        information = inside / (inside + 2 * math.exp(-c * c / 2) / c)
    flt = _mle(likelihood=likelihood, covariance="fisher")
    z = _bearings(1, seed=6)[0]
    for k in range(30):
        est = flt.initialise(z[0], OWNSHIP[0]) if k == 0 else flt.step(z[k], OWNSHIP[k], TIMES[k])
    assert est.covariance is not None
    want = _fisher(flt.target_state[0], 30, information)
    np.testing.assert_allclose(np.linalg.inv(est.covariance[0]), want, rtol=1e-5)


def _score(u: np.ndarray, likelihood: str) -> tuple[np.ndarray, np.ndarray]:
    """``psi = rho'`` and ``psi'`` of the losses, written out from the losses' formulas."""
    if likelihood == "gaussian":
        return u, np.ones_like(u)
    if likelihood == "student-t":
        return 4.0 * u / (3.0 + u**2), 4.0 * (3.0 - u**2) / (3.0 + u**2) ** 2
    c = FilterConfig().huber_c
    return np.clip(u, -c, c), (np.abs(u) <= c).astype(float)


@pytest.mark.parametrize("likelihood", ["gaussian", "student-t", "huber"])
def test_the_sandwich_covariance_takes_the_score_moments_from_the_residuals(
    likelihood: str,
) -> None:
    """The default covariance: the Fisher information with one bearing's information
    ``E[psi']^2 / E[psi^2]``, both moments from the window's residuals (30 bearings, 4
    parameters: 26 count) beside 10 pseudo-bearings at the model's information."""
    model = _mle(likelihood=likelihood).loss.information()
    flt = _mle(likelihood=likelihood)
    z = _bearings(1, seed=6, nu=3.0)[0]
    for k in range(30):
        est = flt.initialise(z[0], OWNSHIP[0]) if k == 0 else flt.step(z[k], OWNSHIP[k], TIMES[k])
    assert est.covariance is not None
    s = flt.target_state[0]
    u = _residuals(s, z, 30)[0]
    psi, slope = _score(u, likelihood)
    psi2 = (np.sum(psi**2) + 10 * model) / (26 + 10)
    mean_slope = (np.sum(slope) * 26 / 30 + 10 * model) / (26 + 10)
    want = _fisher(s, 30, mean_slope**2 / psi2)
    np.testing.assert_allclose(np.linalg.inv(est.covariance[0]), want, rtol=1e-5)


@pytest.mark.parametrize("likelihood", ["gaussian", "student-t"])
def test_batched_runs_are_bit_identical_to_runs_alone(likelihood: str) -> None:
    runs = 5
    z = _bearings(runs, seed=7, nu=3.0)
    z[2, 0] += 2.5  # a spurious first bearing in one run
    batched = _run(_mle(runs, likelihood=likelihood), z, vary_sigma=True)
    for r in range(runs):
        alone = _run(_mle(1, likelihood=likelihood), z[r : r + 1], vary_sigma=True)
        for got, want in zip(alone, batched, strict=True):
            assert np.array_equal(got[0], want[r]), (likelihood, r)


def test_a_missed_scan_keeps_the_solution_moved_to_the_scan() -> None:
    flt = _mle(2)
    z = _bearings(2, seed=8)
    for k in range(10):
        flt.initialise(z[:, 0], OWNSHIP[0]) if k == 0 else flt.step(z[:, k], OWNSHIP[k], TIMES[k])
    before, cov_before = flt.target_state, flt._cov.copy()
    est = flt.step([z[0, 10], math.nan], OWNSHIP[10], TIMES[10], detected=[True, False])
    f = np.eye(4)
    f[0, 1] = f[2, 3] = TIMES[10] - TIMES[9]
    np.testing.assert_allclose(flt.target_state[1], f @ before[1], rtol=1e-15)
    np.testing.assert_allclose(est.state[1], f @ before[1] - OWNSHIP[10], rtol=1e-12)
    assert est.covariance is not None
    np.testing.assert_allclose(est.covariance[1], f @ cov_before[1] @ f.T, rtol=1e-8)
    assert not np.allclose(flt.target_state[0], f @ before[0])  # the other run updated
    est = flt.step(math.nan, OWNSHIP[11], TIMES[11], detected=np.zeros(2, bool))
    assert flt.last_residuals == 0 and flt.window_scans == 12


def test_a_failed_step_names_the_runs_and_changes_nothing() -> None:
    """A scan 1e200 s later overflows the solve: the covariance is not finite (the window
    in seconds off: it would fold every scan first)."""
    flt, twin = _mle(2, window_s=0.0), _mle(2, window_s=0.0)
    z = _bearings(2, seed=9)
    for f in (flt, twin):
        for k in range(5):
            f.initialise(z[:, 0], OWNSHIP[0]) if k == 0 else f.step(z[:, k], OWNSHIP[k], TIMES[k])
    state, cov, history = flt.target_state, flt._cov.copy(), flt._history
    with pytest.raises(
        ValueError, match=r"mle: non-finite or non-PD covariance in run\(s\) \[0, 1\]; the filter"
    ):
        flt.step(z[:, 5], OWNSHIP[5], 1e200)
    np.testing.assert_array_equal(flt.target_state, state)
    np.testing.assert_array_equal(flt._cov, cov)
    assert flt._history is history and flt.scans == 5 and flt.time_s == TIMES[4]
    a = flt.step(z[:, 5], OWNSHIP[5], TIMES[5])
    b = twin.step(z[:, 5], OWNSHIP[5], TIMES[5])
    np.testing.assert_array_equal(a.state, b.state)
    np.testing.assert_array_equal(a.covariance, b.covariance)  # type: ignore[arg-type]


def test_a_reciprocal_bearing_gives_no_nan_and_student_t_shrugs_it_off() -> None:
    z = bearing_of(TRUTH) + np.where(np.isin(np.arange(49), [5, 30]), math.pi, 0.0)
    finals = {}
    for likelihood in ("gaussian", "student-t"):
        flt = _mle(likelihood=likelihood)
        for est in _run_estimates(flt, z):
            assert np.isfinite(est.state).all() and np.isfinite(est.covariance).all()  # type: ignore[arg-type]
        finals[likelihood] = math.hypot(*(est.state[0, [0, 2]] - TRUTH[-1, [0, 2]]))
    assert finals["student-t"] < 50.0  # noise-free bearings but two reciprocal ones


def _run_estimates(flt: MaximumLikelihoodFilter, z: np.ndarray) -> list:  # type: ignore[type-arg]
    out = []
    for k in range(z.shape[0]):
        out.append(
            flt.initialise(z[0], OWNSHIP[0]) if k == 0 else flt.step(z[k], OWNSHIP[k], TIMES[k])
        )
    return out


def test_the_window_bounds_the_residuals_of_a_step() -> None:
    """1 Hz scans for 600 s with a window of 40: the window stays within 39-40 scans and no
    step evaluates more than (1 + restarts) starts x (iterations + 1) x 40 residuals; without
    the window the last steps exceed that bound."""
    times = np.arange(600.0)
    own = SCENARIO.ownship.state(times)
    rel = SCENARIO.target.state(times) - own
    z = measure_bearings(rel, SCENARIO.noise(), np.random.default_rng(10))
    bound = 3 * 7 * 40
    windowed = _mle(window_scans=40, restarts=2, iterations=6)
    unbounded = _mle(window_scans=100_000, restarts=2, iterations=6)
    counts = []
    for k, t in enumerate(times):
        for flt in (windowed, unbounded):
            flt.initialise(z[0], own[0], t) if k == 0 else flt.step(z[k], own[k], t)
        assert min(k + 1, 39) <= windowed.window_scans <= 40  # folded in blocks of 40 // 16
        assert windowed.last_residuals <= bound
        counts.append(unbounded.last_residuals)
    assert unbounded.window_scans == 600 and max(counts[-50:]) > bound


def test_folding_the_window_keeps_the_estimate() -> None:
    """On the paper scenario (q about 0), a 12-scan window ends within a fraction of a
    standard deviation of the full batch."""
    z = _bearings(4, seed=11)
    full, window = _mle(4, process_noise=1e-12), _mle(4, process_noise=1e-12, window_scans=12)
    _run(full, z)
    _run(window, z)
    for r in range(4):
        info = np.linalg.inv(full._cov[r])
        assert _mahalanobis(window.target_state[r], full.target_state[r], info) < 0.3


def test_monte_carlo_and_the_tracker_drive_mle() -> None:
    spec = CellSpec("mle", 0, 3.0, likelihood="student-t", outlier_fraction=0.05)
    assert spec.label == "mle+student-t"
    out = run_chunk(SCENARIO, spec, 7, [0, 1, 2], with_nees=True)
    assert np.isfinite(out.errors_m).all() and np.isfinite(out.nees).all()
    np.testing.assert_array_equal(run_chunk(SCENARIO, spec, 7, [1]).errors_m[0], out.errors_m[1])
    tracker = Tracker(TrackerConfig(filter="mle", likelihood="student-t", mle_window_scans=20))
    for k in range(30):
        o = OWNSHIP[k]
        stamp = 1000.0 + float(TIMES[k])
        tracker.add_odometry(OdometrySample(stamp, tuple(o), 0.0))  # type: ignore[arg-type]
        (result,) = tracker.process_bearing(BearingInput(stamp, "c", float(bearing_of(TRUTH[k]))))
        assert getattr(result, "valid", False), result
    flt = tracker.filter_of("c")
    assert isinstance(flt, MaximumLikelihoodFilter) and flt.window_scans == 20


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"window_scans": 1}, r"mle window_scans must be an integer in \[2, 100000\], got 1"),
        ({"window_scans": 2.5}, "mle window_scans must be an integer.*got 2.5"),
        ({"restarts": -1}, r"mle restarts must be an integer in \[0, 100\], got -1"),
        ({"iterations": 0}, r"mle iterations must be an integer in \[1, 10000\], got 0"),
        ({"iterations": True}, "mle iterations must be an integer.*got True"),
    ],
)
def test_bad_options_name_the_field_and_value(options: dict[str, object], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        MLEOptions(**options)  # type: ignore[arg-type]


def test_bad_configuration_and_input_raise_clear_errors() -> None:
    with pytest.raises(ValueError, match="mle must be an MLEOptions, got 3"):
        FilterConfig(mle=3)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="mle_window_scans"):
        TrackerConfig(mle_window_scans=1)
    flt = _mle()
    with pytest.raises(RuntimeError, match="initialise"):
        flt.step(0.0, OWNSHIP[1], 40.0)
    flt.initialise(1.0, OWNSHIP[0], 0.0)
    for kwargs, message in [
        ({"bearing_rad": math.nan}, "bearing_rad must be finite"),
        ({"ownship": np.zeros(3)}, "ownship must have shape"),
        ({"time_s": 0.0}, "dt_s must be finite and > 0"),
        ({"sigma_rad": -0.1}, "sigma_rad must be finite and > 0, got -0.1"),
    ]:
        args: dict[str, object] = {"bearing_rad": 1.0, "ownship": OWNSHIP[1], "time_s": 40.0}
        args.update(kwargs)
        with pytest.raises(ValueError, match=message):
            flt.step(**args)  # type: ignore[arg-type]
        assert flt.scans == 1 and flt.time_s == 0.0 and flt.window_scans == 1


def _one_hz_filter(seconds: int) -> MaximumLikelihoodFilter:
    """A Student-t ``mle`` (no restarts) after *seconds* of 1 Hz bearings of the paper's
    encounter, its window whole."""
    times = np.arange(float(seconds))
    own = SCENARIO.ownship.state(times)
    z = measure_bearings(
        SCENARIO.target.state(times) - own, SCENARIO.noise(), np.random.default_rng(11)
    )
    flt = _mle(likelihood="student-t", restarts=0, window_scans=1000, window_s=0.0)
    for k, t in enumerate(times):
        flt.initialise(z[0], own[0], t) if k == 0 else flt.step(z[k], own[k], t)
    return flt


@pytest.mark.parametrize("offset", [0.1, 0.5])
def test_the_scan_solve_stops_within_step_sigmas_of_the_minimum(offset: float) -> None:
    """From *offset* standard deviations off the minimum of a 1 Hz window along each
    principal direction of its information (0.02-0.1 is what a bearing moves it; the weakest,
    the unobservable range, converges at 0.93 a step), ``step_sigmas`` stops after fewer
    iterations than the strict solve, or as many, within ``WARM_STEP_SIGMAS`` standard
    deviations of its state and within ``WARM_STEP_SIGMAS^2 / 2`` of its cost (a rule on
    the last step alone stopped 0.47 standard deviations short along the range)."""
    flt = _one_hz_filter(400)
    history = flt._history
    assert history is not None
    window = flt._window(history, flt.time_s, flt._prior, None)
    loss = flt.loss
    minimum = levenberg_marquardt(window, loss, flt.target_state, 50)
    info = evaluate(window, loss, minimum.states).normal[0]
    values, vectors = np.linalg.eigh(info)
    saved = 0
    for value, vector in zip(values, vectors.T, strict=True):
        start = minimum.states + offset * vector / math.sqrt(value)
        strict = levenberg_marquardt(window, loss, start, 50)
        loose = levenberg_marquardt(window, loss, start, 50, step_sigmas=WARM_STEP_SIGMAS)
        assert loose.row_iterations[0] <= strict.row_iterations[0]
        saved += int(strict.row_iterations[0] - loose.row_iterations[0])
        assert _mahalanobis(loose.states[0], strict.states[0], info) < WARM_STEP_SIGMAS
        assert loose.cost[0] <= strict.cost[0] + 0.5 * WARM_STEP_SIGMAS**2
    assert saved >= 4


def test_a_1_hz_bearing_costs_the_warm_start_at_most_two_evaluations_on_average() -> None:
    """A 1 Hz track's warm start (no restarts) evaluates its window at most 3 times a
    bearing on average (the first evaluation and 1-2 steps; 4-5 before the step rule)."""
    flt = _one_hz_filter(300)
    times = flt.time_s + 1.0 + np.arange(100.0)
    own = SCENARIO.ownship.state(times)
    z = measure_bearings(
        SCENARIO.target.state(times) - own, SCENARIO.noise(), np.random.default_rng(12)
    )
    evaluations = []
    for k, t in enumerate(times):
        flt.step(z[k], own[k], t)
        evaluations.append(flt.last_residuals / flt.window_scans)
    assert np.mean(evaluations) <= 3.0


# -- the restart schedule -------------------------------------------------------------------


def _restarted_runs(flt: MaximumLikelihoodFilter, z: np.ndarray) -> list[np.ndarray]:
    """The runs each step of the paper scenario restarted (``z`` ``(R, K)``)."""
    restarted = []
    solve = flt._solve

    def spy(*args, **kwargs):  # type: ignore[no-untyped-def]
        restart = args[6]
        restarted.append(np.flatnonzero(restart & args[4]))
        return solve(*args, **kwargs)

    flt._solve = spy  # type: ignore[method-assign]
    _run(flt, z)
    return restarted


def test_restarts_wait_restart_converged_s_once_the_range_is_resolved() -> None:
    """While a run's range sigma is above a tenth of its range (or its solution left its
    basin within ``RESTART_SETTLE_S``) it restarts on every scan (``restart_s`` 30 at 60-s
    scans); once it is below, only after ``restart_converged_s``; the runs keep their own
    schedules in a batch; ``restart_converged_s`` at most ``restart_s`` restarts every
    scan."""
    from ppf_tma.core.filters.mle import RESTART_RANGE_RATIO, RESTART_SETTLE_S

    z = _bearings(3, seed=5)
    dense = _restarted_runs(_mle(3, restart_converged_s=30.0), z)
    assert all(r.tolist() == [0, 1, 2] for r in dense)
    flt = _mle(3, restart_converged_s=600.0)
    resolved = []
    solve = flt._solve

    def spy(*args, **kwargs):  # type: ignore[no-untyped-def]
        calm = ~(args[3] - flt._last_jump_s < RESTART_SETTLE_S)
        resolved.append((flt._range_resolved() & calm, args[6].copy()))
        return solve(*args, **kwargs)

    flt._solve = spy  # type: ignore[method-assign]
    _run(flt, z)
    last = np.full(3, float(TIMES[0]))
    for k, (ok, restart) in enumerate(resolved, start=1):
        waited = TIMES[k] - last
        np.testing.assert_array_equal(restart, ~ok | (waited >= 600.0))
        last[restart] = TIMES[k]
    early, late = resolved[2][0], resolved[-1][0]
    assert not early.any() and late.all(), "the paper's range resolves after the ownship leg"
    sparse = sum(not r.all() for _, r in resolved)
    assert sparse >= 10, sparse
    rel = (flt._state - flt.ownship)[:, [0, 2]]
    position_cov = flt._cov[:, [0, 2]][:, :, [0, 2]]
    r = np.hypot(rel[:, 0], rel[:, 1])
    sigma_r = np.sqrt(np.einsum("ri,rij,rj->r", rel, position_cov, rel)) / r
    assert (flt._range_resolved() == (sigma_r / r < RESTART_RANGE_RATIO)).all()


def test_a_run_without_a_bearing_keeps_its_restart_due() -> None:
    """A run whose restart falls on a scan without its bearing is not restarted there (a
    missed scan has nothing to restart along) and its schedule goes on as the others'."""
    flt = _mle(2, restart_converged_s=30.0)
    z = _bearings(2, seed=6)
    flt.initialise(z[:, 0], OWNSHIP[0], float(TIMES[0]))
    flt.step(z[:, 1], OWNSHIP[1], float(TIMES[1]), detected=np.array([True, False]))
    np.testing.assert_array_equal(flt._last_restart_s, [TIMES[1], TIMES[1]])


def test_a_solution_that_leaves_its_basin_restarts_densely_again() -> None:
    """A step whose solution ends more than ``MERGE_DISTANCE`` standard deviations from its
    warm start (a restart won, a leg change) marks the run unsettled: it restarts every
    ``restart_s`` for ``RESTART_SETTLE_S`` even with its range resolved (a spurious bearing
    can put a young track in a basin near the ownship, whose small range looks resolved)."""
    from ppf_tma.core.filters.mle import RESTART_SETTLE_S

    z = _bearings(1, seed=5)
    flt = _mle(1, restart_converged_s=600.0)
    _run(flt, z, scans=45)
    t = float(TIMES[44])
    assert flt._range_resolved()[0] and flt._last_jump_s[0] == -math.inf
    flt._last_restart_s[:] = t
    assert not flt._restarts_due(t + 60.0)[0]
    warm = propagate_cv(flt._state, 60.0)
    moved = warm.copy()
    moved[:, 0] += 4.0 * math.sqrt(flt._cov[0, 0, 0])
    assert flt._jumped(warm, moved, 60.0)[0] and not flt._jumped(warm, warm, 60.0)[0]
    flt._last_jump_s[:] = t
    assert flt._restarts_due(t + 60.0)[0] and not flt._restarts_due(t + RESTART_SETTLE_S)[0]

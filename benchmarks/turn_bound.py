"""How far the shipped estimator is from the bound on one of the study's turning geometries,
and why: the bound, an efficient estimator of the bound's own model, the estimator's own model
at its best change time, and the estimator as shipped, on the same runs.

    .venv/bin/python benchmarks/turn_bound.py --geometry 8 --runs 200 --noise gaussian

* **bound**: the CRLB of the truth and the noise (:func:`~ppf_tma.core.crlb.truth_bound`:
  the turn's start, new course and speed unknown, its duration known; what the study's
  ``final_crlb_m`` is).
* **oracle**: the maximum-likelihood estimate of exactly those parameters (the state at
  ``t = 0``, the turn's start, new course and speed: :mod:`~ppf_tma.core.path_jacobian`) under
  the noise's own likelihood and eq. (13)'s Gaussian prior, Levenberg-Marquardt started at the
  truth (it knows the basin: it tests whether the bound can be reached, it is no tracker).
* **own model**: the estimator's two-leg model (two constant-velocity legs, the turn's offset,
  the filter's loss) at the last scan, fitted over both legs at every candidate change scan
  from the estimator's final state; the lowest cost (the model's maximum a posteriori over
  the change time on the scan grid).
* **own model, averaged**: the same fits' mean under the posterior over the change scan
  (weights ``exp(-cost)``; what a change time that is a nuisance parameter, marginalised
  rather than chosen, would give).
* **own model at the mean change time**: one fit at the posterior mean change time, between
  two scans (what the refits do since 2026-12-25: ``best_two_leg``'s ``mean_change``).
* **shipped**: the ``default`` cell's final error (``--filters default`` of the study; the
  same runs: geometry ``g`` uses runs ``g * 10^6 + r`` of ``--seed``).

Final RMS with 95 % bootstrap intervals, and each over the bound.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import replace

import numpy as np

from ppf_tma.core.batch_runs import cell_filter, simulate_batch, track_batch
from ppf_tma.core.crlb import bearing_of, prior_moments, truth_bound
from ppf_tma.core.crlb_manoeuvre import bearing_parameter_jacobian
from ppf_tma.core.filters.mle import MaximumLikelihoodFilter
from ppf_tma.core.filters.mle_leg_search import two_leg_fits
from ppf_tma.core.filters.mle_solver import levenberg_marquardt
from ppf_tma.core.filters.mle_two_leg import split_window, two_leg_evaluate
from ppf_tma.core.fisher import scan_information
from ppf_tma.core.models import wrap_angle
from ppf_tma.core.noise import Gaussian, LikelihoodModel, StudentT
from ppf_tma.core.path_jacobian import parameters_of, path_of
from ppf_tma.core.scenario import Scenario
from ppf_tma.core.statistics import bootstrap_interval
from ppf_tma.interface.default_tracker import default_cell
from ppf_tma.studies.robust import RUNS_PER_GEOMETRY, indexed_geometries
from ppf_tma.studies.robust_grid import ALL_NOISES

ORACLE_ITERATIONS = 60


def oracle_errors(
    scenario: Scenario, bearings: np.ndarray, truth_final: np.ndarray, likelihood: LikelihoodModel
) -> np.ndarray:
    """Each run's final position error of the bound's model fitted by maximum likelihood
    (IRLS Levenberg-Marquardt from the truth; module doc).

    :param scenario: the geometry.
    :param bearings: ``(R, K)`` the runs' bearings.
    :param truth_final: ``(R, 4)`` the absolute true states at the last scan.
    :param likelihood: the noise's own likelihood.
    """
    times = scenario.scan_times
    own = scenario.ownship.state(times)
    template = scenario.target
    sigma = scenario.bearing_sigma_rad
    out = np.empty(bearings.shape[0])
    for r, z in enumerate(bearings):
        m1, p1 = prior_moments(z[:1], own[:1, [1, 3]], scenario.prior)
        info1, mean1 = np.linalg.inv(p1[0]), m1[0] + own[0]

        def terms(
            theta: np.ndarray,
            z: np.ndarray = z,
            mean1: np.ndarray = mean1,
            info1: np.ndarray = info1,
        ) -> tuple[float, np.ndarray, np.ndarray]:
            path = path_of(template, theta)
            states = path.state(times)
            u = np.asarray(wrap_angle(z - bearing_of(states - own))) / sigma
            rho, w = likelihood.rho_and_weight(u[1:])
            jac = bearing_parameter_jacobian(path, times, own)[1:] / sigma
            d = states[0] - mean1
            cost = float(np.sum(rho)) + 0.5 * float(d @ info1 @ d)
            grad = -jac.T @ (w * u[1:])
            normal = jac.T @ (w[:, None] * jac)
            grad[:4] += info1 @ d
            normal[:4, :4] += info1
            return cost, grad, normal

        theta = parameters_of(template)
        cost, grad, normal = terms(theta)
        damping = 1e-3
        for _ in range(ORACLE_ITERATIONS):
            step = np.linalg.solve(normal + damping * np.diag(np.diag(normal)), -grad)
            try:
                trial = terms(theta + step)
            except ValueError:  # a leg of speed 0: no course
                damping *= 10.0
                continue
            if trial[0] < cost:
                theta, (cost, grad, normal) = theta + step, trial
                damping = max(damping / 3.0, 1e-9)
                if abs(float(step @ grad)) < 1e-9:
                    break
            else:
                damping *= 4.0
        final = path_of(template, theta).state(times[-1:])[0]
        out[r] = math.hypot(final[0] - truth_final[r, 0], final[2] - truth_final[r, 2])
    return out


def own_model_errors(
    flt: MaximumLikelihoodFilter, truth_final: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each run's final position error of the estimator's two-leg model at its lowest cost
    over every candidate change scan of its last two legs (module doc), from its final state;
    of the fits' mean under the posterior over the change scan (``exp(-cost)``, a flat prior
    over the candidates); and of one fit at the posterior mean change time (between scans).

    :param flt: the estimator after the last scan (every run on a later leg, its previous
        leg's bearings in the window).
    :param truth_final: ``(R, 4)`` the absolute true states at the last scan.
    """
    history, legs = flt._history, flt._legs
    assert history is not None
    t_ref = float(history.times_s[-1])
    span = flt._leg_steps._previous_span(history, legs, t_ref, np.arange(flt.runs))
    if span is None or span.runs.size != flt.runs:
        raise SystemExit("own model: every run needs a leg change whose previous leg is kept")
    settings = flt._fit_settings
    costs = np.full((flt.runs, span.candidates.size), np.inf)
    fits = np.zeros((flt.runs, span.candidates.size, 6))
    for j, scan in enumerate(span.candidates):
        rows = np.flatnonzero(span.valid[:, j])
        if rows.size:
            costs[rows, j], fits[rows, j], _ = two_leg_fits(
                span.window.take(rows),
                settings.loss,
                flt.target_state[rows],
                np.full(rows.size, scan),
                settings.velocity_sigma_mps,
                ORACLE_ITERATIONS,
                settings.turn_rate_rad_s,
            )
    best = fits[np.arange(flt.runs), np.argmin(costs, axis=1)]
    # the posterior over the change scan (flat over the candidates): exp(-cost)
    weight = np.exp(-(costs - costs.min(axis=1, keepdims=True)))
    weight /= weight.sum(axis=1, keepdims=True)
    mean = np.einsum("rc,rcs->rs", weight, fits[:, :, :4])
    # the fit at the posterior mean change time (between scans: the partition at the scan
    # that follows it)
    tau = span.window.tau_s
    tau_mean = np.einsum("rc,c->r", weight, tau[span.candidates])
    scan = np.searchsorted(tau, tau_mean)
    start = np.einsum("rc,rcs->rs", weight, fits)
    two = split_window(span.window, scan, settings.velocity_sigma_mps, settings.turn_rate_rad_s)
    at_mean = levenberg_marquardt(
        replace(two, tau_c=tau_mean),
        settings.loss,
        start,
        ORACLE_ITERATIONS,
        objective=two_leg_evaluate,
    ).states
    return (
        np.hypot(best[:, 0] - truth_final[:, 0], best[:, 2] - truth_final[:, 2]),
        np.hypot(mean[:, 0] - truth_final[:, 0], mean[:, 2] - truth_final[:, 2]),
        np.hypot(at_mean[:, 0] - truth_final[:, 0], at_mean[:, 2] - truth_final[:, 2]),
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--geometry", type=int, default=8)
    parser.add_argument("--runs", type=int, default=200)
    parser.add_argument("--noise", default="gaussian", choices=sorted(ALL_NOISES))
    parser.add_argument("--seed", type=int, default=2026)
    parser.add_argument("--geometries", type=int, default=12)
    args = parser.parse_args()
    scenarios = dict(indexed_geometries(args.geometries, args.seed, ["turn"]))
    if args.geometry not in scenarios:
        raise SystemExit(f"geometry-{args.geometry} is no turning geometry: {sorted(scenarios)}")
    scenario = scenarios[args.geometry]
    noise = ALL_NOISES[args.noise]
    spec = default_cell(
        nu=noise.nu,
        outlier_fraction=noise.outlier_fraction,
        detection_probability=noise.detection_probability,
        run_offset=args.geometry * RUNS_PER_GEOMETRY,
    )
    runs = list(range(args.runs))
    batch = simulate_batch(scenario, spec, args.seed, runs)
    times = scenario.scan_times
    own = scenario.ownship.state(times)
    flt = cell_filter(scenario, spec, args.seed, runs)
    assert isinstance(flt, MaximumLikelihoodFilter)
    for _ in track_batch(flt, batch, times, own, spec.init_scans, False):
        pass
    truth_final = batch.relative[:, -1] + own[-1]
    shipped = np.hypot(*(flt.target_state - truth_final)[:, [0, 2]].T)
    likelihood = Gaussian() if math.isinf(noise.nu) else StudentT(noise.nu)
    best, averaged, at_mean = own_model_errors(flt, truth_final)
    bound = float(truth_bound(scenario, scan_information(spec.noise(scenario)))[-1])
    rows = {
        "oracle (the bound's model, ML from the truth)": oracle_errors(
            scenario, batch.bearings, truth_final, likelihood
        ),
        "own model at its best change scan": best,
        "own model averaged over the change scan": averaged,
        "own model at the posterior mean change time": at_mean,
        "shipped (default)": shipped,
    }
    print(
        f"geometry-{args.geometry} ({scenario.description.split(';', 2)[-1].strip()}), "
        f"{args.noise}, {args.runs} runs, seed {args.seed}: bound {bound:.0f} m"
    )
    rng = np.random.default_rng(0)
    for name, errors in rows.items():
        rms = float(np.sqrt(np.mean(errors**2)))
        low, high = bootstrap_interval(errors, lambda e: float(np.sqrt(np.mean(e**2))), rng)
        lost = int(np.count_nonzero(errors > scenario.divergence_threshold_m))
        print(
            f"  {name:48s} final RMS {rms:6.0f} [{low:.0f}, {high:.0f}] m = "
            f"{rms / bound:.2f} [{low / bound:.2f}, {high / bound:.2f}] x bound, "
            f"median {np.median(errors):.0f} m, lost {lost}"
        )


if __name__ == "__main__":
    main()

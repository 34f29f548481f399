"""The batch estimator's legs on issue 19's encounter: accuracy, NEES, detection delay and
false leg changes, at 40 s and at 1 Hz, under Gaussian, Student-t nu=3 and 5 % spurious
bearings; and the comparison of the leg-change detectors.

    .venv/bin/python benchmarks/mle_legs.py --runs 100 --motions cv,turn60,turn-60,turn30 \
--noises gaussian,t3,c5 [--interval 40,1] [--hours H] [--filters default,mle+student-t] \
[--json out.json]
    .venv/bin/python benchmarks/mle_legs.py --compare --runs 100 --noises gaussian,t3,c5
    .venv/bin/python benchmarks/mle_legs.py --noncentrality 14 --motions turn60,turn-60,turn30

The encounter, the bound and the figures are :mod:`imm_manoeuvre`'s (presets
``manoeuvre_cv``, ``manoeuvre60``, ``manoeuvre30``; ``turnA`` any signed angle; lost = final
error > 1 km with its Wilson interval, final RMS and median with bootstrap intervals, NEES
mean and median over the last 30 scans' worth of time, the delay of the first leg change
after the turn's start and the false ones per 10 h of track, here with the exact Poisson 95 %
interval of that rate), with a noise per cell and the scan intervals ``--interval`` (a comma
list; the same 4800 s of track: 120 scans at 40 s, 4800 at 1 Hz; the delay also in seconds).
``--hours H`` makes the track ``H`` hours long instead (the encounter's last legs held: the
ranges open after the 4800 s, to about 60 km at 10 h; a turn stays at 2400 s).
``default`` is the tracker's shipped configuration (``--filters default``).

``--compare`` runs ``mle+student-t`` without detection on every motion and noise and, at every
scan, the candidate detectors on the same one-leg solution: ``score`` (the largest score
statistic over the change time, :func:`~ppf_tma.core.filters.mle_legs.leg_scores`),
``score+ratio`` (a score alarm confirmed by the fitted two-leg likelihood ratio under the
filter's own loss, the rule before ``leg_test_nu``), the same rule under other test losses
(:data:`DETECTION_LOSSES`, :func:`~ppf_tma.core.filters.mle_legs.leg_test` and
:func:`~ppf_tma.core.filters.mle_legs.test_ratio`: ``t10`` is the shipped one) and ``cusum``
(a two-sided CUSUM of the normalised innovations of the one-leg prediction, clipped at 3
sigma, drift 0.5, the classic onset detector of Page 1954 as Ru, Jilkov, Li and Bashi 2009
compare it); for each, the false alarms per 10 h on ``cv`` and the median delay on the turns
at each of its thresholds (the first alarm of each run; a detector is reset by nothing here).

``--noncentrality N`` prints, for each turning motion, the score statistic of a noise-free
track at each of the N scans from the turn's start (:func:`noncentrality`): how soon any test
of this change can reach its threshold.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import chi2

sys.path.insert(0, str(Path(__file__).resolve().parent))
from imm_manoeuvre import TURN_START_S, figures, leg_figures, row, scenario, track_runs

from ppf_tma.core.batch_runs import simulate_batch
from ppf_tma.core.cells import CellSpec
from ppf_tma.core.filters import BearingFilter, MaximumLikelihoodFilter, make_filter
from ppf_tma.core.filters.mle_cost import evaluate
from ppf_tma.core.filters.mle_leg_search import FitSettings, best_two_leg
from ppf_tma.core.filters.mle_legs import leg_candidates, leg_scores, leg_test, test_ratio
from ppf_tma.core.manoeuvre import LEG_SEARCH_S, LEG_TURN_RATE_DEG_S
from ppf_tma.core.models import bearing_of, wrap_angle
from ppf_tma.core.noise import Gaussian, Huber, LikelihoodModel, StudentT
from ppf_tma.core.runs import run_seed
from ppf_tma.core.scenario import Scenario
from ppf_tma.core.spelling import parse_spelling
from ppf_tma.interface.default_tracker import default_cell

NOISES = {"gaussian": (math.inf, 0.0), "t3": (3.0, 0.0), "c5": (math.inf, 0.05)}
"""The noises of a cell: ``(nu, outlier_fraction)``."""
NEES_SECONDS = 30 * 40.0
"""The NEES is summarised over the last 20 minutes (30 scans at 40 s)."""
SCORE_THRESHOLDS = (8.0, 10.0, 12.0, 14.0, 16.0, 20.0)
CUSUM_THRESHOLDS = (4.0, 6.0, 8.0, 10.0, 12.0, 15.0, 20.0)
CUSUM_DRIFT = 0.5
CUSUM_CLIP = 3.0


def at_interval(sc: Scenario, interval_s: float, hours: float = 0.0) -> Scenario:
    """The scenario with bearings every ``interval_s`` over the same time, or over ``hours``
    hours (0: the same time)."""
    duration = 3600.0 * hours if hours > 0.0 else sc.scan_interval_s * sc.scans
    scans = round(duration / interval_s)
    if interval_s == sc.scan_interval_s and scans == sc.scans:
        return sc
    return dataclasses.replace(sc, scan_interval_s=interval_s, scans=scans)


def poisson_interval(count: int, level: float = 0.95) -> tuple[float, float]:
    """The exact (Garwood) interval of a Poisson mean from an observed ``count``."""
    alpha = 1.0 - level
    low = 0.0 if count == 0 else 0.5 * float(chi2.ppf(alpha / 2.0, 2 * count))
    return low, 0.5 * float(chi2.ppf(1.0 - alpha / 2.0, 2 * count + 2))


OVERRIDES: dict[str, Any] = {}
"""CellSpec fields every cell gets (``--set KEY=VALUE``)."""


def cell_spec(spelling: str, noise: str) -> CellSpec:
    """The cell of a spelling (``default``: the shipped tracker) under a noise, with the
    ``--set`` overrides."""
    nu, eps = NOISES[noise]
    spec = default_cell() if spelling == "default" else parse_spelling(spelling).cell(0)
    return dataclasses.replace(spec, nu=nu, outlier_fraction=eps, **OVERRIDES)


def run_cell(sc: Scenario, spelling: str, noise: str, runs: int, seed: int) -> dict[str, Any]:
    """One filter on one motion and noise: the figures of :func:`imm_manoeuvre.figures`."""
    spec = cell_spec(spelling, noise)
    batch = simulate_batch(sc, spec, seed, range(runs))
    rngs = [np.random.default_rng(run_seed(seed, r).filter) for r in range(runs)]
    flt: BearingFilter = make_filter(spec.filter, spec.filter_config(sc), rngs)
    start = time.process_time()
    errors, nees_values, legs = track_runs(flt, sc, batch, spec.init_scans)
    seconds = time.process_time() - start
    cell = figures(sc, spelling, errors, nees_values, legs, seconds, seed)
    tail = nees_values[:, -max(1, int(NEES_SECONDS / sc.scan_interval_s)) :]
    cell.update(leg_figures(sc, legs, sc.name != "cv"))
    cell.update(
        noise=noise,
        interval_s=sc.scan_interval_s,
        ms_per_run_step=cell["ms_per_run_step"],  # CPU time here
        nees_mean=float(np.mean(tail)),
        nees_median=float(np.median(tail)),
        nees_run_median=float(np.median(np.mean(tail, axis=1))),
    )
    if "delay_scans_median" in cell:
        cell["delay_s_median"] = cell["delay_scans_median"] * sc.scan_interval_s
    false = cell.get("false_legs", cell.get("false_legs_before_turn"))
    if false is not None and false:
        per_10h = cell["false_per_10h"] / false  # 10 h over the track's hours
        cell["false_per_10h_ci"] = [per_10h * v for v in poisson_interval(false)]
    elif false is not None:
        times = sc.scan_times
        end = times[-1] if sc.name == "cv" else TURN_START_S - sc.scan_interval_s
        hours = runs * (end - times[0]) / 3600.0
        cell["false_per_10h_ci"] = [10.0 * v / hours for v in poisson_interval(0)]
    return cell


# -- the comparison of the detectors -----------------------------------------------------------


DETECTION_LOSSES: dict[str, LikelihoodModel | None] = {
    "score+ratio": None,
    "huber3": Huber(3.0),
    "huber2": Huber(2.0),
    "huber1.5": Huber(1.5),
    "t10": StudentT(10.0),
    "t30": StudentT(30.0),
}
"""The test losses ``--compare`` computes the score and the ratio with
(:attr:`~ppf_tma.core.filters.mle_leg_search.FitSettings.test_loss`; ``score+ratio``: the filter's
own Student-t nu = 3; ``huber3``, ``huber2``, ``huber1.5``: Huber's ``c = 3, 2, 1.5`` (a
monotone ``psi``), ``t10``, ``t30``: Student-t nu = 10, 30; each self-normalised, its ratio
against its one-leg fit from the filter's solution)."""


def detector_alarms(sc: Scenario, noise: str, runs: int, seed: int) -> dict[str, np.ndarray]:
    """First alarm scan of every run for every detector and threshold (-1: none), on the
    one-leg ``mle+student-t`` (module doc)."""
    spec = cell_spec("mle+student-t", noise)
    batch = simulate_batch(sc, spec, seed, range(runs))
    rngs = [np.random.default_rng(run_seed(seed, r).filter) for r in range(runs)]
    flt = make_filter("mle", spec.filter_config(sc), rngs)
    assert isinstance(flt, MaximumLikelihoodFilter)
    times, ownship = sc.scan_times, sc.ownship.state(sc.scan_times)
    first = {
        f"{name}:{h:g}": np.full(runs, -1)
        for name, grid in (
            ("score", SCORE_THRESHOLDS),
            *((name, SCORE_THRESHOLDS) for name in DETECTION_LOSSES),
            ("cusum", CUSUM_THRESHOLDS),
        )
        for h in grid
    }
    up, down = np.zeros(runs), np.zeros(runs)
    flt.initialise(batch.bearings[:, 0], ownship[0], float(times[0]))
    settings = FitSettings(
        flt.loss, sc.prior.velocity_sigma_mps, 20, 4, math.radians(LEG_TURN_RATE_DEG_S)
    )
    for k in range(1, sc.scans):
        dt = times[k] - times[k - 1]
        pred = flt.target_state.copy()
        pred[:, 0] += pred[:, 1] * dt
        pred[:, 2] += pred[:, 3] * dt
        f = np.eye(4)
        f[0, 1] = f[2, 3] = dt
        cov = f @ flt._cov @ f.T
        rel = pred - ownship[k]
        r2 = rel[:, 0] ** 2 + rel[:, 2] ** 2
        h = np.stack([rel[:, 2] / r2, np.zeros(runs), -rel[:, 0] / r2, np.zeros(runs)], 1)
        s = sc.bearing_sigma_rad**2 + np.einsum("ri,rij,rj->r", h, cov, h)
        u = wrap_angle(batch.bearings[:, k] - np.arctan2(rel[:, 0], rel[:, 2])) / np.sqrt(s)
        u = np.clip(u, -CUSUM_CLIP, CUSUM_CLIP)
        up, down = np.maximum(0.0, up + u - CUSUM_DRIFT), np.maximum(0.0, down - u - CUSUM_DRIFT)
        flt.step(batch.bearings[:, k], ownship[k], float(times[k]))
        for hc in CUSUM_THRESHOLDS:
            key = f"cusum:{hc:g}"
            first[key][(first[key] < 0) & (np.maximum(up, down) > hc)] = k
        history = flt._history
        assert history is not None
        candidates, valid = leg_candidates(
            history.present,
            history.times_s,
            flt._legs.start_s,
            np.ones(runs, bool),
            3,
            float(times[k]) - LEG_SEARCH_S,
        )
        if candidates.size == 0:
            continue
        window = flt._window(history, float(times[k]), flt._prior, None)
        for name, loss in DETECTION_LOSSES.items():
            fits = replace(settings, test_loss=loss)
            test = leg_test(window, flt._state, candidates, valid, fits)
            best = test.statistic
            if loss is None:
                for hs in SCORE_THRESHOLDS:
                    key = f"score:{hs:g}"
                    first[key][(first[key] < 0) & (best > hs)] = k
            pending = np.stack([first[f"{name}:{hs:g}"] < 0 for hs in SCORE_THRESHOLDS])
            todo = np.flatnonzero((pending & (best > min(SCORE_THRESHOLDS))).any(axis=0))
            if todo.size == 0:
                continue
            sub, start = window.take(todo), flt._state[todo]
            if loss is None:
                fit = best_two_leg(sub, start, candidates, valid[todo], fits)
                ratio = 2.0 * (evaluate(sub, flt.loss, start).cost - fit.cost)
            else:
                ratio, _ = test_ratio(sub, start, candidates, valid[todo], test.take(todo), fits)
            for hs in SCORE_THRESHOLDS:
                key = f"{name}:{hs:g}"
                hit = todo[(best[todo] > hs) & (ratio > hs)]
                first[key][hit[first[key][hit] < 0]] = k
    return first


def compare(args: argparse.Namespace) -> list[dict[str, Any]]:
    """The detectors' false alarms per 10 h on ``cv`` and delays on the turns."""
    out = []
    for noise in args.noises.split(","):
        results = {
            m: detector_alarms(
                at_interval(scenario(m), float(args.interval), args.hours),
                noise,
                args.runs,
                args.seed,
            )
            for m in args.motions.split(",")
        }
        for key in next(iter(results.values())):
            line: dict[str, Any] = {"noise": noise, "detector": key}
            for motion, first in results.items():
                sc = at_interval(scenario(motion), float(args.interval), args.hours)
                alarms = first[key]
                if motion == "cv":
                    hours = args.runs * sc.scan_interval_s * sc.scans / 3600.0
                    line["false_per_10h"] = 10.0 * float((alarms >= 0).sum()) / hours
                    line["false_runs"] = int((alarms >= 0).sum())
                else:
                    k_turn = int(np.searchsorted(sc.scan_times, TURN_START_S))
                    hit = alarms >= k_turn
                    early = int(((alarms >= 0) & (alarms < k_turn)).sum())
                    delay = alarms[hit] - k_turn
                    line[f"{motion}_delay_scans"] = float(np.median(delay)) if hit.any() else None
                    line[f"{motion}_detected_pct"] = 100.0 * float(hit.mean())
                    line[f"{motion}_early"] = early
            out.append(line)
            print(json.dumps(line), flush=True)
    return out


def noncentrality(sc: Scenario, scans_after: int) -> list[float]:
    """The score statistic a noise-free track reaches: the largest over the change time
    (:func:`~ppf_tma.core.filters.mle_legs.leg_scores`, the Gaussian loss at its model
    information) at the one-leg ``mle+gaussian`` solution on the true bearings, at each of the
    ``scans_after + 1`` scans from the turn's start.  With noise the statistic at a change is
    noncentral chi-square with 2 degrees of freedom and this noncentrality (times the
    information of a bearing under the noise and the test's loss, relative to the Gaussian's:
    at best the noise's own Fisher information, 2/3 for Student-t nu = 3), plus the prior's
    bias of the first value (Rao 1948; the efficient test's speed, whatever its loss)."""
    spec = cell_spec("mle+gaussian", "gaussian")
    batch = simulate_batch(sc, spec, 1, [0])
    truth = bearing_of(batch.relative)
    rngs = [np.random.default_rng(run_seed(1, 0).filter)]
    flt = make_filter("mle", spec.filter_config(sc), rngs)
    assert isinstance(flt, MaximumLikelihoodFilter)
    times, ownship = sc.scan_times, sc.ownship.state(sc.scan_times)
    k_turn = int(np.searchsorted(times, TURN_START_S))
    flt.initialise(truth[:, 0], ownship[0], float(times[0]))
    out = []
    for k in range(1, min(k_turn + scans_after + 1, sc.scans)):
        flt.step(truth[:, k], ownship[k], float(times[k]))
        history = flt._history
        assert history is not None
        if k < k_turn:
            continue
        candidates, valid = leg_candidates(
            history.present,
            history.times_s,
            flt._legs.start_s,
            np.ones(1, bool),
            3,
            float(times[k]) - LEG_SEARCH_S,
        )
        window = flt._window(history, float(times[k]), flt._prior, None)
        scores = leg_scores(window, Gaussian(), flt._state, candidates, valid)
        out.append(float(scores.best()[0][0]))
    return out


def extra(cell: dict[str, Any]) -> str:
    """The row's tail: the delay in seconds and the 95 % interval of the false legs per 10 h
    (:func:`imm_manoeuvre.row` prints the rate itself)."""
    text = f"  delay {cell['delay_s_median']:.0f} s" if "delay_s_median" in cell else ""
    if "false_per_10h_ci" in cell:
        low, high = cell["false_per_10h_ci"]
        text += f"  false/10h 95 % [{low:.2f}, {high:.2f}]"
    return text


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=100)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--filters", default="default")
    parser.add_argument("--motions", default="cv,turn60,turn-60,turn30")
    parser.add_argument("--noises", default="gaussian,t3,c5")
    parser.add_argument("--interval", default="40", help="scan intervals, s (a comma list)")
    parser.add_argument("--hours", type=float, default=0.0, help="track hours (0: 4800 s)")
    parser.add_argument("--compare", action="store_true", help="compare the detectors")
    parser.add_argument(
        "--noncentrality", type=int, default=0, help="noise-free statistic, N scans from the turn"
    )
    parser.add_argument("--set", default="", help="CellSpec overrides, KEY=VALUE,...")
    parser.add_argument("--json", default="")
    args = parser.parse_args(argv)
    for item in filter(None, args.set.split(",")):
        key, _, value = item.partition("=")
        kind = type(getattr(CellSpec("mle", 0), key))
        OVERRIDES[key] = kind(value)
    if args.noncentrality:
        cells = []
        for motion in args.motions.split(","):
            values = noncentrality(scenario(motion), args.noncentrality)
            cells.append({"motion": motion, "noncentrality": values})
            print(motion, " ".join(f"{k}:{v:.1f}" for k, v in enumerate(values)), flush=True)
    elif args.compare:
        cells = compare(args)
    else:
        cells = []
        for interval in (float(v) for v in args.interval.split(",")):
            for noise in args.noises.split(","):
                for motion in args.motions.split(","):
                    sc = at_interval(scenario(motion), interval, args.hours)
                    for spelling in args.filters.split(","):
                        cell = run_cell(sc, spelling, noise, args.runs, args.seed)
                        cells.append(cell)
                        print(f"{noise:8s} {sc.scan_interval_s:g}s {row(cell)}{extra(cell)}")
                        sys.stdout.flush()
    if args.json:
        Path(args.json).write_text(json.dumps({"seed": args.seed, "cells": cells}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Which leg-advice criterion ranks the legs as the tracker flies them?  The leg-advice
study's flights cached once, every criterion scored on them.

    .venv/bin/python benchmarks/advice_criteria.py fly --runs 20 --geometries 30 --cache DIR
    .venv/bin/python benchmarks/advice_criteria.py score --cache DIR [--criteria a,b,...]
    .venv/bin/python benchmarks/advice_criteria.py hypotheses --cache DIR

``fly`` runs :func:`ppf_tma.studies.advice_trials.fly_start` on every start of ``ppf-tma
advise-study`` (the same starts, seed and runs: the same numbers as a study of that size,
``--prior`` as the study's) and writes each start's flights to ``DIR/start-NN.npz`` (a start
already there is kept: delete the directory after changing the tracker). ``score`` advises
every run of every start with each criterion of :data:`ppf_tma.core.advice_legs.CRITERIA` (or
those given, spelled ``CRITERION[:HYPOTHESES][@HORIZON_S]``, e.g. ``rollout:8``,
``range_sigma:1@1200``), each at the solution and on the oracle's true state, and prints the
study's figures per criterion: the geometries within 1.1 x the best, within 0.5 x the median,
both (Wilson 95 % intervals), both of the attainable, the median over the geometries of the
advised / best ratio and of Spearman's rank correlation between the criterion (the median
over the runs) and the final RMS flown, the paper start's result, and how often the criterion
picks the default's leg. Paired: every criterion meets the same flights. Its cost: ``ppf-tma
bench --advice --criterion C``. ``hypotheses`` says why scoring on range hypotheses does not
help (:func:`hypotheses`).
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy.stats import spearmanr

from ppf_tma.core.advice_legs import CRITERIA, Leg, LegRequest, OwnshipNow
from ppf_tma.core.advice_scores import range_hypotheses, score_contact
from ppf_tma.core.statistics import wilson_interval
from ppf_tma.interface.default_tracker import default_cell
from ppf_tma.studies.advice_conditions import PRIOR_MODES, draw_priors
from ppf_tma.studies.advice_study import (
    BEST_FACTOR,
    DEFAULT_SEED,
    MEDIAN_FACTOR,
    study_starts,
)
from ppf_tma.studies.advice_trials import Flights, Variant, advise_flights, fly_start
from ppf_tma.studies.robust_grid import RUNS_PER_GEOMETRY


def save_flights(path: Path, flights: Flights) -> None:
    """One start's flights as ``.npz``."""
    legs = np.array(
        [[g.course_rad, g.turn_rate_rad_s, g.start_s, g.turn_end_s] for g in flights.legs]
    )
    np.savez(
        path,
        at_s=flights.at_s,
        own_time_s=flights.own_at.time_s,
        own_state=flights.own_at.state,
        horizon_s=flights.request.horizon_s,
        legs=legs,
        final_errors_m=flights.final_errors_m,
        solution_time_s=flights.solution_time_s,
        states=flights.states,
        covariances=flights.covariances,
        truth=flights.truth,
        at_errors_m=flights.at_errors_m,
        scan_interval_s=flights.scan_interval_s,
        bearing_information=flights.bearing_information,
    )


def load_flights(path: Path) -> Flights:
    """:func:`save_flights`'s flights."""
    z = np.load(path)
    return Flights(
        float(z["at_s"]),
        OwnshipNow(float(z["own_time_s"]), z["own_state"]),
        replace(LegRequest(), horizon_s=float(z["horizon_s"])),
        tuple(Leg(*map(float, row)) for row in z["legs"]),
        z["final_errors_m"],
        float(z["solution_time_s"]),
        z["states"],
        z["covariances"],
        z["truth"],
        z["at_errors_m"],
        float(z["scan_interval_s"]),
        float(z["bearing_information"]),
    )


def fly(args: argparse.Namespace) -> None:
    args.cache.mkdir(parents=True, exist_ok=True)
    spec = default_cell()
    for index, (start, at_s) in enumerate(study_starts(args.geometries)):
        path = args.cache / f"start-{index:02d}.npz"
        if path.exists():
            continue
        tick = time.perf_counter()
        cell = replace(spec, run_offset=index * RUNS_PER_GEOMETRY)
        priors = (
            draw_priors(start, args.seed, cell.run_offset, args.runs)
            if args.prior == "drawn"
            else None
        )
        flights = fly_start(start, cell, at_s, LegRequest(), args.seed, args.runs, priors)
        save_flights(path, flights)
        print(f"{start.name}: {time.perf_counter() - tick:.0f} s", flush=True)


def _rms(errors: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(errors))))


def _pct(k: int, n: int) -> str:
    lo, hi = wilson_interval(k, n)
    return f"{k:2d}/{n} {100 * k / n:3.0f} % [{100 * lo:.0f}, {100 * hi:.0f}]"


def score(args: argparse.Namespace) -> None:
    paths = sorted(args.cache.glob("start-*.npz"))
    flights = [load_flights(p) for p in paths]
    names = args.criteria.split(",") if args.criteria else list(CRITERIA)
    print(f"{len(flights) - 1} geometries x {flights[0].final_errors_m.shape[0]} runs")
    header = (
        f"{'criterion':24} {'<= 1.1 best':18} {'<= 0.5 median':18} {'both':18} "
        f"{'of attain.':10} {'adv/best med':12} {'rho med':8}"
    )
    print(header + " same pick as range_sigma:1")
    defaults: dict[int, np.ndarray] = {}
    for name in names:
        spec, hyp, horizon = name, 1, 0.0
        if "@" in name:
            name, h = name.split("@")
            horizon = float(h)
        if ":" in name:
            name, h = name.split(":")
            hyp = int(h)
        rows: dict[str, list[tuple[bool, bool, bool, float]]] = {"advice": [], "oracle": []}
        rhos, same = [], []
        for i, f in enumerate(flights):
            trial = advise_flights(f, (Variant(name, name, hyp, horizon),))
            runs = f.final_errors_m.shape[0]
            rms = np.array([_rms(f.final_errors_m[:, c]) for c in range(len(f.legs))])
            best, median = rms.min(), float(np.median(rms))
            for key, which in (("advice", name), ("oracle", "oracle")):
                value = _rms(f.final_errors_m[np.arange(runs), trial.chosen[which]])
                rows[key].append(
                    (
                        value <= BEST_FACTOR * best,
                        value <= MEDIAN_FACTOR * median,
                        best <= MEDIAN_FACTOR * median,
                        value / best,
                    )
                )
            if i not in defaults:
                defaults[i] = advise_flights(f, (Variant("d", "range_sigma", 1),)).chosen["d"]
            same.append(float(np.mean(trial.chosen[name] == defaults[i])))
            rhos.append(spearmanr(np.median(trial.predicted_score[name], axis=0), rms)[0])
        for key, label in (("advice", spec), ("oracle", "  oracle")):
            geo = rows[key][1:]
            n = len(geo)
            kb = sum(g[0] for g in geo)
            km = sum(g[1] for g in geo)
            kk = sum(g[0] and g[1] for g in geo)
            att = [g for g in geo if g[2]]
            paper = rows[key][0]
            rho = f"{np.nanmedian(rhos[1:]):+.2f}" if key == "advice" else ""
            print(
                f"{label:24} {_pct(kb, n):18} {_pct(km, n):18} {_pct(kk, n):18} "
                f"{sum(g[0] and g[1] for g in att):2d} of {len(att):2d}   "
                f"{np.median([g[3] for g in geo]):8.2f}     {rho:8} "
                "  "
                f"paper {'both' if paper[0] and paper[1] else 'miss'} {paper[3]:.2f}"
                + (f"  {100 * np.mean(same):.0f} %" if key == "advice" else "")
            )


def hypotheses(args: argparse.Namespace) -> None:
    """Why scoring on range hypotheses does not help: whether the solutions' covariance spans
    the truth (NEES at the advice), how often three range hypotheses change the default's
    pick and what that costs, how each hypothesis's own pick flies, and how the pick of the
    hypothesis nearest the truth flies (all over every run of every geometry)."""
    flights = [load_flights(p) for p in sorted(args.cache.glob("start-*.npz"))][1:]
    nees, agree, changed, own_picks, nearest = [], [], [], [], []
    for f in flights:
        end = f.own_at.time_s + f.request.horizon_s
        rms = np.sqrt(np.mean(np.square(f.final_errors_m), axis=0))
        dev = f.states - f.truth
        nees += list(np.einsum("ri,rij,rj->r", dev, np.linalg.inv(f.covariances), dev))
        for r in range(f.final_errors_m.shape[0]):
            solution = f.solution(r)
            one = score_contact(solution, f.own_at, f.legs, end, 1)
            three = score_contact(solution, f.own_at, f.legs, end, 3)
            p1, p3 = int(np.argmin(one.range_sigma_m)), int(np.argmin(three.range_sigma_m))
            agree.append(p1 == p3)
            if p1 != p3:
                changed.append(rms[p3] / rms[p1])
            picks = np.argmin(three.range_variance, axis=1)  # each hypothesis's own pick
            own_picks.append(rms[picks] / rms.min())
            states, _ = range_hypotheses(solution, f.own_at, 3)
            near = int(np.argmin(np.hypot(*(states - f.truth[r])[:, [0, 2]].T)))
            nearest.append(rms[picks[near]] / rms.min())
    ratios = np.array(own_picks)
    print(
        f"NEES at the advice: median {np.median(nees):.1f}, within chi2(4)'s 95 % point "
        f"{100 * np.mean(np.array(nees) <= 9.4877):.0f} %"
    )
    print(
        f"3 range hypotheses pick the default's leg in {100 * np.mean(agree):.0f} % of runs; "
        f"where not, their leg's RMS / the default's: median {np.median(changed):.2f}"
    )
    print(
        "each hypothesis's own pick / best (median; within 1.1 x): centre, near (-sqrt3 s), "
        "far (+sqrt3 s): "
        + ", ".join(
            f"{np.median(ratios[:, h]):.2f} ({100 * np.mean(ratios[:, h] <= BEST_FACTOR):.0f} %)"
            for h in range(3)
        )
    )
    print(
        f"the pick of the hypothesis nearest the truth / best: median {np.median(nearest):.2f}"
        f", within 1.1 x in {100 * np.mean(np.array(nearest) <= BEST_FACTOR):.0f} % of runs"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    f = sub.add_parser("fly")
    f.add_argument("--runs", type=int, default=20)
    f.add_argument("--geometries", type=int, default=30)
    f.add_argument("--seed", type=int, default=DEFAULT_SEED)
    f.add_argument("--cache", type=Path, required=True)
    f.add_argument("--prior", choices=PRIOR_MODES, default=PRIOR_MODES[0])
    s = sub.add_parser("score")
    s.add_argument("--cache", type=Path, required=True)
    s.add_argument("--criteria", default="")
    h = sub.add_parser("hypotheses")
    h.add_argument("--cache", type=Path, required=True)
    args = parser.parse_args()
    {"fly": fly, "score": score, "hypotheses": hypotheses}[args.command](args)


if __name__ == "__main__":
    main()

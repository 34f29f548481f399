"""The batch estimator's speed-ups checked for the same numbers, and one cell's tracking cost
(docs/benchmarks.md, "Exact speed-ups of the batch estimator").

    PYTHONPATH=/tmp/before .venv/bin/python benchmarks/mle_exact.py record /tmp/before.pkl
    .venv/bin/python benchmarks/mle_exact.py record /tmp/after.pkl
    .venv/bin/python benchmarks/mle_exact.py compare /tmp/before.pkl /tmp/after.pkl
    .venv/bin/python benchmarks/mle_exact.py cell turn60 gaussian --runs 100 [--reps 1]
    .venv/bin/python benchmarks/mle_exact.py mixture-ab [--runs 50 --reps 3]

``record`` writes every output of the shipped tracker (``Tracker(TrackerConfig())``) on the
track of ``bench_mle_track.py`` (``--hours``, 1: state, covariance, leg, status and the
solution quality's fields of every bearing) and every estimate (state, covariance, legs) of
the shipped configuration at every scan of ``mle_legs.py``'s cells (cv and turns of +60,
-60, +30, +111, -137 degrees under Gaussian, Student-t nu=3 and 5 % spurious bearings, 24
runs each, seed 1, at 40 s) and of a +60 degree turn at 4 s (3 runs, 1200 scans);
``PYTHONPATH=TREE`` runs another source tree (``git archive REV ppf_tma | tar -x -C TREE``).
``compare`` says whether two records are the same bit for bit (NaN equal to NaN) and where
not; ``compare --estimates`` looks only at the estimates (:data:`ESTIMATES`), for a change
meant to move only the covariances.  ``cell`` runs the imports and a 2-run warm-up, then
``--reps`` times one cell's tracking (``imm_manoeuvre.track_runs``, no figures) and prints its
CPU per run-step (``time.process_time``); with ``--reps 0`` and 1 under ``valgrind
--tool=callgrind --trace-children=yes`` the difference of the two totals is the cell's
instruction count, which the machine's load does not change.  ``mixture-ab``: the mixture's
refresh against fits at every scan (:func:`mixture_ab`; mle_leg_mixture's module doc).

Issue 19's cost task (2026-12-25): the two-leg model's ``[I, B]`` Jacobian is made once per
window and kept through the solver's row selections (with the one-leg window's
``present_information``), and the range prior, the turn's Jacobian, the priors' sum and the
solver make fewer numpy calls (``np.where`` only where it changes a number: on a few rows it
costs about ten ufunc calls); ``record``/``compare`` the same bit for bit.  Callgrind on 400
two-leg evaluations and 100 two-leg fits captured from ``cell turn60 t3``: 4643 -> 4389 M
instructions (-5.5 %); a whole turning cell (``cell turn60 t3 --runs 6``) about -2 %, within
the count's run-to-run spread: far from the 10 % the issue's cost goal needed.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import pickle
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import mle_legs
from bench_mle_track import long_track, odometry_sample
from imm_manoeuvre import scenario, track_runs

import ppf_tma
from ppf_tma.core.batch_runs import simulate_batch, track_batch
from ppf_tma.core.filters import make_filter, mle_leg_mixture
from ppf_tma.core.geometries import draw_geometries
from ppf_tma.core.runs import run_seed
from ppf_tma.core.tracking import BearingInput, Tracker, TrackerConfig
from ppf_tma.core.tracking.inputs import TrackOutput
from ppf_tma.interface.default_tracker import default_cell

MOTIONS = ("cv", "turn60", "turn-60", "turn30", "turn111", "turn-137")
NOISES = ("gaussian", "t3", "c5")
STUDY_NOISES = {"gaussian": (math.inf, 0.0), "t3": (3.0, 0.0), "c10": (math.inf, 0.1)}
"""The noises of ``mixture-ab``'s cells: ``(nu, outlier_fraction)``."""
EVERY_SCAN = (0.0, 1000)
"""``(MIXTURE_REFRESH_S, MIXTURE_ITERATIONS)`` that fit the mixture at every scan to
convergence: main before the refresh, bit for bit (``record``/``compare``)."""


def tracker_outputs(hours: float) -> list[Any]:
    """Every output of the shipped tracker on the long track (a rejection as its repr)."""
    tracker = Tracker(TrackerConfig())
    times, ownship, _, bearings = long_track(hours)
    out: list[Any] = []
    for k in range(times.size):
        tracker.add_odometry(odometry_sample(float(times[k]), ownship[k]))
        bearing = BearingInput(float(times[k]), "c1", float(bearings[k]))
        for o in tracker.process_bearing(bearing):
            if not isinstance(o, TrackOutput):
                out.append(repr(o))
                continue
            out.append(
                (
                    o.state.copy(),
                    o.covariance.copy(),
                    o.leg,
                    o.quality,
                    o.range_sigma_m,
                    o.course_sigma_rad,
                    o.speed_sigma_mps,
                    o.bearing_rate_residual_rad_s,
                    o.status,
                )
            )
    return out


def cell_estimates(motion: str, noise: str, runs: int, interval_s: float) -> list[Any]:
    """Every estimate of the shipped configuration at every scan of one cell."""
    sc = mle_legs.at_interval(scenario(motion), interval_s)
    spec = mle_legs.cell_spec("default", noise)
    batch = simulate_batch(sc, spec, 1, range(runs))
    rngs = [np.random.default_rng(run_seed(1, r).filter) for r in range(runs)]
    flt = make_filter(spec.filter, spec.filter_config(sc), rngs)
    times = sc.scan_times
    out = []
    for k, est in track_batch(flt, batch, times, sc.ownship.state(times), spec.init_scans, True):
        assert est.covariance is not None
        out.append((k, est.state.copy(), est.covariance.copy(), flt.legs.copy()))
    return out


def record(path: Path, hours: float) -> None:
    """Write the outputs (module doc)."""
    result: dict[str, Any] = {"tree": ppf_tma.__file__, "track": tracker_outputs(hours)}
    for noise in NOISES:
        for motion in MOTIONS:
            result[f"{motion}/{noise}"] = cell_estimates(motion, noise, 24, 40.0)
    result["turn60/4s"] = cell_estimates("turn60", "gaussian", 3, 4.0)
    path.write_bytes(pickle.dumps(result))
    print(f"recorded {len(result) - 1} parts from {result['tree']}")


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, np.ndarray):
        return bool(a.shape == b.shape and np.array_equal(a, b, equal_nan=True))
    if isinstance(a, float) and math.isnan(a):
        return isinstance(b, float) and math.isnan(b)
    return bool(a == b)


ESTIMATES = {"track": (0, 2), "cell": (0, 1, 3)}
"""The fields of a record's outputs that are estimates (``compare --estimates``): the
tracker's state and leg (not its covariance, quality, sigmas, residual or status), a cell's
scan, state and legs (not its covariance)."""


def compare(first: Path, second: Path, estimates: bool = False) -> int:
    """0 when the two records are the same bit for bit; else 1, printing where not.

    :param first: one record.
    :param second: the other.
    :param estimates: compare only the estimates (:data:`ESTIMATES`), not the covariances.
    """
    a, b = pickle.loads(first.read_bytes()), pickle.loads(second.read_bytes())
    differences = 0
    for key in sorted(set(a) - {"tree"}):
        x, y = a[key], b.get(key)
        if y is None or len(x) != len(y):
            print(f"{key}: missing or of another length")
            differences += 1
            continue
        fields = ESTIMATES["track" if key == "track" else "cell"] if estimates else None
        for i, (p, q) in enumerate(zip(x, y, strict=True)):
            items = [(p, q)] if isinstance(p, str) else list(zip(p, q, strict=True))
            if fields is not None and not isinstance(p, str):
                items = [items[f] for f in fields]
            if not all(_same(u, v) for u, v in items):
                print(f"{key}: output {i} differs")
                differences += 1
                break
    what = "estimates" if estimates else "parts"
    print(f"{len(a) - 1} {what}: " + ("the same bit for bit" if not differences else "DIFFER"))
    return 1 if differences else 0


def cell_cost(motion: str, noise: str, runs: int, reps: int, interval_s: float) -> None:
    """One cell's tracking CPU per run-step, after the imports and a 2-run warm-up."""
    sc = mle_legs.at_interval(scenario(motion), interval_s)
    spec = mle_legs.cell_spec("default", noise)

    def one(n: int) -> float:
        batch = simulate_batch(sc, spec, 1, range(n))
        rngs = [np.random.default_rng(run_seed(1, r).filter) for r in range(n)]
        flt = make_filter(spec.filter, spec.filter_config(sc), rngs)
        start = time.process_time()
        track_runs(flt, sc, batch, spec.init_scans)
        return time.process_time() - start

    one(2)
    for _ in range(reps):
        seconds = one(runs)
        print(f"{motion} {noise}: {1e3 * seconds / (runs * sc.scans):.4f} ms per run-step")


def mixture_ab(reps: int, runs: int) -> None:
    """The default's CPU per run-step on issue 19's study's turning geometries (12 drawn, seed
    2026's runs) under :data:`STUDY_NOISES`, with the mixture fitted at every scan
    (:data:`EVERY_SCAN`, A) and as shipped (B), interleaved in one process (the order swapped
    each repeat), so that the machine's drift falls on both alike."""
    shipped = (mle_leg_mixture.MIXTURE_REFRESH_S, mle_leg_mixture.MIXTURE_ITERATIONS)
    geometries = [g for g in draw_geometries(12, None) if g.target_motion == "turn"]

    def one(sc: Any, noise: str, knobs: tuple[float, int]) -> float:
        mle_leg_mixture.MIXTURE_REFRESH_S, mle_leg_mixture.MIXTURE_ITERATIONS = knobs
        nu, eps = STUDY_NOISES[noise]
        spec = dataclasses.replace(default_cell(), nu=nu, outlier_fraction=eps)
        batch = simulate_batch(sc, spec, 2026, range(runs))
        rngs = [np.random.default_rng(run_seed(2026, r).filter) for r in range(runs)]
        flt = make_filter(spec.filter, spec.filter_config(sc), rngs)
        start = time.process_time()
        track_runs(flt, sc, batch, spec.init_scans)
        return 1e3 * (time.process_time() - start) / (runs * sc.scans)

    one(geometries[0], "gaussian", shipped)
    ratios = []
    for rep in range(reps):
        total = {"A": 0.0, "B": 0.0}
        arms = [("A", EVERY_SCAN), ("B", shipped)]
        for sc in geometries:
            for noise in STUDY_NOISES:
                for name, knobs in arms if rep % 2 == 0 else arms[::-1]:
                    value = one(sc, noise, knobs)
                    total[name] += value
                    print(f"{rep} {sc.name} {noise} {name} {value:.4f}", flush=True)
        mle_leg_mixture.MIXTURE_REFRESH_S, mle_leg_mixture.MIXTURE_ITERATIONS = shipped
        cells = len(geometries) * len(STUDY_NOISES)
        ratios.append(total["B"] / total["A"])
        print(
            f"repeat {rep}: A {total['A'] / cells:.4f} B {total['B'] / cells:.4f} ms per "
            f"run-step, B/A {ratios[-1]:.3f}",
            flush=True,
        )
    print("B/A per repeat: " + ", ".join(f"{r:.3f}" for r in ratios))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    rec = sub.add_parser("record", help="write every output")
    rec.add_argument("path", type=Path)
    rec.add_argument("--hours", type=float, default=1.0, help="length of the tracker's track")
    cmp = sub.add_parser("compare", help="two records the same bit for bit?")
    cmp.add_argument("first", type=Path)
    cmp.add_argument("second", type=Path)
    cmp.add_argument(
        "--estimates", action="store_true", help="only the estimates, not the covariances"
    )
    cell = sub.add_parser("cell", help="one cell's tracking CPU per run-step")
    cell.add_argument("motion")
    cell.add_argument("noise", choices=sorted(mle_legs.NOISES))
    cell.add_argument("--runs", type=int, default=100)
    cell.add_argument("--reps", type=int, default=1)
    cell.add_argument("--interval", type=float, default=40.0, help="scan interval, s")
    ab = sub.add_parser("mixture-ab", help="the mixture's refresh against every scan, CPU")
    ab.add_argument("--runs", type=int, default=50)
    ab.add_argument("--reps", type=int, default=3)
    args = parser.parse_args(argv)
    if args.command == "record":
        record(args.path, args.hours)
        return 0
    if args.command == "compare":
        return compare(args.first, args.second, args.estimates)
    if args.command == "mixture-ab":
        mixture_ab(args.reps, args.runs)
        return 0
    cell_cost(args.motion, args.noise, args.runs, args.reps, args.interval)
    return 0


if __name__ == "__main__":
    sys.exit(main())

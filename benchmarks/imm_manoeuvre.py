"""The IMM and the gated Kalman baselines on a target that turns once mid-track.

    .venv/bin/python benchmarks/imm_manoeuvre.py --runs 100 --filters imm+student-t:gate=4:init=5,\
ekf+student-t:gate=4:init=5 --motions cv,turn60,turn30

The encounter is issue 19's (presets ``manoeuvre_cv``, ``manoeuvre60``, ``manoeuvre30``: 120
scans at 40 s, ownship legs before and after the target's one turn at 2400 s; ``turnA``
turns the same target by any signed angle A at 0.5 deg/s, e.g. ``turn-60`` to port).  Per
cell: lost % (final error > 1 km) with its Wilson interval, final RMS and median with
bootstrap intervals, the bound (a finite- difference Fisher matrix of the two-leg constant-
velocity trajectory with the change time unknown: 7 parameters, the change time fitted so
that the final positions agree; 4 parameters without a turn; plus the information of the
filters' prior of eq. 13 on the first scan's state, as the project's bounds), NEES mean and
median over the last 30 scans, and for a filter that detects legs: the runs that declared a
leg change, the delay of the first one after the turn's start (scans, median and quartiles)
and the false leg changes (declared before the turn, or at all on ``cv``) per 10 h of track.
``--imm KEY=VALUE,...`` overrides the IMM's options (``IMMOptions`` fields) for every IMM
cell.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from typing import Any

import numpy as np

from ppf_tma.core.arrays import FloatArray, IntArray
from ppf_tma.core.batch_runs import RunBatch, simulate_batch, track_batch
from ppf_tma.core.filters import BearingFilter, IMMOptions, make_filter, prior_moments
from ppf_tma.core.metrics import position_error
from ppf_tma.core.presets import load_scenario
from ppf_tma.core.runs import run_seed
from ppf_tma.core.scenario import Scenario, Turn
from ppf_tma.core.spelling import parse_spelling
from ppf_tma.core.statistics import bootstrap_interval, nees, wilson_interval

SCANS = 120
TURN_START_S = 2400.0
TURN_RATE_DEG_S = 0.5
NEES_SCANS = 30
THRESHOLD_M = 1000.0


def scenario(motion: str) -> Scenario:
    """The encounter with the target's motion: ``cv`` (preset ``manoeuvre_cv``), ``turn60``
    and ``turn30`` (presets ``manoeuvre60``, ``manoeuvre30``), or ``turnA`` for any signed
    angle A (the presets' target turning A degrees at 0.5 deg/s from 2400 s), ``turnA@R`` at
    R deg/s."""
    presets = {"cv": "manoeuvre_cv", "turn60": "manoeuvre60", "turn30": "manoeuvre30"}
    if motion in presets:
        return dataclasses.replace(load_scenario(presets[motion]), name=motion)
    base = load_scenario("manoeuvre_cv")
    angle_text, _, rate_text = motion.removeprefix("turn").partition("@")
    angle = float(angle_text)
    rate = float(rate_text) if rate_text else TURN_RATE_DEG_S
    turn = Turn(TURN_START_S, TURN_START_S + abs(angle) / rate, math.copysign(rate, angle))
    target = dataclasses.replace(base.target, turns=(turn,))
    return dataclasses.replace(base, name=motion, target=target)


def two_leg_bound(sc: Scenario, turned: bool) -> float:
    """The final RMS position bound of the two-leg trajectory (module docstring)."""
    times = sc.scan_times
    own = sc.ownship.state(times)
    truth = sc.target.state(times)
    end = times[-1]
    v1, v2 = truth[0, [1, 3]], truth[-1, [1, 3]]
    p0 = truth[0, [0, 2]]
    if turned:  # p_end = p0 + v1 tc + v2 (end - tc)
        d = truth[-1, [0, 2]] - p0 - v2 * end
        tc = float(np.dot(d, v1 - v2) / np.dot(v1 - v2, v1 - v2))
        theta = np.array([*p0, *v1, *v2, tc])
    else:
        theta = np.array([*p0, *v1])

    def positions(th: np.ndarray, t: np.ndarray) -> np.ndarray:
        if not turned:
            return th[None, 0:2] + th[None, 2:4] * t[:, None]
        before = np.minimum(t, th[6])[:, None]
        after = np.maximum(t - th[6], 0.0)[:, None]
        return th[None, 0:2] + th[None, 2:4] * before + th[None, 4:6] * after

    def bearings(th: np.ndarray) -> np.ndarray:
        p = positions(th, times)
        return np.arctan2(p[:, 0] - own[:, 0], p[:, 1] - own[:, 2])

    steps = np.array([1.0, 1.0, 1e-3, 1e-3, 1e-3, 1e-3, 0.5])[: theta.size]
    jac = np.empty((times.size, theta.size))
    grad = np.empty((2, theta.size))
    for i, h in enumerate(steps):
        up, down = theta.copy(), theta.copy()
        up[i] += h
        down[i] -= h
        diff = bearings(up) - bearings(down)
        jac[:, i] = np.arctan2(np.sin(diff), np.cos(diff)) / (2 * h)
        grad[:, i] = (positions(up, times[-1:])[0] - positions(down, times[-1:])[0]) / (2 * h)
    info = jac.T @ jac / sc.bearing_sigma_rad**2
    rel0 = truth[0] - own[0]  # the prior of eq. 13 on [x, vx, y, vy] at the first scan
    _, prior_cov = prior_moments(
        np.arctan2(rel0[None, 0], rel0[None, 2]), own[:1, [1, 3]], sc.prior
    )
    select = np.zeros((4, theta.size))
    select[[0, 2, 1, 3], [0, 1, 2, 3]] = 1.0  # theta's x0, y0, vx1, vy1
    info += select.T @ np.linalg.inv(prior_cov[0]) @ select
    cov = grad @ np.linalg.inv(info) @ grad.T
    return float(math.sqrt(np.trace(cov)))


def track_runs(
    flt: BearingFilter, sc: Scenario, batch: RunBatch, init_scans: int
) -> tuple[FloatArray, FloatArray, IntArray]:
    """A new *flt* over the batch's runs (:func:`~ppf_tma.core.batch_runs.track_batch`):
    every run's position error, NEES and leg index at every scan, each ``(runs, K)``.

    :param flt: a new filter of the batch's runs.
    :param sc: the scenario that made the batch.
    :param batch: the runs' bearings and truths.
    :param init_scans: the initiation's ``M``.
    """
    times = sc.scan_times
    ownship = sc.ownship.state(times)
    runs = batch.bearings.shape[0]
    errors = np.empty((runs, sc.scans))
    nees_values = np.empty((runs, sc.scans))
    legs = np.zeros((runs, sc.scans), dtype=np.int64)
    for k, est in track_batch(flt, batch, times, ownship, init_scans, True):
        errors[:, k] = position_error(est.state, batch.relative[:, k])
        assert est.covariance is not None  # asked for
        nees_values[:, k] = nees(est.state, est.covariance, batch.relative[:, k])
        legs[:, k] = flt.legs
    return errors, nees_values, legs


def run_cell(
    sc: Scenario, spelling: str, runs: int, seed: int, imm: dict[str, Any]
) -> dict[str, Any]:
    """One filter on one motion: errors, NEES and legs of every run and scan."""
    spec = parse_spelling(spelling).cell(0)
    config = spec.filter_config(sc)
    if spec.filter == "imm" and imm:
        config = dataclasses.replace(config, imm=dataclasses.replace(config.imm, **imm))
    batch = simulate_batch(sc, spec, seed, range(runs))
    rngs = [np.random.default_rng(run_seed(seed, r).filter) for r in range(runs)]
    flt: BearingFilter = make_filter(spec.filter, config, rngs)
    start = time.perf_counter()
    errors, nees_values, legs = track_runs(flt, sc, batch, spec.init_scans)
    seconds = time.perf_counter() - start
    return figures(sc, spelling, errors, nees_values, legs, seconds, seed)


def figures(
    sc: Scenario,
    spelling: str,
    errors: np.ndarray,
    nees_values: np.ndarray,
    legs: np.ndarray,
    seconds: float,
    seed: int,
) -> dict[str, Any]:
    """The cell's figures with their intervals (module docstring)."""
    runs = errors.shape[0]
    final = errors[:, -1]
    lost = int((final > THRESHOLD_M).sum())
    lo, hi = wilson_interval(lost, runs)
    rng = np.random.default_rng(seed)
    rms_ci = bootstrap_interval(final, lambda v: float(np.sqrt(np.mean(v**2))), rng)
    med_ci = bootstrap_interval(final, lambda v: float(np.median(v)), rng)
    turned = sc.name != "cv"
    bound = two_leg_bound(sc, turned)
    tail = nees_values[:, -NEES_SCANS:]
    out: dict[str, Any] = {
        "motion": sc.name,
        "filter": spelling,
        "runs": runs,
        "lost_pct": 100.0 * lost / runs,
        "lost_ci": [100.0 * lo, 100.0 * hi],
        "final_rms_m": float(np.sqrt(np.mean(final**2))),
        "final_rms_ci": list(rms_ci),
        "final_median_m": float(np.median(final)),
        "final_median_ci": list(med_ci),
        "bound_m": bound,
        "nees_mean": float(np.mean(tail)),
        "nees_median": float(np.median(tail)),
        "ms_per_run_step": 1e3 * seconds / (runs * sc.scans),
    }
    if legs.any() or spelling.startswith("imm"):
        out.update(leg_figures(sc, legs, turned))
    return out


def leg_figures(sc: Scenario, legs: np.ndarray, turned: bool) -> dict[str, Any]:
    """Leg changes: detection delay after the turn's start and false leg changes."""
    times = sc.scan_times
    change = np.diff(legs, axis=1, prepend=0) > 0  # (R, K) scans that declared a leg change
    hours = (times[-1] - times[0]) / 3600.0
    if not turned:
        false = int(change.sum())
        return {
            "false_legs": false,
            "false_per_10h": 10.0 * false / (hours * legs.shape[0]),
            "runs_with_false_leg": int(change.any(axis=1).sum()),
        }
    first_turn_scan = int(np.searchsorted(times, TURN_START_S))
    early = change[:, :first_turn_scan]
    late = change[:, first_turn_scan:]
    detected = late.any(axis=1)
    delays = np.argmax(late, axis=1)[detected].astype(float)
    early_hours = (times[first_turn_scan - 1] - times[0]) / 3600.0
    return {
        "detected_pct": 100.0 * float(detected.mean()),
        "delay_scans_median": float(np.median(delays)) if delays.size else math.nan,
        "delay_scans_quartiles": (
            [float(q) for q in np.percentile(delays, [25, 75])] if delays.size else []
        ),
        "false_legs_before_turn": int(early.sum()),
        "false_per_10h": 10.0 * float(early.sum()) / (early_hours * legs.shape[0]),
        "extra_legs_after_turn": int(np.maximum(late.sum(axis=1) - 1, 0).sum()),
    }


def row(cell: dict[str, Any]) -> str:
    """One line of the table."""
    text = (
        f"{cell['motion']:8s} {cell['filter']:32s} lost {cell['lost_pct']:5.1f} "
        f"[{cell['lost_ci'][0]:.1f}, {cell['lost_ci'][1]:.1f}]  "
        f"RMS {cell['final_rms_m']:6.0f} [{cell['final_rms_ci'][0]:.0f}, "
        f"{cell['final_rms_ci'][1]:.0f}] ({cell['final_rms_m'] / cell['bound_m']:.2f}x "
        f"{cell['bound_m']:.0f})  med {cell['final_median_m']:5.0f} "
        f"[{cell['final_median_ci'][0]:.0f}, {cell['final_median_ci'][1]:.0f}]  "
        f"NEES {cell['nees_mean']:7.2f} / {cell['nees_median']:5.2f}  "
        f"{cell['ms_per_run_step']:.3f} ms"
    )
    if "detected_pct" in cell:
        text += (
            f"  legs {cell['detected_pct']:.0f}% delay {cell['delay_scans_median']:.0f} "
            f"{cell['delay_scans_quartiles']} false/10h {cell['false_per_10h']:.2f} "
            f"extra {cell['extra_legs_after_turn']}"
        )
    elif "false_per_10h" in cell:
        text += f"  false legs {cell['false_legs']} ({cell['false_per_10h']:.2f} per 10 h)"
    return text


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=100)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument(
        "--filters",
        default="imm+student-t:gate=4:init=5,ekf+student-t:gate=4:init=5,ukf+huber:gate=4:init=5",
    )
    parser.add_argument("--motions", default="cv,turn60,turn30")
    parser.add_argument("--imm", default="", help="IMMOptions overrides, KEY=VALUE,...")
    parser.add_argument("--json", default="")
    args = parser.parse_args(argv)
    imm: dict[str, Any] = {}
    for item in filter(None, args.imm.split(",")):
        key, _, value = item.partition("=")
        kind = type(getattr(IMMOptions(), key))
        imm[key] = kind(value)
    cells = []
    for motion in args.motions.split(","):
        sc = scenario(motion)
        for spelling in args.filters.split(","):
            cell = run_cell(sc, spelling, args.runs, args.seed, imm)
            cells.append(cell)
            print(row(cell), flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"imm": imm, "seed": args.seed, "cells": cells}, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())

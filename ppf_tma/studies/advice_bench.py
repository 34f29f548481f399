"""``ppf-tma bench --advice``: the cost of one leg advice (:func:`ppf_tma.core.advice.advise`).

The contacts are the paper scenario's target rotated about the ownship (as the sim spreads
contacts), each with the Cramér-Rao covariance of its first 600 s as its solution; the
ownship holds 140 degrees until the advice at 600 s.  One advice scores every candidate leg
on every contact over the horizon (the paper's 40-s scans to its last scan, or a 1-Hz sonar
over 20 minutes, which the advice sums on a grid of at most 240 points).

The yardstick is the recursion of :mod:`ppf_tma.core.crlb` written as a careful user would
for this question: per contact and candidate, the information moved scan by scan
(``J <- F^-T J F^-1 + I h h^T``, ``F^-1`` built once per interval), then the range variance
``g^T J^-1 g`` at the end; the same ownship paths
(:func:`~ppf_tma.core.advice_legs.ownship_states`, built once), every scan (no thinning).
Its predicted sigmas are compared with the advice's (the largest relative difference is
printed: the thinning's, for a 1-Hz contact).  Times are the median and the 95th percentile
over the repeats, the two interleaved.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from ppf_tma.core.advice import advise
from ppf_tma.core.advice_legs import (
    CRITERIA,
    LegRequest,
    OwnshipNow,
    candidate_legs,
    ownship_states,
)
from ppf_tma.core.advice_scores import ContactSolution, prediction_times
from ppf_tma.core.crlb import information_matrices
from ppf_tma.core.models import transition_matrix
from ppf_tma.core.presets import load_scenario
from ppf_tma.core.scenario import Scenario

AT_S = 600.0
"""When the bench's advice is asked, s."""


def _contacts(
    start: Scenario, count: int, interval_s: float
) -> tuple[list[ContactSolution], OwnshipNow]:
    """*count* contacts (the paper's target rotated by 40 degrees each) and the ownship."""
    times = start.scan_times[start.scan_times <= AT_S]
    own_path = start.ownship
    own_times = own_path.state(times)
    out = []
    for i in range(count):
        a = math.radians(40.0 * i)
        rot = np.array([[math.cos(a), math.sin(a)], [-math.sin(a), math.cos(a)]])
        truth = start.target.state(times)
        pos = truth[:, [0, 2]] @ rot.T
        vel = truth[:, [1, 3]] @ rot.T
        target = np.stack([pos[:, 0], vel[:, 0], pos[:, 1], vel[:, 1]], axis=-1)
        info = information_matrices(
            times, target - own_times, own_times[0, [1, 3]], start.noise(), start.prior
        )
        out.append(
            ContactSolution(
                f"c{i}",
                float(times[-1]),
                target[-1],
                np.linalg.inv(info[-1]),
                interval_s,
                1.0 / start.bearing_sigma_rad**2,
            )
        )
    return out, OwnshipNow(AT_S, own_path.state(np.array([AT_S]))[0])


def yardstick(
    solutions: Sequence[ContactSolution], ownship: OwnshipNow, request: LegRequest
) -> np.ndarray:
    """Each leg's worst predicted range sigma by the scan-by-scan recursion (module doc).

    :param solutions: the contacts.
    :param ownship: the ownship now.
    :param request: the grid and the horizon.
    :returns: ``(C,)`` metres, in the grid's order.
    """
    legs = candidate_legs(ownship, request)
    end = ownship.time_s + request.start_delay_s + request.horizon_s
    worst = np.zeros(len(legs))
    for sol in solutions:
        dt = sol.scan_interval_s
        first = math.floor((ownship.time_s - sol.time_s) / dt) + 1
        last = math.floor((end - sol.time_s) / dt + 1e-9)
        times = sol.time_s + dt * np.arange(first, last + 1)
        paths = ownship_states(ownship, legs, np.append(times, end))
        f_inv = {}
        for c in range(len(legs)):
            j = np.linalg.inv(sol.covariance)
            x = np.array(sol.state, dtype=np.float64)
            t_prev = sol.time_s
            for k, t in enumerate(times):
                step = float(t - t_prev)
                if step not in f_inv:
                    f_inv[step] = np.linalg.inv(transition_matrix(step))
                x = transition_matrix(step) @ x
                j = f_inv[step].T @ j @ f_inv[step]
                rel = x - paths[c, k]
                r2 = rel[0] ** 2 + rel[2] ** 2
                h = np.array([rel[2] / r2, 0.0, -rel[0] / r2, 0.0])
                j += sol.bearing_information * np.outer(h, h)
                t_prev = float(t)
            span = end - t_prev
            x_end = transition_matrix(span) @ x if span > 0 else x
            j_end = (
                np.linalg.inv(transition_matrix(span)).T
                @ j
                @ np.linalg.inv(transition_matrix(span))
                if span > 0
                else j
            )
            rel = x_end - paths[c, -1]
            r = math.hypot(rel[0], rel[2])
            g = np.array([rel[0] / r, 0.0, rel[2] / r, 0.0])
            worst[c] = max(worst[c], math.sqrt(g @ np.linalg.solve(j_end, g)))
    return worst


def run_advice_bench(
    contacts: Sequence[int] = (1, 3, 10),
    courses: Sequence[int] = (12, 36),
    repeats: int = 25,
    criterion: str = CRITERIA[0],
) -> list[dict[str, Any]]:
    """Time the advice against the yardstick (module doc).

    :param contacts: contact counts.
    :param courses: grid sizes.
    :param repeats: timed repeats of each.
    :param criterion: the advice's criterion (its own hypotheses); the predicted sigmas are
        compared with the yardstick's when it scores the solution alone (else NaN).
    :returns: one row per case.
    """
    paper = load_scenario("paper")
    start = replace(paper, ownship=replace(paper.ownship, turns=()))
    rows = []
    for interval, horizon in ((40.0, 1320.0), (1.0, 1200.0)):
        for n in contacts:
            solutions, own = _contacts(start, n, interval)
            for grid in courses:
                request = LegRequest(horizon_s=horizon, courses=grid, criterion=criterion)
                advice_s: list[float] = []
                advice_cpu_s: list[float] = []
                yard_s: list[float] = []
                for _ in range(repeats):
                    tick, cpu = time.perf_counter(), time.process_time()
                    advice = advise(solutions, own, request)
                    advice_s.append(time.perf_counter() - tick)
                    advice_cpu_s.append(time.process_time() - cpu)
                    if not yard_s or (len(yard_s) < 3 and sum(yard_s) < 1.0):  # it is slow
                        tick = time.perf_counter()
                        expected = yardstick(solutions, own, request)
                        yard_s.append(time.perf_counter() - tick)
                legs = candidate_legs(own, request)
                predicted = np.array(
                    [
                        next(c.range_sigma_m for c in advice.candidates if c.leg == leg)
                        for leg in legs
                    ]
                )
                scans, _ = prediction_times(solutions[0], own.time_s, own.time_s + horizon)
                rows.append(
                    {
                        "scan_interval_s": interval,
                        "horizon_s": horizon,
                        "contacts": n,
                        "courses": grid,
                        "points_per_contact": int(scans.size),
                        "advice_ms_median": 1e3 * float(np.median(advice_s)),
                        "advice_ms_p95": 1e3 * float(np.percentile(advice_s, 95)),
                        "advice_cpu_ms_median": 1e3 * float(np.median(advice_cpu_s)),
                        "yardstick_ms_median": 1e3 * float(np.median(yard_s)),
                        "criterion": criterion,
                        "max_relative_difference": (
                            float(np.max(np.abs(predicted - expected) / expected))
                            if request.hypothesis_count == 1
                            else math.nan
                        ),
                    }
                )
    return rows


def advice_bench_table(rows: Sequence[dict[str, Any]]) -> str:
    """The rows as a text table.

    :param rows: :func:`run_advice_bench`'s rows.
    """
    lines = [
        f"{'scan s':>6} {'contacts':>8} {'courses':>7} {'points':>6} {'advice ms p50':>13} "
        f"{'p95':>7} {'CPU ms p50':>10} {'yardstick ms':>12} {'speed-up':>8} "
        f"{'max rel. diff':>13}"
    ]
    for r in rows:
        lines.append(
            f"{r['scan_interval_s']:6g} {r['contacts']:8d} {r['courses']:7d} "
            f"{r['points_per_contact']:6d} {r['advice_ms_median']:13.2f} "
            f"{r['advice_ms_p95']:7.2f} {r['advice_cpu_ms_median']:10.2f} "
            f"{r['yardstick_ms_median']:12.1f} "
            f"{r['yardstick_ms_median'] / r['advice_ms_median']:7.0f}x "
            f"{r['max_relative_difference']:13.1e}"
        )
    return "\n".join(lines)

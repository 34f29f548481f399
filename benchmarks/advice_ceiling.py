"""How well can a Fisher-information criterion rank the legs at all?  The leg-advice study's
starts scored by the whole track's information on the true state.

    .venv/bin/python benchmarks/advice_ceiling.py [--results docs/advice/results.json]

For every start of ``ppf-tma advise-study`` (the geometries are drawn again from their seed,
so ``--results`` must be a default-seed run with as many geometries) each candidate leg is
scored by the range sigma at the last scan that the bearings of the *whole* track (from the
first scan, the ownship holding its first leg until the advice, then the leg) give about the
*true* state at the advice's time, with no prior and the bearings' Gaussian sigma: the
Cramér-Rao bound of a constant-velocity contact, i.e. the best a Fisher criterion could know
(no solution error, no covariance of the tracker's).  Against the final RMS flown
(``results.json``): Spearman's rank correlation over the legs, the flown RMS of the leg that
bound picks over the best's, and the median over the legs of the flown RMS over the bound
(below 1: the tracker beats the bearings' bound, with information the bearings do not carry:
its priors).
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import spearmanr

from ppf_tma.core.advice_legs import LegRequest, candidate_legs, leg_ownship
from ppf_tma.core.advice_scores import leg_information
from ppf_tma.core.arrays import FloatArray
from ppf_tma.core.filters.mle_cost import RangePrior, range_prior_terms
from ppf_tma.core.scenario import Scenario
from ppf_tma.studies.advice_study import BEST_FACTOR, MEDIAN_FACTOR, study_starts
from ppf_tma.studies.advice_trials import start_ownship_at


def prior_information(start: Scenario, at_s: float) -> FloatArray:
    """The information of the tracker's prior (eq. 13 without its bearing:
    :class:`~ppf_tma.core.filters.config.PriorConfig`'s range at the first scan and each
    velocity component) about the state at *at_s*, ``(4, 4)``, at the truth."""
    prior = start.prior
    t0 = float(start.scan_times[0])
    back = t0 - at_s
    truth0 = start.target.state(np.array([t0]))[0]
    own0 = start.ownship.state(np.array([t0]))[0]
    east, north = truth0[0] - own0[0], truth0[2] - own0[2]
    r = float(np.hypot(east, north))
    ux, uy = east / r, north / r
    grad = np.array([ux, ux * back, uy, uy * back])  # d range(t0) / d state(at_s)
    info = np.outer(grad, grad) / prior.range_sigma_m**2
    info[1, 1] += 1.0 / prior.velocity_sigma_mps**2
    info[3, 3] += 1.0 / prior.velocity_sigma_mps**2
    return info


def prior_map_error_m(start: Scenario, at_s: float) -> float:
    """The position error at *at_s* of the tracker's prior alone (the `mle` cost's range and
    velocity prior, :func:`~ppf_tma.core.filters.mle_cost.range_prior_terms`) along the one
    family of solutions that bearings from a straight ownship leg cannot tell apart (the true
    relative state scaled by ``k``): where it is small, the prior happens to sit on the truth
    and a leg that adds little information keeps that lucky solution, m."""
    times = start.scan_times
    rel = start.target.state(np.array([at_s]))[0] - start.ownship.state(np.array([at_s]))[0]
    own_at = start.ownship.state(np.array([at_s]))[0]
    own0 = start.ownship.state(times[:1])[0]
    p = start.prior
    prior = RangePrior(
        float(times[0]) - at_s,
        np.array([own0[0]]),
        np.array([own0[2]]),
        p.range_m,
        p.range_sigma_m,
        p.velocity_sigma_mps,
    )
    scales = np.linspace(0.2, 3.0, 2801)
    costs = range_prior_terms(prior, scales[:, None] * rel + own_at)[0]
    k = float(scales[int(np.argmin(costs))])
    return abs(k - 1.0) * float(np.hypot(rel[0], rel[2]))


def track_bound_sigmas(start: Scenario, at_s: float, with_prior: bool = False) -> list[float]:
    """Per candidate leg (the study's grid and order), the whole track's range-sigma bound
    at the last scan about the true state at *at_s* (module doc), m.

    :param with_prior: add the tracker's prior information (:func:`prior_information`).
    """
    times = start.scan_times
    own_at = start_ownship_at(start, at_s)
    request = replace(LegRequest(), horizon_s=float(times[-1]) - at_s, start_delay_s=0.0)
    legs = candidate_legs(own_at, request)
    truth = start.target.state(np.array([at_s]))[0]
    own = np.stack([leg_ownship(start.ownship, leg).state(times) for leg in legs])
    info, _ = leg_information(truth[None], at_s, own, times, 1.0 / start.bearing_sigma_rad**2)
    if with_prior:
        info = info + prior_information(start, at_s)
    span = float(times[-1]) - at_s
    sigmas = []
    for c in range(len(legs)):
        east = truth[0] + truth[1] * span - own[c, -1, 0]
        north = truth[2] + truth[3] * span - own[c, -1, 2]
        r = float(np.hypot(east, north))
        grad = np.array([east / r, east / r * span, north / r, north / r * span])
        sigmas.append(float(np.sqrt(grad @ np.linalg.solve(info[0, c], grad))))
    return sigmas


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--results", type=Path, default=Path("docs/advice/results.json"))
    parser.add_argument(
        "--with-prior",
        action="store_true",
        help="add the tracker's range and velocity prior to the bearings' information",
    )
    args = parser.parse_args()
    results: dict[str, Any] = json.loads(args.results.read_text())
    records = [results["paper"], *results["starts"]]
    starts = study_starts(results["geometries"])
    print(
        "start        motion  rho(bound)  rho(advice)  bound's pick / best  RMS / bound  "
        "prior MAP error  error at advice"
    )
    picks, both = [], []
    for (start, at_s), record in zip(starts, records, strict=True):
        if abs(at_s - record["at_s"]) > 1e-6:
            raise SystemExit(f"{record['name']}: not the results' start (another seed?)")
        bound = track_bound_sigmas(start, at_s, args.with_prior)
        flown = [leg["final_rms_m"] for leg in record["legs"]]
        advice = [leg["predicted_range_sigma_m_median"] for leg in record["legs"]]
        picked = flown[int(np.argmin(bound))]
        pick = picked / min(flown)
        picks.append(pick)
        both.append(pick <= BEST_FACTOR and picked <= MEDIAN_FACTOR * float(np.median(flown)))
        print(
            f"{record['name']:12} {record['target_motion']:6} {spearmanr(bound, flown)[0]:+10.2f} "
            f"{spearmanr(advice, flown)[0]:+12.2f} {pick:20.2f} "
            f"{float(np.median(np.divide(flown, bound))):12.2f} "
            f"{prior_map_error_m(start, at_s):14.0f} m "
            f"{record['error_at_advice_m_median']:13.0f} m"
        )
    within = sum(p <= BEST_FACTOR for p in picks[1:])
    print(
        f"geometries on which the bound's pick is within {BEST_FACTOR:g} x the best: "
        f"{within} of {len(picks) - 1}; both goals: {sum(both[1:])} of {len(both) - 1} "
        f"(the paper's start: {'both' if both[0] else 'not both'})"
    )


if __name__ == "__main__":
    main()

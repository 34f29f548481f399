"""Error of the prior's centre when the first bearing is not kept: a measurement, not a test.

``.venv/bin/python benchmarks/init_centre.py`` compares, over the runs whose first bearing is
rejected (5 % spurious bearings) or missing (``late``), two centres at the first scan's time,
both built on the first kept bearing alone (the prior's bearing; every other kept bearing is
an update, so none is counted twice): that bearing as it is (``near``) and carried back by
the bearing rate the filter's prior expects (``carried``, what
:func:`ppf_tma.core.initiation.initiate` uses).  Degrees, on the paper scenario (2000 runs)
and on 40 random geometries of the study's distribution (300 runs each).
"""

from __future__ import annotations

import numpy as np

from ppf_tma.core.batch_runs import simulate_batch
from ppf_tma.core.cells import CellSpec
from ppf_tma.core.geometries import draw_geometries
from ppf_tma.core.initiation import RatePrior, initiation_consensus
from ppf_tma.core.models import bearing_of, wrap_angle
from ppf_tma.core.presets import load_scenario
from ppf_tma.core.scenario import Scenario

KINDS = ("near", "carried")


def centre_errors(scenario: Scenario, runs: int, m: int, late: bool) -> dict[str, np.ndarray]:
    """Each centre's error, degrees, over the runs whose first bearing is not kept."""
    batch = simulate_batch(scenario, CellSpec("ekf", 0, outlier_fraction=0.05), 1, range(runs))
    detected = batch.detected.copy()
    if late:
        detected[:, 0] = False
    times, sigma = scenario.scan_times, scenario.bearing_sigma_rad
    own = np.tile(scenario.ownship.state(times[:1])[0][[1, 3]], (runs, 1))
    rate = RatePrior(own, scenario.prior)
    near = initiation_consensus(batch.bearings, times, sigma, m, detected)
    carried = initiation_consensus(batch.bearings, times, sigma, m, detected, rate_prior=rate)
    first_kept = (detected & ~near.rejected)[:, 0]
    truth = bearing_of(batch.relative[:, 0])
    centres = {"near": near.centre_rad, "carried": carried.centre_rad}
    return {k: np.degrees(wrap_angle(c - truth))[~first_kept] for k, c in centres.items()}


def summary(errors: list[np.ndarray]) -> str:
    """RMS (errors clipped at 10 degrees) and the share beyond 2 and 4 degrees."""
    e = np.abs(np.concatenate(errors))
    rms = float(np.sqrt(np.mean(np.minimum(e, 10.0) ** 2)))
    return f"rms {rms:.2f}, > 2°: {100 * np.mean(e > 2):.1f} %, > 4°: {100 * np.mean(e > 4):.1f} %"


def main() -> None:
    """Print one line per centre, window and condition."""
    paper = load_scenario("paper")
    geometries = draw_geometries(40, None)
    for late in (False, True):
        for m in (3, 5):
            on_paper = centre_errors(paper, 2000, m, late)
            others = [centre_errors(g, 300, m, late) for g in geometries]
            print(f"{'late' if late else 'first rejected'}, M = {m}")
            for kind in KINDS:
                print(
                    f"  {kind:5} paper: {summary([on_paper[kind]])} | "
                    f"geometries: {summary([o[kind] for o in others])}"
                )


if __name__ == "__main__":
    main()

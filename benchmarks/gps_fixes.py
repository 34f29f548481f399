"""A GPS-only ownship against odometry: the same scenarios tracked from exact and noisy fixes.

    .venv/bin/python benchmarks/gps_fixes.py --seeds 10 --noise 0,3,10

Per seed of the paper scenario, the shipped tracker (``mle+student-t``) runs through the
node's feed (:class:`~ppf_tma.interface.feed.TrackerFeed`) on the sim's messages
(:func:`ppf_tma.bag.simbag.sim_messages`): once on its odometry, then on its fixes only
(``datum 43.0, 5.9``, ``publish_odometry false``) with Gaussian receiver noise of each
``--noise`` sigma (metres per axis, added in the local ENU frame and converted back to WGS84
with pymap3d; 0: exact fixes).  It prints each run's final position error and, over the
seeds, the median final error per ownship source and the mean absolute difference of the
final error from the odometry run's.  A ``--seed-noise`` seeds the receiver noise.
"""

from __future__ import annotations

import argparse
import math
from types import SimpleNamespace
from typing import Any

import numpy as np

from ppf_tma.bag.simbag import sim_messages
from ppf_tma.core.datum import GeoPoint
from ppf_tma.core.sim_config import SimConfig
from ppf_tma.core.simulation import TruthEvent, sim_events
from ppf_tma.core.tracking import Tracker, TrackOutput
from ppf_tma.interface.feed import TrackerFeed
from ppf_tma.interface.feed_inputs import WorldFrame
from ppf_tma.interface.geodesy import LocalFrame
from ppf_tma.interface.params import tracker_settings

DATUM = GeoPoint(43.0, 5.9)


def _ns(fields: Any) -> Any:
    if isinstance(fields, dict):
        return SimpleNamespace(**{k: _ns(v) for k, v in fields.items()})
    return fields


def final_error_m(config: SimConfig, noise_m: float, rng: np.random.Generator) -> float:
    """The final position error of the shipped tracker on *config*'s messages, m."""
    settings, _ = tracker_settings({})
    outputs: list[TrackOutput] = []
    feed = TrackerFeed(
        Tracker(settings), outputs.append, lambda *a: None, frame=WorldFrame(), datum=DATUM
    )
    local = LocalFrame(DATUM)
    for topic, _, stamp_s, fields in sim_messages(config, clock=False):
        if topic == "/ownship/odom":
            feed.odometry(_ns(fields))
        elif topic == "/ownship/fix":
            if noise_m > 0.0:
                east, north, _ = local.enu(fields["latitude"], fields["longitude"], 0.0)
                east, north = east + rng.normal(0.0, noise_m), north + rng.normal(0.0, noise_m)
                fields["latitude"], fields["longitude"], _ = local.geodetic(east, north)
            feed.fix(_ns(fields))
        elif topic == "/bearing":
            feed.bearing(_ns(fields), stamp_s)
    feed.flush(None)
    truth = [e for e in sim_events(config) if isinstance(e, TruthEvent)][-1]
    last = outputs[-1]
    return math.hypot(last.state[0] - truth.state[0], last.state[2] - truth.state[2])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--noise", default="0,3,10", help="receiver sigmas, m per axis")
    parser.add_argument("--seed-noise", type=int, default=1)
    args = parser.parse_args()
    noises = [float(n) for n in args.noise.split(",")]
    rng = np.random.default_rng(args.seed_noise)
    rows = []
    for seed in range(args.seeds):
        row = [final_error_m(SimConfig(seed=seed), 0.0, rng)]
        gps = SimConfig(seed=seed, datum=DATUM.spelled(), publish_odometry=False)
        row += [final_error_m(gps, noise, rng) for noise in noises]
        rows.append(row)
        print(
            f"seed {seed}: final error m, odometry {row[0]:.1f}; fixes "
            + ", ".join(f"{n:g} m {e:.1f}" for n, e in zip(noises, row[1:], strict=True)),
            flush=True,
        )
    table = np.array(rows)
    medians = np.median(table, axis=0)
    diffs = np.mean(np.abs(table[:, 1:] - table[:, :1]), axis=0)
    print(f"median final error over {args.seeds} seeds: odometry {medians[0]:.0f} m")
    for noise, median, diff in zip(noises, medians[1:], diffs, strict=True):
        print(
            f"  fixes, noise {noise:g} m: median {median:.0f} m, mean |final error - "
            f"odometry's| {diff:.2g} m"
        )


if __name__ == "__main__":
    main()

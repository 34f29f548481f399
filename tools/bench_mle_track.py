"""Per-bearing processing time of the core tracker on a long track (the ``mle`` budget).

``python tools/bench_mle_track.py [--hours 2] [--rate 1] [--filter mle] [--window 300]
[--likelihood gaussian]`` drives :class:`~ppf_tma.core.tracking.Tracker` (what the ``tracker``
node and ``bag track`` call) with one contact: a target at constant velocity 10 km away, an
ownship zig-zagging (a 60-degree turn every 20 minutes), 1-degree Gaussian bearings at
``--rate`` Hz and odometry with every bearing.  It times every ``process_bearing`` call and
prints p50, p90, p99 and the maximum in ms, the window's length and the final position
error.  Run it beside ``--filter ekf`` (a step of a few microseconds) to see what the
machine's load alone adds to the percentiles.  A measurement, not a test: the numbers depend
on the machine and its load.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from ppf_tma.core.filters.mle import MaximumLikelihoodFilter
from ppf_tma.core.models import KNOT_MPS
from ppf_tma.core.scenario import Ownship, Target, Turn
from ppf_tma.core.tracking import BearingInput, OdometrySample, Tracker, TrackerConfig


def zigzag(hours: float) -> Ownship:
    """5 kn, course 140 degrees, a 60-degree turn (port and starboard in turn) every 20 min."""
    turns = []
    t, sign = 600.0, -1.0
    while t < hours * 3600.0:
        turns.append(Turn(t, t + 120.0, sign * 0.5))
        t, sign = t + 1200.0, -sign
    return Ownship(0.0, 0.0, 5.0, 140.0, tuple(turns))


def main() -> None:
    """Run the track, print the timing percentiles."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--hours", type=float, default=2.0)
    parser.add_argument("--rate", type=float, default=1.0, help="bearings per second")
    parser.add_argument("--filter", default="mle")
    parser.add_argument("--window", type=int, default=None, help="mle_window_scans")
    parser.add_argument("--restarts", type=int, default=None, help="mle_restarts")
    parser.add_argument("--likelihood", default="gaussian")
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    options: dict[str, object] = {"filter": args.filter, "likelihood": args.likelihood}
    if args.window is not None:
        options["mle_window_scans"] = args.window
    if args.restarts is not None:
        options["mle_restarts"] = args.restarts
    tracker = Tracker(TrackerConfig(**options))  # type: ignore[arg-type]
    own = zigzag(args.hours)
    target = Target(9840.0, 1700.0, 4.0, 220.0)
    times = np.arange(0.0, args.hours * 3600.0, 1.0 / args.rate)
    ownship, truth = own.state(times), target.state(times)
    rel = truth - ownship
    rng = np.random.default_rng(args.seed)
    bearings = np.arctan2(rel[:, 0], rel[:, 2]) + math.radians(1.0) * rng.standard_normal(
        times.shape
    )
    elapsed = np.empty(times.shape)
    error = math.nan
    for k, t in enumerate(times):
        o = ownship[k]
        heading = math.atan2(o[1], o[3])
        tracker.add_odometry(OdometrySample(float(t), (o[0], o[1], o[2], o[3]), heading))
        tick = time.perf_counter()
        results = tracker.process_bearing(BearingInput(float(t), "c1", float(bearings[k])))
        elapsed[k] = time.perf_counter() - tick
        state = getattr(results[0], "state", None) if results else None
        if state is not None:
            error = float(math.hypot(state[0] - truth[k, 0], state[2] - truth[k, 2]))
    flt = tracker.filter_of("c1")
    window = flt.window_scans if isinstance(flt, MaximumLikelihoodFilter) else 0
    ms = 1e3 * elapsed
    print(
        f"{args.filter} ({args.likelihood}), {times.size} bearings over {args.hours:g} h at "
        f"{args.rate:g} Hz, ownship {5.0 * KNOT_MPS:.2f} m/s: per bearing p50 "
        f"{np.percentile(ms, 50):.2f} ms, p90 {np.percentile(ms, 90):.2f} ms, p99 "
        f"{np.percentile(ms, 99):.2f} ms, max {ms.max():.2f} ms; window {window} scans; "
        f"final position error {error:.0f} m"
    )


if __name__ == "__main__":
    main()

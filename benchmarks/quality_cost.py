"""The solution quality's share of the tracker's CPU per bearing (docs/benchmarks.md, "The
shipped tracker with leg changes": "The solution quality made cheaper").

    .venv/bin/python benchmarks/quality_cost.py [--hours 1] [--filters default,ekf]

:class:`~ppf_tma.core.tracking.Tracker` with one contact on the long track of
``bench_mle_track.py`` (a target at constant velocity 10 km away, the ownship zig-zagging, 1 Hz,
1-degree Gaussian bearings): the whole run's CPU per bearing (``time.process_time``) and, by
a wrapper around :func:`ppf_tma.core.tracking.outputs.scan_quality`, the part of it the
solution quality takes.  ``PYTHONPATH=OTHER_TREE`` runs another source tree's code (the
before and after of a change, on one machine state).
"""

from __future__ import annotations

import argparse
import time
from typing import Any

from bench_mle_track import long_track, odometry_sample

import ppf_tma
from ppf_tma.core.tracking import BearingInput, Tracker, TrackerConfig
from ppf_tma.core.tracking import outputs as tracking_outputs


def measure(filter_name: str, hours: float) -> dict[str, Any]:
    """One track through one tracker: CPU per bearing, in the quality and in all."""
    config = TrackerConfig() if filter_name == "default" else TrackerConfig(filter=filter_name)
    tracker = Tracker(config)
    times, ownship, _, bearings = long_track(hours)
    original = tracking_outputs.scan_quality
    spent = [0.0]

    def timed(*args: Any, **kwargs: Any) -> Any:
        tick = time.process_time()
        try:
            return original(*args, **kwargs)
        finally:
            spent[0] += time.process_time() - tick

    tracking_outputs.scan_quality = timed
    try:
        start = time.process_time()
        for k in range(times.size):
            tracker.add_odometry(odometry_sample(float(times[k]), ownship[k]))
            tracker.process_bearing(BearingInput(float(times[k]), "c1", float(bearings[k])))
        total = time.process_time() - start
    finally:
        tracking_outputs.scan_quality = original
    return {
        "filter": config.filter if filter_name != "default" else f"default ({config.filter})",
        "bearings": times.size,
        "cpu_ms_per_bearing": 1e3 * total / times.size,
        "quality_ms_per_bearing": 1e3 * spent[0] / times.size,
        "quality_share": spent[0] / total,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--hours", type=float, default=1.0, help="length of the track")
    parser.add_argument("--filters", default="default,ekf", help="comma-separated")
    args = parser.parse_args()
    print(f"ppf_tma from {ppf_tma.__file__}")
    print("filter                       bearings  CPU ms/bearing  quality ms/bearing  share")
    for name in args.filters.split(","):
        r = measure(name, args.hours)
        print(
            f"{r['filter']:28} {r['bearings']:8d} {r['cpu_ms_per_bearing']:15.3f} "
            f"{r['quality_ms_per_bearing']:19.3f} {100 * r['quality_share']:5.0f} %"
        )


if __name__ == "__main__":
    main()

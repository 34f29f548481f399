"""What ``track/markers`` costs per bearing: the trail update, the fields, the messages.

``python tools/bench_markers.py [--trail 100] [--calls 2000]`` times, on one estimate of the
sample bag ``bags/paper_gaussian`` (EKF), the per-bearing work of the tracker node:

* ``record``: the trail update, done for every estimate (also when nobody subscribes);
* ``markers``: the ``MarkerArray`` field dicts (only while ``track/markers`` is subscribed);
* ``rclpy``: filling the rclpy message from them (the node; skipped without ROS);
* ``rosbags``: building the rosbags message (``bag track --out``);

and ``bag track --out`` per scan (its three messages, written).  A measurement, not a test:
the numbers depend on the machine and its load.
"""

from __future__ import annotations

import argparse
import importlib.util
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from ppf_tma.bag import offline
from ppf_tma.bag.build import build_message
from ppf_tma.core.tracking import TrackerConfig
from ppf_tma.interface import topics
from ppf_tma.interface.markers import MarkerStyle, TacticalPicture

BAG = Path(__file__).resolve().parents[1] / "bags" / "paper_gaussian"


def per_call(fn: Callable[[], object], calls: int) -> float:
    """Seconds per call of *fn* (best of three rounds)."""
    best = float("inf")
    for _ in range(3):
        start = time.perf_counter()
        for _ in range(calls):
            fn()
        best = min(best, (time.perf_counter() - start) / calls)
    return best


def main() -> None:
    """Print the costs."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--trail", type=int, default=100, help="marker_trail_length")
    parser.add_argument("--calls", type=int, default=2000)
    args = parser.parse_args()
    run = offline.run_tracker(BAG, TrackerConfig(filter="ekf"), log=lambda _: None)
    output = run.scans[-1].output
    picture = TacticalPicture("map", MarkerStyle(trail_length=args.trail))
    for _ in range(args.trail):
        picture.record(output)
    fields = picture.markers(output)
    points = sum(len(m.get("points", [])) for m in fields["markers"])
    print(f"one contact, trail {args.trail}: {len(fields['markers'])} markers, {points} points")
    record_s = per_call(lambda: picture.record(output), args.calls)
    fields_s = per_call(lambda: picture.markers(output), args.calls)
    print(f"record (every estimate):  {1e6 * record_s:8.2f} us")
    print(f"markers (fields):         {1e3 * fields_s:8.3f} ms")
    if importlib.util.find_spec("visualization_msgs") is not None:
        from visualization_msgs.msg import MarkerArray

        from ppf_tma.ros.msgfill import build

        rclpy_s = per_call(lambda: build(MarkerArray, fields), args.calls // 4)
        print(f"rclpy MarkerArray (node): {1e3 * rclpy_s:8.3f} ms")
    bag_s = per_call(lambda: build_message(topics.MARKER_ARRAY_TYPE, fields), args.calls // 4)
    print(f"rosbags MarkerArray:      {1e3 * bag_s:8.3f} ms")
    scans = len(run.scans)
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        written = offline.write_track_bag(run, Path(tmp) / "out", "mcap", BAG)
        elapsed = time.perf_counter() - start
    print(
        f"bag track --out: {written} messages for {scans} scans, "
        f"{1e3 * elapsed / scans:.2f} ms per scan (estimate, odometry and markers)"
    )


if __name__ == "__main__":
    main()

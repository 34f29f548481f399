"""The ``tracker`` node with its main thread's CPU split by part, for
``bench_node_cpu.py --parts`` (docs/benchmarks.md, "The node's share of a bearing").

Run in the tracker executable's place (the same ``--ros-args``): wraps the runtime's
callbacks, the core's step and output, the publications and the message work with timers of
``time.thread_time`` (CPU of the executor's thread) and ``time.perf_counter`` (wall); each
``SIGUSR1`` appends a snapshot of the sums and call counts to the JSON list at
``$TRACKER_PARTS_OUT``.  The difference of two snapshots is the parts of the bearings between
them.  Each timer costs about a microsecond, so the parts of a cheap call read high.
"""

from __future__ import annotations

import collections
import functools
import json
import os
import signal
import sys
import time
from typing import Any

import rclpy.executors
import rclpy.publisher

from ppf_tma.core.filters import base
from ppf_tma.core.tracking import tracker
from ppf_tma.interface import feed, markers, messages
from ppf_tma.ros import msgcdr, msgfill, tracker_outputs, tracker_runtime
from ppf_tma.ros.tracker_node import main

CPU: collections.defaultdict[str, float] = collections.defaultdict(float)
WALL: collections.defaultdict[str, float] = collections.defaultdict(float)
CALLS: collections.Counter[str] = collections.Counter()
SNAPSHOTS: list[dict[str, Any]] = []

PARTS = [
    (rclpy.executors.SingleThreadedExecutor, "spin_once", "executor.spin_once"),
    (tracker_runtime.TrackerRuntime, "_work", "runtime._work"),
    (tracker_runtime.TrackerRuntime, "_take_pending", "runtime._take_pending"),
    (tracker_runtime.TrackerRuntime, "_odometry", "runtime._odometry"),
    (tracker_runtime.TrackerRuntime, "on_diagnostics_timer", "runtime.on_diagnostics_timer"),
    (feed.TrackerFeed, "enqueue", "feed.enqueue"),
    (feed.TrackerFeed, "_run", "feed._run"),
    (tracker.Tracker, "process_valid", "tracker.process_valid"),
    (base.BearingFilter, "step", "core: filter.step"),
    (tracker.Tracker, "_output", "core: tracker._output"),
    (tracker_outputs.TrackerOutputs, "estimate", "outputs.estimate"),
    (messages, "track_estimate_fields", "messages.track_estimate_fields"),
    (messages, "track_odometry_fields", "messages.track_odometry_fields"),
    (msgfill.Refill, "__call__", "msgfill.Refill"),
    (msgcdr.CdrEncoder, "__call__", "msgcdr.CdrEncoder"),
    (markers.TacticalPicture, "record", "picture.record"),
    (rclpy.publisher.Publisher, "publish", "Publisher.publish"),
]


def _timed(owner: Any, name: str, label: str) -> None:
    function = getattr(owner, name)

    @functools.wraps(function)
    def timed(*args: Any, **kwargs: Any) -> Any:
        cpu, wall = time.thread_time(), time.perf_counter()
        try:
            return function(*args, **kwargs)
        finally:
            CPU[label] += time.thread_time() - cpu
            WALL[label] += time.perf_counter() - wall
            CALLS[label] += 1

    setattr(owner, name, timed)


def _snapshot(*_: Any) -> None:
    SNAPSHOTS.append(
        {
            "thread_cpu_s": time.thread_time(),
            "process_cpu_s": time.process_time(),
            "cpu_s": dict(CPU),
            "wall_s": dict(WALL),
            "calls": dict(CALLS),
        }
    )
    path = os.environ.get("TRACKER_PARTS_OUT")
    if path:
        with open(path, "w") as out:
            json.dump(SNAPSHOTS, out)


def table(first: dict[str, Any], last: dict[str, Any]) -> list[str]:
    """The lines of the parts between two snapshots, ms per published estimate."""
    bearings = last["calls"].get("outputs.estimate", 0) - first["calls"].get("outputs.estimate", 0)
    if not bearings:
        return ["no estimate published between the snapshots"]
    per = 1e3 / bearings
    process_ms = per * (last["process_cpu_s"] - first["process_cpu_s"])
    thread_ms = per * (last["thread_cpu_s"] - first["thread_cpu_s"])
    lines = [
        f"{bearings} estimates; the process {process_ms:.3f} ms CPU each, its executor "
        f"thread {thread_ms:.3f}",
        "part                                  CPU ms   wall ms   calls per estimate",
    ]
    rows = []
    for label, cpu in last["cpu_s"].items():
        cpu_ms = per * (cpu - first["cpu_s"].get(label, 0.0))
        wall_ms = per * (last["wall_s"][label] - first["wall_s"].get(label, 0.0))
        calls = (last["calls"][label] - first["calls"].get(label, 0)) / bearings
        rows.append((cpu_ms, f"{label:36s} {cpu_ms:7.3f} {wall_ms:9.3f} {calls:9.2f}"))
    return lines + [row for _, row in sorted(rows, reverse=True)]


if __name__ == "__main__":
    for owner, name, label in PARTS:
        _timed(owner, name, label)
    signal.signal(signal.SIGUSR1, _snapshot)
    sys.argv[0] = "tracker"
    sys.exit(main())

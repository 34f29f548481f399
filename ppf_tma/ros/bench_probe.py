"""The load generator of ``ppf-tma ros-bench``: feeds a tracker over DDS, times its answers.

``python -m ppf_tma.ros.bench_probe latency --count 300 --rate 10`` publishes, per bearing,
the ownship odometry at the bearing's stamp and then the bearing, and measures the wall time
from publishing the bearing to receiving its ``track/estimate`` (same process, monotonic
clock).  ``capacity --contacts C --duration D`` publishes one bearing per contact per wall
second (evenly spread, odometry at 10 Hz) and reports how many estimates came back and how
late (``--warmup-s W`` first feeds every contact W seconds of bearings, untimed, so that its
filter's window is full); it also subscribes ``track/odom`` and ``track/particles``
(counted), so the tracker builds and publishes them as it would for RViz.  ``steady
--contacts C --warmup-s W --timed-s T`` feeds W scenario seconds of bearings in lock step,
says ``WARMED {json}``, then T more (every window full) for the tracker's CPU per bearing
(``benchmarks/bench_node_cpu.py`` reads it at the two lines).  Each prints one ``RESULT
{json}`` line.  Geometry: the paper preset, contact ``i``'s target rotated by
``i * 360 / C`` degrees (as :mod:`ppf_tma.core.simulation` does).
"""

from __future__ import annotations

import argparse
import functools
import math
import sys
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
import rclpy
from nav_msgs.msg import Odometry
from ppf_tma_msgs.msg import Bearing, TrackEstimate
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import PointCloud2

from ppf_tma.core.models import bearing_of, wrap_angle
from ppf_tma.core.sim_config import SimConfig
from ppf_tma.core.simulation import BearingEvent, OdometryEvent, Simulation
from ppf_tma.interface import messages, topics
from ppf_tma.interface.probe_lines import format_line
from ppf_tma.ros.msgfill import build
from ppf_tma.ros.shutdown import ignore_further_signals
from ppf_tma.ros.take import take_pending

STAMP0 = 1.0e9


class _Feeder:
    """Publishes odometry and bearings for *contacts* and times the estimates."""

    def __init__(self, contacts: int, all_outputs: bool = False) -> None:
        rclpy.init()
        self.node = rclpy.create_node("ppf_tma_bench_probe")
        qos = QoSProfile(depth=10_000, reliability=ReliabilityPolicy.RELIABLE)
        self.odom_pub = self.node.create_publisher(Odometry, topics.OWNSHIP_ODOM_TOPIC, qos)
        self.bearing_pub = self.node.create_publisher(Bearing, topics.BEARING_TOPIC, qos)
        self._subs = [
            (
                self.node.create_subscription(
                    TrackEstimate, topics.ESTIMATE_TOPIC, self._on_estimate, qos
                ),
                self._on_estimate,
            )
        ]
        self.outputs = {"odom": 0, "particles": 0}
        if all_outputs:  # a display client: best effort, it never slows the tracker down
            display = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)
            for cls, topic, what in (
                (Odometry, topics.TRACK_ODOM_TOPIC, "odom"),
                (PointCloud2, topics.PARTICLES_TOPIC, "particles"),
            ):
                counter = functools.partial(self._count, what)
                sub = self.node.create_subscription(cls, topic, counter, display)
                self._subs.append((sub, counter))
        ids = tuple(f"c{i}" for i in range(contacts))
        self.sim = Simulation(SimConfig(contacts=ids, contact_spread_deg=360.0 / contacts))
        self.ids = ids
        self.sent: dict[tuple[str, int], float] = {}
        self.latencies: list[float] = []
        self.received = 0

    def _count(self, what: str, msg: Any) -> None:
        self.outputs[what] += 1

    def _on_estimate(self, msg: Any) -> None:
        now = time.monotonic()
        key = (
            str(msg.contact_id),
            int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec),
        )
        sent = self.sent.pop(key, None)
        if sent is not None:
            self.latencies.append(now - sent)
            self.received += 1

    def wait_matched(self, timeout: float = 30.0) -> bool:
        """Spin until the tracker's subscriptions and estimate publisher are matched."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if (
                self.bearing_pub.get_subscription_count() > 0
                and self.odom_pub.get_subscription_count() > 0
                and self.node.count_publishers(topics.ESTIMATE_TOPIC) > 0
            ):
                self.spin_for(0.5)
                return True
            self.spin_for(0.05)
        return False

    def spin_for(self, seconds: float) -> None:
        """Serve callbacks for *seconds*, taking every waiting message at each turn."""
        end = time.monotonic() + seconds
        while True:
            left = end - time.monotonic()
            if left <= 0:
                return
            rclpy.spin_once(self.node, timeout_sec=min(left, 0.01))
            for sub, handle in self._subs:
                take_pending(sub, handle)

    def publish_odometry(self, scenario_t: float) -> float:
        """Publish the ownship at scenario time *scenario_t*; return the stamp."""
        own = self.sim.scenario.ownship.state(scenario_t)
        stamp = STAMP0 + scenario_t
        heading = float(wrap_angle(math.atan2(own[1], own[3])))
        event = OdometryEvent(stamp, (own[0], own[1], own[2], own[3]), heading)
        self.odom_pub.publish(build(Odometry, messages.sim_odometry_fields(event, "map", "b")))
        return stamp

    def publish_bearing(self, index: int, scenario_t: float) -> None:
        """Publish contact *index*'s noise-free bearing at scenario time *scenario_t*."""
        cid = self.ids[index]
        rel = self.sim.targets[cid].state(scenario_t) - self.sim.scenario.ownship.state(scenario_t)
        stamp = STAMP0 + scenario_t
        event = BearingEvent(stamp, cid, float(bearing_of(rel)), 0.0, 0)
        msg = build(Bearing, messages.bearing_fields(event, "b"))
        ns = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
        self.sent[(cid, ns)] = time.monotonic()
        self.bearing_pub.publish(msg)

    def close(self) -> None:
        """Destroy the node and shut rclpy down."""
        ignore_further_signals()
        self.node.destroy_node()
        rclpy.try_shutdown()


def _stats(latencies: Sequence[float]) -> dict[str, float | None]:
    if not latencies:
        return {"median_ms": None, "p99_ms": None, "max_ms": None}
    arr = 1e3 * np.asarray(latencies)
    return {
        "median_ms": float(np.median(arr)),
        "p99_ms": float(np.percentile(arr, 99)),
        "max_ms": float(arr.max()),
    }


def latency(count: int, rate_hz: float, warmup: int) -> dict[str, Any]:
    """Bearing-in to estimate-out latency of one contact at *rate_hz* bearings per second.

    :param count: bearings timed (after *warmup* untimed ones).
    :param rate_hz: bearings per wall second.
    :param warmup: first bearings not timed (the filter's creation).
    """
    feeder = _Feeder(1)
    try:
        if not feeder.wait_matched():
            return {"error": "tracker not discovered"}
        for k in range(warmup + count):
            t = 1.0 * k
            feeder.publish_odometry(t)
            feeder.publish_bearing(0, t)
            if k == warmup - 1:
                feeder.spin_for(1.0 / rate_hz)
                feeder.latencies.clear()
                feeder.received = 0
                continue
            feeder.spin_for(1.0 / rate_hz)
        feeder.spin_for(2.0)
        return {"sent": count, "received": feeder.received, **_stats(feeder.latencies)}
    finally:
        feeder.close()


WARMUP_STALL_S = 10.0
"""Wall seconds without a new answer after which :func:`warm_up` counts the unanswered
bearings beyond its allowance as lost and goes on."""


def warm_up(
    feeder: _Feeder, contacts: int, warmup_s: int, timeout_s: float, first_s: int | None = None
) -> tuple[float, int]:
    """Fill every contact's history: one bearing per contact per scenario second over the
    *warmup_s* seconds before scenario time 0 (or from *first_s* on), odometry at each
    second, in lock step with the tracker (a second's bearings go out once at most two
    seconds' worth are unanswered).  Not timed.  A bearing the tracker never answers (dropped
    on the way, or by its queues) would hold the lock step to the timeout: once no answer has
    come for :data:`WARMUP_STALL_S`, the unanswered beyond the allowance are counted lost and
    the warm-up goes on.

    :param feeder: the feeder.
    :param contacts: number of contacts.
    :param warmup_s: scenario seconds (bearings per contact).
    :param timeout_s: most wall seconds.
    :param first_s: the first scenario second (None: ``-warmup_s``).
    :returns: the wall seconds it took and the bearings counted lost.
    """
    start = time.monotonic()
    sent = lost = 0

    def wait_until(allowed: int, poll_s: float) -> int:
        """Spin until at most *allowed* bearings are unanswered (or the timeout); the lost."""
        seen, last = feeder.received, time.monotonic()
        while sent - lost - feeder.received > allowed and time.monotonic() - start < timeout_s:
            feeder.spin_for(poll_s)
            if feeder.received != seen:
                seen, last = feeder.received, time.monotonic()
            elif time.monotonic() - last >= WARMUP_STALL_S:
                return lost + (sent - lost - feeder.received - allowed)
        return lost

    first = -warmup_s if first_s is None else first_s
    for second in range(first, first + warmup_s):
        feeder.publish_odometry(float(second))
        for index in range(contacts):
            feeder.publish_bearing(index, float(second))
        sent += contacts
        lost = wait_until(2 * contacts, 0.01)
    lost = wait_until(0, 0.05)
    return time.monotonic() - start, lost


def capacity(
    contacts: int, duration_s: float, odom_hz: float = 10.0, warmup_s: int = 0
) -> dict[str, Any]:
    """Feed *contacts* contacts at one bearing per contact per second for *duration_s*.

    :param contacts: number of contacts.
    :param duration_s: wall seconds of load (after a one-second warm-up round).
    :param odom_hz: odometry rate.
    :param warmup_s: scenario seconds of bearings fed first, untimed (:func:`warm_up`): at
        least the filter's window, so that every contact's window is full when timed.
    """
    feeder = _Feeder(contacts, all_outputs=True)
    try:
        if not feeder.wait_matched():
            return {"error": "tracker not discovered"}
        warm_wall_s, warm_lost = warm_up(
            feeder, contacts, warmup_s, 60.0 + 0.05 * contacts * warmup_s
        )
        warm_answered = feeder.received
        feeder.latencies.clear()
        feeder.received = 0
        per_tick = contacts / odom_hz
        t0 = time.monotonic()
        sent = 0
        next_contact = 0
        tick = 0
        warm_ticks = int(odom_hz)  # the first second creates the filters; not timed
        total_ticks = warm_ticks + int(duration_s * odom_hz)
        carry = 0.0
        while tick < total_ticks:
            due = t0 + tick / odom_hz
            feeder.spin_for(max(0.0, due - time.monotonic()))
            scenario_t = tick / odom_hz
            feeder.publish_odometry(scenario_t)
            carry += per_tick
            n_now = int(carry)
            carry -= n_now
            for _ in range(n_now):
                feeder.publish_bearing(next_contact, scenario_t)
                next_contact = (next_contact + 1) % contacts
                sent += tick >= warm_ticks
            tick += 1
            if tick == warm_ticks:
                feeder.spin_for(1.0)
                feeder.latencies.clear()
                feeder.received = 0
                t0 += 1.0
        feeder.spin_for(5.0)
        return {
            "contacts": contacts,
            "duration_s": duration_s,
            "warmup_s": warmup_s,
            "warmup_wall_s": warm_wall_s,
            "warmup_answered": warm_answered,
            "warmup_lost": warm_lost,
            "sent": sent,
            "received": feeder.received,
            "odometry_received": feeder.outputs["odom"],
            "particle_clouds_received": feeder.outputs["particles"],
            **_stats(feeder.latencies),
        }
    finally:
        feeder.close()


def steady(contacts: int, warmup_s: int, timed_s: int) -> dict[str, Any]:
    """Full-window work in lock step, for the tracker's CPU per bearing: :func:`warm_up`
    over *warmup_s* scenario seconds, a ``WARMED {json}`` line once every bearing of it was
    answered, then *timed_s* more seconds the same way (every contact's window full, the
    tracker as busy as it can be without a queue) and the ``RESULT``.  Whoever started the
    tracker reads its CPU time at the two lines (``benchmarks/bench_node_cpu.py``).

    :param contacts: number of contacts.
    :param warmup_s: scenario seconds fed first (the window).
    :param timed_s: scenario seconds fed after the ``WARMED`` line.
    """
    feeder = _Feeder(contacts, all_outputs=True)
    try:
        if not feeder.wait_matched():
            return {"error": "tracker not discovered"}
        timeout_s = 60.0 + 0.05 * contacts * (warmup_s + timed_s)
        warm_wall_s, warm_lost = warm_up(feeder, contacts, warmup_s, timeout_s)
        warmed = {"warmup_wall_s": warm_wall_s, "warmup_lost": warm_lost}
        warmed["warmup_answered"] = feeder.received
        print(format_line("WARMED", warmed), flush=True)
        feeder.latencies.clear()
        feeder.received = 0
        wall_s, lost = warm_up(feeder, contacts, timed_s, timeout_s, first_s=0)
        return {
            "contacts": contacts,
            "warmup_s": warmup_s,
            "timed_s": timed_s,
            **warmed,
            "sent": contacts * timed_s,
            "received": feeder.received,
            "lost": lost,
            "wall_s": wall_s,
            "odometry_received": feeder.outputs["odom"],
        }
    finally:
        feeder.close()


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point (see the module doc).

    :param argv: arguments (default ``sys.argv[1:]``).
    """
    parser = argparse.ArgumentParser(prog="ppf_tma.ros.bench_probe", description=__doc__)
    sub = parser.add_subparsers(dest="mode", required=True)
    lat = sub.add_parser("latency")
    lat.add_argument("--count", type=int, default=300)
    lat.add_argument("--rate", type=float, default=10.0)
    lat.add_argument("--warmup", type=int, default=10)
    cap = sub.add_parser("capacity")
    cap.add_argument("--contacts", type=int, required=True)
    cap.add_argument("--duration", type=float, default=10.0)
    cap.add_argument("--warmup-s", type=int, default=0, help="scenario s fed first, untimed")
    std = sub.add_parser("steady")
    std.add_argument("--contacts", type=int, required=True)
    std.add_argument("--warmup-s", type=int, default=600)
    std.add_argument("--timed-s", type=int, default=300)
    args = parser.parse_args(argv)
    if args.mode == "latency":
        result = latency(args.count, args.rate, args.warmup)
    elif args.mode == "steady":
        result = steady(args.contacts, args.warmup_s, args.timed_s)
    else:
        result = capacity(args.contacts, args.duration, warmup_s=args.warmup_s)
    print(format_line("RESULT", result), flush=True)
    return 0 if "error" not in result else 1


if __name__ == "__main__":
    sys.exit(main())

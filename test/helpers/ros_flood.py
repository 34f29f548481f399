"""Child process of the hardening tests: feeds a tracker floods and listens to its answers.

``python ros_flood.py MODE [options]`` publishes ownship odometry at 10 Hz (stamp = wall time
since start + ``STAMP0``) and, per mode, bearings whose stamps trail the odometry by 0.2 s
(noise-free bearings of the paper scenario's target, contact ``i`` rotated by 40 i degrees):

* ``load --contacts C --rate R --duration D``: C contacts at R bearings/s each, until SIGINT
  or D seconds (the busy background of the signal test);
* ``storm --rate 2000 --victim-rate 1 --duration D``: contact ``storm`` at 2000/s and contact
  ``victim`` at 1/s; prints ``RESULT {"victim_sent", "victim_estimates", "storm_sent",
  "storm_estimates", "diagnostics": [the last /diagnostics statuses during the storm],
  "diagnostics_after": [those 3 s after it]}``;
* ``ids --count N --size BYTES``: N bearings with distinct ids of BYTES characters full of
  quotes, then ``RESULT {"sent"}``;
* ``junk --count N``: N bearings with distinct short ids containing quotes (each a new
  contact), then bearings of contact ``real``; ``RESULT {"junk_sent", "real_sent",
  "real_estimates"}``.

Prints ``READY`` once matched with a tracker.  Stops by itself after its work.
"""

from __future__ import annotations

import argparse
import json
import math
import signal
import sys
import time
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from ppf_tma_msgs.msg import Bearing, TrackEstimate
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from ppf_tma.core.models import bearing_of, wrap_angle
from ppf_tma.core.sim_config import SimConfig
from ppf_tma.core.simulation import BearingEvent, OdometryEvent, Simulation
from ppf_tma.interface import messages
from ppf_tma.ros.msgfill import build

STAMP0 = 1.6e9
LAG_S = 0.2


class Flood:
    """Publisher of odometry and bearings, listener of estimates and diagnostics."""

    def __init__(self, contacts: tuple[str, ...]) -> None:
        rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
        self.stop = False
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._on_signal)
        self.node = rclpy.create_node("ppf_tma_flood")
        qos = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)
        self.odom_pub = self.node.create_publisher(Odometry, "ownship/odom", qos)
        self.bearing_pub = self.node.create_publisher(Bearing, "bearing", qos)
        self.estimates: dict[str, int] = {}
        self.diagnostics: list[Any] = []
        self.node.create_subscription(TrackEstimate, "track/estimate", self._on_estimate, qos)
        self.node.create_subscription(
            DiagnosticArray, "/diagnostics", self._on_diagnostics, QoSProfile(depth=50)
        )
        ids = contacts or ("c0",)
        self.sim = Simulation(SimConfig(contacts=ids, contact_spread_deg=40.0))
        self.t0 = time.monotonic()
        self.next_odom = 0.0

    def _on_signal(self, signum: int, frame: Any) -> None:
        self.stop = True

    def _on_estimate(self, msg: Any) -> None:
        cid = str(msg.contact_id)
        key = cid if len(cid) < 64 and "'" not in cid else "<junk>"
        self.estimates[key] = self.estimates.get(key, 0) + 1

    def _on_diagnostics(self, msg: Any) -> None:
        self.diagnostics = [
            {
                "name": s.name,
                "level": int.from_bytes(s.level, "little")
                if isinstance(s.level, bytes)
                else int(s.level),
                "message": s.message,
                "values": {kv.key: kv.value for kv in s.values},
            }
            for s in msg.status
        ]

    def now(self) -> float:
        """Scenario seconds since start."""
        return time.monotonic() - self.t0

    def wait_matched(self, timeout: float = 30.0) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and not self.stop:
            if (
                self.bearing_pub.get_subscription_count() > 0
                and self.odom_pub.get_subscription_count() > 0
                and self.node.count_publishers("track/estimate") > 0
            ):
                self.spin_for(0.5)
                return True
            self.spin_for(0.05)
        return False

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while (left := end - time.monotonic()) > 0 and not self.stop:
            self.tick()
            rclpy.spin_once(self.node, timeout_sec=min(left, 0.01))

    def tick(self) -> None:
        """Publish the odometry when due (10 Hz)."""
        t = self.now()
        if t < self.next_odom:
            return
        self.next_odom = t + 0.1
        own = self.sim.scenario.ownship.state(t)
        heading = float(wrap_angle(math.atan2(own[1], own[3])))
        event = OdometryEvent(STAMP0 + t, (own[0], own[1], own[2], own[3]), heading)
        self.odom_pub.publish(build(Odometry, messages.sim_odometry_fields(event, "map", "b")))

    def bearing(self, cid: str, index: int, t: float | None = None) -> None:
        """Publish contact *cid*'s bearing (geometry of contact *index*) at scenario time."""
        t = max(0.0, self.now() - LAG_S) if t is None else t
        ids = list(self.sim.targets)
        target = self.sim.targets[ids[index % len(ids)]]
        rel = target.state(t) - self.sim.scenario.ownship.state(t)
        event = BearingEvent(STAMP0 + t, cid, float(bearing_of(rel)), 0.0, 0)
        self.bearing_pub.publish(build(Bearing, messages.bearing_fields(event, "b")))

    def close(self) -> None:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        self.node.destroy_node()
        rclpy.try_shutdown()


def result(data: dict[str, Any]) -> None:
    print("RESULT " + json.dumps(data), flush=True)


def run_load(flood: Flood, contacts: int, rate: float, duration: float) -> None:
    period = 1.0 / (contacts * rate)
    k = 0
    end = time.monotonic() + duration
    while not flood.stop and time.monotonic() < end:
        flood.bearing(f"c{k % contacts}", k % contacts)
        k += 1
        flood.spin_for(period)
    result({"sent": k})


def run_storm(flood: Flood, rate: float, victim_rate: float, duration: float) -> None:
    storm_sent = victim_sent = 0
    start = time.monotonic()
    next_victim = start + 1.0 / victim_rate
    while not flood.stop and (now := time.monotonic()) < start + duration:
        due = start + storm_sent / rate
        if now < due:
            flood.spin_for(min(due - now, 0.001))
            continue
        flood.bearing("storm", 0)
        storm_sent += 1
        if now >= next_victim:
            flood.bearing("victim", 1)
            victim_sent += 1
            next_victim += 1.0 / victim_rate
        if storm_sent % 50 == 0:
            flood.tick()
            rclpy.spin_once(flood.node, timeout_sec=0.0)
    during = flood.diagnostics  # the last /diagnostics heard while the storm blew
    flood.spin_for(3.0)
    result(
        {
            "storm_sent": storm_sent,
            "victim_sent": victim_sent,
            "storm_estimates": flood.estimates.get("storm", 0),
            "victim_estimates": flood.estimates.get("victim", 0),
            "seconds": time.monotonic() - start,
            "diagnostics": during,
            "diagnostics_after": flood.diagnostics,
        }
    )


def run_ids(flood: Flood, count: int, size: int) -> None:
    for i in range(count):
        if flood.stop:
            break
        cid = f"{i}'" + "'\"x" * (size // 3)
        flood.bearing(cid[:size], 0)
        flood.spin_for(0.002)
    flood.spin_for(2.0)
    result({"sent": count})


def run_junk(flood: Flood, count: int) -> None:
    for i in range(count):
        flood.bearing(f"junk'{i}\" x='{i}'", i)
        flood.spin_for(0.01)
    flood.spin_for(1.0)
    real = 0
    for _ in range(10):
        flood.bearing("real", 1)
        real += 1
        flood.spin_for(0.5)
    flood.spin_for(2.0)
    real_estimates = flood.estimates.get("real", 0)
    result({"junk_sent": count, "real_sent": real, "real_estimates": real_estimates})


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    sub = parser.add_subparsers(dest="mode", required=True)
    load = sub.add_parser("load")
    load.add_argument("--contacts", type=int, default=20)
    load.add_argument("--rate", type=float, default=5.0)
    load.add_argument("--duration", type=float, default=300.0)
    storm = sub.add_parser("storm")
    storm.add_argument("--rate", type=float, default=2000.0)
    storm.add_argument("--victim-rate", type=float, default=1.0)
    storm.add_argument("--duration", type=float, default=30.0)
    ids = sub.add_parser("ids")
    ids.add_argument("--count", type=int, default=1500)
    ids.add_argument("--size", type=int, default=100_000)
    junk = sub.add_parser("junk")
    junk.add_argument("--count", type=int, default=200)
    args = parser.parse_args()
    flood = Flood(tuple(f"c{i}" for i in range(9)))
    try:
        if not flood.wait_matched():
            print("NOT MATCHED", flush=True)
            return 1
        print("READY", flush=True)
        if args.mode == "load":
            run_load(flood, args.contacts, args.rate, args.duration)
        elif args.mode == "storm":
            run_storm(flood, args.rate, args.victim_rate, args.duration)
        elif args.mode == "ids":
            run_ids(flood, args.count, args.size)
        else:
            run_junk(flood, args.count)
        return 0
    finally:
        flood.close()


if __name__ == "__main__":
    sys.exit(main())

"""Child process of test_ros_gate.py: feeds a running tracker the paper contact's clean
bearings with 180-degree outliers at given scans, then reads ``/diagnostics``.

Run as ``python ros_gate_probe.py --spurious 10,20,30``.  It prints ``READY`` once matched
with the tracker, then ``RESULT {"estimates": n, "contact": {key: value}}`` with the last
``/diagnostics`` status of contact ``target``, and exits.
"""

from __future__ import annotations

import argparse
import json
import math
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
from ppf_tma.core.presets import load_scenario
from ppf_tma.core.simulation import BearingEvent, OdometryEvent
from ppf_tma.interface import messages
from ppf_tma.ros.msgfill import build

STAMP0 = 1.6e9
CONTACT = "target"


class GateProbe:
    """Publisher of odometry and bearings, listener of estimates and ``/diagnostics``."""

    def __init__(self) -> None:
        rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("ppf_tma_gate_probe")
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.odom_pub = self.node.create_publisher(Odometry, "ownship/odom", qos)
        self.bearing_pub = self.node.create_publisher(Bearing, "bearing", qos)
        self.estimates = 0
        self.status: dict[str, str] = {}
        self.node.create_subscription(TrackEstimate, "track/estimate", self._on_estimate, qos)
        self.node.create_subscription(
            DiagnosticArray, "/diagnostics", self._on_diagnostics, QoSProfile(depth=50)
        )

    def _on_estimate(self, msg: Any) -> None:
        self.estimates += 1

    def _on_diagnostics(self, msg: Any) -> None:
        for s in msg.status:
            if s.name.endswith(f"contact {CONTACT}"):
                self.status = {kv.key: kv.value for kv in s.values}

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while (left := end - time.monotonic()) > 0:
            rclpy.spin_once(self.node, timeout_sec=min(left, 0.01))

    def matched(self, timeout: float = 30.0) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if (
                self.bearing_pub.get_subscription_count()
                and self.odom_pub.get_subscription_count()
            ):
                self.spin_for(0.5)
                return True
            self.spin_for(0.05)
        return False

    def odometry(self, t: float, own: Any) -> None:
        heading = float(wrap_angle(math.atan2(own[1], own[3])))
        event = OdometryEvent(STAMP0 + t, (own[0], own[1], own[2], own[3]), heading)
        self.odom_pub.publish(build(Odometry, messages.sim_odometry_fields(event, "map", "b")))

    def feed(self, spurious: set[int]) -> int:
        """The 49 scans: odometry half a second either side, then the bearing."""
        scenario = load_scenario("paper")
        times = scenario.scan_times
        z = bearing_of(scenario.relative_states(scenario.target_states()))
        for k, t in enumerate(times):
            for dt in (-0.5, 0.5):
                self.odometry(float(t) + dt, scenario.ownship.state(float(t) + dt))
            bearing = float(wrap_angle(z[k] + (math.pi if k in spurious else 0.0)))
            event = BearingEvent(STAMP0 + float(t), CONTACT, bearing, 0.0, 0)
            self.bearing_pub.publish(build(Bearing, messages.bearing_fields(event, "b")))
            self.spin_for(0.1)
        return len(times)

    def close(self) -> None:
        self.node.destroy_node()
        rclpy.try_shutdown()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--spurious", default="", help="comma-separated scan indices")
    parser.add_argument("--wait", type=float, default=10.0, help="s to wait for the status")
    args = parser.parse_args()
    spurious = {int(v) for v in args.spurious.split(",") if v.strip()}
    probe = GateProbe()
    try:
        if not probe.matched():
            print("NOT MATCHED", flush=True)
            return 1
        print("READY", flush=True)
        sent = probe.feed(spurious)
        deadline = time.monotonic() + args.wait
        while time.monotonic() < deadline and not (
            probe.estimates >= sent and probe.status.get("scans") == str(sent)
        ):
            probe.spin_for(0.2)
        probe.spin_for(1.5)  # one more diagnostics period after the last bearing
        print("RESULT " + json.dumps({"estimates": probe.estimates, "contact": probe.status}))
        return 0
    finally:
        probe.close()


if __name__ == "__main__":
    sys.exit(main())

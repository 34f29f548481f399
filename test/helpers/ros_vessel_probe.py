"""Child process of test_ros_vessel.py: what namespaced trackers publish to a vessel's stack.

``python ros_vessel_probe.py --trackers a,b --expect 49 --reset a`` listens to
``/<ns>/track/estimate``, ``/<ns>/track/markers`` (each array as its markers' ``(action,
frame_id)``), ``/<ns>/track/fix`` (latitude, longitude) and ``/diagnostics`` (every status
name and hardware id), prints ``READY`` once every tracker publishes, waits until each
tracker gave *expect* estimates, calls ``/<reset>/tracker/reset``, listens one more second
and prints one ``RESULT {json}`` line.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from ppf_tma_msgs.msg import TrackEstimate
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import NavSatFix
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray

from ppf_tma.interface import conversions as conv


class VesselProbe:
    def __init__(self, namespaces: list[str]) -> None:
        rclpy.init()
        self.node = rclpy.create_node("ppf_tma_vessel_probe")
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.namespaces = namespaces
        self.estimates: dict[str, list[dict[str, Any]]] = {ns: [] for ns in namespaces}
        self.arrays: dict[str, list[list[tuple[int, str]]]] = {ns: [] for ns in namespaces}
        self.fixes: dict[str, list[dict[str, Any]]] = {ns: [] for ns in namespaces}
        self.statuses: dict[str, str] = {}
        for ns in namespaces:
            self.node.create_subscription(
                TrackEstimate,
                f"/{ns}/track/estimate",
                lambda m, ns=ns: self.estimates[ns].append(conv.track_estimate_values(m)),
                qos,
            )
            self.node.create_subscription(
                MarkerArray,
                f"/{ns}/track/markers",
                lambda m, ns=ns: self.arrays[ns].append(
                    [(int(x.action), str(x.header.frame_id)) for x in m.markers]
                ),
                qos,
            )
            self.node.create_subscription(
                NavSatFix,
                f"/{ns}/track/fix",
                lambda m, ns=ns: self.fixes[ns].append(
                    {
                        "time_s": conv.stamp_to_seconds(m.header.stamp),
                        "latitude": m.latitude,
                        "longitude": m.longitude,
                        "covariance": list(m.position_covariance),
                        "covariance_type": int(m.position_covariance_type),
                        "frame_id": m.header.frame_id,
                    }
                ),
                qos,
            )
        self.node.create_subscription(
            DiagnosticArray, "/diagnostics", self._on_diagnostics, QoSProfile(depth=50)
        )

    def _on_diagnostics(self, msg: Any) -> None:
        for status in msg.status:
            self.statuses[str(status.name)] = str(status.hardware_id)

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while (left := end - time.monotonic()) > 0:
            rclpy.spin_once(self.node, timeout_sec=min(left, 0.05))

    def spin_until(self, done: Any, timeout: float) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end and not done():
            self.spin_for(0.05)
        return bool(done())

    def ready(self) -> bool:
        return all(
            self.node.count_publishers(f"/{ns}/track/estimate") > 0
            and self.node.count_publishers(f"/{ns}/track/markers") > 0
            for ns in self.namespaces
        )

    def reset(self, ns: str) -> bool:
        client = self.node.create_client(Trigger, f"/{ns}/tracker/reset")
        if not client.wait_for_service(timeout_sec=10.0):
            return False
        future = client.call_async(Trigger.Request())
        rclpy.spin_until_future_complete(self.node, future, timeout_sec=10.0)
        result = future.result()
        return bool(result is not None and result.success)


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--trackers", required=True)
    parser.add_argument("--expect", type=int, required=True)
    parser.add_argument("--reset", default="")
    parser.add_argument("--timeout", type=float, default=90.0)
    args = parser.parse_args(argv)
    probe = VesselProbe(args.trackers.split(","))
    try:
        if not probe.spin_until(probe.ready, 30.0):
            print("NOT READY", flush=True)
            return 1
        probe.spin_for(1.0)
        print("READY", flush=True)
        probe.spin_until(
            lambda: all(len(e) >= args.expect for e in probe.estimates.values()), args.timeout
        )
        probe.spin_for(1.5)  # the last markers, a diagnostics period
        before = {ns: len(a) for ns, a in probe.arrays.items()}
        reset = probe.reset(args.reset) if args.reset else None
        probe.spin_for(1.0)
        result = {
            "estimates": probe.estimates,
            "arrays": {ns: a[: before[ns]] for ns, a in probe.arrays.items()},
            "after_reset": {ns: a[before[ns] :] for ns, a in probe.arrays.items()},
            "fixes": probe.fixes,
            "statuses": probe.statuses,
            "reset": reset,
        }
        print("RESULT " + json.dumps(result), flush=True)
        return 0
    finally:
        probe.node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

"""Child process of test_ros_viz.py: markers and odometry frames against a running tracker.

``python ros_viz_probe.py`` prints ``READY`` once matched with the tracker, then one
``RESULT {json}`` line and exits 0:

* ``markers``: odometry in ``map`` at 1 Hz and 8 bearings of contact ``viz``; the estimates
  and the ``track/markers`` arrays heard (each marker as a plain dict); then ``~/reset`` and
  the arrays heard after it.
* ``strict``: odometry in ``odom`` (not the tracker's ``map``) and bearings of contact ``f``:
  the estimates heard (none expected) and the tracker's node status on ``/diagnostics``.
* ``accept``: ``accept_any_odom_frame := true`` at run time, then the same: the estimates.
"""

from __future__ import annotations

import json
import math
import sys
import time
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from ppf_tma_msgs.msg import Bearing, TrackEstimate
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray

from ppf_tma.core.simulation import BearingEvent, OdometryEvent
from ppf_tma.interface import messages
from ppf_tma.ros.msgfill import build

T0 = 1.7e9
BEARINGS = [0.80 - 0.01 * k for k in range(8)]
"""The bearings of contact ``viz`` (radians, true), at t = 1 .. 8 s."""
STRICT_ODOMETRY = 15
"""Odometry messages sent in the wrong frame."""


def _stamp(s: Any) -> float:
    return float(s.sec) + float(s.nanosec) * 1e-9


def _marker(m: Any) -> dict[str, Any]:
    return {
        "ns": m.ns,
        "id": m.id,
        "type": m.type,
        "action": m.action,
        "frame_id": m.header.frame_id,
        "time_s": _stamp(m.header.stamp),
        "position": [m.pose.position.x, m.pose.position.y],
        "points": [[p.x, p.y] for p in m.points],
        "text": m.text,
    }


def _estimate(e: Any) -> dict[str, Any]:
    return {
        "contact_id": e.contact_id,
        "time_s": _stamp(e.header.stamp),
        "state": list(e.state),
        "covariance": list(e.covariance),
        "range": e.range,
        "scans": e.scans,
        "frame_id": e.header.frame_id,
    }


class VizProbe:
    def __init__(self) -> None:
        rclpy.init()
        self.node = rclpy.create_node("ppf_tma_viz_probe")
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.odom_pub = self.node.create_publisher(Odometry, "ownship/odom", qos)
        self.bearing_pub = self.node.create_publisher(Bearing, "bearing", qos)
        self.estimates: list[dict[str, Any]] = []
        self.arrays: list[list[dict[str, Any]]] = []
        self.node_status: dict[str, Any] | None = None
        self.node.create_subscription(
            TrackEstimate, "track/estimate", lambda m: self.estimates.append(_estimate(m)), qos
        )
        self.node.create_subscription(
            MarkerArray,
            "track/markers",
            lambda m: self.arrays.append([_marker(x) for x in m.markers]),
            qos,
        )
        self.node.create_subscription(
            DiagnosticArray, "/diagnostics", self._on_diagnostics, QoSProfile(depth=10)
        )
        self.params = self.node.create_client(SetParameters, "/tracker/set_parameters")
        self.reset = self.node.create_client(Trigger, "/tracker/reset")

    def _on_diagnostics(self, msg: Any) -> None:
        for status in msg.status:
            if status.name == "tracker: node":
                self.node_status = {
                    "level": int.from_bytes(bytes(status.level), "little")
                    if not isinstance(status.level, int)
                    else status.level,
                    "message": status.message,
                    "values": {kv.key: kv.value for kv in status.values},
                }

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while (left := end - time.monotonic()) > 0:
            rclpy.spin_once(self.node, timeout_sec=min(left, 0.02))

    def spin_until(self, done: Any, timeout: float) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if done():
                return True
            self.spin_for(0.05)
        return bool(done())

    def wait_matched(self) -> bool:
        return self.spin_until(
            lambda: (
                self.bearing_pub.get_subscription_count() > 0
                and self.odom_pub.get_subscription_count() > 0
                and self.node.count_publishers("track/markers") > 0
                and self.params.service_is_ready()
                and self.reset.service_is_ready()
            ),
            30.0,
        ) and (self.spin_for(1.0) or True)

    def odometry(self, t: float, frame: str) -> None:
        event = OdometryEvent(T0 + t, (2.0 * t, 2.0, 0.0, 0.0), math.pi / 2)
        self.odom_pub.publish(build(Odometry, messages.sim_odometry_fields(event, frame, "b")))

    def bearing(self, cid: str, t: float, z: float) -> None:
        event = BearingEvent(T0 + t, cid, z, 0.0, 0)
        self.bearing_pub.publish(build(Bearing, messages.bearing_fields(event, "sonar")))

    def call(self, client: Any, request: Any) -> Any:
        future = client.call_async(request)
        rclpy.spin_until_future_complete(self.node, future, timeout_sec=10.0)
        return future.result()


def markers(probe: VizProbe) -> dict[str, Any]:
    for k, z in enumerate(BEARINGS):
        probe.odometry(float(k), "map")
        probe.odometry(k + 0.5, "map")
        probe.spin_for(0.05)
        probe.bearing("viz", k + 0.5, z)
        probe.spin_for(0.1)
    probe.odometry(len(BEARINGS) + 1.0, "map")
    probe.spin_until(lambda: len(probe.estimates) >= len(BEARINGS), 15.0)
    # the DELETEALL the tracker sends its first subscriber, then one array per estimate
    probe.spin_until(lambda: len(probe.arrays) >= len(probe.estimates) + 1, 5.0)
    before = len(probe.arrays)
    answer = probe.call(probe.reset, Trigger.Request())
    probe.spin_until(lambda: len(probe.arrays) > before + 1, 5.0)  # DELETEs, DELETEALL
    probe.spin_for(0.3)
    return {
        "estimates": list(probe.estimates),
        "arrays": probe.arrays[:before],
        "after_reset": probe.arrays[before:],
        "reset": None
        if answer is None
        else {"success": answer.success, "message": answer.message},
    }


def frames(probe: VizProbe, start_s: float) -> list[dict[str, Any]]:
    probe.estimates.clear()
    for k in range(STRICT_ODOMETRY):
        probe.odometry(start_s + k, "odom")
        if k in (3, 8):
            probe.spin_for(0.05)
            probe.bearing("f", start_s + k + 0.5, 1.0)
        probe.spin_for(0.05)
    probe.spin_for(1.0)  # held bearings wait odom_wait_s (0.5 s) for odometry, then drop
    return list(probe.estimates)


def set_accept(probe: VizProbe) -> bool:
    value = ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=True)
    request = SetParameters.Request(
        parameters=[Parameter(name="accept_any_odom_frame", value=value)]
    )
    result = probe.call(probe.params, request)
    return bool(result is not None and result.results[0].successful)


def main() -> int:
    probe = VizProbe()
    try:
        if not probe.wait_matched():
            print("NOT MATCHED", flush=True)
            return 1
        print("READY", flush=True)
        data: dict[str, Any] = {"markers": markers(probe)}
        strict = frames(probe, 100.0)
        probe.spin_until(
            lambda: (
                probe.node_status is not None
                and int(probe.node_status["values"].get("dropped frame_mismatch", "0"))
                >= STRICT_ODOMETRY
            ),
            5.0,
        )
        probe.spin_for(1.2)  # one more /diagnostics period: the count is final
        data["strict"] = {"estimates": strict, "node_status": probe.node_status}
        data["accept"] = {"set": set_accept(probe), "estimates": frames(probe, 200.0)}
        print("RESULT " + json.dumps(data), flush=True)
        return 0
    finally:
        probe.node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())

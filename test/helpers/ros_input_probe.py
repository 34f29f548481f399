"""Child process of test_ros_nodes.py: feeds a running tracker good and bad inputs.

Run as ``python ros_input_probe.py``.  It prints ``READY`` once matched with the tracker,
then one ``RESULT {json}`` line per phase and ``DONE``:

* ``no_odometry``: bearings of contact ``lost`` before any odometry; estimates received.
* ``good``: each good bearing of contact ``good`` (index k, estimate state and scans).
* ``bad``: for each bad input, whether an estimate for ``good`` came back (it must not) and
  the estimate of the next good bearing.
* ``params``: the results of run-time ``set_parameters`` calls.
* ``reset``: the ``~/reset`` answer and the next estimate's ``scans``.

:func:`good_input` defines the good inputs, so the test can replay them offline.
"""

from __future__ import annotations

import json
import math
import sys
import time
from typing import Any

from ppf_tma.core.models import bearing_of, wrap_angle
from ppf_tma.core.presets import load_scenario
from ppf_tma.core.simulation import BearingEvent, OdometryEvent
from ppf_tma.interface import conversions as conv
from ppf_tma.interface import messages

STAMP0 = 1_500_000_000.0
SCAN_S = 40.0
TRACKER = "/tracker"


def good_input(k: int) -> tuple[OdometryEvent, BearingEvent]:
    """Odometry and noise-free bearing of scan *k* of the paper scenario (contact ``good``).

    :param k: scan index (>= 0).
    """
    scenario = load_scenario("paper")
    t = SCAN_S * k
    own = scenario.ownship.state(t)
    target = scenario.target.state(t)
    stamp = STAMP0 + t
    heading = float(wrap_angle(math.atan2(own[1], own[3])))
    odom = OdometryEvent(stamp, (own[0], own[1], own[2], own[3]), heading)
    z = float(bearing_of(target - own))
    return odom, BearingEvent(stamp, "good", z, 0.0, 0)


class Probe:
    """Publisher of odometry and bearings, listener of estimates, parameter client."""

    def __init__(self) -> None:
        import rclpy
        from nav_msgs.msg import Odometry
        from ppf_tma_msgs.msg import Bearing, TrackEstimate
        from rcl_interfaces.srv import SetParameters
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from std_srvs.srv import Trigger

        self.rclpy = rclpy
        self.Odometry, self.Bearing = Odometry, Bearing
        rclpy.init()
        self.node = rclpy.create_node("ppf_tma_input_probe")
        qos = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)
        self.odom_pub = self.node.create_publisher(Odometry, "ownship/odom", qos)
        self.bearing_pub = self.node.create_publisher(Bearing, "bearing", qos)
        self.estimates: list[Any] = []
        self.node.create_subscription(TrackEstimate, "track/estimate", self.estimates.append, qos)
        self.params = self.node.create_client(SetParameters, f"{TRACKER}/set_parameters")
        self.reset = self.node.create_client(Trigger, f"{TRACKER}/reset")

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while (left := end - time.monotonic()) > 0:
            self.rclpy.spin_once(self.node, timeout_sec=min(left, 0.02))

    def wait_matched(self, timeout: float = 30.0) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if (
                self.bearing_pub.get_subscription_count() > 0
                and self.odom_pub.get_subscription_count() > 0
                and self.node.count_publishers("track/estimate") > 0
                and self.params.service_is_ready()
                and self.reset.service_is_ready()
            ):
                self.spin_for(0.5)
                return True
            self.spin_for(0.05)
        return False

    def publish_odometry(self, event: OdometryEvent) -> None:
        from ppf_tma.ros.msgfill import build

        fields = messages.sim_odometry_fields(event, "map", "b")
        self.odom_pub.publish(build(self.Odometry, fields))

    def publish_bearing(self, fields: dict[str, Any]) -> None:
        from ppf_tma.ros.msgfill import build

        self.bearing_pub.publish(build(self.Bearing, fields))

    def estimates_of(self, contact: str) -> list[Any]:
        return [e for e in self.estimates if e.contact_id == contact]

    def send_good(self, k: int, timeout: float = 5.0) -> dict[str, Any] | None:
        """Publish scan k's odometry and bearing; wait for its estimate."""
        odom, bearing = good_input(k)
        before = len(self.estimates_of("good"))
        self.publish_odometry(odom)
        self.publish_bearing(messages.bearing_fields(bearing, "b"))
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.spin_for(0.02)
            got = self.estimates_of("good")
            if len(got) > before:
                return conv.track_estimate_values(got[-1])
        return None

    def set_param(self, name: str, value: Any) -> dict[str, Any]:
        from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
        from rcl_interfaces.srv import SetParameters

        pv = ParameterValue()
        if isinstance(value, bool):
            pv.type, pv.bool_value = ParameterType.PARAMETER_BOOL, value
        elif isinstance(value, int):
            pv.type, pv.integer_value = ParameterType.PARAMETER_INTEGER, value
        elif isinstance(value, float):
            pv.type, pv.double_value = ParameterType.PARAMETER_DOUBLE, value
        else:
            pv.type, pv.string_value = ParameterType.PARAMETER_STRING, str(value)
        request = SetParameters.Request(parameters=[Parameter(name=name, value=pv)])
        future = self.params.call_async(request)
        self.rclpy.spin_until_future_complete(self.node, future, timeout_sec=10.0)
        result = future.result()
        if result is None:
            return {"name": name, "value": value, "successful": None, "reason": "timeout"}
        r = result.results[0]
        return {"name": name, "value": value, "successful": r.successful, "reason": r.reason}

    def call_reset(self) -> dict[str, Any]:
        from std_srvs.srv import Trigger

        future = self.reset.call_async(Trigger.Request())
        self.rclpy.spin_until_future_complete(self.node, future, timeout_sec=10.0)
        result = future.result()
        return {
            "success": None if result is None else result.success,
            "message": "" if result is None else result.message,
        }

    def close(self) -> None:
        from ppf_tma.ros.shutdown import ignore_further_signals

        ignore_further_signals()
        self.node.destroy_node()
        self.rclpy.try_shutdown()


def emit(phase: str, data: Any) -> None:
    print("RESULT " + json.dumps({"phase": phase, "data": data}), flush=True)


def bad_inputs(k: int) -> list[tuple[str, list[dict[str, Any]]]]:
    """Named bad inputs for contact ``good`` around scan *k* (each a list of messages)."""
    _, bearing = good_input(k)
    base = messages.bearing_fields(bearing, "b")

    def variant(**changes: Any) -> dict[str, Any]:
        fields = json.loads(json.dumps(base))
        fields.update(changes)
        return fields

    prev = messages.bearing_fields(good_input(k - 1)[1], "b")
    storm = []
    for i in range(3000):
        kind = i % 5
        if kind == 0:
            storm.append(variant(bearing=math.nan))
        elif kind == 1:
            storm.append(variant(sigma=-1.0))
        elif kind == 2:
            storm.append(variant(reference=9))
        elif kind == 3:
            storm.append(dict(prev))  # stale duplicate
        else:  # many new contacts: capacity is bounded by max_contacts
            storm.append(variant(contact_id=f"storm{i}"))
    return [
        ("nan_bearing", [variant(bearing=math.nan)]),
        ("inf_bearing", [variant(bearing=math.inf)]),
        ("out_of_range_bearing", [variant(bearing=10.0)]),
        ("negative_sigma", [variant(sigma=-0.01)]),
        ("nan_sigma", [variant(sigma=math.nan)]),
        ("unknown_reference", [variant(reference=7)]),
        ("zero_stamp", [variant(header={"stamp": {"sec": 0, "nanosec": 0}, "frame_id": "b"})]),
        ("empty_contact_id", [variant(contact_id="")]),
        ("stale_duplicate", [prev]),
        ("storm", storm),
    ]


def main() -> int:
    probe = Probe()
    try:
        if not probe.wait_matched():
            print("NOT MATCHED", flush=True)
            return 1
        print("READY", flush=True)
        # 1. bearings without any odometry
        for k in range(3):
            _, b = good_input(k)
            fields = messages.bearing_fields(b, "b")
            fields["contact_id"] = "lost"
            probe.publish_bearing(fields)
            probe.spin_for(0.3)
        probe.spin_for(1.5)
        emit("no_odometry", {"estimates": len(probe.estimates_of("lost"))})
        # 2. good bearings
        good = []
        for k in range(6):
            good.append({"k": k, "estimate": probe.send_good(k)})
        emit("good", good)
        # 3. each bad input, then the next good bearing
        k = 6
        bad = []
        for name, batch in bad_inputs(k):
            before = len(probe.estimates_of("good"))
            for fields in batch:
                probe.publish_bearing(fields)
            probe.spin_for(0.6 if len(batch) == 1 else 3.0)
            leaked = len(probe.estimates_of("good")) - before
            bad.append(
                {"name": name, "leaked": leaked, "k": k, "next": probe.send_good(k, timeout=10.0)}
            )
            k += 1
        emit("bad", bad)
        # 4. run-time parameters
        changes = [
            ("particles", 0),
            ("particles", "many"),
            ("filter", "kalman"),
            ("bearing_sigma_deg", -1.0),
            ("estimate", "median"),
            ("odom_queue_depth", 5),
            ("max_published_particles", 100),
            # A `ros2 param load` of a dump sets use_sim_time to its current value.
            ("use_sim_time", False),
        ]
        emit("params", [probe.set_param(n, v) for n, v in changes])
        after = probe.send_good(k)
        emit("after_params", {"k": k, "estimate": after})
        # 5. reset
        reset = probe.call_reset()
        emit("reset", {"answer": reset, "next": probe.send_good(k + 1)})
        print("DONE", flush=True)
        return 0
    finally:
        probe.close()


if __name__ == "__main__":
    sys.exit(main())

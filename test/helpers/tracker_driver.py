"""What the child processes of the ROS tests that script a tracker share (ros_reliab.py,
ros_sequences.py): reliable publishers of odometry and bearings, the estimates heard, the
tracker's ``set_parameters`` client, waiting until matched, and parameter sets."""

from __future__ import annotations

import time
from typing import Any

import rclpy
from nav_msgs.msg import Odometry
from ppf_tma_msgs.msg import Bearing, TrackEstimate
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.qos import QoSProfile, ReliabilityPolicy


class TrackerDriver:
    """A node that feeds the tracker (``/tracker``) and listens to its estimates.

    :param node_name: this node's name.
    :param depth: the publishers' and the estimate subscription's queue depth.
    :param spin_step_s: longest single wait of :meth:`spin_for`.
    """

    def __init__(self, node_name: str, depth: int, spin_step_s: float) -> None:
        rclpy.init()
        self.node = rclpy.create_node(node_name)
        self.spin_step_s = spin_step_s
        qos = QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)
        self.odom_pub = self.node.create_publisher(Odometry, "ownship/odom", qos)
        self.bearing_pub = self.node.create_publisher(Bearing, "bearing", qos)
        self.estimates: list[Any] = []
        self.node.create_subscription(TrackEstimate, "track/estimate", self.estimates.append, qos)
        self.params = self.node.create_client(SetParameters, "/tracker/set_parameters")
        self.clients: list[Any] = [self.params]
        """Every service client :meth:`wait_matched` waits for."""

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while (left := end - time.monotonic()) > 0:
            rclpy.spin_once(self.node, timeout_sec=min(left, self.spin_step_s))

    def wait_matched(self) -> bool:
        """Wait (30 s at most) until the tracker hears us, publishes and serves every client."""
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline:
            if (
                self.bearing_pub.get_subscription_count() > 0
                and self.odom_pub.get_subscription_count() > 0
                and self.node.count_publishers("track/estimate") > 0
                and all(client.service_is_ready() for client in self.clients)
            ):
                self.spin_for(0.5)
                return True
            self.spin_for(0.05)
        return False

    def set_parameters(
        self, assignments: list[tuple[str, Any]], timeout_s: float = 20.0
    ) -> tuple[bool, str]:
        """One ``SetParameters`` request; whether every one succeeded, and the reasons."""
        request = SetParameters.Request(parameters=[parameter(n, v) for n, v in assignments])
        future = self.params.call_async(request)
        rclpy.spin_until_future_complete(self.node, future, timeout_sec=timeout_s)
        result = future.result()
        if result is None:
            return False, "no answer"
        ok = all(r.successful for r in result.results)
        return ok, "; ".join(r.reason for r in result.results if r.reason)


def parameter(name: str, text: Any) -> Parameter:
    """A parameter from a command-line value: bool, integer, double, else string."""
    value = ParameterValue()
    if isinstance(text, bool) or text in ("true", "false"):
        value.type, value.bool_value = ParameterType.PARAMETER_BOOL, text in (True, "true")
    elif isinstance(text, int) or (isinstance(text, str) and text.lstrip("-").isdigit()):
        value.type, value.integer_value = ParameterType.PARAMETER_INTEGER, int(text)
    else:
        try:
            value.type, value.double_value = ParameterType.PARAMETER_DOUBLE, float(text)
        except ValueError:
            value.type, value.string_value = ParameterType.PARAMETER_STRING, str(text)
    return Parameter(name=name, value=value)

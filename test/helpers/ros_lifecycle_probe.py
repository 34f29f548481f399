"""Child process of test_ros_lifecycle.py: a managed tracker driven through its lifecycle.

``python ros_lifecycle_probe.py transitions`` drives ``/tracker`` (``tracker_managed``) with
real ``lifecycle_msgs/srv/ChangeState`` and ``GetState`` calls and feeds it odometry and
bearings between them; at each step it records the state, what the tracker subscribes and
publishes (graph counts) and the estimates heard, then prints one ``RESULT {json}`` line.
The last step is the ``shutdown`` transition (the process of the tracker then exits).

``python ros_lifecycle_probe.py refused`` asks a tracker started with parameters that cannot
work together to configure (it must fail and stay unconfigured), fixes them with
``SetParameters`` and configures again.

``python ros_lifecycle_probe.py autostarted`` waits for an autostarted tracker's state and
feeds it: it must be active and track.
"""

from __future__ import annotations

import json
import math
import sys
import time
from typing import Any

import rclpy
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from nav_msgs.msg import Odometry
from ppf_tma_msgs.msg import Bearing, TrackEstimate
from rcl_interfaces.srv import SetParameters
from rclpy.qos import QoSProfile, ReliabilityPolicy
from tracker_driver import parameter

from ppf_tma.core.simulation import BearingEvent, OdometryEvent
from ppf_tma.interface import messages
from ppf_tma.ros.msgfill import build

T0 = 1.7e9


class LifecycleProbe:
    def __init__(self) -> None:
        rclpy.init()
        self.node = rclpy.create_node("ppf_tma_lifecycle_probe")
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.odom_pub = self.node.create_publisher(Odometry, "ownship/odom", qos)
        self.bearing_pub = self.node.create_publisher(Bearing, "bearing", qos)
        self.estimates: list[dict[str, Any]] = []
        self.node.create_subscription(
            TrackEstimate,
            "track/estimate",
            lambda m: self.estimates.append({"contact_id": m.contact_id, "scans": m.scans}),
            qos,
        )
        self.change = self.node.create_client(ChangeState, "/tracker/change_state")
        self.get = self.node.create_client(GetState, "/tracker/get_state")
        self.params = self.node.create_client(SetParameters, "/tracker/set_parameters")
        self.t = 0.0

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while (left := end - time.monotonic()) > 0:
            rclpy.spin_once(self.node, timeout_sec=min(left, 0.02))

    def call(self, client: Any, request: Any, timeout: float = 15.0) -> Any:
        if not client.wait_for_service(timeout_sec=timeout):
            return None
        future = client.call_async(request)
        rclpy.spin_until_future_complete(self.node, future, timeout_sec=timeout)
        return future.result()

    def state(self) -> str:
        answer = self.call(self.get, GetState.Request())
        return "no answer" if answer is None else str(answer.current_state.label)

    def transition(self, transition_id: int) -> bool:
        answer = self.call(
            self.change, ChangeState.Request(transition=Transition(id=transition_id))
        )
        self.spin_for(0.5)  # the graph (publishers, subscriptions) catches up
        return bool(answer is not None and answer.success)

    def graph(self) -> dict[str, int]:
        return {
            "estimate_publishers": self.node.count_publishers("/track/estimate"),
            "diagnostics_publishers": self.node.count_publishers("/diagnostics"),
            "odometry_subscribers": self.node.count_subscribers("/ownship/odom"),
            "bearing_subscribers": self.node.count_subscribers("/bearing"),
        }

    def feed(self, scans: int, cid: str = "c") -> int:
        """Publish *scans* odometry/bearing pairs; return the estimates heard for them."""
        before = len(self.estimates)
        for _ in range(scans):
            for dt in (0.0, 0.5, 1.0):
                event = OdometryEvent(T0 + self.t + dt, (2.0 * (self.t + dt), 2.0, 0.0, 0.0), 1.57)
                fields = messages.sim_odometry_fields(event, "map", "base_link")
                self.odom_pub.publish(build(Odometry, fields))
            self.spin_for(0.05)
            z = 0.8 - 0.01 * self.t
            bearing = BearingEvent(T0 + self.t + 0.5, cid, z, 0.0, 0)
            self.bearing_pub.publish(build(Bearing, messages.bearing_fields(bearing, "sonar")))
            self.t += 1.0
            self.spin_for(0.15)
        self.spin_for(1.5)
        return len(self.estimates) - before

    def step(self, name: str, ok: bool | None = None, scans: int = 0) -> dict[str, Any]:
        heard = self.feed(scans) if scans else 0
        return {
            "step": name,
            "ok": ok,
            "state": self.state(),
            **self.graph(),
            "estimates": heard,
            "last_scans": self.estimates[-1]["scans"] if self.estimates else None,
        }


def transitions(probe: LifecycleProbe) -> list[dict[str, Any]]:
    steps = [probe.step("start", scans=3)]
    steps.append(probe.step("configure", probe.transition(Transition.TRANSITION_CONFIGURE), 3))
    steps.append(probe.step("activate", probe.transition(Transition.TRANSITION_ACTIVATE), 4))
    steps.append(probe.step("deactivate", probe.transition(Transition.TRANSITION_DEACTIVATE), 3))
    steps.append(probe.step("reactivate", probe.transition(Transition.TRANSITION_ACTIVATE), 2))
    ok = probe.transition(Transition.TRANSITION_DEACTIVATE)
    ok = probe.transition(Transition.TRANSITION_CLEANUP) and ok
    steps.append(probe.step("cleanup", ok, 2))
    ok = probe.transition(Transition.TRANSITION_CONFIGURE)
    ok = probe.transition(Transition.TRANSITION_ACTIVATE) and ok
    steps.append(probe.step("configure_again", ok, 2))
    ok = probe.transition(Transition.TRANSITION_ACTIVE_SHUTDOWN)
    steps.append({"step": "shutdown", "ok": ok})
    return steps


def refused(probe: LifecycleProbe) -> list[dict[str, Any]]:
    steps = [probe.step("start")]
    steps.append(probe.step("configure", probe.transition(Transition.TRANSITION_CONFIGURE)))
    answer = probe.call(
        probe.params, SetParameters.Request(parameters=[parameter("particles", 1000)])
    )
    fixed = bool(answer is not None and all(r.successful for r in answer.results))
    steps.append(probe.step("particles_fixed", fixed))
    steps.append(probe.step("configure_again", probe.transition(Transition.TRANSITION_CONFIGURE)))
    return steps


def autostarted(probe: LifecycleProbe) -> list[dict[str, Any]]:
    deadline = time.monotonic() + 30.0
    while probe.state() != "active" and time.monotonic() < deadline:
        probe.spin_for(0.2)
    probe.spin_for(1.0)
    return [probe.step("autostarted", scans=3)]


def main(argv: list[str]) -> int:
    probe = LifecycleProbe()
    try:
        if not probe.get.wait_for_service(timeout_sec=30.0):
            print("NO SERVICE", flush=True)
            return 1
        probe.spin_for(1.0)
        run = {"transitions": transitions, "refused": refused, "autostarted": autostarted}
        steps = run[argv[0]](probe)
        print("RESULT " + json.dumps(steps), flush=True)
        return 0
    finally:
        probe.node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    assert math.isfinite(T0)
    sys.exit(main(sys.argv[1:]))

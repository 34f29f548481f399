"""Child process of test_ros_hardening.py: short scripted sequences against a tracker.

``python ros_sequences.py MODE`` prints ``READY`` once matched, then ``RESULT {json}``:

* ``hold``: odometry at t0 and t0 + 1 s, then a bearing at t0 + 2 s (newer than the newest
  odometry, within ``max_odom_age``): the tracker holds it for ``odom_wait_s`` of wall time,
  then extrapolates.  No ``/clock`` is ever published.  ``{"estimate_after_s"}`` (None when
  no estimate came within 10 s).
* ``filter``: two bearings of contact ``old`` (filter ``ppf``), then ``filter := pf`` at run
  time, a third bearing of ``old`` and one of ``new``; also odometry 1e300 m away.
  ``{"old": [filters], "new": [filters], "set": successful}``.
"""

from __future__ import annotations

import json
import sys
import time
from typing import Any

import rclpy
from nav_msgs.msg import Odometry
from ppf_tma_msgs.msg import Bearing
from tracker_driver import TrackerDriver

from ppf_tma.core.simulation import BearingEvent, OdometryEvent
from ppf_tma.interface import messages
from ppf_tma.ros.msgfill import build

T0 = 1.7e9


class Sequences(TrackerDriver):
    def __init__(self) -> None:
        super().__init__("ppf_tma_sequences", depth=100, spin_step_s=0.02)

    def odometry(self, t: float, x: float = 0.0) -> None:
        event = OdometryEvent(T0 + t, (x, 2.0, 0.0, 0.0), 1.5707963)
        self.odom_pub.publish(build(Odometry, messages.sim_odometry_fields(event, "map", "b")))

    def bearing(self, cid: str, t: float, z: float = 0.8) -> None:
        event = BearingEvent(T0 + t, cid, z, 0.0, 0)
        self.bearing_pub.publish(build(Bearing, messages.bearing_fields(event, "b")))

    def wait_estimates(self, count: int, timeout: float) -> float | None:
        start = time.monotonic()
        while time.monotonic() - start < timeout:
            if len(self.estimates) >= count:
                return time.monotonic() - start
            self.spin_for(0.02)
        return None

    def set_filter(self, name: str) -> bool:
        return self.set_parameters([("filter", name)], timeout_s=10.0)[0]


def hold(seq: Sequences) -> dict[str, Any]:
    seq.odometry(0.0, 0.0)
    seq.odometry(1.0, 2.0)
    seq.spin_for(0.5)
    seq.bearing("held", 2.0)
    return {"estimate_after_s": seq.wait_estimates(1, 10.0)}


def filters(seq: Sequences) -> dict[str, Any]:
    for k in range(12):
        seq.odometry(float(k), 2.0 * k)
    seq.spin_for(0.3)
    seq.bearing("old", 1.0)
    seq.spin_for(0.3)
    seq.bearing("old", 2.0, 0.81)
    seq.wait_estimates(2, 10.0)
    ok = seq.set_filter("pf")
    seq.spin_for(0.3)
    seq.bearing("old", 3.0, 0.82)
    seq.bearing("new", 3.0, 0.5)
    seq.wait_estimates(4, 10.0)
    absurd = OdometryEvent(T0 + 20.0, (1e300, 2.0, 0.0, 0.0), 1.5707963)
    seq.odom_pub.publish(build(Odometry, messages.sim_odometry_fields(absurd, "map", "b")))
    seq.spin_for(1.0)
    by_contact: dict[str, list[str]] = {"old": [], "new": []}
    for est in seq.estimates:
        by_contact.setdefault(str(est.contact_id), []).append(str(est.filter))
    return {**by_contact, "set": ok}


def main() -> int:
    seq = Sequences()
    try:
        if not seq.wait_matched():
            print("NOT MATCHED", flush=True)
            return 1
        print("READY", flush=True)
        data = hold(seq) if sys.argv[1] == "hold" else filters(seq)
        print("RESULT " + json.dumps(data), flush=True)
        return 0
    finally:
        seq.node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())

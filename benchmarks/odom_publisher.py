"""Child of ``bench_tracker_process.py::bench_odometry_cpu``: odometry at ``--rate`` Hz for
``--seconds`` and one bearing per contact per second; prints ``START`` when it begins and
``SENT n`` at the end."""

from __future__ import annotations

import argparse
import sys
import time

import rclpy
from nav_msgs.msg import Odometry
from ppf_tma_msgs.msg import Bearing
from rclpy.qos import QoSProfile, ReliabilityPolicy

from ppf_tma.core.simulation import BearingEvent, OdometryEvent
from ppf_tma.interface import messages
from ppf_tma.ros.msgfill import build


def publish(rate: float, seconds: float, contacts: int) -> int:
    """Odometry at *rate* Hz and one bearing per contact per second."""
    rclpy.init()
    node = rclpy.create_node("odom_cpu_publisher")
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    odom_pub = node.create_publisher(Odometry, "ownship/odom", qos)
    bearing_pub = node.create_publisher(Bearing, "bearing", qos)
    deadline = time.monotonic() + 30.0
    while odom_pub.get_subscription_count() == 0 and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    time.sleep(1.0)
    print("START", flush=True)
    t0 = time.time()
    start = time.monotonic()
    sent = 0
    next_bearing = 1.0
    while (elapsed := time.monotonic() - start) < seconds:
        time.sleep(max(0.0, start + sent / rate - time.monotonic()))
        stamp = t0 + sent / rate
        event = OdometryEvent(stamp, (2.0 * sent / rate, 2.0, 0.0, 0.0), 1.5707963)
        odom_pub.publish(build(Odometry, messages.sim_odometry_fields(event, "map", "b")))
        sent += 1
        if elapsed >= next_bearing:
            next_bearing += 1.0
            for c in range(contacts):
                ev = BearingEvent(stamp - 0.2, f"c{c}", 0.5 + 0.01 * c, 0.0, 0)
                bearing_pub.publish(build(Bearing, messages.bearing_fields(ev, "b")))
    print(f"SENT {sent}", flush=True)
    time.sleep(1.0)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--rate", type=float, default=1000.0)
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--contacts", type=int, default=1)
    args = parser.parse_args()
    return publish(args.rate, args.seconds, args.contacts)


if __name__ == "__main__":
    sys.exit(main())

"""Child process of test_ros_clock.py: ``/clock`` as subscribers of both kinds see it.

``python ros_clock_probe.py listen --count N`` subscribes ``/clock`` twice, best effort with
depth 1 (what every rclpy and rclcpp ``TimeSource`` does) and reliable with depth 10 (a
user's reliable subscription), and runs a third node with ``use_sim_time``; it prints
``READY``, then, once both subscriptions got N messages (or at ``--timeout``), one ``RESULT
{json}`` line: the counts, the first and last times of each, the ``use_sim_time`` node's
``now()``, and the reliability, durability and depth the publishers of ``/clock`` offer.

``python ros_clock_probe.py publish`` publishes ``/clock`` as rclcpp's ``ClockQoS`` does (best
effort, keep last 1, volatile: ``ros2 bag play --clock``) from 1e9 s on, 100 Hz, until stopped.
"""

from __future__ import annotations

import argparse
import json
import sys
import time


def main(argv: list[str] | None = None) -> int:
    """Entry point of both roles."""
    parser = argparse.ArgumentParser()
    parser.add_argument("role", choices=["listen", "publish"])
    parser.add_argument("--count", type=int, default=20)
    parser.add_argument("--timeout", type=float, default=40.0)
    args = parser.parse_args(argv)

    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock

    rclpy.init()
    node = rclpy.create_node("clock_probe")
    try:
        if args.role == "publish":
            best_effort = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
            pub = node.create_publisher(Clock, "/clock", best_effort)
            sec = [1_000_000_000]

            def tick() -> None:
                msg = Clock()
                msg.clock.sec = sec[0]
                pub.publish(msg)
                sec[0] += 1

            node.create_timer(0.01, tick)
            print("PUBLISHING", flush=True)
            rclpy.spin(node)
            return 0
        got: dict[str, list[float]] = {"best_effort": [], "reliable": []}

        def listener(kind: str) -> object:
            def on_clock(msg: Clock) -> None:
                got[kind].append(msg.clock.sec + msg.clock.nanosec * 1e-9)

            return on_clock

        node.create_subscription(
            Clock,
            "/clock",
            listener("best_effort"),
            QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT),
        )
        node.create_subscription(
            Clock,
            "/clock",
            listener("reliable"),
            QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE),
        )
        sim_time = rclpy.create_node(
            "clock_probe_sim_time", parameter_overrides=[Parameter("use_sim_time", value=True)]
        )
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        executor.add_node(sim_time)
        print("READY", flush=True)
        deadline = time.monotonic() + args.timeout
        while time.monotonic() < deadline and min(len(v) for v in got.values()) < args.count:
            executor.spin_once(timeout_sec=0.05)
        offered = [
            {
                "reliability": info.qos_profile.reliability.name,
                "durability": info.qos_profile.durability.name,
                "depth": info.qos_profile.depth,
            }
            for info in node.get_publishers_info_by_topic("/clock")
        ]
        now = sim_time.get_clock().now().nanoseconds * 1e-9
        result = {
            "counts": {k: len(v) for k, v in got.items()},
            "first": {k: v[0] if v else None for k, v in got.items()},
            "last": {k: v[-1] if v else None for k, v in got.items()},
            "sim_time_now": now,
            "offered": offered,
        }
        print("RESULT " + json.dumps(result), flush=True)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())

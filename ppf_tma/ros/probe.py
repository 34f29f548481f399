"""A listening node for the demo and the tests: prints what it hears as JSON lines.

``python -m ppf_tma.ros.probe [--clock]`` subscribes (reliable) ``track/estimate``,
``target/truth``, ``bearing`` and, with ``--clock``, ``/clock``; it prints ``READY`` once
subscribed, then one line per message (:mod:`ppf_tma.interface.probe_lines`)::

    EST {"time_s": ..., "contact_id": ..., "state": [...], ..., "recv_wall": ...}
    TRUTH {"time_s": ..., "contact_id": ..., "state": [x, vx, y, vy]}
    BRG {"time_s": ..., "contact_id": ..., "bearing": ..., "reference": ...}

and, on SIGINT or SIGTERM (handled cleanly, see :mod:`ppf_tma.ros.shutdown`),
``CLOCK {"count": n, "first": t0, "last": t1, "monotonic": bool}`` and
``DONE``.  The parent (demo, tests) reads the lines with :class:`ppf_tma.launch.procs.NodeProcess`.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from functools import partial
from typing import Any

import rclpy
from nav_msgs.msg import Odometry
from ppf_tma_msgs.msg import Bearing, TrackEstimate
from rclpy.executors import ExternalShutdownException
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock

from ppf_tma.interface import conversions as conv
from ppf_tma.interface import topics
from ppf_tma.interface.probe_lines import format_line
from ppf_tma.interface.stop_signal import StopSignal
from ppf_tma.ros.dds import clock_subscription_qos
from ppf_tma.ros.shutdown import ignore_further_signals, spin_until_stopped


def _emit(kind: str, record: dict[str, Any]) -> None:
    print(format_line(kind, record), flush=True)


def run(with_clock: bool, estimate_topics: Sequence[str] = (topics.ESTIMATE_TOPIC,)) -> int:
    """Listen until SIGINT.

    :param with_clock: also count ``/clock`` messages.
    :param estimate_topics: the ``TrackEstimate`` topics to listen to (one per tracker
        namespace); each ``EST`` record names its topic.
    :returns: the exit status.
    """
    stop = StopSignal().install()
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("ppf_tma_probe")
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    clocks: list[float] = []
    monotonic = True

    def on_estimate(msg: Any, topic: str) -> None:
        record = conv.track_estimate_values(msg)
        record["recv_wall"] = time.time()
        record["topic"] = topic
        _emit("EST", record)

    def on_truth(msg: Any) -> None:
        sample = conv.odometry_sample(msg)
        _emit(
            "TRUTH",
            {"time_s": sample.time_s, "contact_id": msg.child_frame_id, "state": sample.ownship},
        )

    def on_bearing(msg: Any) -> None:
        b = conv.bearing_input(msg)
        _emit(
            "BRG",
            {
                "time_s": b.time_s,
                "contact_id": b.contact_id,
                "bearing": b.bearing_rad,
                "reference": b.reference,
            },
        )

    def on_clock(msg: Any) -> None:
        nonlocal monotonic
        t = conv.stamp_to_seconds(msg.clock)
        if clocks and t < clocks[-1]:
            monotonic = False
        clocks.append(t)

    for topic in estimate_topics:
        node.create_subscription(TrackEstimate, topic, partial(on_estimate, topic=topic), qos)
    node.create_subscription(Odometry, topics.TRUTH_TOPIC, on_truth, qos)
    node.create_subscription(Bearing, topics.BEARING_TOPIC, on_bearing, qos)
    if with_clock:
        # best effort, as a TimeSource (it hears a ClockQoS publisher too), but as deep as the
        # probe's other queues: it counts every clock
        clock_qos = clock_subscription_qos(depth=qos.depth)
        node.create_subscription(Clock, topics.CLOCK_TOPIC, on_clock, clock_qos)
    print("READY", flush=True)
    try:
        spin_until_stopped(node, stop)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        ignore_further_signals()
        if with_clock:
            _emit(
                "CLOCK",
                {
                    "count": len(clocks),
                    "first": clocks[0] if clocks else None,
                    "last": clocks[-1] if clocks else None,
                    "monotonic": monotonic,
                },
            )
        print("DONE", flush=True)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point: ``python -m ppf_tma.ros.probe [--clock]``.

    :param argv: arguments (default ``sys.argv[1:]``).
    """
    parser = argparse.ArgumentParser(prog="ppf_tma.ros.probe", description=__doc__)
    parser.add_argument("--clock", action="store_true", help="count /clock messages")
    parser.add_argument(
        "--estimates",
        action="append",
        default=None,
        metavar="TOPIC",
        help=f"a TrackEstimate topic to listen to (repeatable; default {topics.ESTIMATE_TOPIC})",
    )
    args, _ros = parser.parse_known_args(argv)
    return run(args.clock, args.estimates or (topics.ESTIMATE_TOPIC,))


if __name__ == "__main__":
    sys.exit(main())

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

With ``--wait-publishers N`` it subscribes to ``bearing`` only once its estimate
subscriptions have matched ``N`` publishers in all (the trackers it expects), or after
:data:`WAIT_PUBLISHERS_S`.  A sim that waits for the probe's bearing subscription
(``wait_for_subscribers``) then starts only when the trackers' estimates reach the probe:
``track/estimate`` is reliable, but a reliable publisher delivers nothing to a subscription
it has not matched yet, and on a loaded machine the trackers' first estimates were lost so
(a test comparing the node with the offline tracker then saw its third estimate first).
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

WAIT_PUBLISHERS_S = 25.0
"""Longest wall time, from its start, the probe waits for its estimate publishers
(``--wait-publishers``): under the 30 s a launcher gives it to say ``READY`` after the trackers
started."""


def _emit(kind: str, record: dict[str, Any]) -> None:
    print(format_line(kind, record), flush=True)


def _wait_for_publishers(subscriptions: Sequence[Any], wanted: int, stop: StopSignal) -> None:
    """Wait until *subscriptions* have matched *wanted* publishers in all (or
    :data:`WAIT_PUBLISHERS_S` passed: then say so on stderr and go on)."""
    deadline = time.monotonic() + WAIT_PUBLISHERS_S
    while sum(s.get_publisher_count() for s in subscriptions) < wanted and not stop.requested:
        if time.monotonic() > deadline:
            matched = sum(s.get_publisher_count() for s in subscriptions)
            print(
                f"probe: only {matched} of {wanted} estimate publisher(s) matched after "
                f"{WAIT_PUBLISHERS_S:g} s; listening anyway",
                file=sys.stderr,
                flush=True,
            )
            return
        time.sleep(0.05)


def run(
    with_clock: bool,
    estimate_topics: Sequence[str] = (topics.ESTIMATE_TOPIC,),
    wait_publishers: int = 0,
) -> int:
    """Listen until SIGINT.

    :param with_clock: also count ``/clock`` messages.
    :param estimate_topics: the ``TrackEstimate`` topics to listen to (one per tracker
        namespace); each ``EST`` record names its topic.
    :param wait_publishers: estimate publishers to match before subscribing to ``bearing``
        (the module doc; 0: none).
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

    estimate_subs = [
        node.create_subscription(TrackEstimate, topic, partial(on_estimate, topic=topic), qos)
        for topic in estimate_topics
    ]
    node.create_subscription(Odometry, topics.TRUTH_TOPIC, on_truth, qos)
    _wait_for_publishers(estimate_subs, wait_publishers, stop)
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
    parser.add_argument(
        "--wait-publishers",
        type=int,
        default=0,
        metavar="N",
        help="subscribe to bearing only once the estimate topics have N publishers matched "
        f"in all (at most {WAIT_PUBLISHERS_S:g} s; default 0: at once)",
    )
    args, _ros = parser.parse_known_args(argv)
    return run(args.clock, args.estimates or (topics.ESTIMATE_TOPIC,), args.wait_publishers)


if __name__ == "__main__":
    sys.exit(main())

"""Child process of test_ros_reliab.py: scripted inputs against a real tracker.

``python ros_reliab.py MODE [options]`` prints ``READY`` once matched with a tracker, then
``RESULT {json}``:

* ``stream --scale S [--second-sensor] [--stray-after K] [--passes P]``: the paper contact
  (:mod:`reliab_inputs`) published at S times real time; ``--second-sensor`` adds a second
  array's bearings 0.3 wall seconds behind the first's; ``--stray-after K`` publishes one
  odometry sample stamped 100 s in the past right after the K-th bearing; ``--passes 2``
  publishes the scenario again from its first stamp (a restarted simulation); ``--quiet-s
  Q`` listens after the stream until no estimate came for Q s (a tracker that lags; at most
  120 s) instead of 2 s.
  ``{"estimates": [[stamp, scans, x, vx, y, vy], ...], "sent": n, "diagnostics": {...}}``.
* ``set NAME=VALUE ...``: one ``SetParameters`` request per argument (a ``;`` in an argument
  sets several parameters in one request); ``{"results": [[successful, reason], ...]}``.
* ``contacts --count N --bearings B [--prefix c] [--sequential]``: N new contacts, B
  bearings each, 0.2 / N s apart, round-robin (or one contact after the other), odometry at
  10 Hz, then listens until no estimate came for 3 s; ``{"estimates": {id: count}, "node":
  {...}}``.
* ``flood-sets --count N --seconds T``: N sets of ``diag_backlog_warn`` spread over T s.
* ``reset``: calls ``~/reset``; ``{"message": ...}``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from typing import Any

import rclpy
import reliab_inputs as inputs  # the script's directory is on sys.path
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from ppf_tma_msgs.msg import Bearing
from rclpy.qos import QoSProfile
from std_srvs.srv import Trigger
from tracker_driver import TrackerDriver

from ppf_tma.core.simulation import BearingEvent, OdometryEvent
from ppf_tma.ros.msgfill import build

STRAY_BACK_S = 100.0


class Driver(TrackerDriver):
    def __init__(self) -> None:
        super().__init__("ppf_tma_reliab", depth=1000, spin_step_s=0.005)
        self.diagnostics: dict[str, Any] = {}
        self.node.create_subscription(
            DiagnosticArray, "/diagnostics", self._on_diagnostics, QoSProfile(depth=50)
        )
        self.reset_client = self.node.create_client(Trigger, "/tracker/reset")
        self.clients.append(self.reset_client)

    def _on_diagnostics(self, msg: Any) -> None:
        for status in msg.status:
            self.diagnostics[status.name] = {kv.key: kv.value for kv in status.values}

    def odometry(self, event: OdometryEvent) -> None:
        self.odom_pub.publish(build(Odometry, inputs.odometry_message_fields(event)))

    def bearing(self, event: BearingEvent, frame_id: str) -> None:
        self.bearing_pub.publish(build(Bearing, inputs.bearing_message_fields(event, frame_id)))

    def wait_for_diagnostics(self, seconds: float = 2.5) -> None:
        self.diagnostics.clear()
        end = time.monotonic() + seconds
        while time.monotonic() < end and "tracker: node" not in self.diagnostics:
            self.spin_for(0.05)


def _estimate_rows(estimates: list[Any]) -> list[list[float]]:
    rows = []
    for msg in estimates:
        stamp = float(msg.header.stamp.sec) + float(msg.header.stamp.nanosec) * 1e-9
        rows.append([stamp, int(msg.scans), *(float(v) for v in msg.state)])
    return rows


def _until_quiet(drv: Driver, quiet_s: float) -> None:
    """Spin until no estimate came for *quiet_s* (at most 120 s)."""
    end = time.monotonic() + 120.0
    seen, quiet_until = len(drv.estimates), time.monotonic() + quiet_s
    while time.monotonic() < min(end, quiet_until):
        rclpy.spin_once(drv.node, timeout_sec=0.01)
        if len(drv.estimates) != seen:
            seen, quiet_until = len(drv.estimates), time.monotonic() + quiet_s


def run_stream(
    drv: Driver, scale: float, second: bool, stray_after: int, passes: int, quiet_s: float = 0.0
) -> None:
    items = inputs.schedule(second_sensor=second)
    sent = 0
    for _ in range(passes):
        start = time.monotonic()
        bearings = 0
        last_odom: OdometryEvent | None = None
        for item in items:
            due = start + item.at_s / scale + item.extra_wall_s
            while (left := due - time.monotonic()) > 0:
                rclpy.spin_once(drv.node, timeout_sec=min(left, 0.005))
            if item.kind == "odom":
                assert isinstance(item.event, OdometryEvent)
                drv.odometry(item.event)
                last_odom = item.event
                continue
            assert isinstance(item.event, BearingEvent)
            drv.bearing(item.event, item.frame_id)
            sent += 1
            bearings += 1
            if bearings == stray_after and last_odom is not None:
                stray = OdometryEvent(
                    last_odom.time_s - STRAY_BACK_S, last_odom.ownship, last_odom.heading_rad
                )
                drv.odometry(stray)
        if quiet_s > 0.0:
            _until_quiet(drv, quiet_s)
        else:
            drv.spin_for(2.0)
    drv.wait_for_diagnostics()
    node = drv.diagnostics.get("tracker: node", {})
    print(
        "RESULT "
        + json.dumps({"estimates": _estimate_rows(drv.estimates), "sent": sent, "node": node}),
        flush=True,
    )


def run_set(drv: Driver, args: list[str]) -> None:
    results = []
    for arg in args:
        pairs = [part.split("=", 1) for part in arg.split(";")]
        results.append(list(drv.set_parameters([(n, v) for n, v in pairs])))
    print("RESULT " + json.dumps({"results": results}), flush=True)


def run_contacts(drv: Driver, count: int, bearings: int, prefix: str, sequential: bool) -> None:
    t0 = time.time()
    odom = [inputs.odometry_events()[0]]
    next_odom = 0.0

    def tick() -> None:
        nonlocal next_odom
        now = time.time() - t0
        if now >= next_odom:
            next_odom = now + 0.1
            ev = odom[0]
            drv.odometry(OdometryEvent(t0 + now, ev.ownship, ev.heading_rad))

    for k in range(bearings * count):
        cid = f"{prefix}{k // bearings if sequential else k % count}"
        tick()
        stamp = time.time() - 0.3
        drv.bearing(BearingEvent(stamp, cid, 0.5 + 0.001 * k, 0.0, 0), "bow")
        end = time.monotonic() + 0.2 / max(1, count)
        while time.monotonic() < end:
            tick()
            rclpy.spin_once(drv.node, timeout_sec=0.005)
    counts: dict[str, int] = {}
    quiet_until = time.monotonic() + 3.0  # until 3 s without a new estimate (or 120 s)
    end = time.monotonic() + 120.0
    seen = 0
    while time.monotonic() < min(end, quiet_until):
        tick()
        rclpy.spin_once(drv.node, timeout_sec=0.01)
        if len(drv.estimates) != seen:
            seen = len(drv.estimates)
            quiet_until = time.monotonic() + 3.0
    for msg in drv.estimates:
        counts[str(msg.contact_id)] = counts.get(str(msg.contact_id), 0) + 1
    drv.wait_for_diagnostics()
    node = drv.diagnostics.get("tracker: node", {})
    print("RESULT " + json.dumps({"estimates": counts, "node": node}), flush=True)


def run_flood_sets(drv: Driver, count: int, seconds: float) -> None:
    ok = 0
    start = time.monotonic()
    for k in range(count):
        ok += drv.set_parameters([("diag_backlog_warn", 100 + k % 2)])[0]
        drv.spin_for(max(0.0, start + (k + 1) * seconds / count - time.monotonic()))
    elapsed_s = time.monotonic() - start
    print("RESULT " + json.dumps({"successful": ok, "elapsed_s": elapsed_s}), flush=True)


def run_reset(drv: Driver) -> None:
    future = drv.reset_client.call_async(Trigger.Request())
    rclpy.spin_until_future_complete(drv.node, future, timeout_sec=20.0)
    result = future.result()
    print("RESULT " + json.dumps({"message": None if result is None else result.message}))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    sub = parser.add_subparsers(dest="mode", required=True)
    stream = sub.add_parser("stream")
    stream.add_argument("--scale", type=float, default=100.0)
    stream.add_argument("--second-sensor", action="store_true")
    stream.add_argument("--stray-after", type=int, default=0)
    stream.add_argument("--passes", type=int, default=1)
    stream.add_argument("--quiet-s", type=float, default=0.0)
    setp = sub.add_parser("set")
    setp.add_argument("assignments", nargs="+")
    contacts = sub.add_parser("contacts")
    contacts.add_argument("--count", type=int, default=4)
    contacts.add_argument("--bearings", type=int, default=4)
    contacts.add_argument("--prefix", default="c")
    contacts.add_argument("--sequential", action="store_true")
    flood = sub.add_parser("flood-sets")
    flood.add_argument("--count", type=int, default=500)
    flood.add_argument("--seconds", type=float, default=10.0)
    sub.add_parser("reset")
    args = parser.parse_args()
    drv = Driver()
    try:
        if not drv.wait_matched():
            print("NOT MATCHED", flush=True)
            return 1
        print("READY", flush=True)
        if args.mode == "stream":
            run_stream(
                drv, args.scale, args.second_sensor, args.stray_after, args.passes, args.quiet_s
            )
        elif args.mode == "set":
            run_set(drv, args.assignments)
        elif args.mode == "contacts":
            run_contacts(drv, args.count, args.bearings, args.prefix, args.sequential)
        elif args.mode == "flood-sets":
            run_flood_sets(drv, args.count, args.seconds)
        else:
            run_reset(drv)
        return 0
    finally:
        drv.node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())

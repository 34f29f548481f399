"""Child process of test_ros_advice.py: two contacts of the paper's start fed to a real
tracker, then its ``~/advise_leg`` asked.

``python ros_advice.py SCALE`` publishes (reliable) the odometry at 1 Hz and the bearings of
:func:`advice_inputs.items` up to 600 s at SCALE times real time, waits for every estimate,
then calls ``/tracker/advise_leg`` three times (a good request, an unknown criterion, an
unknown contact) and prints ``RESULT {json}``: ``{"estimates": n, "answers": [...]}``, each
answer the response as plain values.
"""

from __future__ import annotations

import json
import sys
import time
from typing import Any

import advice_inputs as inputs  # the script's directory is on sys.path
import rclpy
from nav_msgs.msg import Odometry
from ppf_tma_msgs.msg import Bearing
from ppf_tma_msgs.srv import AdviseLeg
from tracker_driver import TrackerDriver

from ppf_tma.core.simulation import OdometryEvent
from ppf_tma.interface.conversions import stamp_to_seconds
from ppf_tma.ros.msgfill import build


def _candidate(c: Any) -> dict[str, Any]:
    return {
        "course_deg": c.course_deg,
        "turn_rate_deg_s": c.turn_rate_deg_s,
        "start_s": stamp_to_seconds(c.start),
        "turn_end_s": stamp_to_seconds(c.turn_end),
        "predicted_range_sigma_m": c.predicted_range_sigma_m,
        "log_det_fim": c.log_det_fim,
        "contact_range_sigma_m": list(c.contact_range_sigma_m),
        "min_range_m": c.min_range_m,
        "too_close": c.too_close,
    }


def _answer(response: Any) -> dict[str, Any]:
    return {
        "success": response.success,
        "message": response.message,
        "stamp_s": stamp_to_seconds(response.stamp),
        "contact_ids": list(response.contact_ids),
        "candidates": [_candidate(c) for c in response.candidates],
        "best": _candidate(response.best),
    }


def main(scale: float) -> int:
    driver = TrackerDriver("ppf_tma_advice", depth=1000, spin_step_s=0.005)
    client = driver.node.create_client(AdviseLeg, "/tracker/advise_leg")
    driver.clients.append(client)
    if not driver.wait_matched():
        print("no tracker", flush=True)
        return 1
    print("READY", flush=True)
    items = inputs.items()
    wall0 = time.monotonic()
    for at_s, event in items:
        driver.spin_for(max(0.0, wall0 + at_s / scale - time.monotonic()))
        if isinstance(event, OdometryEvent):
            driver.odom_pub.publish(build(Odometry, inputs.odometry_fields(event)))
        else:
            driver.bearing_pub.publish(build(Bearing, inputs.bearing_fields(event)))
    bearings = sum(not isinstance(e, OdometryEvent) for _, e in items)
    deadline = time.monotonic() + 60.0
    while len(driver.estimates) < bearings and time.monotonic() < deadline:
        driver.spin_for(0.1)
    driver.spin_for(0.5)
    answers = []
    for request in (
        AdviseLeg.Request(horizon_s=inputs.HORIZON_S),
        AdviseLeg.Request(criterion="fastest"),
        AdviseLeg.Request(contact_ids=["nobody"]),
    ):
        future = client.call_async(request)
        rclpy.spin_until_future_complete(driver.node, future, timeout_sec=30.0)
        result = future.result()
        answers.append(None if result is None else _answer(result))
    print("RESULT " + json.dumps({"estimates": len(driver.estimates), "answers": answers}))
    driver.node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main(float(sys.argv[1])))

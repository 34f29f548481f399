"""Child process of test_ros_advice.py: the managed tracker (``tracker_managed``) configured,
activated, fed a few scans of one contact, then asked ``~/advise_leg``.

Prints ``RESULT {json}``: ``{"services": [...], "estimates": n, "advice": {...}}``.
"""

from __future__ import annotations

import json
import sys

import rclpy
from lifecycle_msgs.msg import Transition
from ppf_tma_msgs.srv import AdviseLeg
from ros_lifecycle_probe import LifecycleProbe  # the script's directory is on sys.path


def main() -> int:
    probe = LifecycleProbe()
    ok = probe.transition(Transition.TRANSITION_CONFIGURE)
    ok = probe.transition(Transition.TRANSITION_ACTIVATE) and ok
    heard = probe.feed(6)
    services = sorted(
        name for name, _ in probe.node.get_service_names_and_types() if "advise" in name
    )
    client = probe.node.create_client(AdviseLeg, "/tracker/advise_leg")
    answer = probe.call(client, AdviseLeg.Request(horizon_s=600.0, courses=8))
    advice = None
    if answer is not None:
        advice = {
            "success": answer.success,
            "message": answer.message,
            "contacts": list(answer.contact_ids),
            "candidates": len(answer.candidates),
        }
    print(
        "RESULT "
        + json.dumps({"ok": ok, "services": services, "estimates": heard, "advice": advice}),
        flush=True,
    )
    probe.node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())

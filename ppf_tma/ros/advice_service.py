"""The tracker's ``~/advise_leg`` service (``ppf_tma_msgs/srv/AdviseLeg``): leg advice on its
contacts' present solutions (docs/ros.md#leg-advice).

Glue only, so that every node holding a :class:`~ppf_tma.core.tracking.Tracker` (the tracker,
a lifecycle tracker) serves the same answer: message -> :func:`~ppf_tma.interface.
advice_fields.request_of` -> :func:`~ppf_tma.core.tracking.advice_inputs.advise_tracker` ->
:func:`~ppf_tma.interface.advice_fields.response_fields` -> message.  A request the core
refuses (a bad field, no odometry, no contact with an estimate) is answered with ``success``
false and the reason; the node keeps running.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from ppf_tma_msgs.srv import AdviseLeg
from rclpy.node import Node
from rclpy.service import Service

from ppf_tma.core.tracking import Tracker
from ppf_tma.core.tracking.advice_inputs import advise_tracker
from ppf_tma.interface import topics
from ppf_tma.interface.advice_fields import failure_fields, request_of, response_fields
from ppf_tma.ros.msgfill import fill


def serve_advice(
    node: Node, tracker: Callable[[], Tracker], log: Callable[[str], None] | None = None
) -> Service:
    """Create ``~/advise_leg`` on *node*.

    :param node: the node.
    :param tracker: returns the tracker to advise from (called per request: a node may
        replace its tracker).
    :param log: called with one line per answer (default: the node's info logger).
    """
    say = log or node.get_logger().info

    def on_request(request: Any, response: Any) -> Any:
        try:
            leg_request, contacts = request_of(request)
            advice = advise_tracker(tracker(), leg_request, contacts)
        except ValueError as exc:
            say(f"advise_leg: no advice: {exc}")
            return fill(response, failure_fields(str(exc)))
        best = advice.best
        say(
            f"advise_leg: best of {len(advice.candidates)} legs for {len(advice.contacts)} "
            f"contact(s): course {best.leg.course_deg:.0f} deg, turn "
            f"{best.leg.turn_rate_deg_s:+.2f} deg/s, predicted range sigma "
            f"{best.range_sigma_m:.0f} m"
        )
        return fill(response, response_fields(advice))

    return node.create_service(AdviseLeg, topics.ADVISE_LEG_SERVICE, on_request)

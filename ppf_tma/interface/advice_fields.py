"""Leg advice as message fields and as JSON: the ``~/advise_leg`` service's request and
response (``ppf_tma_msgs/srv/AdviseLeg``, ``ppf_tma_msgs/msg/LegCandidate``) and the JSON of
``ppf-tma advise``, one conversion each way so that both say the same.

Courses are nautical degrees (clockwise from true north) on both sides; no ENU angle
crosses here.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from ppf_tma.core.advice import Advice, ScoredLeg
from ppf_tma.core.advice_legs import (
    CRITERIA,
    DEFAULT_COURSES,
    DEFAULT_HORIZON_S,
    DEFAULT_MIN_RANGE_M,
    DEFAULT_TURN_RATE_DEG_S,
    LegRequest,
)
from ppf_tma.interface.conversions import Fields, stamp_fields


def leg_request(
    horizon_s: float = 0.0,
    turn_rate_deg_s: float = 0.0,
    courses: int = 0,
    start_delay_s: float = 0.0,
    criterion: str = "",
    min_range_m: float = 0.0,
) -> LegRequest:
    """The :class:`~ppf_tma.core.advice_legs.LegRequest` of a service request's fields, a 0 (or
    ``""``) taking the field's default.

    :param horizon_s: the legs' horizon, s.
    :param turn_rate_deg_s: the turn rate, deg/s.
    :param courses: courses in the grid.
    :param start_delay_s: the turn's delay after the present time, s.
    :param criterion: one of :data:`~ppf_tma.core.advice_legs.CRITERIA`.
    :param min_range_m: closest approach allowed, m.
    :raises ValueError: for a bad value, naming the field.
    """
    return LegRequest(
        horizon_s=float(horizon_s) or DEFAULT_HORIZON_S,
        turn_rate_deg_s=float(turn_rate_deg_s) or DEFAULT_TURN_RATE_DEG_S,
        courses=int(courses) or DEFAULT_COURSES,
        start_delay_s=float(start_delay_s),
        criterion=str(criterion) or CRITERIA[0],
        min_range_m=float(min_range_m) or DEFAULT_MIN_RANGE_M,
    )


def request_of(msg: Any) -> tuple[LegRequest, list[str]]:
    """The request and the contacts of an ``AdviseLeg`` request message.

    :param msg: the request (rclpy or rosbags).
    :raises ValueError: for a bad value, naming the field.
    """
    request = leg_request(
        msg.horizon_s,
        msg.turn_rate_deg_s,
        msg.courses,
        msg.start_delay_s,
        msg.criterion,
        msg.min_range_m,
    )
    return request, [str(c) for c in msg.contact_ids]


def candidate_fields(scored: ScoredLeg) -> Fields:
    """``ppf_tma_msgs/LegCandidate`` fields of a scored leg.

    :param scored: the leg and its predictions.
    """
    leg = scored.leg
    return {
        "course_deg": leg.course_deg,
        "turn_rate_deg_s": leg.turn_rate_deg_s,
        "start": stamp_fields(leg.start_s),
        "turn_end": stamp_fields(leg.turn_end_s),
        "predicted_range_sigma_m": scored.range_sigma_m,
        "log_det_fim": scored.log_det_fim,
        "contact_range_sigma_m": list(scored.contact_range_sigma_m),
        "min_range_m": scored.min_range_m if math.isfinite(scored.min_range_m) else 0.0,
        "too_close": scored.too_close,
    }


def response_fields(advice: Advice) -> Fields:
    """``AdviseLeg`` response fields of an advice (``success`` true; the contacts skipped, if
    any, in ``message``).

    :param advice: the advice.
    """
    skipped = "; ".join(f"{cid}: {why}" for cid, why in advice.skipped)
    candidates = [candidate_fields(c) for c in advice.candidates]
    return {
        "success": True,
        "message": f"skipped {skipped}" if skipped else "",
        "stamp": stamp_fields(advice.time_s),
        "contact_ids": list(advice.contacts),
        "candidates": candidates,
        "best": candidates[0],
    }


def failure_fields(reason: str) -> Fields:
    """``AdviseLeg`` response fields when no advice could be given.

    :param reason: why.
    """
    return {"success": False, "message": reason, "contact_ids": [], "candidates": []}


def candidate_json(scored: ScoredLeg, contacts: Sequence[str], origin_s: float) -> dict[str, Any]:
    """One candidate as ``ppf-tma advise`` writes it (times from *origin_s*).

    :param scored: the leg and its predictions.
    :param contacts: the advice's contacts (keys of ``contact_range_sigma_m``).
    :param origin_s: the stamp written as time 0 (the scenario's start).
    """
    leg = scored.leg
    return {
        "course_deg": leg.course_deg,
        "turn_rate_deg_s": leg.turn_rate_deg_s,
        "start_s": leg.start_s - origin_s,
        "turn_end_s": leg.turn_end_s - origin_s,
        "predicted_range_sigma_m": scored.range_sigma_m,
        "predicted_position_error_m": scored.position_error_m,
        "log_det_fim": scored.log_det_fim,
        "contact_range_sigma_m": dict(zip(contacts, scored.contact_range_sigma_m, strict=True)),
        "min_range_m": scored.min_range_m,
        "too_close": scored.too_close,
    }


def advice_json(advice: Advice, origin_s: float = 0.0) -> dict[str, Any]:
    """The advice as ``ppf-tma advise --json`` writes it: ``time_s``, ``end_s``,
    ``criterion``, ``contacts``, ``skipped``, ``candidates`` (best first) and ``best``.

    :param advice: the advice.
    :param origin_s: the stamp written as time 0.
    """
    candidates = [candidate_json(c, advice.contacts, origin_s) for c in advice.candidates]
    return {
        "time_s": advice.time_s - origin_s,
        "end_s": advice.end_s - origin_s,
        "criterion": advice.criterion,
        "contacts": list(advice.contacts),
        "skipped": [{"contact_id": cid, "why": why} for cid, why in advice.skipped],
        "candidates": candidates,
        "best": candidates[0],
    }


def advice_lines(advice: Advice, origin_s: float = 0.0) -> list[str]:
    """The ranked candidates as a text table.

    :param advice: the advice.
    :param origin_s: the stamp printed as time 0.
    """
    head = (
        f"{'rank':>4} {'course':>7} {'turn':>14} {'start s':>8} {'on course s':>11} "
        f"{'range sigma m':>13} {'position m':>10} {'log det J':>9} {'closest m':>9}"
    )
    if len(advice.contacts) > 1:
        head += "  " + " ".join(f"{cid[:12]:>12}" for cid in advice.contacts)
    lines = [head]
    for rank, scored in enumerate(advice.candidates, 1):
        leg = scored.leg
        rate = leg.turn_rate_deg_s
        side = "hold" if rate == 0.0 else f"{abs(rate):.2f}/s {'stbd' if rate > 0 else 'port'}"
        line = (
            f"{rank:>4} {leg.course_deg:6.0f}\u00b0 {side:>14} {leg.start_s - origin_s:8.0f} "
            f"{leg.turn_end_s - origin_s:11.0f} {scored.range_sigma_m:13.0f} "
            f"{scored.position_error_m:10.0f} {scored.log_det_fim:9.2f} {scored.min_range_m:9.0f}"
        )
        if len(advice.contacts) > 1:
            line += "  " + " ".join(f"{s:12.0f}" for s in scored.contact_range_sigma_m)
        if scored.too_close:
            line += "  too close"
        lines.append(line)
    return lines

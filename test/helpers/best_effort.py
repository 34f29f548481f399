"""What the ROS tests may assert about a best-effort stream.

The tracker subscribes to ``bearing`` and ``ownship/odom`` with the sensor-data QoS (best
effort, as a sonar driver's publisher would be, and a reliable subscription would not match
it): on a loaded machine DDS may drop a message the tracker's process was too starved to
take in time.  So a test asserts what a user relies on — at least :data:`FRACTION` of the
bearings answered, every answered bearing once and in order, the final error — never one named
scan; and it compares a live tracker with a reference only over what both received
(:func:`same_history`, :func:`answered`).  Streams that are reliable end to end (the sim's
publications to the probe or the recorder, the tracker's ``track/*``) stay exact.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

FRACTION = 0.95
"""The fraction of a best-effort stream a test requires (47 of the paper's 49 bearings)."""


def enough(count: int, total: int) -> bool:
    """Whether *count* is at least :data:`FRACTION` of *total*."""
    return count >= math.ceil(FRACTION * total)


def least(total: int) -> int:
    """The smallest count :func:`enough` accepts out of *total*."""
    return math.ceil(FRACTION * total)


def stamp_key(time_s: float) -> int:
    """A stamp in ms, the key that pairs estimates of the same bearing."""
    return round(time_s * 1e3)


def answered(estimates: Iterable[Mapping[str, Any]]) -> dict[str, set[int]]:
    """The bearings each contact's estimates answer: contact -> stamps (:func:`stamp_key`)."""
    out: dict[str, set[int]] = {}
    for est in estimates:
        out.setdefault(est["contact_id"], set()).add(stamp_key(est["time_s"]))
    return out


def consecutive_scans(estimates: Sequence[Mapping[str, Any]]) -> bool:
    """Whether a contact's estimates, in time order, count its scans 1, 2, 3, …: every bearing
    the tracker received was answered once, in order (a bearing DDS dropped is not counted)."""
    ordered = sorted(estimates, key=lambda e: e["time_s"])
    return [e["scans"] for e in ordered] == list(range(1, len(ordered) + 1))


def same_history(
    first: Sequence[Mapping[str, Any]], second: Sequence[Mapping[str, Any]]
) -> list[tuple[Mapping[str, Any], Mapping[str, Any]]]:
    """The pairs of estimates of one contact by two trackers that had received the same
    bearings when they made them (the same stamps answered up to and including this one), so
    their filters saw the same inputs and must agree exactly.

    :param first: one tracker's estimates of the contact.
    :param second: the other's.
    """
    a = sorted(first, key=lambda e: e["time_s"])
    b = {stamp_key(e["time_s"]): e for e in second}
    b_seen = sorted(b)
    pairs = []
    a_seen: list[int] = []
    for est in a:
        key = stamp_key(est["time_s"])
        a_seen.append(key)
        if key in b and [k for k in b_seen if k <= key] == a_seen:
            pairs.append((est, b[key]))
    return pairs

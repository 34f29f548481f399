"""``/diagnostics`` of the tracker (``diagnostic_msgs/DiagnosticArray`` fields), ROS-free.

One status for the node and one per tracked contact, each with a level:

* node: ERROR when the last odometry is older than ``diag_odom_age_error_s`` wall seconds or
  the p99 processing time per bearing exceeds ``diag_processing_error_ms``; WARN when no
  odometry came yet, it is older than ``diag_odom_age_warn_s``, the p99 exceeds
  ``diag_processing_warn_ms``, the backlog holds ``diag_backlog_warn`` bearings or more, or
  inputs were dropped during the last period; else OK;
* contact: ERROR when its last estimate is not finite or older than
  ``diag_estimate_age_error_s``; WARN when it is older than ``diag_estimate_age_warn_s``, its
  position sigma (square root of the position covariance's trace) exceeds
  ``diag_position_sigma_warn_m``, or its bearings were dropped during the last period.  A
  contact also reports the bearings its Kalman filter's innovation gate refused
  (``gated scans``, and ``gated in a row`` now; 0 without a gate), its solution's quality
  (:mod:`ppf_tma.core.quality`: ``quality`` unobservable / converging / solid, the range,
  course and speed sigmas and the bearing-rate residual); the status message names the
  quality state (the quality is no fault: it sets no level), and its legs (``leg``: the leg
  changes its filter accepted, ``leg start s``: when the current leg began, stamp seconds);
  a contact whose leg grew during the last period says so in its message (``leg change:
  leg 2 from 1234.5 s``, level OK: a manoeuvre is news, not a fault), and one whose leg fell
  (its filter withdrew a change the bearings no longer support) says ``leg change withdrawn:
  back on leg 1 from 1000.0 s``.
  A towed array's contact also reports ``left/right ambiguity`` (``open`` or ``resolved``),
  and its message says ``left/right ambiguous`` while it is open.

Status names start with the node's fully qualified name without its leading slash
(:func:`status_prefix`): ``tracker: node`` in the root namespace, ``a/tracker: node`` for
``/a/tracker``, so two trackers in two namespaces are told apart (rqt's Runtime Monitor and a
diagnostic aggregator key statuses by name).

Values are strings (``KeyValue``): counts, rates per second over the last period, ages in
wall seconds, percentiles in milliseconds, drops by reason since start.  At most
``diagnostics_max_contacts`` contact statuses are published, the worst levels first (the
node's status says how many were left out).
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass
from typing import Any

from ppf_tma.core.quality import QUALITY_NAMES
from ppf_tma.interface.conversions import header_fields
from ppf_tma.interface.feed_stats import ContactStats, FeedStats, percentiles_ms

OK, WARN, ERROR = 0, 1, 2
LEVEL_NAMES = ("OK", "WARN", "ERROR")
Fields = dict[str, Any]


@dataclass(frozen=True)
class DiagnosticLimits:
    """The thresholds of the module doc (node options ``diag_*``)."""

    odom_age_warn_s: float = 2.0
    odom_age_error_s: float = 10.0
    estimate_age_warn_s: float = 120.0
    estimate_age_error_s: float = 600.0
    position_sigma_warn_m: float = 5000.0
    processing_warn_ms: float = 100.0
    processing_error_ms: float = 1000.0
    backlog_warn: int = 100
    max_contacts: int = 100


def _values(items: dict[str, object]) -> list[Fields]:
    def text(v: object) -> str:
        return f"{v:.6g}" if isinstance(v, float) else str(v)

    return [{"key": k, "value": text(v)} for k, v in items.items()]


def _drops_text(drops: Counter[str]) -> str:
    return ", ".join(f"{k}={v}" for k, v in sorted(drops.items()) if v) or "none"


def _status(
    level: int, name: str, hardware_id: str, problems: list[str], values: Fields
) -> Fields:
    message = "; ".join(problems) if problems else "ok"
    return {
        "level": bytes([level]),
        "name": name,
        "message": message,
        "hardware_id": hardware_id,
        "values": _values(values),
    }


def status_prefix(fully_qualified_name: str) -> str:
    """The prefix of a node's status names: its fully qualified name without the leading
    slash (``/a/tracker`` -> ``a/tracker``; ``/tracker`` -> ``tracker``).

    :param fully_qualified_name: the node's namespace and name (rclpy's
        ``get_fully_qualified_name()``).
    """
    return fully_qualified_name.lstrip("/") or fully_qualified_name


class DiagnosticsReport:
    """Builds one ``DiagnosticArray`` per call from the feed's statistics.

    :param node_name: the prefix of the status names (:func:`status_prefix`): ``<node>: node``,
        ``<node>: contact <id>``; also their ``hardware_id``.
    :param limits: the thresholds.
    """

    def __init__(self, node_name: str, limits: DiagnosticLimits) -> None:
        self.node_name = node_name
        self.limits = limits
        self._last_s: float | None = None
        self._last_drops: Counter[str] = Counter()
        self._last_received: dict[str, int] = {}
        self._last_contact_drops: dict[str, Counter[str]] = {}
        self._last_legs: dict[str, int] = {}

    def __call__(
        self,
        stats: FeedStats,
        scans: dict[str, int],
        backlog: int,
        now_s: float,
        stamp_s: float,
        frame_id: str = "",
        held: int = 0,
        memory_bytes: int = 0,
        gated: dict[str, tuple[int, int]] | None = None,
        legs: dict[str, tuple[int, float]] | None = None,
    ) -> Fields:
        """The ``DiagnosticArray`` fields now.

        :param stats: the feed's statistics.
        :param scans: bearings used per tracked contact.
        :param backlog: bearings queued.
        :param now_s: monotonic time, s.
        :param stamp_s: the header stamp (the node's clock), s.
        :param frame_id: the header frame.
        :param held: bearings waiting (reorder window, odometry hold, time-jump agreement).
        :param memory_bytes: bytes of the contacts' filters (counted in memory_budget_mb).
        :param gated: per tracked contact, the bearings the gate refused, in all and in a
            row (:meth:`~ppf_tma.core.tracking.Tracker.gated_scans_of`; None: not reported).
        :param legs: per tracked contact, its leg index and the current leg's start
            (:meth:`~ppf_tma.core.tracking.Tracker.legs_of`; None: not reported).
        """
        period = None if self._last_s is None else max(now_s - self._last_s, 1e-9)
        received: dict[str, int] = {}
        contact_drops: dict[str, Counter[str]] = {}
        contacts = []
        for cid in sorted(scans):
            contact = stats.contacts.get(cid, ContactStats())
            status = self._contact(cid, contact, scans[cid], now_s, period)
            if gated is not None:
                total, in_a_row = gated.get(cid, (0, 0))
                status["values"] += _values({"gated scans": total, "gated in a row": in_a_row})
            if legs is not None:
                self._legs(status, cid, *legs.get(cid, (0, math.nan)))
            contacts.append(status)
            received[cid] = contact.received
            contact_drops[cid] = Counter(contact.drops)
        contacts.sort(key=lambda status: -status["level"][0])  # stable: by id within a level
        shown = contacts[: self.limits.max_contacts]
        node = self._node(stats, len(scans), backlog, now_s, period, len(contacts) - len(shown))
        node["values"] += _values({"held": held, "filters memory mb": memory_bytes / 2**20})
        self._last_s, self._last_drops = now_s, Counter(stats.drops)
        self._last_received, self._last_contact_drops = received, contact_drops
        return {"header": header_fields(stamp_s, frame_id), "status": [node, *shown]}

    def _legs(self, status: Fields, cid: str, leg: int, start_s: float) -> None:
        """Add a contact's leg values, and the news of a leg change since the last report
        to its message."""
        status["values"] += _values({"leg": leg, "leg start s": start_s})
        last = self._last_legs.get(cid, 0)
        if leg != last:
            note = (
                f"leg change: leg {leg} from {start_s:.1f} s"
                if leg > last
                else f"leg change withdrawn: back on leg {leg} from {start_s:.1f} s"
            )
            status["message"] = (
                note if status["message"] == "ok" else (f"{status['message']}; {note}")
            )
        self._last_legs[cid] = leg

    def _node(
        self,
        stats: FeedStats,
        contacts: int,
        backlog: int,
        now_s: float,
        period: float | None,
        omitted: int,
    ) -> Fields:
        lim = self.limits
        level, problems = OK, []
        if stats.last_odometry_s is None:
            level, problems = WARN, ["no odometry received yet"]
            odom_age = math.nan
        else:
            odom_age = now_s - stats.last_odometry_s
            if odom_age > lim.odom_age_warn_s:
                level = ERROR if odom_age > lim.odom_age_error_s else WARN
                problems.append(f"odometry {odom_age:.1f} s old")
        p50, p99 = percentiles_ms(stats.timings)
        if p99 > lim.processing_warn_ms:
            level = max(level, ERROR if p99 > lim.processing_error_ms else WARN)
            problems.append(f"p99 processing {p99:.0f} ms per bearing")
        if backlog >= lim.backlog_warn:
            level = max(level, WARN)
            problems.append(f"{backlog} bearings queued")
        recent = stats.drops - self._last_drops
        if period is not None and sum(recent.values()) > 0:
            level = max(level, WARN)
            problems.append(f"dropped in the last {period:.1f} s: {_drops_text(recent)}")
        values: Fields = {
            "level": LEVEL_NAMES[level],
            "contacts": contacts,
            "contacts not listed": omitted,
            "bearings received": stats.received["bearing"],
            "odometry received": stats.received["odometry"],
            "fixes received": stats.received["fix"],
            "bearings of other shards": stats.received["other_shard"],
            "odometry age s": odom_age,
            "backlog": backlog,
            "processing p50 ms": p50,
            "processing p99 ms": p99,
            "time jumps": stats.time_jumps,
            "drops": _drops_text(stats.drops),
        }
        for reason, count in sorted(stats.drops.items()):
            values[f"dropped {reason}"] = count
        return _status(level, f"{self.node_name}: node", self.node_name, problems, values)

    def _contact(
        self, cid: str, contact: ContactStats, scans: int, now_s: float, period: float | None
    ) -> Fields:
        lim = self.limits
        level, problems = OK, []
        age = math.nan if contact.last_estimate_s is None else now_s - contact.last_estimate_s
        if not contact.valid:
            level = ERROR
            problems.append("estimate not finite")
        if age > lim.estimate_age_warn_s:
            level = max(level, ERROR if age > lim.estimate_age_error_s else WARN)
            problems.append(f"last estimate {age:.0f} s ago")
        if contact.position_sigma_m > lim.position_sigma_warn_m:
            level = max(level, WARN)
            problems.append(f"position sigma {contact.position_sigma_m:.0f} m")
        recent = contact.drops - self._last_contact_drops.get(cid, Counter())
        if sum(recent.values()) > 0:
            level = max(level, WARN)
            problems.append(f"dropped recently: {_drops_text(recent)}")
        rate = math.nan
        if period is not None and cid in self._last_received:
            rate = (contact.received - self._last_received[cid]) / period
        p50, p99 = percentiles_ms(contact.timings)
        values: Fields = {
            "level": LEVEL_NAMES[level],
            "scans": scans,
            "bearings received": contact.received,
            "bearing rate hz": rate,
            "estimate age s": age,
            "position sigma m": contact.position_sigma_m,
            "processing p50 ms": p50,
            "processing p99 ms": p99,
            "drops": _drops_text(contact.drops),
            **quality_values(contact),
        }
        if contact.towed:
            values["left/right ambiguity"] = "resolved" if contact.ambiguity_resolved else "open"
        name = f"{self.node_name}: contact {cid}"
        status = _status(level, name, self.node_name, problems, values)
        if contact.estimates:
            quality = f"solution {QUALITY_NAMES[contact.quality]}"
            if not contact.ambiguity_resolved:
                quality += ", left/right ambiguous"
            status["message"] = quality if not problems else f"{quality}; {status['message']}"
        return status


def quality_values(contact: ContactStats) -> Fields:
    """A contact's solution-quality values (its last estimate's).

    :param contact: the contact's statistics.
    """
    return {
        "quality": QUALITY_NAMES[contact.quality],
        "range sigma m": contact.range_sigma_m,
        "course sigma deg": math.degrees(contact.course_sigma_rad),
        "speed sigma mps": contact.speed_sigma_mps,
        "bearing rate residual deg/min": math.degrees(contact.bearing_rate_residual_rad_s) * 60.0,
    }

"""What the tracker feed counts for the operator: drops by reason, rates, processing times.

Bounded: node-level counters are keyed by a fixed set of reasons; per-contact statistics
exist only for contacts the tracker holds (forgotten when a contact is dropped), and the
processing-time samples are kept in fixed-length rings.
"""

from __future__ import annotations

import math
from collections import Counter, deque
from dataclasses import dataclass, field

import numpy as np

from ppf_tma.core.quality import QUALITY_UNOBSERVABLE
from ppf_tma.core.tracking import TrackOutput

NODE_TIMINGS = 2000
"""Processing times kept for the node's percentiles (the most recent)."""
CONTACT_TIMINGS = 200
"""Processing times kept per contact."""


def percentiles_ms(samples_s: deque[float] | list[float]) -> tuple[float, float]:
    """``(p50, p99)`` of processing times in milliseconds, nearest rank (NaN when there is
    none).  Plain Python: it runs for every contact once a second, and numpy's percentile
    costs ten times more on a few hundred samples.

    :param samples_s: durations, s.
    """
    if not samples_s:
        return math.nan, math.nan
    ordered = sorted(samples_s)
    last = len(ordered) - 1
    return 1e3 * ordered[round(0.5 * last)], 1e3 * ordered[round(0.99 * last)]


@dataclass
class ContactStats:
    """One tracked contact's figures.

    :ivar received: bearings received since the contact was created.
    :ivar estimates: estimates published.
    :ivar last_estimate_s: monotonic time of the last estimate, s.
    :ivar position_sigma_m: square root of the trace of the last position covariance, m.
    :ivar valid: whether the last estimate was finite.
    :ivar drops: bearings of this contact dropped, by reason.
    :ivar timings: recent processing times per bearing, s.
    :ivar quality: the last estimate's quality state (:mod:`ppf_tma.core.quality`).
    :ivar range_sigma_m: its range sigma, m.
    :ivar course_sigma_rad: its course sigma, rad.
    :ivar speed_sigma_mps: its speed sigma, m/s.
    :ivar bearing_rate_residual_rad_s: its bearing-rate residual, rad/s.
    :ivar towed: whether the contact is a towed array's (its estimates carried a mirror).
    :ivar ambiguity_resolved: whether its left/right ambiguity is resolved.
    """

    received: int = 0
    estimates: int = 0
    last_estimate_s: float | None = None
    position_sigma_m: float = math.nan
    valid: bool = True
    drops: Counter[str] = field(default_factory=Counter)
    timings: deque[float] = field(default_factory=lambda: deque(maxlen=CONTACT_TIMINGS))
    quality: int = QUALITY_UNOBSERVABLE
    range_sigma_m: float = math.nan
    course_sigma_rad: float = math.nan
    speed_sigma_mps: float = math.nan
    bearing_rate_residual_rad_s: float = math.nan
    towed: bool = False
    ambiguity_resolved: bool = True


@dataclass
class FeedStats:
    """The feed's counters (see the module doc).

    :ivar drops: dropped inputs by reason (rejection kind or intake policy), since start.
    :ivar received: messages received, by topic kind (``bearing``, ``odometry``).
    :ivar time_jumps: resets after a time jump.
    :ivar last_odometry_s: monotonic time of the last accepted odometry, s.
    :ivar timings: recent processing times per bearing, s.
    :ivar contacts: per tracked contact.
    """

    drops: Counter[str] = field(default_factory=Counter)
    received: Counter[str] = field(default_factory=Counter)
    time_jumps: int = 0
    last_odometry_s: float | None = None
    timings: deque[float] = field(default_factory=lambda: deque(maxlen=NODE_TIMINGS))
    contacts: dict[str, ContactStats] = field(default_factory=dict)

    def drop(self, reason: str, contact_id: str = "", count: int = 1) -> None:
        """Count dropped inputs (also on their contact when that is tracked).

        :param reason: the reason (a fixed set: rejection kinds and intake policies).
        :param contact_id: their contact, if any.
        :param count: how many.
        """
        self.drops[reason] += count
        stats = self.contacts.get(contact_id)
        if stats is not None:
            stats.drops[reason] += count

    def bearing_received(self, contact_id: str) -> None:
        """Count a received bearing.

        :param contact_id: its contact.
        """
        self.received["bearing"] += 1
        stats = self.contacts.get(contact_id)
        if stats is not None:
            stats.received += 1

    def processed(
        self,
        contact_id: str,
        seconds: float,
        now_s: float,
        covariance: np.ndarray | None,
        valid: bool = True,
        output: TrackOutput | None = None,
    ) -> None:
        """Record a processed bearing (and its estimate, when *covariance* is given).

        :param contact_id: the contact.
        :param seconds: processing time, s.
        :param now_s: monotonic time, s.
        :param covariance: the estimate's ``(4, 4)`` covariance, or None when none was made.
        :param valid: whether the estimate is finite.
        :param output: the estimate, for its quality (None: not recorded).
        """
        self.timings.append(seconds)
        if covariance is None:
            return
        stats = self.contacts.get(contact_id)
        if stats is None:
            stats = self.contacts[contact_id] = ContactStats(received=1)
        stats.timings.append(seconds)
        stats.estimates += 1
        stats.last_estimate_s = now_s
        stats.valid = valid
        trace = float(covariance[0, 0] + covariance[2, 2])
        stats.position_sigma_m = math.sqrt(trace) if trace >= 0.0 else math.nan
        if output is not None:
            stats.quality = output.quality
            stats.range_sigma_m = output.range_sigma_m
            stats.course_sigma_rad = output.course_sigma_rad
            stats.speed_sigma_mps = output.speed_sigma_mps
            stats.bearing_rate_residual_rad_s = output.bearing_rate_residual_rad_s
            stats.towed = stats.towed or output.mirror_state is not None
            stats.ambiguity_resolved = output.ambiguity_resolved

    def forget(self, contact_id: str) -> None:
        """Drop a contact's statistics (the contact is gone).

        :param contact_id: the contact.
        """
        self.contacts.pop(contact_id, None)

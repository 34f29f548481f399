"""Where a :class:`~ppf_tma.interface.feed.TrackerFeed`'s bearings wait before a filter takes
them: one :class:`WaitingBearings`, the feed's, and the one owner of the odometry's
:attr:`~ppf_tma.core.tracking.OdometryBuffer.keep_from_s`.

A bearing waits for one of four things, each in the part of the structure cut for it:

* a filter (:attr:`WaitingBearings.queued`, :mod:`ppf_tma.interface.intake`): queued per
  contact behind a slow tracker, served round-robin (the node's :meth:`TrackerFeed.work`);
* its contact's other sensors (:attr:`WaitingBearings.reorder`,
  :mod:`ppf_tma.interface.reorder`): held in stamp order for ``reorder_window_s``;
* the odometry of its stamp (:attr:`WaitingBearings.for_odometry`, :class:`OdometryHold`):
  a bearing newer than the newest odometry (another topic, another queue) is held in stamp
  order until odometry at or after its stamp comes, or ``odom_wait_s`` of the caller's clock
  has passed (then it is processed with the odometry extrapolated), at most
  ``max_held_bearings`` (the oldest processed at once beyond); the simulation's advice
  replay (:mod:`ppf_tma.interface.simulated_advice`) feeds its tracker through one too;
* a time jump's agreement (:attr:`WaitingBearings.parked`, :class:`Parking`): stamped on a
  candidate timeline that waits for ``time_jump_confirm`` samples to agree
  (:mod:`ppf_tma.core.tracking.timeline`), at most ``max_held_bearings`` (the oldest dropped
  beyond, ``parked_full``).

The odometry they need: a bearing queued or held in the reorder window may wait while newer
odometry comes; the odometry buffer is trimmed to ``odom_buffer_s`` of its newest sample, but
not past what the oldest of them needs (``keep_from_s``, within the buffer's sample cap).  The
bound is lowered as bearings start to wait (:meth:`WaitingBearings.keep`) and made exact after
each work slice and flush (:meth:`WaitingBearings.refresh_bound`).  Parked bearings are on
another timeline and bearings held for odometry are newer than the newest: neither needs
older odometry.
"""

from __future__ import annotations

import bisect
import math
from collections import deque
from collections.abc import Iterator
from dataclasses import dataclass

from ppf_tma.core.tracking import BearingInput, OdometrySample, Rejection, Tracker, TrackResult
from ppf_tma.interface.intake import BearingIntake
from ppf_tma.interface.reorder import ReorderBuffer

Waiting = tuple[BearingInput, float]
"""A bearing and the time it arrived at (the caller's clock)."""


@dataclass(frozen=True)
class _Held:
    bearing: BearingInput
    since: float


class OdometryHold:
    """A tracker's bearings that wait for the odometry of their stamp, in stamp order (module
    doc): every bearing and odometry sample of the tracker goes in through it.

    :param tracker: the tracker.
    """

    def __init__(self, tracker: Tracker) -> None:
        self.tracker = tracker
        self._held: list[_Held] = []

    def __len__(self) -> int:
        return len(self._held)

    def clear(self) -> None:
        """Forget every held bearing."""
        self._held.clear()

    def bearing(self, bearing: BearingInput, since: float | None = None) -> list[TrackResult]:
        """Run a bearing through its contact's filter, or hold it until its odometry comes.

        :param bearing: the received bearing.
        :param since: the caller's clock for the hold (default: the bearing's stamp).
        :returns: the results produced now (empty when the bearing is held, for odometry or
            by a tentative contact; several when it completes a contact's initiation):
            estimates, or why a bearing was dropped.
        """
        tracker = self.tracker
        rejected = tracker.bearing_rejection(bearing)
        if rejected is not None:
            return [rejected]
        cfg = tracker.config
        newest = tracker.odometry.newest_time
        if cfg.odom_wait_s <= 0.0 or (newest is not None and bearing.time_s <= newest):
            return tracker.process_valid(bearing)
        held = _Held(bearing, float(bearing.time_s) if since is None else since)
        oldest = self._held.pop(0).bearing if len(self._held) >= cfg.max_held_bearings else None
        bisect.insort(self._held, held, key=lambda h: h.bearing.time_s)
        return [] if oldest is None else tracker.process_valid(oldest)

    def odometry(self, sample: OdometrySample, checked: bool = False) -> list[TrackResult]:
        """Buffer an ownship sample (:meth:`Tracker.add_odometry`) and process the held
        bearings stamped at or before it, in stamp order.

        :param sample: the ownship odometry.
        :param checked: the sample passed the odometry checks already.
        :returns: a :class:`Rejection` if the sample was dropped, else the results of the
            released bearings.
        """
        refused: list[TrackResult] = list(self.tracker.add_odometry(sample, checked))
        if refused:
            return refused
        stamp = sample.time_s
        ready = [h.bearing for h in self._held if h.bearing.time_s <= stamp]
        if ready:
            self._held = [h for h in self._held if h.bearing.time_s > stamp]
        return [r for b in ready for r in self.tracker.process_valid(b)]

    def flush(self, now: float | None) -> list[TrackResult]:
        """Process the bearings held ``odom_wait_s`` or more by *now* (all when *now* is
        None), in stamp order.

        :param now: the caller's clock (as given to :meth:`bearing`).
        """
        if now is None:
            due, self._held = self._held, []
        else:
            limit = now - self.tracker.config.odom_wait_s
            due = [h for h in self._held if h.since <= limit]
            self._held = [h for h in self._held if h.since > limit]
        return [r for h in due for r in self.tracker.process_valid(h.bearing)]

    def take(self, newer_than: float = -math.inf) -> list[Waiting]:
        """Remove the held bearings stamped after *newer_than*; return them with the time
        they were held at (in stamp order), unprocessed.

        :param newer_than: a stamp, s (default: every held bearing).
        """
        taken = [(h.bearing, h.since) for h in self._held if h.bearing.time_s > newer_than]
        self._held = [h for h in self._held if h.bearing.time_s <= newer_than]
        return taken


class Parking:
    """Bearings parked while a candidate timeline waits for agreement, in arrival order."""

    def __init__(self) -> None:
        self._parked: deque[Waiting] = deque()

    def __len__(self) -> int:
        return len(self._parked)

    def __iter__(self) -> Iterator[Waiting]:
        return iter(self._parked)

    def park(self, bearing: BearingInput, since: float, max_bearings: int) -> Rejection | None:
        """Park a bearing; when more than *max_bearings* would be parked, drop the oldest and
        return why (``parked_full``).

        :param bearing: the bearing.
        :param since: its arrival time.
        :param max_bearings: ``max_held_bearings``.
        """
        self._parked.append((bearing, since))
        if len(self._parked) <= max_bearings:
            return None
        old, _ = self._parked.popleft()
        return Rejection(
            "parked_full",
            f"bearing of {old.contact_id!r} at {old.time_s:.3f} s dropped: "
            "max_held_bearings bearings already wait for a time jump's agreement",
            old.contact_id,
        )

    def take(self) -> list[Waiting]:
        """Remove and return every parked bearing, in arrival order."""
        parked, self._parked = list(self._parked), deque()
        return parked

    def clear(self) -> None:
        """Drop every parked bearing."""
        self._parked.clear()


class WaitingBearings:
    """Every bearing a feed took and its tracker has not (module doc).

    :param tracker: the feed's tracker (its odometry's bound is set here; its bearings and
        odometry go in through :attr:`for_odometry`).
    :param queued: the queues of :meth:`TrackerFeed.enqueue` (None: the feed processes each
        bearing as it comes).
    :param reorder: the reorder window.
    """

    def __init__(
        self, tracker: Tracker, queued: BearingIntake | None, reorder: ReorderBuffer
    ) -> None:
        self.tracker = tracker
        self.queued = queued
        self.reorder = reorder
        self.for_odometry = OdometryHold(tracker)
        self.parked = Parking()

    @property
    def held(self) -> int:
        """Bearings held (not queued): in the reorder window, for odometry, or for a time
        jump's agreement."""
        return len(self.reorder) + len(self.for_odometry) + len(self.parked)

    # -- the odometry they need -----------------------------------------------------------

    def keep(self, stamp_s: float) -> None:
        """A bearing stamped *stamp_s* waits: lower the odometry's bound to it.

        :param stamp_s: the bearing's stamp.
        """
        odometry = self.tracker.odometry
        odometry.keep_from_s = min(odometry.keep_from_s, float(stamp_s))

    def refresh_bound(self) -> None:
        """Make the odometry's bound the oldest stamp of the bearings queued and held in the
        reorder window (``inf`` when none waits).  O(1) when none waits or when the bound
        keeps no more than ``odom_buffer_s`` anyway; else O(waiting)."""
        odometry = self.tracker.odometry
        queued = len(self.queued) if self.queued is not None else 0
        if not queued and not len(self.reorder):
            odometry.keep_from_s = math.inf
            return
        newest = odometry.newest_time
        if newest is None or odometry.keep_from_s >= newest - odometry.keep_s:
            return  # the bound holds nothing back yet
        oldest = self.queued.oldest_stamp() if self.queued is not None else math.inf
        odometry.keep_from_s = min(oldest, self.reorder.oldest_stamp())

    @property
    def keep_from_s(self) -> float:
        """The odometry's bound: the oldest stamp a waiting bearing may still need."""
        return self.tracker.odometry.keep_from_s

    # -- a time jump and a reset ----------------------------------------------------------

    def take_old(self, newer_than: float, now_s: float) -> list[Waiting]:
        """Remove the queued and held bearings stamped after *newer_than* (the old timeline's,
        to be processed before a reset), in stamp order; a queued one with *now_s*.

        :param newer_than: the new timeline's start plus ``time_jump_threshold_s``, s.
        :param now_s: the caller's clock.
        """
        queued = self.queued.take_newer_than(newer_than) if self.queued is not None else []
        old = [(b, now_s) for b in queued]
        old += self.reorder.take_newer_than(newer_than) + self.for_odometry.take(newer_than)
        return sorted(old, key=lambda item: item[0].time_s)

    def take_held(self) -> list[Waiting]:
        """Remove every held bearing (reorder window, odometry hold, parked: the new
        timeline's, to go on after a reset), in stamp order."""
        kept = self.reorder.take_newer_than(-math.inf) + self.for_odometry.take()
        kept += self.parked.take()
        return sorted(kept, key=lambda item: item[0].time_s)

    def clear(self, queues: bool = False) -> None:
        """Drop the bearings held in the reorder window, for odometry and parked and, with
        *queues*, the queued ones and their rate-limit state; the bound is then the oldest
        queued stamp.

        :param queues: also drop the queued bearings.
        """
        self.reorder.clear()
        self.for_odometry.clear()
        self.parked.clear()
        if queues and self.queued is not None:
            self.queued.clear()
        self.tracker.odometry.keep_from_s = (
            self.queued.oldest_stamp() if self.queued is not None else math.inf
        )

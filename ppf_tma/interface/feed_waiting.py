"""Bearings that wait in a :class:`~ppf_tma.interface.feed.TrackerFeed` before the tracker
takes them, and the odometry they need.

* Parked bearings: stamped on a candidate timeline that waits for ``time_jump_confirm``
  samples to agree (:mod:`ppf_tma.core.tracking.timeline`), at most ``max_held_bearings``
  (the oldest dropped beyond, ``parked_full``).
* The odometry of waiting bearings: a bearing queued behind a slow filter (the intake) or
  held in the reorder window may wait while newer odometry comes; the odometry buffer is
  trimmed to ``odom_buffer_s`` of its newest sample, but not past what the oldest waiting
  bearing needs (:attr:`~ppf_tma.core.tracking.OdometryBuffer.keep_from_s`, within the
  buffer's sample cap).  The bound is lowered as bearings start to wait
  (:func:`keep_odometry_from`) and made exact after each work slice and flush
  (:func:`refresh_odometry_bound`).  Parked bearings are on another timeline and bearings held
  for odometry are newer than the newest: neither needs older odometry.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterator

from ppf_tma.core.tracking import BearingInput, OdometryBuffer, Rejection
from ppf_tma.interface.intake import BearingIntake
from ppf_tma.interface.reorder import ReorderBuffer

Waiting = tuple[BearingInput, float]
"""A bearing and the time it arrived at (the caller's clock)."""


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


def keep_odometry_from(odometry: OdometryBuffer, stamp_s: float) -> None:
    """A bearing stamped *stamp_s* waits: lower the odometry's bound to it.

    :param odometry: the tracker's odometry buffer.
    :param stamp_s: the bearing's stamp.
    """
    odometry.keep_from_s = min(odometry.keep_from_s, float(stamp_s))


def refresh_odometry_bound(
    odometry: OdometryBuffer, intake: BearingIntake | None, reorder: ReorderBuffer
) -> None:
    """Make the odometry's bound the oldest stamp of the bearings queued in *intake* and held
    in *reorder* (``inf`` when none waits).  O(1) when none waits or when the bound keeps no
    more than ``odom_buffer_s`` anyway; else O(waiting).

    :param odometry: the tracker's odometry buffer.
    :param intake: the feed's queues (None: none).
    :param reorder: the feed's reorder window.
    """
    queued = len(intake) if intake is not None else 0
    if not queued and not len(reorder):
        odometry.keep_from_s = math.inf
        return
    newest = odometry.newest_time
    if newest is None or odometry.keep_from_s >= newest - odometry.keep_s:
        return  # the bound holds nothing back yet
    oldest = intake.oldest_stamp() if intake is not None else math.inf
    odometry.keep_from_s = min(oldest, reorder.oldest_stamp())

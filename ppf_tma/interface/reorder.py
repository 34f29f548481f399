"""The reorder window: several sensors on one contact, applied in stamp order.

A filter takes a contact's bearings in stamp order, so a bearing that arrives after one of
its contact stamped later is stale and dropped.  Two arrays on one contact (bow and flank,
a towed array with its own latency) interleave their stamps but not their arrivals: without
a window every bearing of the slower array is stale.  The window holds each bearing
``reorder_window_s`` and releases a contact's held bearings in stamp order:

* on the caller's clock (wall time live, bag time in ``bag track``): a bearing held for the
  window is released, with every bearing of its contact stamped before it;
* on the stamps: when a bearing of the contact stamped ``reorder_window_s`` or more later
  arrives, the older ones are released at once (a stream faster than real time, a replay at
  a high rate, does not wait on the wall clock).

So a bearing is used when it arrives less than ``reorder_window_s`` (wall) after a bearing of
its contact stamped later, and is stamped less than ``reorder_window_s`` before the newest of
its contact; later ones are stale as without the window.  Every estimate is delayed by up to
the window (in real time; the stamp rule releases fast streams sooner).  The released bearing
keeps its arrival time, so the odometry hold (``odom_wait_s``) counts from its arrival: the
two holds overlap, a bearing waits at most the longer of the two.  At most ``max_bearings``
are held; beyond, the one held longest is released early (with its contact's older ones).
"""

from __future__ import annotations

import bisect
import itertools
import math
from dataclasses import dataclass, field

from ppf_tma.core.tracking import BearingInput

Released = tuple[BearingInput, float]
"""A released bearing and the time it arrived at (the caller's clock)."""


@dataclass(order=True)
class _Entry:
    stamp: float
    seq: int
    since: float = field(compare=False)
    bearing: BearingInput = field(compare=False)


class ReorderBuffer:
    """The window of the module doc.

    :param window_s: ``reorder_window_s`` (0: every bearing is released at once).
    :param max_bearings: most bearings held.
    """

    def __init__(self, window_s: float, max_bearings: int) -> None:
        self.window_s = float(window_s)
        self.max_bearings = int(max_bearings)
        self._held: dict[str, list[_Entry]] = {}  # per contact, in stamp order
        self._size = 0
        self._seq = itertools.count()

    def __len__(self) -> int:
        """Bearings held."""
        return self._size

    def push(self, bearing: BearingInput, now_s: float) -> list[Released]:
        """Hold a bearing; return what it releases (its contact's bearings stamped a window
        or more before the newest, and the longest held beyond ``max_bearings``).

        :param bearing: a bearing (validated).
        :param now_s: its arrival time on the caller's clock, s.
        """
        if self.window_s <= 0.0:
            return [(bearing, now_s)]
        cid = bearing.contact_id
        entries = self._held.setdefault(cid, [])
        bisect.insort(entries, _Entry(float(bearing.time_s), next(self._seq), now_s, bearing))
        self._size += 1
        released = self._release(cid, entries[-1].stamp - self.window_s)
        if self._size > self.max_bearings:
            released += self._release_longest_held()
        return _in_stamp_order(released)

    def due(self, now_s: float | None) -> list[Released]:
        """Release the bearings held for the window by *now_s* (each with its contact's
        older ones), in stamp order.

        :param now_s: the caller's clock, s (None: release everything, e.g. at a bag's end).
        """
        if now_s is None:
            return self.take_newer_than(-math.inf)
        limit = now_s - self.window_s
        released: list[_Entry] = []
        for cid in list(self._held):
            entries = self._held[cid]
            ripe = [e.stamp for e in entries if e.since <= limit]
            if ripe:
                released += self._release(cid, max(ripe))
        return _in_stamp_order(released)

    def take_newer_than(self, time_s: float) -> list[Released]:
        """Remove and return the held bearings stamped after *time_s*, in stamp order.

        :param time_s: a stamp, s.
        """
        taken: list[_Entry] = []
        for cid in list(self._held):
            entries = self._held[cid]
            keep = [e for e in entries if e.stamp <= time_s]
            taken += [e for e in entries if e.stamp > time_s]
            if keep:
                self._held[cid] = keep
            else:
                del self._held[cid]
        self._size -= len(taken)
        return [(e.bearing, e.since) for e in sorted(taken)]

    def clear(self) -> int:
        """Drop every held bearing; return how many were held."""
        count = self._size
        self._held.clear()
        self._size = 0
        return count

    def _release(self, cid: str, up_to_stamp: float) -> list[_Entry]:
        """Remove the contact's entries stamped at or before *up_to_stamp*."""
        entries = self._held[cid]
        cut = 0
        while cut < len(entries) and entries[cut].stamp <= up_to_stamp:
            cut += 1
        out = entries[:cut]
        if cut == len(entries):
            del self._held[cid]
        else:
            del entries[:cut]
        self._size -= cut
        return out

    def _release_longest_held(self) -> list[_Entry]:
        cid, entry = min(
            ((c, e) for c, entries in self._held.items() for e in entries),
            key=lambda item: (item[1].since, item[1].seq),
        )
        return self._release(cid, entry.stamp)


def _in_stamp_order(entries: list[_Entry]) -> list[Released]:
    return [(e.bearing, e.since) for e in sorted(entries)]

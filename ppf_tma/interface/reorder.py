"""The reorder window: several sensors on one contact, applied in stamp order.

A filter takes a contact's bearings in stamp order, so a bearing that arrives after one of
its contact stamped later is stale and dropped.  Two arrays on one contact (bow and flank,
a towed array with its own latency) interleave their stamps but not their arrivals: without
a window every bearing of the slower array is stale.

The window holds only what needs it: a contact's bearings go through at once while one
sensor (``header.frame_id``) reports it, and are held once a second sensor has reported it
within ``sensor_memory_s`` (stamp time; the tracker's ``contact_timeout``, the time one
sensor's bearings keep a contact alive) of its newest bearing.  So a one-sensor contact
costs no latency; the first bearing of a second sensor arrives unheld, and when a bearing of
the first sensor stamped after it was already processed, it is stale (dropped and counted as
``stale``).  A held bearing is released, with every bearing of its contact stamped before it:

* when every sensor reporting the contact has reported a bearing stamped at or after it (each
  sensor's own bearings arrive in stamp order, so nothing older can still come from them: the
  release waits for the slowest sensor, not for the whole window);
* when it has been held ``reorder_window_s`` on the caller's clock (wall time live, bag time
  in ``bag track``): a sensor that missed a scan or stopped reporting holds it no longer;
* on the stamps: when a bearing of the contact stamped ``reorder_window_s`` or more later
  arrives (a stream faster than real time, a replay at a high rate, does not wait on the wall
  clock).

So a bearing is used when it arrives less than ``reorder_window_s`` (wall) after a bearing of
its contact stamped later, and is stamped less than ``reorder_window_s`` before the newest of
its contact; later ones are stale as without the window.  The released bearing keeps its
arrival time, so the odometry hold (``odom_wait_s``) counts from its arrival: the two holds
overlap, a bearing waits at most the longer of the two.  At most ``max_bearings`` are held;
beyond, the one held longest is released early (with its contact's older ones).  The sensors
are remembered for at most :func:`sensor_log_contacts` contacts (least recently seen
forgotten) and :data:`SENSORS_PER_CONTACT` sensors each (the newest kept).
"""

from __future__ import annotations

import bisect
import itertools
import math
from collections import OrderedDict
from dataclasses import dataclass, field

from ppf_tma.core.tracking import BearingInput

Released = tuple[BearingInput, float]
"""A released bearing and the time it arrived at (the caller's clock)."""
MIN_SENSOR_LOG_CONTACTS = 64
"""Fewest contacts whose sensors are remembered (see :func:`sensor_log_contacts`)."""
SENSORS_PER_CONTACT = 4
"""Most sensors remembered per contact (those with the newest bearings)."""


@dataclass(order=True)
class _Entry:
    stamp: float
    seq: int
    since: float = field(compare=False)
    bearing: BearingInput = field(compare=False)


def sensor_log_contacts(max_contacts: int) -> int:
    """Most contacts whose sensors are remembered (least recently seen forgotten): twice
    ``max_contacts``, at least :data:`MIN_SENSOR_LOG_CONTACTS` (the bearings of contacts the
    tracker refuses pass through the window too).

    :param max_contacts: the tracker's ``max_contacts``.
    """
    return max(2 * max_contacts, MIN_SENSOR_LOG_CONTACTS)


class SensorLog:
    """The sensors reporting each contact: the newest stamp of each, those within
    *memory_s* of the contact's newest bearing (bounded: see the module doc).

    :param memory_s: how long a sensor counts after its last bearing, stamp time, s.
    :param max_contacts: most contacts remembered (:func:`sensor_log_contacts`).
    """

    def __init__(self, memory_s: float, max_contacts: int) -> None:
        self.memory_s = float(memory_s)
        self.max_contacts = int(max_contacts)
        self._contacts: OrderedDict[str, dict[str, float]] = OrderedDict()

    def __len__(self) -> int:
        """Contacts remembered."""
        return len(self._contacts)

    def seen(self, bearing: BearingInput) -> dict[str, float]:
        """Record a bearing; return the contact's sensors now, each with its newest stamp.

        :param bearing: a bearing.
        """
        cid, stamp = bearing.contact_id, float(bearing.time_s)
        sensors = self._contacts.pop(cid, None) or {}
        sensors[bearing.sensor] = max(sensors.get(bearing.sensor, -math.inf), stamp)
        if len(sensors) > 1:
            since = max(sensors.values()) - self.memory_s
            sensors = {s: t for s, t in sensors.items() if t >= since}
            if len(sensors) > SENSORS_PER_CONTACT:
                newest = sorted(sensors.items(), key=lambda item: -item[1])
                sensors = dict(newest[:SENSORS_PER_CONTACT])
        self._contacts[cid] = sensors
        while len(self._contacts) > self.max_contacts:
            self._contacts.popitem(last=False)
        return sensors

    def forget(self, contact_id: str) -> None:
        """Forget a contact's sensors (it was dropped).

        :param contact_id: the contact.
        """
        self._contacts.pop(contact_id, None)

    def clear(self) -> None:
        """Forget every contact."""
        self._contacts.clear()


class ReorderBuffer:
    """The window of the module doc.

    :param window_s: ``reorder_window_s`` (0: every bearing is released at once).
    :param max_bearings: most bearings held.
    :param sensor_memory_s: how long a sensor counts as reporting a contact after its last
        bearing of it, stamp time (the tracker's ``contact_timeout``).
    :param sensor_contacts: most contacts whose sensors are remembered
        (:func:`sensor_log_contacts`).
    """

    def __init__(
        self,
        window_s: float,
        max_bearings: int,
        sensor_memory_s: float = math.inf,
        sensor_contacts: int = MIN_SENSOR_LOG_CONTACTS,
    ) -> None:
        self.window_s = float(window_s)
        self.max_bearings = int(max_bearings)
        self.sensors = SensorLog(sensor_memory_s, sensor_contacts)
        self._held: dict[str, list[_Entry]] = {}  # per contact, in stamp order
        self._size = 0
        self._seq = itertools.count()

    def __len__(self) -> int:
        """Bearings held."""
        return self._size

    def push(self, bearing: BearingInput, now_s: float) -> list[Released]:
        """Hold a bearing (or pass it on at once while one sensor reports its contact and
        none of its bearings is held); return what it releases: itself then, else its
        contact's bearings every sensor has reported past or stamped a window or more
        before the newest, and the longest held beyond ``max_bearings``.

        :param bearing: a bearing (validated).
        :param now_s: its arrival time on the caller's clock, s.
        """
        if self.window_s <= 0.0:
            return [(bearing, now_s)]
        cid = bearing.contact_id
        sensors = self.sensors.seen(bearing)
        if len(sensors) < 2 and cid not in self._held:
            return [(bearing, now_s)]
        entries = self._held.setdefault(cid, [])
        bisect.insort(entries, _Entry(float(bearing.time_s), next(self._seq), now_s, bearing))
        self._size += 1
        reported = min(sensors.values())  # every sensor has reported up to this stamp
        released = self._release(cid, max(entries[-1].stamp - self.window_s, reported))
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

    def oldest_stamp(self) -> float:
        """The oldest stamp of the held bearings (``inf``: none held)."""
        return min((entries[0].stamp for entries in self._held.values()), default=math.inf)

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
        """Drop every held bearing and the sensors seen; return how many bearings were
        held."""
        count = self._size
        self._held.clear()
        self.sensors.clear()
        self._size = 0
        return count

    def _release(self, cid: str, up_to_stamp: float) -> list[_Entry]:
        """Remove the contact's entries stamped at or before *up_to_stamp*."""
        entries = self._held.get(cid)
        if not entries:
            return []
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

"""Bounded, fair intake of bearings: per-contact queues served round-robin, rate limits.

The ``tracker`` node takes every message out of DDS at once and leaves it here, so that when
it falls behind the drops happen in these bounded queues, where they are counted by reason,
and not silently in the DDS queue.  The policy:

* a contact that is tracked has a queue of its own (``contact_queue_depth`` bearings); when
  it is full the oldest bearing is dropped (``queue_full``): the newest bearings are kept;
* bearings of contacts not tracked yet share one queue (``new_contact_queue_depth``, oldest
  dropped: ``new_contact_queue_full``), so a flood of new ids cannot crowd out the contacts
  being tracked; once a contact is tracked its next bearing moves its older ones, in order,
  to its own queue;
* a sensor (``header.frame_id``) sending more than ``max_bearing_rate_hz`` bearings of one
  contact (a token bucket per contact and sensor holding one second's worth) has the excess
  dropped on arrival (``rate_limited``): two arrays on one contact each get the rate;
* :meth:`BearingIntake.pop` serves the queues round-robin: one bearing per contact (and one of
  the new-contact queue) per round, whatever the rates.

Nothing here is ROS or thread-safe: the node calls it from its one executor thread.
"""

from __future__ import annotations

import math
from collections import OrderedDict, deque
from collections.abc import Callable, Hashable
from dataclasses import dataclass

from ppf_tma.core.tracking import BearingInput

RATE_LIMITER_IDS = 4096
"""Most (contact id, sensor) pairs whose token buckets are remembered (least recently seen
forgotten)."""
_NEW = "\x00new"  # the key of the new-contact queue in the round-robin order


@dataclass
class _Bucket:
    tokens: float
    last_s: float


RATE_BURST_S = 5.0
"""Seconds of a key's rate its bucket saves: a node that was busy (or starved of CPU) takes
the bearings DDS kept for it in one burst, and a bucket of one second's rate dropped that
backlog as ``rate_limited`` (a lagging tracker at 400 x real time lost a bearing so)."""


class RateLimiter:
    """Per-key token buckets: *rate_hz* tokens per second, at most ``max(1, rate_hz *
    RATE_BURST_S)`` saved.

    :param rate_hz: sustained rate allowed per key (0: no limit).
    :param max_keys: most keys remembered (least recently seen forgotten: bounded memory).
    """

    def __init__(self, rate_hz: float, max_keys: int = RATE_LIMITER_IDS) -> None:
        self.rate_hz = float(rate_hz)
        self.max_keys = max_keys
        self._buckets: OrderedDict[Hashable, _Bucket] = OrderedDict()

    def __len__(self) -> int:
        return len(self._buckets)

    def allow(self, key: Hashable, now_s: float) -> bool:
        """Whether one more event of *key* at *now_s* is within its rate (takes a token).

        :param key: e.g. the contact id and the sensor.
        :param now_s: a monotonic clock, s.
        """
        if self.rate_hz <= 0.0:
            return True
        burst = max(1.0, self.rate_hz * RATE_BURST_S)
        bucket = self._buckets.pop(key, None)
        if bucket is None:
            bucket = _Bucket(burst, now_s)
        else:
            elapsed = max(0.0, now_s - bucket.last_s)
            bucket.tokens = min(burst, bucket.tokens + elapsed * self.rate_hz)
            bucket.last_s = now_s
        self._buckets[key] = bucket
        if len(self._buckets) > self.max_keys:
            self._buckets.popitem(last=False)
        if bucket.tokens < 1.0:
            return False
        bucket.tokens -= 1.0
        return True

    def clear(self) -> None:
        """Forget every bucket."""
        self._buckets.clear()


Dropped = tuple[str, BearingInput]
"""``(reason, bearing)`` of a bearing the intake dropped."""


class BearingIntake:
    """The queues and the round-robin of the module doc.

    :param contact_depth: bearings queued per tracked contact.
    :param new_depth: bearings queued for contacts not tracked yet (shared).
    :param rate_hz: most bearings per second accepted per contact and sensor (0: no limit).
    :param is_tracked: whether a contact id has a filter already.
    """

    def __init__(
        self,
        contact_depth: int,
        new_depth: int,
        rate_hz: float,
        is_tracked: Callable[[str], bool],
    ) -> None:
        self.contact_depth = contact_depth
        self.new_depth = new_depth
        self.limiter = RateLimiter(rate_hz)
        self._is_tracked = is_tracked
        self._queues: dict[str, deque[BearingInput]] = {}
        self._new: deque[BearingInput] = deque()
        self._new_ids: dict[str, int] = {}  # contact id -> bearings of it in self._new
        self._order: deque[str] = deque()  # keys with queued bearings, in serving order
        self._size = 0

    def __len__(self) -> int:
        """Bearings queued (the backlog)."""
        return self._size

    def configure(self, contact_depth: int, new_depth: int, rate_hz: float) -> None:
        """New limits (queues longer than the new depths shrink as they are served).

        :param contact_depth: bearings queued per tracked contact.
        :param new_depth: bearings queued for new contacts.
        :param rate_hz: rate limit per contact and sensor (0: none).
        """
        self.contact_depth, self.new_depth = contact_depth, new_depth
        self.limiter.rate_hz = float(rate_hz)

    def push(self, bearing: BearingInput, now_s: float) -> list[Dropped]:
        """Queue a (validated) bearing; return what was dropped for it (or to make room).

        :param bearing: the bearing.
        :param now_s: the arrival time on a monotonic clock, s (for the rate limit).
        """
        if not self.limiter.allow((bearing.contact_id, bearing.sensor), now_s):
            return [("rate_limited", bearing)]
        return self._enqueue(bearing)

    def _enqueue(self, bearing: BearingInput) -> list[Dropped]:
        cid = bearing.contact_id
        if not self._is_tracked(cid):
            return self._push_new(bearing)
        dropped: list[Dropped] = []
        queue = self._queues.get(cid)
        if queue is None:
            queue = self._queues[cid] = deque()
            self._order.append(cid)
        if cid in self._new_ids:  # tracked now: its older bearings leave the shared queue
            queue.extend(self._take_from_new(cid))
        queue.append(bearing)
        self._size += 1
        while len(queue) > self.contact_depth:
            self._size -= 1
            dropped.append(("queue_full", queue.popleft()))
        return dropped

    def _take_from_new(self, cid: str) -> list[BearingInput]:
        """Remove a contact's bearings from the shared queue, in order (they stay counted in
        the backlog: the caller queues them again)."""
        mine = [b for b in self._new if b.contact_id == cid]
        self._new = deque(b for b in self._new if b.contact_id != cid)
        del self._new_ids[cid]
        return mine

    def _push_new(self, bearing: BearingInput) -> list[Dropped]:
        if not self._new:
            self._order.append(_NEW)
        self._new.append(bearing)
        self._new_ids[bearing.contact_id] = self._new_ids.get(bearing.contact_id, 0) + 1
        self._size += 1
        if len(self._new) > self.new_depth:
            return [("new_contact_queue_full", self._pop_new())]
        return []

    def _pop_new(self) -> BearingInput:
        bearing = self._new.popleft()
        self._size -= 1
        left = self._new_ids[bearing.contact_id] - 1
        if left:
            self._new_ids[bearing.contact_id] = left
        else:
            del self._new_ids[bearing.contact_id]
        return bearing

    def pop(self) -> BearingInput | None:
        """The next bearing, round-robin over the contacts; None when nothing is queued."""
        while self._order:
            key = self._order.popleft()
            if key == _NEW:
                if not self._new:
                    continue
                bearing = self._pop_new()
                if self._new:
                    self._order.append(_NEW)
                return bearing
            queue = self._queues.get(key)
            if not queue:
                self._queues.pop(key, None)
                continue
            bearing = queue.popleft()
            self._size -= 1
            if queue:
                self._order.append(key)
            else:
                del self._queues[key]
            return bearing
        return None

    def oldest_stamp(self) -> float:
        """The oldest stamp of the queued bearings (``inf``: none queued); O(queued)."""
        if not self._size:
            return math.inf
        queues = [*self._queues.values(), self._new]
        return min((float(b.time_s) for queue in queues for b in queue), default=math.inf)

    def take_newer_than(self, time_s: float) -> list[BearingInput]:
        """Remove and return the queued bearings stamped after *time_s*, in stamp order.

        :param time_s: a stamp, s.
        """
        taken: list[BearingInput] = []
        kept: list[BearingInput] = []
        while (bearing := self.pop()) is not None:
            (taken if bearing.time_s > time_s else kept).append(bearing)
        for bearing in kept:  # back into their queues, in order (no rate limit again)
            self._enqueue(bearing)
        return sorted(taken, key=lambda b: b.time_s)

    def clear(self) -> int:
        """Drop every queued bearing and rate-limit state; return how many were queued."""
        count = self._size
        self._queues.clear()
        self._new.clear()
        self._new_ids.clear()
        self._order.clear()
        self.limiter.clear()
        self._size = 0
        return count

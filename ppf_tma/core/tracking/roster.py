"""The contacts a :class:`~ppf_tma.core.tracking.Tracker` holds: who is tracked, what their
filters take of the memory budget, and who goes when.

* expiry: a contact whose last bearing is more than ``contact_timeout`` s older than the
  newest stamp seen is dropped (stamp time, so live and offline agree);
* capacity: at most ``max_contacts`` contacts.  A new contact beyond that replaces the
  stalest *unconfirmed* contact (fewer than ``confirm_scans`` bearings), so a flood of junk
  ids cannot lock a real contact out; confirmed contacts are never evicted, and when all are
  confirmed the new contact is refused (``capacity``);
* memory: a contact's filter is counted against what ``memory_budget_mb`` leaves for the
  filters (:mod:`ppf_tma.core.tracking.memory`) when it is made, at initiation (a tentative
  contact holds only its bearings, which the budget counts as a buffer of ``max_contacts``
  times ``init_scans``).  A new contact whose filter would not fit even after evicting every
  unconfirmed contact that holds one is refused at its first bearing (``memory_budget``); at
  initiation the stalest unconfirmed contacts holding a filter are evicted until it fits, and
  when that is not enough (the budget filled while it was tentative) the contact is dropped
  with its held bearings, each counted as ``memory_budget``.

Every contact dropped is listed in :attr:`ContactRoster.dropped` with why (``expired``,
``evicted``, ``reset``) until the caller drains it.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

from ppf_tma.core.ambiguity import MirrorPair
from ppf_tma.core.filters import BearingFilter
from ppf_tma.core.quality import DEFAULT_THRESHOLDS
from ppf_tma.core.tracking.config import TrackerConfig
from ppf_tma.core.tracking.inputs import Rejection, TrackOutput
from ppf_tma.core.tracking.memory import megabytes
from ppf_tma.core.tracking.scans import Scan


@dataclass
class Contact:
    """One tracked contact."""

    flt: BearingFilter | None
    """None while the contact is tentative (fewer than ``init_scans`` bearings)."""
    filter_name: str
    last_time_s: float
    init_scans: int = 1
    pending: list[Scan] = field(default_factory=list)
    memory_bytes: int = 0
    """Bytes of its filter counted in :attr:`ContactRoster.memory_used` (0 while tentative)."""
    recent: deque[Scan] = field(
        default_factory=lambda: deque(maxlen=DEFAULT_THRESHOLDS.window_scans)
    )
    """Its latest scans that made an estimate, oldest first (the quality's window)."""
    last_output: TrackOutput | None = None
    """Its latest estimate (what leg advice starts from)."""
    conical: bool = False
    """Its bearings are a towed array's cone angles (set by its first bearing)."""
    pair: MirrorPair | None = None
    """A conical contact's two mirror hypotheses (:mod:`~ppf_tma.core.tracking.ambiguity`;
    ``flt`` is then the published one's filter)."""
    pair_filter_bytes: int = 0
    """Bytes of one of its pair's filters, as counted when they were made."""

    @property
    def scans(self) -> int:
        """Bearings used by the filter, or held while tentative."""
        return self.flt.scans if self.flt is not None else len(self.pending)


class ContactRoster:
    """The contacts of the module doc, by id (in creation order)."""

    def __init__(self) -> None:
        self.contacts: dict[str, Contact] = {}
        self.memory_used = 0
        """Bytes of the contacts' filters (what :mod:`~ppf_tma.core.tracking.memory` counts)."""
        self.dropped: list[tuple[str, str]] = []
        """``(contact_id, why)`` of every contact dropped since the caller last drained it:
        ``expired`` (``contact_timeout``), ``evicted`` (an unconfirmed contact replaced) or
        ``reset`` (:meth:`clear`)."""
        self._newest_s = -math.inf
        self._oldest_s = math.inf  # a lower bound of the contacts' last bearing times

    def add(self, contact_id: str, contact: Contact) -> None:
        """Track a new contact.

        :param contact_id: its id.
        :param contact: the contact.
        """
        self.contacts[contact_id] = contact
        self._oldest_s = min(self._oldest_s, contact.last_time_s)

    def count_filter(self, contact: Contact, flt: BearingFilter, size_bytes: int) -> None:
        """Give a tentative contact its filter, counted in :attr:`memory_used`.

        :param contact: the contact.
        :param flt: its new filter.
        :param size_bytes: the filter's bytes (its class's ``memory_bytes``).
        """
        contact.flt, contact.memory_bytes = flt, size_bytes
        self.memory_used += size_bytes

    def release(self, contact: Contact, size_bytes: int) -> None:
        """Stop counting *size_bytes* of a contact's filters (a pair dropped its loser).

        :param contact: the contact.
        :param size_bytes: the bytes freed.
        """
        freed = min(size_bytes, contact.memory_bytes)
        contact.memory_bytes -= freed
        self.memory_used -= freed

    def remove(self, contact_id: str) -> None:
        """Stop tracking a contact (not listed in :attr:`dropped`).

        :param contact_id: its id.
        """
        self.memory_used -= self.contacts.pop(contact_id).memory_bytes

    def clear(self) -> int:
        """Drop every contact (each listed as ``reset``); return how many there were."""
        count = len(self.contacts)
        self.dropped.extend((cid, "reset") for cid in self.contacts)
        self.contacts.clear()
        self.memory_used = 0
        self._newest_s = -math.inf
        self._oldest_s = math.inf
        return count

    def expire(self, now_s: float, timeout_s: float) -> list[str]:
        """Drop contacts whose last bearing is older than ``now_s - timeout_s``.

        O(1) unless a contact is due: the contacts are only swept when the limit passes a lower
        bound of their last bearing times (which only grow), and the sweep makes it exact.

        :param now_s: the current stamp time.
        :param timeout_s: ``contact_timeout``.
        :returns: the ids dropped.
        """
        self._newest_s = max(self._newest_s, now_s)
        limit = self._newest_s - timeout_s
        if limit <= self._oldest_s:
            return []
        gone = [cid for cid, c in self.contacts.items() if c.last_time_s < limit]
        for cid in gone:
            self.remove(cid)
            self.dropped.append((cid, "expired"))
        self._oldest_s = min((c.last_time_s for c in self.contacts.values()), default=math.inf)
        return gone

    def make_room(self, time_s: float, config: TrackerConfig) -> bool:
        """Whether a new contact fits in ``max_contacts``: expire, then evict the stalest
        unconfirmed contact.

        :param time_s: the new contact's stamp.
        :param config: the tracker's configuration.
        """
        if len(self.contacts) < config.max_contacts:
            return True
        self.expire(time_s, config.contact_timeout)
        if len(self.contacts) < config.max_contacts:
            return True
        return self.evict_unconfirmed(config.confirm_scans)

    def _evictable(
        self, contact_id: str, contact: Contact, confirm_scans: int, keep: str, memory: bool
    ) -> bool:
        return (
            contact_id != keep
            and contact.scans < confirm_scans
            and (contact.memory_bytes > 0 or not memory)
        )

    def evict_unconfirmed(self, confirm_scans: int, keep: str = "", memory: bool = False) -> bool:
        """Evict the stalest unconfirmed contact (but *keep*; with *memory*, one holding a
        filter); False when there is none.

        :param confirm_scans: bearings that confirm a contact.
        :param keep: a contact never evicted (the one making room).
        :param memory: only contacts holding a filter.
        """
        unconfirmed = [
            (c.last_time_s, cid)
            for cid, c in self.contacts.items()
            if self._evictable(cid, c, confirm_scans, keep, memory)
        ]
        if not unconfirmed:
            return False
        _, stalest = min(unconfirmed)
        self.remove(stalest)
        self.dropped.append((stalest, "evicted"))
        return True

    def memory_refusal(
        self,
        contact_id: str,
        need_bytes: int,
        room_bytes: int,
        config: TrackerConfig,
        evict: bool,
        what: str,
    ) -> Rejection | None:
        """None when a new filter of *need_bytes* fits in *room_bytes* (what
        ``memory_budget_mb`` leaves for the contacts' filters), else the ``memory_budget``
        rejection.

        :param contact_id: the new contact.
        :param need_bytes: its filter's bytes.
        :param room_bytes: the filters' room.
        :param config: the tracker's configuration.
        :param evict: evict the stalest unconfirmed contacts holding a filter until it fits
            (at initiation, when the filter is made); else only tell whether it would fit
            after evicting all of them (at the contact's first bearing).
        :param what: the filter, for the message (e.g. ``'ppf filter (particles = 5000)'``).
        """
        confirm = config.confirm_scans
        if evict:
            while self.memory_used + need_bytes > room_bytes and self.evict_unconfirmed(
                confirm, contact_id, memory=True
            ):
                pass
            used = self.memory_used
        else:
            used = self.memory_used - sum(
                c.memory_bytes
                for cid, c in self.contacts.items()
                if self._evictable(cid, c, confirm, contact_id, True)
            )
        if used + need_bytes <= room_bytes:
            return None
        return Rejection(
            "memory_budget",
            f"new contact {contact_id!r} ignored: its {what} needs {megabytes(need_bytes)} and "
            f"the {len(self.contacts)} contacts hold {megabytes(self.memory_used)} of the "
            f"{megabytes(max(room_bytes, 0))} that memory_budget_mb = "
            f"{config.memory_budget_mb:g} MB leaves for filters",
            contact_id,
            "filters",
        )

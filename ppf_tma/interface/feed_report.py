"""Where a :class:`~ppf_tma.interface.feed.TrackerFeed`'s results go: every estimate is
published, every rejection counted by reason and reported, each result timed, and the
contacts the tracker dropped forgotten and reported (expired, evicted, gone)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from ppf_tma.core.tracking import Rejection, TrackOutput, TrackResult
from ppf_tma.interface.allocator import release_free_memory
from ppf_tma.interface.feed_stats import FeedStats

Publish = Callable[[TrackOutput], None]
Drop = Callable[[str, str, str], None]
"""``drop(kind, throttle_key, text)`` for a dropped message."""
Notice = Callable[[str, str], None]
"""``notice(kind, text)`` for an event the operator should see (a time jump, an eviction)."""
Gone = Callable[[list[tuple[str, str]]], None]
"""``gone([(contact_id, why), ...])`` for the contacts the tracker dropped (``expired``,
``evicted``, ``reset``)."""

SELF_DESCRIBED = ("rate_limited", "queue_full", "new_contact_queue_full", "stray_stamp")
"""Drops whose reason already says what was dropped."""
ODOMETRY_KINDS = ("odometry", "frame_mismatch")
"""Rejection kinds of odometry messages (the others are bearings')."""


def ignore(kind: str, text: str) -> None:
    """A :data:`Notice` that discards."""


@dataclass(eq=False)
class FeedReport:
    """The callbacks and the statistics of a feed.

    :param stats: the feed's statistics.
    :param publish: called with every estimate.
    :param drop: called as ``drop(kind, key, text)`` for every dropped input.
    :param clock: monotonic clock of the processing times, s.
    :param expired: called with the id of every contact dropped after ``contact_timeout``.
    :param notice: called as ``notice(kind, text)`` for time jumps and evicted contacts.
    :param gone: called with the contacts dropped (timeout, eviction, reset), once per batch.
    """

    stats: FeedStats
    publish: Publish
    drop: Drop
    clock: Callable[[], float]
    expired: Callable[[str], None] | None = None
    notice: Notice = ignore
    gone: Gone | None = None
    dropped_since_release: bool = field(default=False, init=False)
    """Whether contacts were dropped since the memory was last released."""

    def release_memory(self, force: bool = False) -> bool:
        """Give the memory of dropped contacts back to the system
        (:func:`~ppf_tma.interface.allocator.release_free_memory`) when contacts were dropped
        since the last call (or *force*).

        :param force: release even when no contact was dropped.
        :returns: whether it released.
        """
        if not (force or self.dropped_since_release):
            return False
        self.dropped_since_release = False
        return release_free_memory()

    def reject(self, rejection: Rejection) -> None:
        """Count a rejection and report it.

        :param rejection: why an input was dropped.
        """
        self.stats.drop(rejection.kind, rejection.contact_id)
        what = "odometry" if rejection.kind in ODOMETRY_KINDS else "bearing"
        text = (
            rejection.reason
            if rejection.kind in SELF_DESCRIBED
            else (f"{what} dropped: {rejection.reason}")
        )
        self.drop(rejection.kind, rejection.throttle_key, text)

    def handle(self, results: list[TrackResult], start: float | None = None) -> None:
        """Publish estimates, report rejections; time each (from *start*, publishing
        included) when *start* is given.

        :param results: the tracker's results.
        :param start: when their processing started (None: not timed).
        """
        for result in results:
            if isinstance(result, Rejection):
                self.reject(result)
                covariance, valid, output = None, False, None
            else:
                self.publish(result)
                covariance, valid, output = result.covariance, result.valid, result
            if start is not None:
                now = self.clock()
                self.stats.processed(
                    result.contact_id, now - start, now, covariance, valid, output
                )
                start = now

    def forget(self, dropped: list[tuple[str, str]], also: Callable[[str], None]) -> None:
        """Forget the statistics of the contacts the tracker dropped, report them, and drain
        *dropped* (the tracker's list).

        :param dropped: ``(contact_id, why)`` of each (``Tracker.dropped``).
        :param also: called with each id (what else forgets the contact).
        """
        if not dropped:
            return
        self.dropped_since_release = True
        for contact_id, why in dropped:
            self.stats.forget(contact_id)
            also(contact_id)
            if why == "expired":
                if self.expired is not None:
                    self.expired(contact_id)
            elif why == "evicted":
                self.notice(
                    "evicted",
                    f"contact {contact_id!r} evicted: unconfirmed, and a new contact needed room",
                )
        if self.gone is not None:
            self.gone(list(dropped))
        dropped.clear()

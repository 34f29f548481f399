"""Messages into the tracker core: the one sequence the ``tracker`` node and ``bag track`` run.

No rclpy here: the messages may be rclpy's (live) or rosbags' (offline), read with the
duck-typed conversions.  Each input is converted, handed to
:class:`~ppf_tma.core.tracking.Tracker`, and every output or rejection goes to the caller;
every drop is counted by reason in :attr:`TrackerFeed.stats`.

Two ways in: :meth:`TrackerFeed.bearing` processes a bearing at once (``bag track``), while
:meth:`TrackerFeed.enqueue` only validates the contact id and queues it in a
:class:`~ppf_tma.interface.intake.BearingIntake`, and :meth:`TrackerFeed.work` processes the
queues fairly (the node: a storm on one contact must not starve the others).

Frames: with :attr:`TrackerFeed.odom_frame` set (the node's and ``bag track``'s
``world_frame``, unless ``accept_any_odom_frame``), odometry in another ``header.frame_id`` is
dropped and counted as ``frame_mismatch`` (:func:`~ppf_tma.interface.conversions.
odometry_frame_problem`).

Time jumps: an odometry stamp that goes back by more than ``time_jump_threshold_s`` resets
the tracker, and so does the first input stamped at or before the time a jump of the
caller's clock went back to (:meth:`TrackerFeed.clock_jumped`, from the node's ROS-clock jump
callback).  Queued bearings of the old timeline (stamped after the new time plus the
threshold) are processed first; the others stay queued for the new timeline.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from ppf_tma.core.tracking import (
    BearingInput,
    OdometrySample,
    Rejection,
    Tracker,
    TrackOutput,
    TrackResult,
)
from ppf_tma.core.tracking.inputs import contact_id_problem
from ppf_tma.interface import conversions as conv
from ppf_tma.interface.feed_stats import FeedStats
from ppf_tma.interface.intake import BearingIntake
from ppf_tma.interface.shards import EVERY_CONTACT, Shard

_SELF_DESCRIBED = ("rate_limited", "queue_full", "new_contact_queue_full")
"""Intake drops whose reason already says what was dropped."""
_ODOMETRY_KINDS = ("odometry", "frame_mismatch")
"""Rejection kinds of odometry messages (the others are bearings')."""

Publish = Callable[[TrackOutput], None]
Drop = Callable[[str, str, str], None]
"""``drop(kind, throttle_key, text)`` for a dropped message."""
Notice = Callable[[str, str], None]
"""``notice(kind, text)`` for an event the operator should see (a time jump, an eviction)."""
Gone = Callable[[list[tuple[str, str]]], None]
"""``gone([(contact_id, why), ...])`` for the contacts the tracker dropped (``expired``,
``evicted``, ``reset``)."""


def _ignore(kind: str, text: str) -> None:
    """A :data:`Notice` that discards."""


class TrackerFeed:
    """Drives a :class:`Tracker` from decoded ``Odometry`` and ``Bearing`` messages.

    :param tracker: the tracker core.
    :param publish: called with every estimate.
    :param drop: called as ``drop(kind, key, text)`` for every dropped input.
    :param expired: called with the id of every contact dropped after ``contact_timeout``.
    :param notice: called as ``notice(kind, text)`` for time jumps and evicted contacts.
    :param intake: the queues of :meth:`enqueue` (None: only :meth:`bearing` is used).
    :param clock: monotonic clock of the statistics, s.
    :param shard: the contacts this feed tracks (:mod:`ppf_tma.interface.shards`); the
        others' bearings are counted as ``other_shard`` and ignored.
    :param gone: called with the contacts dropped (timeout, eviction, reset), once per batch.
    :param odom_frame: the ``header.frame_id`` odometry must have (None: any).
    """

    def __init__(
        self,
        tracker: Tracker,
        publish: Publish,
        drop: Drop,
        expired: Callable[[str], None] | None = None,
        *,
        notice: Notice = _ignore,
        intake: BearingIntake | None = None,
        clock: Callable[[], float] = time.monotonic,
        shard: Shard = EVERY_CONTACT,
        gone: Gone | None = None,
        odom_frame: str | None = None,
    ) -> None:
        self.tracker = tracker
        self.publish = publish
        self.drop = drop
        self.expired = expired
        self.notice = notice
        self.intake = intake
        self.clock = clock
        self.stats = FeedStats()
        self.shard = shard
        self.gone = gone
        self.odom_frame = odom_frame
        self._pending_jump: tuple[float, str] | None = None

    # -- odometry -------------------------------------------------------------------------

    def odometry(self, msg: Any) -> OdometrySample | None:
        """Buffer the ownship state and run the bearings that waited for it.

        :param msg: a ``nav_msgs/Odometry``.
        :returns: the sample when it was accepted, else None.
        """
        self.stats.received["odometry"] += 1
        if self._wrong_frame(msg):
            return None
        try:
            sample = conv.odometry_sample(msg)
        except ValueError as exc:
            self._reject(Rejection("odometry", str(exc), code="orientation"))
            return None
        self._reached_pending_jump(sample.time_s)
        jump = self.tracker.stamp_jump(sample)
        if jump is not None:
            self.time_jump(sample.time_s, f"odometry stamps jumped back by {jump:.3f} s")
        results = self.tracker.add_odometry(sample)
        accepted = not any(isinstance(r, Rejection) and r.kind == "odometry" for r in results)
        if accepted:
            self.stats.last_odometry_s = self.clock()
        self._handle(results)
        self.tracker.expire(sample.time_s)
        self._forget_dropped()
        return sample if accepted else None

    def _wrong_frame(self, msg: Any) -> bool:
        """Whether odometry is dropped for its frame (counted as ``frame_mismatch``)."""
        problem = conv.odometry_frame_problem(msg, self.odom_frame)
        if problem is None:
            return False
        self._reject(Rejection("frame_mismatch", problem, code="frame"))
        return True

    # -- bearings -------------------------------------------------------------------------

    def _convert(self, msg: Any) -> BearingInput | None:
        """The bearing of a message; None for an unreadable one or another shard's contact."""
        try:
            bearing = conv.bearing_input(msg)
        except Exception as exc:  # a malformed message must not stop the node
            self._reject(Rejection("invalid", f"unreadable bearing message: {exc!r}", code="read"))
            return None
        if self.shard.count > 1 and not self.shard.owns(bearing.contact_id):
            self.stats.received["other_shard"] += 1
            return None
        return bearing

    def bearing(self, msg: Any, now_s: float) -> None:
        """Run a bearing through its contact's filter now.

        :param msg: a ``ppf_tma_msgs/Bearing``.
        :param now_s: the caller's clock for the odometry hold (wall time live, bag time
            offline).
        """
        bearing = self._convert(msg)
        if bearing is not None:
            self.stats.bearing_received(bearing.contact_id)
            self._process(bearing, now_s)

    def enqueue(self, msg: Any, now_s: float) -> None:
        """Queue a bearing for :meth:`work` (the contact id is checked first: an over-long id
        is never stored).

        :param msg: a ``ppf_tma_msgs/Bearing``.
        :param now_s: monotonic arrival time, s (the rate limit's clock).
        :raises RuntimeError: without an intake.
        """
        if self.intake is None:
            raise RuntimeError("TrackerFeed.enqueue needs an intake")
        bearing = self._convert(msg)
        if bearing is None:
            return
        reason = contact_id_problem(bearing.contact_id, self.tracker.config.max_contact_id_bytes)
        if reason is not None:
            self._reject(Rejection("invalid", reason, code="contact_id"))
            return
        self.stats.bearing_received(bearing.contact_id)
        for why, old in self.intake.push(bearing, now_s):
            cid = old.contact_id
            self._reject(
                Rejection(why, f"bearing of {cid!r} at {old.time_s:.3f} s dropped: {why}", cid)
            )

    def work(self, deadline_s: float, between: Callable[[], None] | None = None) -> bool:
        """Process queued bearings round-robin until none is left or *deadline_s* passes.

        :param deadline_s: monotonic time to stop at, s.
        :param between: called before each bearing (the node takes new messages out of DDS).
        :returns: whether bearings are still queued.
        """
        if self.intake is None:
            return False
        while True:
            if between is not None:
                between()
            bearing = self.intake.pop()
            if bearing is None:
                return False
            self._process(bearing, self.clock())
            if self.clock() >= deadline_s:
                return len(self.intake) > 0

    def _process(self, bearing: BearingInput, now_s: float) -> None:
        self._reached_pending_jump(bearing.time_s)
        start = self.clock()
        try:
            results = self.tracker.process_bearing(bearing, now_s)
        except Exception as exc:  # a bug must not stop the other contacts' tracking
            self._reject(Rejection("error", f"bearing dropped after an error: {exc!r}"))
            return
        self._handle(results, start)

    def flush(self, now_s: float | None) -> None:
        """Process the bearings that waited ``odom_wait_s`` for their odometry.

        :param now_s: the caller's clock (None: flush everything, e.g. at the end of a bag).
        """
        if self.tracker.held:
            self._handle(self.tracker.flush_held(now_s), self.clock())

    # -- resets ---------------------------------------------------------------------------

    def clock_jumped(self, new_time_s: float, reason: str) -> None:
        """The caller's clock jumped back to *new_time_s*: reset when the first input stamped
        at or before it (plus ``time_jump_threshold_s``) comes.

        Messages of the old timeline may still be in flight when the clock's jump is heard
        (DDS does not order messages across topics); they are processed as usual until then.

        When the odometry is already on the new timeline (its stamps jumped first and reset
        the tracker), the clock's jump is the same jump: it is not applied a second time.

        :param new_time_s: the clock after the jump (stamp time), s.
        :param reason: what jumped, for the log.
        """
        newest = self.tracker.odometry.newest_time
        if newest is not None and newest <= new_time_s + self.tracker.config.time_jump_threshold_s:
            return
        self._pending_jump = (new_time_s, reason)

    def _reached_pending_jump(self, stamp_s: float) -> None:
        pending = self._pending_jump
        if pending is None:
            return
        if stamp_s <= pending[0] + self.tracker.config.time_jump_threshold_s:
            self._pending_jump = None
            self.time_jump(*pending)

    def time_jump(self, new_time_s: float, reason: str) -> None:
        """Reset after a jump back in time to *new_time_s* (old-timeline bearings first).

        :param new_time_s: the time after the jump (stamp time), s.
        :param reason: what jumped, for the log.
        """
        if self.intake is not None:
            limit = new_time_s + self.tracker.config.time_jump_threshold_s
            for bearing in self.intake.take_newer_than(limit):
                self._process(bearing, self.clock())
        count = self.reset()
        self.stats.time_jumps += 1
        self.notice("time_jump", f"{reason}: tracker reset ({count} contact(s) dropped)")

    def reset(self) -> int:
        """Forget every contact, held bearing and the odometry; return the contacts dropped."""
        self.stats.contacts.clear()
        self._pending_jump = None
        count = self.tracker.reset()
        self._forget_dropped()
        return count

    # -- results --------------------------------------------------------------------------

    def _reject(self, rejection: Rejection) -> None:
        self.stats.drop(rejection.kind, rejection.contact_id)
        what = "odometry" if rejection.kind in _ODOMETRY_KINDS else "bearing"
        text = (
            rejection.reason
            if rejection.kind in _SELF_DESCRIBED
            else (f"{what} dropped: {rejection.reason}")
        )
        self.drop(rejection.kind, rejection.throttle_key, text)

    def _handle(self, results: list[TrackResult], start: float | None = None) -> None:
        """Publish estimates, report rejections; time each (from *start*, publishing
        included) when *start* is given."""
        for result in results:
            if isinstance(result, Rejection):
                self._reject(result)
                covariance, valid = None, False
            else:
                self.publish(result)
                covariance, valid = result.covariance, result.valid
            if start is not None:
                now = self.clock()
                self.stats.processed(result.contact_id, now - start, now, covariance, valid)
                start = now
        self._forget_dropped()

    def _forget_dropped(self) -> None:
        """Forget the statistics of the contacts the tracker dropped, and report them."""
        dropped = self.tracker.dropped
        if not dropped:
            return
        for contact_id, why in dropped:
            self.stats.forget(contact_id)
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

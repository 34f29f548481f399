"""Messages into the tracker core: the one sequence the ``tracker`` node and ``bag track`` run.

No rclpy here: the messages may be rclpy's (live) or rosbags' (offline), read with the
duck-typed conversions.  Each input is converted, handed to
:class:`~ppf_tma.core.tracking.Tracker`, and every output or rejection goes to the caller;
every drop is counted by reason in :attr:`TrackerFeed.stats`.

Two ways in: :meth:`TrackerFeed.bearing` processes a bearing at once (``bag track``), while
:meth:`TrackerFeed.enqueue` only validates the contact id and queues it in a
:class:`~ppf_tma.interface.intake.BearingIntake`, and :meth:`TrackerFeed.work` processes the
queues fairly (the node: a storm on one contact must not starve the others).

Several sensors on one contact: with ``reorder_window_s`` the bearings of a contact that
more than one sensor reports wait in a :class:`~ppf_tma.interface.reorder.ReorderBuffer` and
are applied in stamp order, so a second array's bearings late by less than the window are
used (a contact one sensor reports goes through at once).

Frames: with :attr:`TrackerFeed.odom_frame` set (the node's and ``bag track``'s
``world_frame``, unless ``accept_any_odom_frame``), odometry in another ``header.frame_id`` is
dropped and counted as ``frame_mismatch`` (:func:`~ppf_tma.interface.conversions.
odometry_frame_problem`).

Time jumps: odometry stamps that go back by more than ``time_jump_threshold_s`` reset the
tracker once ``time_jump_confirm`` consecutive samples agree on the new timeline
(:mod:`ppf_tma.core.tracking.timeline`; a stray sample is dropped and counted as
``stray_stamp``, and the bearings of the candidate timeline wait, parked, until it is
confirmed or refuted), and so does the first input stamped at or before the time a jump of
the caller's clock went back to (:meth:`TrackerFeed.clock_jumped`, from the node's ROS-clock
jump callback).  Bearings of the old timeline (stamped after the new time plus the
threshold: queued, in the window or held for odometry) are processed first; the others are
kept for the new timeline, after its odometry.
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable, Iterable
from typing import Any

from ppf_tma.core.tracking import (
    BearingInput,
    OdometrySample,
    Rejection,
    Tracker,
    TrackOutput,
    TrackResult,
)
from ppf_tma.core.tracking.inputs import bearing_problem, contact_id_problem, sensor_problem
from ppf_tma.core.tracking.timeline import BACK, HELD
from ppf_tma.interface import conversions as conv
from ppf_tma.interface.allocator import release_free_memory
from ppf_tma.interface.feed_stats import FeedStats
from ppf_tma.interface.intake import BearingIntake
from ppf_tma.interface.reorder import ReorderBuffer, sensor_log_contacts
from ppf_tma.interface.shards import EVERY_CONTACT, Shard

_SELF_DESCRIBED = ("rate_limited", "queue_full", "new_contact_queue_full", "stray_stamp")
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
    :param reorder_window_s: the reorder window (``reorder_window_s``; 0: none, every
        bearing goes to the tracker as it comes); it holds at most ``max_held_bearings``.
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
        reorder_window_s: float = 0.0,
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
        cfg = tracker.config
        self.reorder = ReorderBuffer(
            reorder_window_s,
            cfg.max_held_bearings,
            cfg.contact_timeout,
            sensor_log_contacts(cfg.max_contacts),
        )
        self._parked: deque[tuple[BearingInput, float]] = deque()
        self._pending_jump: tuple[float, str] | None = None
        self._dropped_since_release = False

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
        verdict = self.tracker.place_odometry(sample)
        for stray in verdict.strays:
            self._stray(stray)
        if verdict.action == HELD:
            if verdict.strays:  # another candidate timeline: its bearings wait on
                self._unpark()
            return None
        if verdict.action == BACK:
            confirm = len(verdict.samples)
            self.time_jump(
                verdict.samples[0].time_s,
                f"odometry stamps jumped back by {verdict.back_s:.3f} s"
                + (f" ({confirm} samples agree)" if confirm > 1 else ""),
                verdict.samples,
            )
            return sample
        accepted = False
        for one in verdict.samples or (sample,):
            accepted = self._add_odometry(one, verdict.checked)
        if self._parked:  # refuted (or outvoted the newest samples): as usual now
            self._unpark()
        return sample if accepted else None

    def unreadable_odometry(self, reason: str) -> None:
        """Count and report an odometry message that could not be read.

        :param reason: why.
        """
        self.stats.received["odometry"] += 1
        self._reject(Rejection("odometry", f"unreadable odometry message: {reason}", code="read"))

    def _add_odometry(self, sample: OdometrySample, checked: bool = False) -> bool:
        results = self.tracker.add_odometry(sample, checked)
        accepted = not any(isinstance(r, Rejection) and r.kind == "odometry" for r in results)
        if accepted:
            self.stats.last_odometry_s = self.clock()
        self._handle(results)
        # a contact whose bearings wait (a tracker that lags) is not expired by the odometry
        # that came meanwhile: its bearings did come
        self.tracker.expire(min(sample.time_s, self.tracker.odometry.keep_from_s))
        self._forget_dropped()
        return accepted

    def _stray(self, sample: OdometrySample) -> None:
        newest = self.tracker.odometry.newest_time
        off = "" if newest is None else f" ({sample.time_s - newest:+.3f} s from the newest)"
        confirm = self.tracker.config.time_jump_confirm
        self._reject(
            Rejection(
                "stray_stamp",
                f"odometry stamped {sample.time_s:.3f} s dropped{off}: off the odometry's "
                f"timeline, and time_jump_confirm = {confirm} samples did not agree with it",
                code="odometry",
            )
        )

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
        max_bytes = self.tracker.config.max_contact_id_bytes
        reason = contact_id_problem(bearing.contact_id, max_bytes)
        if reason is not None:
            self._reject(Rejection("invalid", reason, code="contact_id"))
            return
        reason = sensor_problem(bearing.sensor, max_bytes)
        if reason is not None:
            self._reject(Rejection("invalid", reason, code="frame_id"))
            return
        self.stats.bearing_received(bearing.contact_id)
        self._waits(bearing.time_s)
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
        try:
            while True:
                if between is not None:
                    between()
                bearing = self.intake.pop()
                if bearing is None:
                    return False
                self._process(bearing, self.clock())
                if self.clock() >= deadline_s:
                    return len(self.intake) > 0
        finally:
            self._refresh_waits()

    def _waits(self, stamp_s: float) -> None:
        """A bearing stamped *stamp_s* may wait (queued, in the reorder window): the odometry
        buffer keeps what it needs (:attr:`~ppf_tma.core.tracking.OdometryBuffer.keep_from_s`;
        a lower bound, made exact by :meth:`_refresh_waits`)."""
        odometry = self.tracker.odometry
        odometry.keep_from_s = min(odometry.keep_from_s, float(stamp_s))

    def _refresh_waits(self) -> None:
        """The odometry keeps what the waiting bearings need: the oldest stamp of those queued
        and in the reorder window (O(1) when none waits, or when the bound keeps no more than
        ``odom_buffer_s`` anyway; else O(waiting)).  Bearings parked for a time jump are on
        another timeline, and those held for odometry newer than the newest: neither needs
        older odometry."""
        odometry = self.tracker.odometry
        queued = len(self.intake) if self.intake is not None else 0
        if not queued and not len(self.reorder):
            odometry.keep_from_s = math.inf
            return
        newest = odometry.newest_time
        if newest is None or odometry.keep_from_s >= newest - odometry.keep_s:
            return  # the bound holds nothing back yet
        oldest = self.intake.oldest_stamp() if self.intake is not None else math.inf
        odometry.keep_from_s = min(oldest, self.reorder.oldest_stamp())

    def _process(self, bearing: BearingInput, now_s: float) -> None:
        """A bearing in: parked while its timeline waits for agreement, else through the
        reorder window to the tracker."""
        self._reached_pending_jump(bearing.time_s)
        pending = self.tracker.timeline.pending()
        if (
            pending is not None
            and bearing.time_s <= pending + self.tracker.config.time_jump_threshold_s
        ):
            self._parked.append((bearing, now_s))
            if len(self._parked) > self.tracker.config.max_held_bearings:
                old, _ = self._parked.popleft()
                self._reject(
                    Rejection(
                        "parked_full",
                        f"bearing of {old.contact_id!r} at {old.time_s:.3f} s dropped: "
                        "max_held_bearings bearings already wait for a time jump's agreement",
                        old.contact_id,
                    )
                )
            return
        if self.reorder.window_s > 0.0 and bearing_problem(
            bearing, self.tracker.config.max_contact_id_bytes
        ):
            self._run([(bearing, now_s)], now=True)  # a bad bearing is refused at once
            return
        self._run(self.reorder.push(bearing, now_s))
        if len(self.reorder):  # held there while odometry may come
            self._waits(self.reorder.oldest_stamp())

    def _run(self, bearings: Iterable[tuple[BearingInput, float]], now: bool = False) -> None:
        """Hand bearings to the tracker (with their arrival times, for the odometry hold), or
        process them at once (*now*: no hold)."""
        for bearing, since in bearings:
            start = self.clock()
            try:
                if now:
                    results = self.tracker.process_now(bearing)
                else:
                    results = self.tracker.process_bearing(bearing, since)
            except Exception as exc:  # a bug must not stop the other contacts' tracking
                self._reject(Rejection("error", f"bearing dropped after an error: {exc!r}"))
                continue
            self._handle(results, start)

    def _unpark(self) -> None:
        parked, self._parked = list(self._parked), deque()
        for bearing, since in parked:
            self._process(bearing, since)

    @property
    def held(self) -> int:
        """Bearings waiting: in the reorder window, for odometry, or for a time jump's
        agreement."""
        return len(self.reorder) + self.tracker.held + len(self._parked)

    def flush(self, now_s: float | None) -> None:
        """Apply the bearings whose reorder window passed, and process those that waited
        ``odom_wait_s`` for their odometry.

        :param now_s: the caller's clock (None: flush everything, e.g. at the end of a bag).
        """
        if now_s is None and self._parked:
            self.tracker.timeline.clear()
            self._unpark()
        if len(self.reorder):
            self._run(self.reorder.due(now_s))
        if self.tracker.held:
            self._handle(self.tracker.flush_held(now_s), self.clock())
        self._refresh_waits()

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

    def time_jump(
        self, new_time_s: float, reason: str, samples: Iterable[OdometrySample] = ()
    ) -> None:
        """Reset after a jump back in time to *new_time_s*: the old timeline's bearings are
        processed first; then the new timeline's odometry (*samples*, or the candidates that
        wait for agreement) is buffered and its bearings go on.

        :param new_time_s: the time after the jump (stamp time), s.
        :param reason: what jumped, for the log.
        :param samples: the new timeline's first odometry samples.
        """
        limit = new_time_s + self.tracker.config.time_jump_threshold_s
        now = self.clock()
        old = [(b, now) for b in self.intake.take_newer_than(limit)] if self.intake else []
        old += self.reorder.take_newer_than(limit) + self.tracker.take_held(limit)
        self._run(sorted(old, key=lambda item: item[0].time_s), now=True)
        kept = self.reorder.take_newer_than(-math.inf) + self.tracker.take_held()
        kept += list(self._parked)
        first = list(samples)
        if not first and self.tracker.timeline.pending() is not None:
            first = list(self.tracker.timeline.candidates)
        count = self.reset()
        self.stats.time_jumps += 1
        self.notice("time_jump", f"{reason}: tracker reset ({count} contact(s) dropped)")
        for sample in first:
            self._add_odometry(sample, checked=True)
        for bearing, since in sorted(kept, key=lambda item: item[0].time_s):
            self._process(bearing, since)

    def reset(self, queues: bool = False) -> int:
        """Forget every contact, held bearing and the odometry; return the contacts dropped.

        :param queues: also drop the bearings queued in the intake and its rate-limit state
            (``~/reset``; a time jump keeps the queued bearings of the new timeline).
        """
        self.stats.contacts.clear()
        self._pending_jump = None
        self.reorder.clear()
        self._parked.clear()
        if queues and self.intake is not None:
            self.intake.clear()
        count = self.tracker.reset()
        self.tracker.odometry.keep_from_s = (
            self.intake.oldest_stamp() if self.intake is not None else math.inf
        )
        self._forget_dropped()
        self.release_memory(force=True)
        return count

    def release_memory(self, force: bool = False) -> bool:
        """Give the memory of dropped contacts back to the system
        (:func:`~ppf_tma.interface.allocator.release_free_memory`) when contacts were dropped
        since the last call (or *force*); the node calls it once per diagnostics period.

        :param force: release even when no contact was dropped.
        :returns: whether it released.
        """
        if not (force or self._dropped_since_release):
            return False
        self._dropped_since_release = False
        return release_free_memory()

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
        self._dropped_since_release = True
        for contact_id, why in dropped:
            self.stats.forget(contact_id)
            self.reorder.sensors.forget(contact_id)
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

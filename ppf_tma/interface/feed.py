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
are applied in stamp order (a contact one sensor reports goes through at once).  Every
bearing that waits (queued, in the reorder window, for odometry, parked for a time jump's
agreement) is in the feed's :attr:`TrackerFeed.waiting`
(:class:`~ppf_tma.interface.waiting.WaitingBearings`), which alone sets the odometry's
bound for them.

Frames: :attr:`TrackerFeed.frame` (:class:`~ppf_tma.interface.feed_inputs.WorldFrame`) is
``world_frame``, or the first odometry's frame when that is empty; odometry in another frame
is dropped as ``frame_mismatch`` unless ``accept_any_odom_frame``
(:func:`~ppf_tma.interface.feed_inputs.read_odometry`).

Fixes (``ownship/fix``, :meth:`TrackerFeed.fix`): with ``ownship_source`` ``fix``, or
``auto`` once the first fix came, the ownship's positions are the fixes in the local ENU frame
at the datum (:mod:`ppf_tma.interface.feed_fixes`; the first fix gives the datum unless
``datum`` does), buffered like odometry; the odometry then only gives the velocity and the
heading.  The world frame is then that local frame (``world_frame``, else ``map``), and
:attr:`TrackerFeed.geo` gives the estimates' latitude and longitude.

Time jumps: odometry stamps that go back by more than ``time_jump_threshold_s`` reset the
tracker once ``time_jump_confirm`` consecutive samples agree (:mod:`ppf_tma.core.tracking.
timeline`; a stray is dropped as ``stray_stamp``, the candidate timeline's bearings wait,
parked), and so does the first input stamped at or before the time a jump of the caller's
clock went back to (:meth:`TrackerFeed.clock_jumped`).  Bearings of the old timeline are
processed first, the others kept for the new one (:meth:`TrackerFeed.time_jump`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable
from typing import Any

from ppf_tma.core.datum import GeoPoint
from ppf_tma.core.tracking import (
    BearingInput,
    OdometrySample,
    Rejection,
    Tracker,
    TrackResult,
)
from ppf_tma.core.tracking.inputs import bearing_problem, odometry_problem
from ppf_tma.core.tracking.timeline import BACK, HELD
from ppf_tma.interface.feed_fixes import OwnshipFromFixes, datum_of
from ppf_tma.interface.feed_inputs import (
    AUTO,
    FIX_FRAME,
    FROM_FIXES,
    FROM_ODOMETRY,
    WorldFrame,
    queue_problem,
    read_bearing,
    read_fix,
    read_odometry,
    stray_rejection,
)
from ppf_tma.interface.feed_report import Drop, FeedReport, Gone, Notice, Publish, ignore
from ppf_tma.interface.feed_stats import FeedStats
from ppf_tma.interface.geodesy import LocalFrame
from ppf_tma.interface.intake import BearingIntake
from ppf_tma.interface.reorder import ReorderBuffer, sensor_log_contacts
from ppf_tma.interface.shards import EVERY_CONTACT, Shard
from ppf_tma.interface.waiting import WaitingBearings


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
    :param frame: the tracker's world frame and its rule for odometry (None: any frame, the
        first odometry's for the outputs).
    :param reorder_window_s: the reorder window (``reorder_window_s``; 0: none, every
        bearing goes to the tracker as it comes); it holds at most ``max_held_bearings``.
    :param ownship_source: ``auto``, ``odometry`` or ``fix`` (``ownship_source``; module
        doc).
    :param datum: the local frame's origin (``datum``; None: the first fix's).
    """

    def __init__(
        self,
        tracker: Tracker,
        publish: Publish,
        drop: Drop,
        expired: Callable[[str], None] | None = None,
        *,
        notice: Notice = ignore,
        intake: BearingIntake | None = None,
        clock: Callable[[], float] = time.monotonic,
        shard: Shard = EVERY_CONTACT,
        gone: Gone | None = None,
        frame: WorldFrame | None = None,
        reorder_window_s: float = 0.0,
        ownship_source: str = AUTO,
        datum: GeoPoint | None = None,
    ) -> None:
        self.tracker = tracker
        self.clock = clock
        self.stats = FeedStats()
        now = lambda: self.clock()  # noqa: E731 (the feed's clock, also when replaced)
        self.report = FeedReport(self.stats, publish, drop, now, expired, notice, gone)
        self.shard = shard
        self.frame = frame if frame is not None else WorldFrame(accept_any=True)
        cfg = tracker.config
        reorder = ReorderBuffer(
            reorder_window_s,
            cfg.max_held_bearings,
            cfg.contact_timeout,
            sensor_log_contacts(cfg.max_contacts),
        )
        self.waiting = WaitingBearings(tracker, intake, reorder)
        """Every bearing taken and not yet processed, and the odometry's bound for them."""
        self._pending_jump: tuple[float, str] | None = None
        self.geo = LocalFrame(datum) if datum is not None else None
        """The local ENU frame at the datum (None: no datum yet)."""
        self.fixes = (
            OwnshipFromFixes(cfg.max_odom_age) if ownship_source != FROM_ODOMETRY else None
        )
        self.from_fixes = ownship_source == FROM_FIXES
        """Whether the ownship's positions are the fixes (else the odometry's)."""

    # -- odometry -------------------------------------------------------------------------

    def odometry(self, msg: Any) -> OdometrySample | None:
        """Buffer the ownship state and run the bearings that waited for it.

        :param msg: a ``nav_msgs/Odometry``.
        :returns: the sample when it was accepted, else None.
        """
        self.stats.received["odometry"] += 1
        if self.from_fixes:
            self._motion(msg)
            return None
        known = self.frame.name
        sample = read_odometry(msg, self.frame)
        if self.frame.name != known:
            self.report.notice(
                "frame",
                f"world frame {self.frame.name!r} adopted from the first odometry's "
                "header.frame_id (world_frame is empty): estimates, track/odom and markers are "
                "in it"
                + ("" if self.frame.accept_any else ", and odometry in another frame is dropped"),
            )
        if isinstance(sample, Rejection):
            self.report.reject(sample)
            return None
        if self.fixes is not None:  # auto: the fixes that may come take its velocity
            self.fixes.motion(sample)
        return self._place(sample)

    def _place(self, sample: OdometrySample) -> OdometrySample | None:
        """Buffer an ownship sample (from odometry or a fix) on its timeline and run the
        bearings that waited for it; return it when accepted."""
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
        if self.waiting.parked:  # refuted (or outvoted the newest samples): as usual now
            self._unpark()
        return sample if accepted else None

    def _motion(self, msg: Any) -> None:
        """An odometry message while the positions are the fixes': its velocity and heading
        only (in any frame: its pose is not used)."""
        sample = read_odometry(msg, None)
        if isinstance(sample, Rejection):
            self.report.reject(sample)
            return
        cfg = self.tracker.config
        problem = odometry_problem(sample, math.inf, cfg.max_odom_speed_mps)
        if problem is not None:
            self.report.reject(Rejection("odometry", problem[1], code=problem[0]))
            return
        assert self.fixes is not None
        self.fixes.motion(sample)

    def fix(self, msg: Any) -> OdometrySample | None:
        """Buffer the ownship position of a fix (the first one gives the datum and, with
        ``ownship_source`` ``auto``, switches the positions to the fixes) and run the bearings
        that waited for it.

        :param msg: a ``sensor_msgs/NavSatFix``.
        :returns: the sample when it was accepted, else None.
        """
        self.stats.received["fix"] += 1
        if self.fixes is None:  # ownship_source odometry
            return None
        fix = read_fix(msg)
        if isinstance(fix, Rejection):
            self.report.reject(fix)
            return None
        if self.geo is None:
            self.geo = LocalFrame(datum_of(fix))
            self.report.notice(
                "datum",
                f"datum {self.geo.datum.spelled()} (lat, lon, alt) from the first fix: the "
                "local ENU frame's origin",
            )
        if not self.from_fixes:
            self._switch_to_fixes()
        sample = self.fixes.sample(fix, self.geo)
        if isinstance(sample, Rejection):
            self.report.reject(sample)
            return None
        return self._place(sample)

    def _switch_to_fixes(self) -> None:
        """``auto``: the first fix; the positions are the fixes' from now on (a tracker that
        had odometry positions is reset: they are in another frame)."""
        had = len(self.tracker.odometry) > 0 or len(self.tracker.contacts) > 0
        self.from_fixes = True
        dropped = f": tracker reset ({self.reset()} contact(s) dropped)" if had else ""
        self.report.notice(
            "ownship",
            "ownship positions from ownship/fix from now on, in the local ENU frame "
            f"{self.world_frame!r}; odometry gives the velocity and heading" + dropped,
        )

    def unreadable_odometry(self, reason: str) -> None:
        """Count and report an odometry message that could not be read.

        :param reason: why.
        """
        self.stats.received["odometry"] += 1
        self.report.reject(
            Rejection("odometry", f"unreadable odometry message: {reason}", code="read")
        )

    def _add_odometry(self, sample: OdometrySample, checked: bool = False) -> bool:
        results = self.waiting.for_odometry.odometry(sample, checked)
        accepted = not any(isinstance(r, Rejection) and r.kind == "odometry" for r in results)
        if accepted:
            self.stats.last_odometry_s = self.clock()
        self._handle(results)
        # a contact whose bearings wait (a tracker that lags) is not expired by the odometry
        # that came meanwhile: its bearings did come
        self.tracker.expire(min(sample.time_s, self.waiting.keep_from_s))
        self._forget_dropped()
        return accepted

    def _stray(self, sample: OdometrySample) -> None:
        newest = self.tracker.odometry.newest_time
        self.report.reject(stray_rejection(sample, newest, self.tracker.config.time_jump_confirm))

    # -- bearings -------------------------------------------------------------------------

    def _convert(self, msg: Any) -> BearingInput | None:
        """The bearing of a message; None for an unreadable one or another shard's contact."""
        bearing = read_bearing(msg)
        if isinstance(bearing, Rejection):
            self.report.reject(bearing)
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
        refused = queue_problem(bearing, self.tracker.config.max_contact_id_bytes)
        if refused is not None:
            self.report.reject(refused)
            return
        self.stats.bearing_received(bearing.contact_id)
        self.waiting.keep(bearing.time_s)
        for why, old in self.intake.push(bearing, now_s):
            cid = old.contact_id
            self.report.reject(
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
            self.waiting.refresh_bound()

    def _process(self, bearing: BearingInput, now_s: float) -> None:
        """A bearing in: parked while its timeline waits for agreement, else through the
        reorder window to the tracker."""
        self._reached_pending_jump(bearing.time_s)
        pending = self.tracker.timeline.pending()
        if (
            pending is not None
            and bearing.time_s <= pending + self.tracker.config.time_jump_threshold_s
        ):
            full = self.waiting.parked.park(bearing, now_s, self.tracker.config.max_held_bearings)
            if full is not None:
                self.report.reject(full)
            return
        if self.reorder.window_s > 0.0 and bearing_problem(
            bearing, self.tracker.config.max_contact_id_bytes
        ):
            self._run([(bearing, now_s)], now=True)  # a bad bearing is refused at once
            return
        self._run(self.reorder.push(bearing, now_s))
        if len(self.reorder):  # held there while odometry may come
            self.waiting.keep(self.reorder.oldest_stamp())

    def _run(self, bearings: Iterable[tuple[BearingInput, float]], now: bool = False) -> None:
        """Hand bearings to the tracker (with their arrival times, for the odometry hold), or
        process them at once (*now*: no hold)."""
        for bearing, since in bearings:
            start = self.clock()
            try:
                if now:
                    results = self.tracker.process_bearing(bearing)
                else:
                    results = self.waiting.for_odometry.bearing(bearing, since)
            except Exception as exc:  # a bug must not stop the other contacts' tracking
                self.report.reject(Rejection("error", f"bearing dropped after an error: {exc!r}"))
                continue
            self._handle(results, start)

    def _unpark(self) -> None:
        for bearing, since in self.waiting.parked.take():
            self._process(bearing, since)

    @property
    def intake(self) -> BearingIntake | None:
        """The queues of :meth:`enqueue` (:attr:`WaitingBearings.queued`; None: none)."""
        return self.waiting.queued

    @property
    def reorder(self) -> ReorderBuffer:
        """The reorder window (:attr:`WaitingBearings.reorder`)."""
        return self.waiting.reorder

    @property
    def world_frame(self) -> str:
        """The frame of the outputs: :attr:`WorldFrame.name`, or with positions from fixes
        ``world_frame`` or :data:`~ppf_tma.interface.feed_inputs.FIX_FRAME`."""
        if self.from_fixes:
            return self.frame.configured or FIX_FRAME
        return self.frame.name

    @property
    def held(self) -> int:
        """Bearings waiting: in the reorder window, for odometry, or for a time jump's
        agreement."""
        return self.waiting.held

    def flush(self, now_s: float | None) -> None:
        """Apply the bearings whose reorder window passed, and process those that waited
        ``odom_wait_s`` for their odometry.

        :param now_s: the caller's clock (None: flush everything, e.g. at the end of a bag).
        """
        if now_s is None and self.waiting.parked:
            self.tracker.timeline.clear()
            self._unpark()
        if len(self.reorder):
            self._run(self.reorder.due(now_s))
        if len(self.waiting.for_odometry):
            self._handle(self.waiting.for_odometry.flush(now_s), self.clock())
        self.waiting.refresh_bound()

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
        self._run(self.waiting.take_old(limit, self.clock()), now=True)
        kept = self.waiting.take_held()
        first = list(samples)
        if not first and self.tracker.timeline.pending() is not None:
            first = list(self.tracker.timeline.candidates)
        count = self.reset()
        self.stats.time_jumps += 1
        self.report.notice("time_jump", f"{reason}: tracker reset ({count} contact(s) dropped)")
        for sample in first:
            self._add_odometry(sample, checked=True)
        for bearing, since in kept:
            self._process(bearing, since)

    def reset(self, queues: bool = False) -> int:
        """Forget every contact, held bearing and the odometry; return the contacts dropped.

        :param queues: also drop the bearings queued in the intake and its rate-limit state
            (``~/reset``; a time jump keeps the queued bearings of the new timeline).
        """
        self.stats.contacts.clear()
        self._pending_jump = None
        if self.fixes is not None:
            self.fixes.clear()
        self.waiting.clear(queues)
        count = self.tracker.reset()
        self._forget_dropped()
        self.release_memory(force=True)
        return count

    def release_memory(self, force: bool = False) -> bool:
        """Give the memory of dropped contacts back to the system when contacts were dropped
        since the last call, or *force* (:meth:`FeedReport.release_memory`); the node calls it
        once per diagnostics period."""
        return self.report.release_memory(force)

    # -- results --------------------------------------------------------------------------

    def _handle(self, results: list[TrackResult], start: float | None = None) -> None:
        """Publish estimates, report rejections, time each (:class:`FeedReport`), then forget
        the contacts the tracker dropped."""
        self.report.handle(results, start)
        self._forget_dropped()

    def _forget_dropped(self) -> None:
        self.report.forget(self.tracker.dropped, self.reorder.sensors.forget)

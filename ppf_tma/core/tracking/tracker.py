"""The tracker's logic around the filters (ROS-free): time alignment, contacts, validation.

:class:`Tracker` is what the ``tracker`` node and the bag tool ``track`` drive.  It holds

* an odometry buffer: the ownship state at a bearing's stamp is interpolated linearly
  between the two samples around it, or extrapolated at constant velocity from the nearest
  end; in both cases the nearest sample must be at most ``max_odom_age`` s away;
* a hold for bearings that arrive before the odometry of their stamp (another topic, another
  queue): such a bearing waits up to ``odom_wait_s`` (of the caller's clock ``now``) and is
  processed as soon as odometry at or after its stamp arrives, in stamp order;
* one filter per ``contact_id``, created on its first bearing.  Its generator is seeded with
  ``SeedSequence(seed, spawn_key=contact_key(contact_id))``, so a contact's numbers depend
  only on the tracker seed and its id (not on the other contacts, nor on arrival order);
* track initiation over ``init_scans`` bearings (:mod:`ppf_tma.core.initiation`): a new
  contact is *tentative* and holds its first ``init_scans`` bearings with their ownship
  states; nothing is published for it until the last of them arrives.  Then its filter is
  initiated from all of them at once (the prior centred on a bearing they agree on, a bearing
  they reject predicted across) and the tracker answers that bearing with one estimate per
  held bearing, in stamp order, each with its own stamp and ``scans`` (a rejected one has the
  status ``rejected at initiation``), so every bearing still gets one estimate.  A tentative
  contact whose bearings stop is dropped at ``contact_timeout`` like any contact, its
  bearings never published (:attr:`Tracker.tentative_bearings` counts those held);
  ``init_scans = 1`` is the filter's own initialisation on the first bearing;
* contact expiry: a contact whose last bearing is more than ``contact_timeout`` s older than
  the newest stamp seen (odometry or bearing) is dropped.  Time is the stamps' time, so the
  same input gives the same output live and offline;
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
  with its held bearings, each counted as ``memory_budget``;
* time jumps: :meth:`Tracker.place_odometry` tells whether an odometry stamp continues the
  timeline, waits for agreement, or confirms a jump (:mod:`ppf_tma.core.tracking.timeline`;
  the caller then resets, see :meth:`ppf_tma.interface.feed.TrackerFeed.time_jump`).

Each contact keeps the filter it was created with: a run-time change of ``filter`` applies to
new contacts, and every estimate names the filter that made it.

Bearings are nautical (clockwise from true north); a ``RELATIVE`` bearing (clockwise from the
bow) is turned into a true one by adding the ownship heading at its stamp.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field, replace

from ppf_tma.core.filters import BearingFilter, FilterConfig, make_filter
from ppf_tma.core.initiation import initiate
from ppf_tma.core.models import RELATIVE, wrap_angle
from ppf_tma.core.tracking.config import TrackerConfig
from ppf_tma.core.tracking.contacts import contact_rng
from ppf_tma.core.tracking.inputs import (
    BearingInput,
    FloatArray,
    OdometrySample,
    Rejection,
    TrackOutput,
    TrackResult,
    bearing_problem,
    odometry_problem,
)
from ppf_tma.core.tracking.memory import (
    contact_bytes,
    filters_room_bytes,
    megabytes,
    odometry_samples,
)
from ppf_tma.core.tracking.odometry import OdometryBuffer
from ppf_tma.core.tracking.outputs import TrackedEstimate, track_output
from ppf_tma.core.tracking.timeline import (
    BACK,
    CONTINUE,
    RESUMED,
    TimelineGuard,
    TimelineVerdict,
)


@dataclass(frozen=True)
class _Held:
    bearing: BearingInput
    since: float


@dataclass(frozen=True)
class _Scan:
    """A bearing of a tentative contact, aligned with the odometry (true, wrapped)."""

    bearing_rad: float
    ownship: FloatArray
    time_s: float
    sigma_rad: float | None


@dataclass
class _Contact:
    flt: BearingFilter | None
    """None while the contact is tentative (fewer than ``init_scans`` bearings)."""
    filter_name: str
    last_time_s: float
    init_scans: int = 1
    pending: list[_Scan] = field(default_factory=list)
    memory_bytes: int = 0
    """Bytes of its filter counted in :attr:`Tracker.memory_used` (0 while tentative)."""

    @property
    def scans(self) -> int:
        """Bearings used by the filter, or held while tentative."""
        return self.flt.scans if self.flt is not None else len(self.pending)


class Tracker:
    """One filter per contact, fed by odometry and bearings (see the module doc).

    :param config: the tracker's configuration.
    :param output_particles: most particles attached to each output for display (0: none);
        a node sets it from its publishing limit.
    :param reserved_bytes: bytes of ``memory_budget_mb`` the caller holds beside the core
        (the node's queues and messages), not available to the filters.
    """

    def __init__(
        self, config: TrackerConfig, output_particles: int = 0, reserved_bytes: int = 0
    ) -> None:
        if isinstance(output_particles, bool) or output_particles < 0:
            raise ValueError(f"output_particles must be >= 0, got {output_particles!r}")
        self.config = config
        self.output_particles = int(output_particles)
        self.reserved_bytes = int(reserved_bytes)
        self._filter_config = config.filter_config()
        self.odometry = OdometryBuffer(
            config.max_odom_age, config.odom_buffer_s, odometry_samples(config.odom_buffer_s)
        )
        self.timeline = TimelineGuard(
            config.time_jump_confirm,
            config.time_jump_threshold_s,
            max(config.time_jump_threshold_s, config.max_odom_age),
        )
        self.memory_used = 0
        """Bytes of the contacts' filters (what :mod:`~ppf_tma.core.tracking.memory` counts)."""
        self._contacts: dict[str, _Contact] = {}
        self._held: list[_Held] = []
        self._newest_s = -math.inf
        self._oldest_s = math.inf  # a lower bound of the contacts' last bearing times
        self.dropped: list[tuple[str, str]] = []
        """``(contact_id, why)`` of every contact dropped since the caller last drained it:
        ``expired`` (``contact_timeout``), ``evicted`` (an unconfirmed contact replaced) or
        ``reset`` (:meth:`reset`)."""

    @property
    def contacts(self) -> tuple[str, ...]:
        """Ids of the contacts being tracked."""
        return tuple(self._contacts)

    def filter_of(self, contact_id: str) -> BearingFilter | None:
        """The filter of a contact, or None (also while the contact is tentative).

        :param contact_id: the contact id.
        """
        contact = self._contacts.get(contact_id)
        return contact.flt if contact else None

    def scans_of(self, contact_id: str) -> int:
        """Bearings used by a contact's filter, or held by a tentative contact (0 for an
        unknown contact).

        :param contact_id: the contact id.
        """
        contact = self._contacts.get(contact_id)
        return contact.scans if contact else 0

    @property
    def tentative_bearings(self) -> int:
        """Bearings held by tentative contacts (not published yet: fewer than their
        ``init_scans``)."""
        return sum(len(c.pending) for c in self._contacts.values())

    def gated_scans_of(self, contact_id: str) -> tuple[int, int]:
        """Bearings of a contact the innovation gate refused: in all, and in a row now
        (``(0, 0)`` for an unknown contact or a filter that does not gate).

        :param contact_id: the contact id.
        """
        contact = self._contacts.get(contact_id)
        if contact is None or contact.flt is None:  # unknown, or tentative (not initiated)
            return 0, 0
        in_a_row = getattr(contact.flt, "gated_in_a_row", None)
        return int(contact.flt.gated_scans[0]), 0 if in_a_row is None else int(in_a_row[0])

    def stamp_jump(self, sample: OdometrySample) -> float | None:
        """How far a (valid) odometry sample is behind the newest odometry, s, when that is a
        time jump.

        :param sample: an odometry sample (an invalid one is never a jump).
        :returns: the backward jump when ``reset_on_time_jump`` is on and it exceeds
            ``time_jump_threshold_s``, else None.
        """
        cfg = self.config
        newest = self.odometry.newest_time
        if not cfg.reset_on_time_jump or newest is None:
            return None
        if odometry_problem(sample, cfg.max_odom_position_m, cfg.max_odom_speed_mps):
            return None
        back = newest - float(sample.time_s)
        return back if back > cfg.time_jump_threshold_s else None

    def place_odometry(self, sample: OdometrySample) -> TimelineVerdict:
        """Which timeline a sample is on (:class:`~ppf_tma.core.tracking.timeline.TimelineGuard`):
        continue, wait for agreement, a confirmed jump back, or a timeline that outvotes the
        newest buffered samples (fewer than ``time_jump_confirm`` of them, dropped as strays).
        An invalid sample continues (:meth:`add_odometry` drops it); without
        ``reset_on_time_jump`` a step back continues too (and is dropped as out of order).

        :param sample: an odometry sample.
        """
        cfg = self.config
        newest = self.odometry.newest_time
        if odometry_problem(sample, cfg.max_odom_position_m, cfg.max_odom_speed_mps):
            return TimelineVerdict(CONTINUE)
        if not cfg.reset_on_time_jump and newest is not None and sample.time_s < newest:
            return TimelineVerdict(CONTINUE, strays=tuple(self._drop_candidates()), checked=True)
        verdict = self.timeline.observe(sample, newest)
        if verdict.action != BACK:
            return verdict
        first = verdict.samples[0].time_s
        ahead = self.odometry.count_after(first)
        if ahead >= cfg.time_jump_confirm or ahead == len(self.odometry):
            return verdict  # a real jump back: the caller resets
        strays = verdict.strays + tuple(self.odometry.drop_after(first))
        return replace(verdict, action=RESUMED, strays=strays)

    def _drop_candidates(self) -> list[OdometrySample]:
        strays = list(self.timeline.candidates)
        self.timeline.clear()
        return strays

    def reconfigure(self, config: TrackerConfig) -> None:
        """Use a new configuration.

        Time alignment, expiry and output settings apply at once; the filter settings and
        ``init_scans`` apply to contacts created afterwards (reset to restart every contact
        with them).

        :param config: the new configuration.
        """
        self.config = config
        self._filter_config = config.filter_config()
        self.odometry.max_age_s = config.max_odom_age
        self.odometry.keep_s = config.odom_buffer_s
        self.odometry.max_samples = odometry_samples(config.odom_buffer_s)
        self.timeline.confirm = config.time_jump_confirm
        self.timeline.back_s = config.time_jump_threshold_s
        self.timeline.gap_s = max(config.time_jump_threshold_s, config.max_odom_age)

    def reset(self) -> int:
        """Forget every contact, held bearing and the odometry; return the contacts dropped
        (each is added to :attr:`dropped` as ``reset``)."""
        count = len(self._contacts)
        self.dropped.extend((cid, "reset") for cid in self._contacts)
        self._contacts.clear()
        self.memory_used = 0
        self._held.clear()
        self.odometry.clear()
        self.timeline.clear()
        self._newest_s = -math.inf
        self._oldest_s = math.inf
        return count

    def expire(self, now_s: float) -> list[str]:
        """Drop contacts whose last bearing is older than ``now_s - contact_timeout``.

        O(1) unless a contact is due: the contacts are only swept when the limit passes a lower
        bound of their last bearing times (which only grow), and the sweep makes it exact.

        :param now_s: the current stamp time.
        :returns: the ids dropped.
        """
        self._newest_s = max(self._newest_s, now_s)
        limit = self._newest_s - self.config.contact_timeout
        if limit <= self._oldest_s:
            return []
        gone = [cid for cid, c in self._contacts.items() if c.last_time_s < limit]
        for cid in gone:
            self._remove(cid)
            self.dropped.append((cid, "expired"))
        self._oldest_s = min((c.last_time_s for c in self._contacts.values()), default=math.inf)
        return gone

    def _remove(self, contact_id: str) -> None:
        self.memory_used -= self._contacts.pop(contact_id).memory_bytes

    @property
    def held(self) -> int:
        """Bearings waiting for odometry."""
        return len(self._held)

    def take_held(self, newer_than: float = -math.inf) -> list[tuple[BearingInput, float]]:
        """Remove the held bearings stamped after *newer_than*; return them with the time
        they were held at (in stamp order), unprocessed.

        :param newer_than: a stamp, s (default: every held bearing).
        """
        taken = [(h.bearing, h.since) for h in self._held if h.bearing.time_s > newer_than]
        self._held = [h for h in self._held if h.bearing.time_s <= newer_than]
        return taken

    def process_now(self, bearing: BearingInput) -> list[TrackResult]:
        """Run a bearing through its contact's filter at once (no hold: the odometry is
        extrapolated within ``max_odom_age`` when it is late).

        :param bearing: the received bearing.
        :returns: as :meth:`process_bearing` (empty while a tentative contact holds it).
        """
        problem = bearing_problem(bearing, self.config.max_contact_id_bytes)
        if problem is not None:
            cid = bearing.contact_id if problem[0] != "contact_id" else ""
            return [Rejection("invalid", problem[1], cid, problem[0])]
        return self._process(bearing)

    def add_odometry(self, sample: OdometrySample, checked: bool = False) -> list[TrackResult]:
        """Buffer an ownship sample and process the held bearings it makes usable.

        :param sample: the ownship odometry.
        :param checked: the sample passed the odometry checks already
            (:meth:`place_odometry`).
        :returns: a :class:`Rejection` if the sample was dropped, else the results of the
            released bearings (in stamp order).
        """
        cfg = self.config
        problem = (
            None
            if checked
            else odometry_problem(sample, cfg.max_odom_position_m, cfg.max_odom_speed_mps)
        )
        if problem is None:
            order = self.odometry.add(sample)
            problem = None if order is None else ("order", order)
        if problem is not None:
            return [Rejection("odometry", problem[1], code=problem[0])]
        ready = [h for h in self._held if h.bearing.time_s <= sample.time_s]
        if not ready:
            return []
        self._held = [h for h in self._held if h.bearing.time_s > sample.time_s]
        return [r for h in ready for r in self._process(h.bearing)]

    def process_bearing(
        self, bearing: BearingInput, now: float | None = None
    ) -> list[TrackResult]:
        """Run a bearing through its contact's filter, or hold it until its odometry comes.

        :param bearing: the received bearing.
        :param now: the caller's clock for the hold (default: the bearing's stamp).
        :returns: the results produced now (empty when the bearing is held, for odometry or
            by a tentative contact; several when it completes a contact's initiation):
            estimates, or why a bearing was dropped.
        """
        problem = bearing_problem(bearing, self.config.max_contact_id_bytes)
        if problem is not None:
            cid = bearing.contact_id if problem[0] != "contact_id" else ""
            return [Rejection("invalid", problem[1], cid, problem[0])]
        newest = self.odometry.newest_time
        if self.config.odom_wait_s <= 0.0 or (newest is not None and bearing.time_s <= newest):
            return self._process(bearing)
        results: list[TrackResult] = []
        if len(self._held) >= self.config.max_held_bearings:
            results += self._process(self._held.pop(0).bearing)
        since = float(bearing.time_s) if now is None else now
        bisect.insort(self._held, _Held(bearing, since), key=lambda h: h.bearing.time_s)
        return results

    def flush_held(self, now: float | None = None) -> list[TrackResult]:
        """Process the bearings held for ``odom_wait_s`` or more (all when *now* is None).

        :param now: the caller's clock (as given to :meth:`process_bearing`).
        :returns: their results, in stamp order.
        """
        if now is None:
            due, self._held = self._held, []
        else:
            limit = now - self.config.odom_wait_s
            due = [h for h in self._held if h.since <= limit]
            self._held = [h for h in self._held if h.since > limit]
        return [r for h in due for r in self._process(h.bearing)]

    def _process(self, bearing: BearingInput) -> list[TrackResult]:
        """Align a validated bearing with the odometry and run its contact's filter (or hold
        it while the contact is tentative)."""
        cid = bearing.contact_id
        t = float(bearing.time_s)
        contact = self._contacts.get(cid)
        if contact is not None and t <= contact.last_time_s:
            return [
                Rejection(
                    "stale",
                    f"bearing of {cid!r} at {t:.9f} s is not after its last one at "
                    f"{contact.last_time_s:.9f} s (out of order or duplicate)",
                    cid,
                )
            ]
        if contact is None:
            refused = self._admit(cid, t)
            if refused is not None:
                return [refused]
        aligned = self.odometry.at(t)
        if isinstance(aligned, str):
            return [Rejection("no_odometry", f"bearing of {cid!r} dropped: {aligned}", cid)]
        ownship, heading = aligned
        z = float(bearing.bearing_rad)
        if bearing.reference == RELATIVE:
            z += heading
        z = float(wrap_angle(z))
        sigma = float(bearing.sigma_rad) if bearing.sigma_rad > 0.0 else None
        if contact is None or contact.flt is None:
            return self._hold(cid, contact, _Scan(z, ownship, t, sigma))
        try:
            est = contact.flt.step(z, ownship, t, sigma_rad=sigma, with_covariance=True)
        except ValueError as exc:
            return [self._filter_rejection(cid, exc)]
        contact.last_time_s = t
        self.expire(t)
        assert est.covariance is not None
        return [self._output(cid, contact, est.state[0], est.covariance[0], ownship, t, z)]

    def _filter_rejection(self, cid: str, exc: ValueError) -> Rejection:
        return Rejection("filter", f"bearing of {cid!r} rejected by the filter: {exc}", cid)

    def _hold(self, cid: str, contact: _Contact | None, scan: _Scan) -> list[TrackResult]:
        """Hold a tentative contact's bearing; initiate its track at the last one."""
        if contact is None:
            contact = _Contact(None, self.config.filter, scan.time_s, self.config.init_scans)
            self._contacts[cid] = contact
            self._oldest_s = min(self._oldest_s, scan.time_s)
        contact.pending.append(scan)
        contact.last_time_s = scan.time_s
        results = (
            self._initiate(cid, contact) if len(contact.pending) >= contact.init_scans else []
        )
        self.expire(scan.time_s)
        return results

    def _initiate(self, cid: str, contact: _Contact) -> list[TrackResult]:
        """Initiate a tentative contact's filter from its held bearings
        (:func:`ppf_tma.core.initiation.initiate`): one output per bearing.

        A filter that refuses its first bearing leaves the contact unknown (as without
        initiation: the next bearing starts it again); one that refuses a later bearing keeps
        the estimates before it, and the window's remaining bearings are dropped with it.
        """
        scans, contact.pending = contact.pending, []
        refused = self._memory_refusal(cid, contact.filter_name, evict=True)
        if refused is not None:  # the budget filled up while it was tentative
            del self._contacts[cid]
            return [refused] * len(scans)
        size = contact_bytes(contact.filter_name, self._filter_config)
        flt = make_filter(
            contact.filter_name,
            self._contact_filter_config(scans[0].sigma_rad),
            contact_rng(self.config.seed, cid),
        )
        window = initiate(
            flt,
            [s.bearing_rad for s in scans],
            [s.time_s for s in scans],
            [s.ownship for s in scans],
            contact.init_scans,
            sigmas_rad=[s.sigma_rad for s in scans],
            with_covariance=True,
        )
        results: list[TrackResult] = []
        try:
            for w, est, decision in window:
                if contact.flt is None:
                    contact.flt, contact.memory_bytes = flt, size
                    self.memory_used += size
                assert est.covariance is not None
                status = "rejected at initiation" if decision.rejected[0, w] else None
                scan = scans[w]
                results.append(
                    self._output(
                        cid,
                        contact,
                        est.state[0],
                        est.covariance[0],
                        scan.ownship,
                        scan.time_s,
                        scan.bearing_rad,
                        status,
                    )
                )
        except ValueError as exc:
            if contact.flt is None:
                del self._contacts[cid]
            results += [self._filter_rejection(cid, exc)] * (len(scans) - len(results))
        return results

    def _admit(self, cid: str, time_s: float) -> Rejection | None:
        """Make room for a new contact (``max_contacts``), or say why it is refused: no room,
        or its filter could not fit in ``memory_budget_mb`` even after the evictions its
        initiation may make (:meth:`_memory_refusal`; checked now so that a contact the
        budget cannot hold is refused at its first bearing, not after ``init_scans``)."""
        if not self._make_room(time_s):
            return Rejection(
                "capacity",
                f"new contact {cid!r} ignored: already tracking max_contacts = "
                f"{self.config.max_contacts} confirmed contacts",
                cid,
            )
        return self._memory_refusal(cid, self.config.filter, evict=False)

    def _memory_refusal(self, cid: str, filter_name: str, evict: bool) -> Rejection | None:
        """None when a new filter of *filter_name* fits in what ``memory_budget_mb`` leaves
        for the contacts' filters, else the ``memory_budget`` rejection.

        :param cid: the new contact.
        :param filter_name: its filter.
        :param evict: evict the stalest unconfirmed contacts holding a filter until it fits
            (at initiation, when the filter is made); else only tell whether it would fit
            after evicting all of them (at the contact's first bearing).
        """
        need = contact_bytes(filter_name, self._filter_config)
        room = filters_room_bytes(self.config, self.reserved_bytes)
        if evict:
            while self.memory_used + need > room and self._evict_unconfirmed(cid, memory=True):
                pass
            used = self.memory_used
        else:
            used = self.memory_used - sum(
                c.memory_bytes for k, c in self._contacts.items() if self._evictable(k, c, cid)
            )
        if used + need <= room:
            return None
        return Rejection(
            "memory_budget",
            f"new contact {cid!r} ignored: its {filter_name} filter (particles = "
            f"{self._filter_config.particles}) needs {megabytes(need)} and the "
            f"{len(self._contacts)} contacts hold {megabytes(self.memory_used)} of the "
            f"{megabytes(max(room, 0))} that memory_budget_mb = "
            f"{self.config.memory_budget_mb:g} MB leaves for filters",
            cid,
            "filters",
        )

    def _make_room(self, time_s: float) -> bool:
        """Whether a new contact fits: expire, then evict the stalest unconfirmed contact."""
        if len(self._contacts) < self.config.max_contacts:
            return True
        self.expire(time_s)
        if len(self._contacts) < self.config.max_contacts:
            return True
        return self._evict_unconfirmed()

    def _evictable(
        self, contact_id: str, contact: _Contact, keep: str, memory: bool = True
    ) -> bool:
        return (
            contact_id != keep
            and contact.scans < self.config.confirm_scans
            and (contact.memory_bytes > 0 or not memory)
        )

    def _evict_unconfirmed(self, keep: str = "", memory: bool = False) -> bool:
        """Evict the stalest unconfirmed contact (but *keep*; with *memory*, one holding a
        filter); False when there is none."""
        unconfirmed = [
            (c.last_time_s, cid)
            for cid, c in self._contacts.items()
            if self._evictable(cid, c, keep, memory)
        ]
        if not unconfirmed:
            return False
        _, stalest = min(unconfirmed)
        self._remove(stalest)
        self.dropped.append((stalest, "evicted"))
        return True

    def _contact_filter_config(self, first_sigma_rad: float | None) -> FilterConfig:
        """A new contact's filter configuration: the prior's bearing spread is the first
        message's sigma when it has one, else ``bearing_sigma_deg``."""
        if first_sigma_rad is None:
            return self._filter_config
        prior = replace(self._filter_config.prior, bearing_sigma_rad=first_sigma_rad)
        return replace(self._filter_config, prior=prior)

    def _output(
        self,
        cid: str,
        contact: _Contact,
        relative: FloatArray,
        covariance: FloatArray,
        ownship: FloatArray,
        time_s: float,
        measured_rad: float,
        status: str | None = None,
    ) -> TrackOutput:
        assert contact.flt is not None
        return track_output(
            TrackedEstimate(cid, contact.filter_name, contact.flt, relative, covariance),
            ownship,
            time_s,
            self.output_particles,
            status,
            measured_rad,
        )

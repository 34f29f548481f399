"""The tracker's logic around the filters (ROS-free): time alignment, contacts, validation.

:class:`Tracker` is what the ``tracker`` node and the bag tool ``track`` drive.  It holds

* an odometry buffer: the ownship state at a bearing's stamp is interpolated linearly
  between the two samples around it, or extrapolated at constant velocity from the nearest
  end; in both cases the nearest sample must be at most ``max_odom_age`` s away;
* nothing that waits: a bearing is processed when it is given, with the odometry the buffer
  has (a bearing that comes before the odometry of its stamp waits for it in the feed's
  :class:`~ppf_tma.interface.waiting.OdometryHold`, ``odom_wait_s``; :meth:`process_valid`
  is what the hold releases it to);
* one filter per ``contact_id``, created on its first bearing.  Its generator is seeded with
  ``SeedSequence(seed, spawn_key=contact_key(contact_id))``, so a contact's numbers depend
  only on the tracker seed and its id (not on the other contacts, nor on arrival order); its
  periodic work (the leg test, ``mle``'s restarts) runs at a phase of the period taken from
  the id (:func:`~ppf_tma.core.tracking.contacts.contact_phase`), so that contacts initiated
  together do not all run it in the same second;
* track initiation over ``init_scans`` bearings (:mod:`ppf_tma.core.tracking.scans`): a new
  contact is *tentative* and holds its first ``init_scans`` bearings; nothing is published
  for it until the last arrives, then one estimate per held bearing, in stamp order.  A
  tentative contact whose bearings stop is dropped at ``contact_timeout``, its bearings
  never published (:attr:`Tracker.tentative_bearings`); ``init_scans = 1`` is the filter's
  own initialisation on the first bearing;
* the contacts (:mod:`ppf_tma.core.tracking.roster`): expiry after ``contact_timeout`` of
  stamp time (the newest stamp seen, odometry or bearing, so the same input gives the same
  output live and offline), at most ``max_contacts`` (a new contact replaces the stalest
  unconfirmed one, or is refused: ``capacity``) and their filters within what
  ``memory_budget_mb`` leaves for them (counted when initiation makes a filter; refused:
  ``memory_budget``);
* time jumps: :meth:`Tracker.place_odometry` tells whether an odometry stamp continues the
  timeline, waits for agreement, or confirms a jump (:mod:`ppf_tma.core.tracking.timeline`;
  the caller then resets, see :meth:`ppf_tma.interface.feed.TrackerFeed.time_jump`).

Each contact keeps the filter it was created with: a run-time change of ``filter`` applies to
new contacts, and every estimate names the filter that made it.

Bearings are nautical (clockwise from true north); a ``RELATIVE`` bearing (clockwise from the
bow) is turned into a true one by adding the ownship heading at its stamp.  A sensor with a
mount (:attr:`Tracker.mounts`, by the bearing's frame id) is the observer of its bearings, at
its lever arm from the ownship's reference point, and its ``RELATIVE`` bearings are from its
axis (:mod:`ppf_tma.core.tracking.mounts`).
"""

from __future__ import annotations

import math
from collections.abc import Iterator

from ppf_tma.core.ambiguity import MirrorPair, PairEstimate
from ppf_tma.core.filters import BearingFilter
from ppf_tma.core.filters.moments import Estimate
from ppf_tma.core.models import CONICAL
from ppf_tma.core.tracking import ambiguity
from ppf_tma.core.tracking.config import TrackerConfig
from ppf_tma.core.tracking.contacts import contact_filter
from ppf_tma.core.tracking.inputs import (
    BearingInput,
    OdometrySample,
    Rejection,
    TrackOutput,
    TrackResult,
    bearing_problem,
    odometry_problem,
)
from ppf_tma.core.tracking.memory import contact_bytes, filters_room_bytes, odometry_samples
from ppf_tma.core.tracking.mounts import AT_REFERENCE, SensorMount
from ppf_tma.core.tracking.odometry import OdometryBuffer
from ppf_tma.core.tracking.outputs import TrackedEstimate, track_output
from ppf_tma.core.tracking.roster import Contact, ContactRoster
from ppf_tma.core.tracking.scans import (
    REJECTED_AT_INITIATION,
    Scan,
    aligned,
    contact_filter_config,
    initiated,
)
from ppf_tma.core.tracking.timeline import TimelineGuard, TimelineVerdict, jump_back_s, place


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
        self.roster = ContactRoster()
        self._contacts = self.roster.contacts
        self.mounts: dict[str, SensorMount] = {}
        """The sensors' mounts by frame id (a bearing's ``header.frame_id``); a sensor without
        one is at the ownship's reference point, looking ahead."""

    @property
    def memory_used(self) -> int:
        """Bytes of the contacts' filters (what :mod:`~ppf_tma.core.tracking.memory` counts)."""
        return self.roster.memory_used

    @property
    def dropped(self) -> list[tuple[str, str]]:
        """``(contact_id, why)`` of every contact dropped since the caller last drained it
        (:attr:`~ppf_tma.core.tracking.roster.ContactRoster.dropped`; the caller clears it)."""
        return self.roster.dropped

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

    def latest_outputs(self) -> dict[str, TrackOutput]:
        """Each tracked contact's latest estimate (contacts without one yet left out)."""
        return {
            cid: c.last_output for cid, c in self._contacts.items() if c.last_output is not None
        }

    def recent_scans(self, contact_id: str) -> list[Scan]:
        """A contact's latest scans that made an estimate, oldest first (empty for an unknown
        contact).

        :param contact_id: the contact id.
        """
        contact = self._contacts.get(contact_id)
        return list(contact.recent) if contact else []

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

    def legs_of(self, contact_id: str) -> tuple[int, float]:
        """A contact's leg index (the leg changes its filter accepted) and when the current
        leg began, stamp seconds (``(0, nan)`` for an unknown or tentative contact).

        :param contact_id: the contact id.
        """
        contact = self._contacts.get(contact_id)
        if contact is None or contact.flt is None:
            return 0, math.nan
        return int(contact.flt.legs[0]), float(contact.flt.leg_start_s[0])

    def stamp_jump(self, sample: OdometrySample) -> float | None:
        """How far a (valid) odometry sample is behind the newest odometry, s, when that is a
        time jump (:func:`~ppf_tma.core.tracking.timeline.jump_back_s`).

        :param sample: an odometry sample (an invalid one is never a jump).
        """
        return jump_back_s(sample, self.odometry, self.config)

    def place_odometry(self, sample: OdometrySample) -> TimelineVerdict:
        """Which timeline a sample is on (:func:`~ppf_tma.core.tracking.timeline.place`):
        continue, wait for agreement, a confirmed jump back, or a timeline that outvotes the
        newest buffered samples.

        :param sample: an odometry sample.
        """
        return place(sample, self.timeline, self.odometry, self.config)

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
        """Forget every contact and the odometry; return the contacts dropped (each is added
        to :attr:`dropped` as ``reset``)."""
        self.odometry.clear()
        self.timeline.clear()
        return self.roster.clear()

    def expire(self, now_s: float) -> list[str]:
        """Drop contacts whose last bearing is older than ``now_s - contact_timeout``
        (:meth:`~ppf_tma.core.tracking.roster.ContactRoster.expire`).

        :param now_s: the current stamp time.
        :returns: the ids dropped.
        """
        return self.roster.expire(now_s, self.config.contact_timeout)

    def add_odometry(self, sample: OdometrySample, checked: bool = False) -> list[Rejection]:
        """Buffer an ownship sample.

        :param sample: the ownship odometry.
        :param checked: the sample passed the odometry checks already
            (:meth:`place_odometry`).
        :returns: a :class:`Rejection` if the sample was dropped, else nothing.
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
        return []

    def bearing_rejection(self, bearing: BearingInput) -> Rejection | None:
        """Why a bearing is refused before any filter sees it (a field and its value:
        :func:`~ppf_tma.core.tracking.inputs.bearing_problem`), or None.

        :param bearing: the received bearing.
        """
        problem = bearing_problem(bearing, self.config.max_contact_id_bytes)
        if problem is None:
            return None
        cid = bearing.contact_id if problem[0] != "contact_id" else ""
        return Rejection("invalid", problem[1], cid, problem[0])

    def process_bearing(self, bearing: BearingInput) -> list[TrackResult]:
        """Run a bearing through its contact's filter now, with the odometry the buffer has
        (extrapolated within ``max_odom_age`` when it is late).

        :param bearing: the received bearing.
        :returns: the results (empty while a tentative contact holds it; several when it
            completes a contact's initiation): estimates, or why a bearing was dropped.
        """
        rejected = self.bearing_rejection(bearing)
        return [rejected] if rejected is not None else self.process_valid(bearing)

    def process_valid(self, bearing: BearingInput) -> list[TrackResult]:
        """:meth:`process_bearing` of a bearing :meth:`bearing_rejection` let through: align
        it with the odometry and run its contact's filter (or hold it while the contact is
        tentative).

        :param bearing: a valid bearing.
        """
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
        conical = bearing.reference == CONICAL
        if contact is not None and contact.conical != conical:
            return [ambiguity.mixed_reference(cid, contact.conical)]
        if contact is None:
            refused = self._admit(cid, t, conical)
            if refused is not None:
                return [refused]
        scan = aligned(bearing, self.odometry, self.mounts.get(bearing.sensor, AT_REFERENCE))
        if isinstance(scan, str):
            return [Rejection("no_odometry", f"bearing of {cid!r} dropped: {scan}", cid)]
        if contact is None or contact.flt is None:
            return self._hold(cid, contact, scan)
        if contact.pair is not None:
            return self._step_pair(cid, contact, contact.pair, scan)
        try:
            est = contact.flt.step(
                scan.bearing_rad, scan.ownship, t, sigma_rad=scan.sigma_rad, with_covariance=True
            )
        except ValueError as exc:
            return [self._filter_rejection(cid, exc)]
        contact.last_time_s = t
        self.expire(t)
        return [self._output(cid, contact, est, scan)]

    def _step_pair(
        self, cid: str, contact: Contact, pair: MirrorPair, scan: Scan
    ) -> list[TrackResult]:
        """A conical bearing through its contact's mirror pair
        (:mod:`~ppf_tma.core.tracking.ambiguity`)."""
        try:
            est = ambiguity.step_pair(pair, scan, self._filter_config.bearing_sigma_rad)
        except ValueError as exc:
            return [self._filter_rejection(cid, exc)]
        contact.last_time_s = scan.time_s
        self.expire(scan.time_s)
        return [self._pair_output(cid, contact, pair, est, scan)]

    def _pair_output(
        self,
        cid: str,
        contact: Contact,
        pair: MirrorPair,
        est: PairEstimate,
        scan: Scan,
        status: str | None = None,
    ) -> TrackOutput:
        """A pair's output; the filters it dropped are released from the memory count."""
        contact.flt = ambiguity.pair_filter(pair)
        held = len(pair.alive) * contact.pair_filter_bytes
        if held < contact.memory_bytes:
            self.roster.release(contact, contact.memory_bytes - held)
        output = self._output(cid, contact, est.estimate, ambiguity.read_scan(scan, est), status)
        contact.last_output = ambiguity.with_mirror(output, est)
        return contact.last_output

    def _filter_rejection(self, cid: str, exc: ValueError) -> Rejection:
        return Rejection("filter", f"bearing of {cid!r} rejected by the filter: {exc}", cid)

    def _hold(self, cid: str, contact: Contact | None, scan: Scan) -> list[TrackResult]:
        """Hold a tentative contact's bearing; initiate its track at the last one."""
        if contact is None:
            contact = Contact(None, self.config.filter, scan.time_s, self.config.init_scans)
            contact.conical = scan.conical
            self.roster.add(cid, contact)
        contact.pending.append(scan)
        contact.last_time_s = scan.time_s
        results = (
            self._initiate(cid, contact) if len(contact.pending) >= contact.init_scans else []
        )
        self.expire(scan.time_s)
        return results

    def _initiate(self, cid: str, contact: Contact) -> list[TrackResult]:
        """Initiate a tentative contact's filter from its held bearings
        (:func:`ppf_tma.core.initiation.initiate`): one output per bearing.

        A filter that refuses its first bearing leaves the contact unknown (as without
        initiation: the next bearing starts it again); one that refuses a later bearing keeps
        the estimates before it, and the window's remaining bearings are dropped with it.
        """
        scans, contact.pending = contact.pending, []
        refused = self._memory_refusal(cid, contact.filter_name, evict=True, pair=contact.conical)
        if refused is not None:  # the budget filled up while it was tentative
            self.roster.remove(cid)
            return [refused] * len(scans)
        if contact.conical:
            return self._initiate_pair(cid, contact, scans)
        size = contact_bytes(contact.filter_name, self._filter_config)
        flt = contact_filter(
            contact.filter_name,
            contact_filter_config(self._filter_config, scans[0].sigma_rad),
            self.config.seed,
            cid,
        )
        results: list[TrackResult] = []
        try:
            for scan, est, status in initiated(flt, scans, contact.init_scans):
                if contact.flt is None:
                    self.roster.count_filter(contact, flt, size)
                results.append(self._output(cid, contact, est, scan, status))
        except ValueError as exc:
            if contact.flt is None:
                self.roster.remove(cid)
            results += [self._filter_rejection(cid, exc)] * (len(scans) - len(results))
        return results

    def _initiate_pair(self, cid: str, contact: Contact, scans: list[Scan]) -> list[TrackResult]:
        """:meth:`_initiate` for a conical contact: its mirror pair, both hypotheses seeded
        alike (so that on a straight leg they stay exact mirrors)."""
        config = contact_filter_config(
            self._filter_config,
            ambiguity.first_sigma(scans[0], self._filter_config.bearing_sigma_rad),
        )
        pair = MirrorPair(
            (
                contact_filter(contact.filter_name, config, self.config.seed, cid),
                contact_filter(contact.filter_name, config, self.config.seed, cid),
            ),
            self.config.ambiguity_config(),
        )
        contact.pair_filter_bytes = contact_bytes(contact.filter_name, self._filter_config)
        size = 2 * contact.pair_filter_bytes
        default = self._filter_config.bearing_sigma_rad
        results: list[TrackResult] = []
        window: Iterator[tuple[Scan, PairEstimate, str | None]]
        try:
            if contact.init_scans == 1:
                est = ambiguity.start_pair(pair, scans[0], default)
                window = iter([(scans[0], est, None)])
            else:
                window = (
                    (scans[w], est, REJECTED_AT_INITIATION if rejected else None)
                    for w, est, rejected in ambiguity.initiate_pair(pair, scans, default)
                )
            for scan, est, status in window:
                if contact.flt is None:
                    self.roster.count_filter(contact, pair.leading_filter, size)
                    contact.pair = pair
                results.append(self._pair_output(cid, contact, pair, est, scan, status))
        except ValueError as exc:
            if contact.flt is None:
                self.roster.remove(cid)
            results += [self._filter_rejection(cid, exc)] * (len(scans) - len(results))
        return results

    def _admit(self, cid: str, time_s: float, conical: bool = False) -> Rejection | None:
        """Make room for a new contact (``max_contacts``), or say why it is refused: no room,
        or its filter could not fit in ``memory_budget_mb`` even after the evictions its
        initiation may make (checked now so that a contact the budget cannot hold is refused
        at its first bearing, not after ``init_scans``)."""
        if not self.roster.make_room(time_s, self.config):
            return Rejection(
                "capacity",
                f"new contact {cid!r} ignored: already tracking max_contacts = "
                f"{self.config.max_contacts} confirmed contacts",
                cid,
            )
        return self._memory_refusal(cid, self.config.filter, evict=False, pair=conical)

    def _memory_refusal(
        self, cid: str, filter_name: str, evict: bool, pair: bool = False
    ) -> Rejection | None:
        """None when a new filter of *filter_name* (two for a conical contact's *pair*) fits
        in what ``memory_budget_mb`` leaves for the contacts' filters (evicting at
        initiation, *evict*), else the rejection
        (:meth:`~ppf_tma.core.tracking.roster.ContactRoster.memory_refusal`)."""
        count = 2 if pair else 1
        what = f"{filter_name} filter (particles = {self._filter_config.particles})"
        return self.roster.memory_refusal(
            cid,
            count * contact_bytes(filter_name, self._filter_config),
            filters_room_bytes(self.config, self.reserved_bytes),
            self.config,
            evict,
            f"two mirror {what}s" if pair else what,
        )

    def _output(
        self, cid: str, contact: Contact, est: Estimate, scan: Scan, status: str | None = None
    ) -> TrackOutput:
        assert contact.flt is not None and est.covariance is not None
        contact.recent.append(scan)
        output = track_output(
            TrackedEstimate(
                cid, contact.filter_name, contact.flt, est.state[0], est.covariance[0]
            ),
            scan.ownship,
            scan.time_s,
            self.output_particles,
            status,
            scan.bearing_rad,
            contact.recent,
        )
        contact.last_output = output
        return output

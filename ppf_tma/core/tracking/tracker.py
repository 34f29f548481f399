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
* contact expiry: a contact whose last bearing is more than ``contact_timeout`` s older than
  the newest stamp seen (odometry or bearing) is dropped.  Time is the stamps' time, so the
  same input gives the same output live and offline;
* capacity: at most ``max_contacts`` contacts.  A new contact beyond that replaces the
  stalest *unconfirmed* contact (fewer than ``confirm_scans`` bearings), so a flood of junk
  ids cannot lock a real contact out; confirmed contacts are never evicted, and when all are
  confirmed the new contact is refused (``capacity``);
* memory: a new contact whose filter would take the contacts past what ``memory_budget_mb``
  leaves for them (:mod:`ppf_tma.core.tracking.memory`) first evicts the stalest unconfirmed
  contacts, and is refused (``memory_budget``) when that is not enough;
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
from dataclasses import dataclass, replace

import numpy as np

from ppf_tma.core.filters import BearingFilter, FilterConfig, make_filter
from ppf_tma.core.models import RELATIVE, bearing_of, wrap_angle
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
from ppf_tma.core.tracking.timeline import (
    BACK,
    CONTINUE,
    RESUMED,
    TimelineGuard,
    TimelineVerdict,
)

TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class _Held:
    bearing: BearingInput
    since: float


@dataclass
class _Contact:
    flt: BearingFilter
    filter_name: str
    last_time_s: float
    memory_bytes: int = 0


def _nautical(angle_rad: float) -> float:
    """An angle in ``[0, 2 pi)``."""
    return float(np.mod(angle_rad, TWO_PI))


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
        ``expired`` (``contact_timeout``) or ``evicted`` (an unconfirmed contact replaced)."""

    @property
    def contacts(self) -> tuple[str, ...]:
        """Ids of the contacts being tracked."""
        return tuple(self._contacts)

    def filter_of(self, contact_id: str) -> BearingFilter | None:
        """The filter of a contact, or None.

        :param contact_id: the contact id.
        """
        contact = self._contacts.get(contact_id)
        return contact.flt if contact else None

    def scans_of(self, contact_id: str) -> int:
        """Bearings used by a contact's filter (0 for an unknown contact).

        :param contact_id: the contact id.
        """
        contact = self._contacts.get(contact_id)
        return contact.flt.scans if contact else 0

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

        Time alignment, expiry and output settings apply at once; the filter settings apply
        to contacts created afterwards (reset to restart every contact with them).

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
        """Forget every contact, held bearing and the odometry; return the contacts dropped."""
        count = len(self._contacts)
        self._contacts.clear()
        self.memory_used = 0
        self._held.clear()
        self.dropped.clear()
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

    def process_now(self, bearing: BearingInput) -> TrackResult:
        """Run a bearing through its contact's filter at once (no hold: the odometry is
        extrapolated within ``max_odom_age`` when it is late).

        :param bearing: the received bearing.
        """
        problem = bearing_problem(bearing, self.config.max_contact_id_bytes)
        if problem is not None:
            cid = bearing.contact_id if problem[0] != "contact_id" else ""
            return Rejection("invalid", problem[1], cid, problem[0])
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
        return [self._process(h.bearing) for h in ready]

    def process_bearing(
        self, bearing: BearingInput, now: float | None = None
    ) -> list[TrackResult]:
        """Run a bearing through its contact's filter, or hold it until its odometry comes.

        :param bearing: the received bearing.
        :param now: the caller's clock for the hold (default: the bearing's stamp).
        :returns: the results produced now (empty when the bearing is held): estimates, or
            why a bearing was dropped.
        """
        problem = bearing_problem(bearing, self.config.max_contact_id_bytes)
        if problem is not None:
            cid = bearing.contact_id if problem[0] != "contact_id" else ""
            return [Rejection("invalid", problem[1], cid, problem[0])]
        newest = self.odometry.newest_time
        if self.config.odom_wait_s <= 0.0 or (newest is not None and bearing.time_s <= newest):
            return [self._process(bearing)]
        results: list[TrackResult] = []
        if len(self._held) >= self.config.max_held_bearings:
            results.append(self._process(self._held.pop(0).bearing))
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
        return [self._process(h.bearing) for h in due]

    def _process(self, bearing: BearingInput) -> TrackResult:
        """Align a validated bearing with the odometry and run its contact's filter."""
        cid = bearing.contact_id
        t = float(bearing.time_s)
        contact = self._contacts.get(cid)
        if contact is not None and t <= contact.last_time_s:
            return Rejection(
                "stale",
                f"bearing of {cid!r} at {t:.9f} s is not after its last one at "
                f"{contact.last_time_s:.9f} s (out of order or duplicate)",
                cid,
            )
        if contact is None:
            refused = self._admit(cid, t)
            if refused is not None:
                return refused
        aligned = self.odometry.at(t)
        if isinstance(aligned, str):
            return Rejection("no_odometry", f"bearing of {cid!r} dropped: {aligned}", cid)
        ownship, heading = aligned
        z = float(bearing.bearing_rad)
        if bearing.reference == RELATIVE:
            z += heading
        z = float(wrap_angle(z))
        sigma = float(bearing.sigma_rad) if bearing.sigma_rad > 0.0 else None
        try:
            if contact is None:
                flt = make_filter(
                    self.config.filter,
                    self._contact_filter_config(sigma),
                    contact_rng(self.config.seed, cid),
                )
                est = flt.initialise(z, ownship, t, with_covariance=True)
                size = contact_bytes(self.config.filter, self._filter_config)
                contact = _Contact(flt, self.config.filter, t, size)
                self.memory_used += size
                self._oldest_s = min(self._oldest_s, t)
            else:
                est = contact.flt.step(z, ownship, t, sigma_rad=sigma, with_covariance=True)
        except ValueError as exc:
            return Rejection("filter", f"bearing of {cid!r} rejected by the filter: {exc}", cid)
        contact.last_time_s = t
        self._contacts[cid] = contact
        self.expire(t)
        assert est.covariance is not None
        return self._output(cid, contact, est.state[0], est.covariance[0], ownship, t)

    def _admit(self, cid: str, time_s: float) -> Rejection | None:
        """Make room for a new contact (``max_contacts`` and ``memory_budget_mb``), or say
        why it is refused."""
        if not self._make_room(time_s):
            return Rejection(
                "capacity",
                f"new contact {cid!r} ignored: already tracking max_contacts = "
                f"{self.config.max_contacts} confirmed contacts",
                cid,
            )
        need = contact_bytes(self.config.filter, self._filter_config)
        room = filters_room_bytes(self.config, self.reserved_bytes)
        while self.memory_used + need > room and self._evict_unconfirmed():
            pass
        if self.memory_used + need <= room:
            return None
        return Rejection(
            "memory_budget",
            f"new contact {cid!r} ignored: its {self.config.filter} filter (particles = "
            f"{self.config.particles}) needs {megabytes(need)} and the {len(self._contacts)} "
            f"contacts hold {megabytes(self.memory_used)} of the {megabytes(max(room, 0))} "
            f"that memory_budget_mb = {self.config.memory_budget_mb:g} MB leaves for filters",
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

    def _evict_unconfirmed(self) -> bool:
        """Evict the stalest unconfirmed contact; False when every contact is confirmed."""
        unconfirmed = [
            (c.last_time_s, cid)
            for cid, c in self._contacts.items()
            if c.flt.scans < self.config.confirm_scans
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
    ) -> TrackOutput:
        flt = contact.flt
        state = relative + ownship
        valid = bool(np.isfinite(state).all() and np.isfinite(covariance).all())
        if not valid:
            status = "non-finite estimate"
        else:
            status = "initialised" if flt.scans == 1 else "tracking"
        particles, weights = self._published_particles(flt, ownship)
        return TrackOutput(
            time_s=time_s,
            contact_id=cid,
            filter=contact.filter_name,
            state=state,
            covariance=covariance,
            range_m=float(math.hypot(relative[0], relative[2])),
            bearing_rad=_nautical(float(bearing_of(relative))),
            course_rad=_nautical(math.atan2(state[1], state[3])),
            speed_mps=float(math.hypot(state[1], state[3])),
            particles=particles,
            particle_weights=weights,
            particle_count=flt.n,
            scans=flt.scans,
            valid=valid,
            status=status,
            ownship=ownship,
        )

    def _published_particles(
        self, flt: BearingFilter, ownship: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """At most :attr:`output_particles` absolute particles ``(M, 4)``, evenly strided, read
        from the component-major cloud, and their weights ``(M,)``."""
        limit = self.output_particles
        if limit <= 0 or flt.n == 0:  # none asked for, or a Kalman filter
            return np.zeros((0, 4)), np.zeros(0)
        cloud, log_w = flt.cloud_and_log_weights()
        if flt.n > limit:
            index = np.linspace(0, flt.n - 1, limit).astype(np.intp)
            cloud, log_w = cloud[:, index], log_w[index]
        return cloud.T + ownship, np.exp(log_w)

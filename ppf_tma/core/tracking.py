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
  same input gives the same output live and offline.

Bearings are nautical (clockwise from true north); a ``RELATIVE`` bearing (clockwise from the
bow) is turned into a true one by adding the ownship heading at its stamp.
"""

from __future__ import annotations

import bisect
import hashlib
import math
from dataclasses import dataclass, field, replace

import numpy as np
import numpy.typing as npt

from ppf_tma.core.filters import (
    FilterConfig,
    ParticleFilterBase,
    PPFOptions,
    PriorConfig,
    make_filter,
)
from ppf_tma.core.filters.config import ESTIMATES, SAMPLINGS
from ppf_tma.core.models import bearing_of, wrap_angle

FloatArray = npt.NDArray[np.float64]

TRUE_NORTH = 0
"""``reference`` of a bearing clockwise from true north (``ppf_tma_msgs/Bearing``)."""
RELATIVE = 1
"""``reference`` of a bearing clockwise from the ownship's bow."""
REFERENCES = (TRUE_NORTH, RELATIVE)
FILTER_NAMES: tuple[str, ...] = ("ppf", "pf")
MAX_BEARING_ABS_RAD = 2.0 * math.pi
"""Bearings are accepted in ``[-2 pi, 2 pi]`` (either ``[0, 2 pi)`` or ``[-pi, pi)`` works)."""
MAX_SIGMA_RAD = math.pi
"""Largest accepted per-message sigma, radians."""
TWO_PI = 2.0 * math.pi
MAX_SEED = 2**31 - 1
"""Largest tracker seed (the ``seed`` parameter's range)."""


def _check_number(name: str, value: object, low: float, high: float) -> None:
    """Raise ``ValueError`` unless ``low <= value <= high`` (a finite real number)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{name} must be a number, got {value!r}")
    if not math.isfinite(value) or not low <= value <= high:
        raise ValueError(f"{name} must be in [{low:g}, {high:g}], got {value!r}")


def _check_int(name: str, value: object, low: int, high: int) -> None:
    """Raise ``ValueError`` unless *value* is an integer in ``[low, high]``."""
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise ValueError(f"{name} must be an integer in [{low}, {high}], got {value!r}")


def _check_choice(name: str, value: object, choices: tuple[str, ...]) -> None:
    if value not in choices:
        raise ValueError(f"{name} must be one of {', '.join(choices)}; got {value!r}")


@dataclass(frozen=True)
class TrackerConfig:
    """Every parameter of the tracker (the ``tracker`` node's parameters).

    :param filter: ``ppf`` or ``pf``.
    :param particles: particles per contact.
    :param bearing_sigma_deg: bearing sigma of the likelihood when a message has sigma 0.
    :param process_noise: the filters' ``q``, m^2/s^3.
    :param prior_range_m: prior range from the first bearing, m.
    :param prior_range_sigma_m: prior range standard deviation, m.
    :param prior_velocity_sigma: prior velocity standard deviation per axis, m/s.
    :param transition_weighting: PPF option (Algorithm 1 line 6 literally).
    :param init_sampling: PPF option, ``gaussian`` or ``max_entropy``.
    :param prediction_sampling: PPF option, ``gaussian`` or ``max_entropy``.
    :param estimate: PPF point estimate, ``mean`` or ``map``.
    :param world_frame: frame of the published estimates (ENU, REP 103).
    :param max_odom_age: largest distance, s, from a bearing's stamp to the nearest odometry.
    :param odom_wait_s: a bearing newer than the newest odometry is held this long (in the
        caller's ``now`` units: wall seconds in the node) for the odometry to catch up;
        0: never held.
    :param max_held_bearings: most bearings held at once (the oldest is then processed).
    :param odom_buffer_s: how much odometry history is kept, s.
    :param contact_timeout: a contact without bearings for this long (stamp time) is dropped.
    :param max_contacts: most contacts tracked at once (bounds memory in a message storm).
    :param max_published_particles: most particles in an output (0: none).
    :param seed: the tracker's seed (each contact's seed derives from it and the id).
    :param odom_queue_depth: depth of the odometry subscription (node only).
    :param bearing_queue_depth: depth of the bearing subscription (node only).
    :param publish_queue_depth: depth of the publications (node only).
    """

    filter: str = "ppf"
    particles: int = 5000
    bearing_sigma_deg: float = 1.0
    process_noise: float = 5e-5
    prior_range_m: float = 10_000.0
    prior_range_sigma_m: float = 3_500.0
    prior_velocity_sigma: float = 2.0
    transition_weighting: bool = False
    init_sampling: str = "gaussian"
    prediction_sampling: str = "gaussian"
    estimate: str = "mean"
    world_frame: str = "map"
    max_odom_age: float = 2.0
    odom_wait_s: float = 0.5
    max_held_bearings: int = 1000
    odom_buffer_s: float = 120.0
    contact_timeout: float = 300.0
    max_contacts: int = 64
    max_published_particles: int = 500
    seed: int = 0
    odom_queue_depth: int = 50
    bearing_queue_depth: int = 100
    publish_queue_depth: int = 50

    def __post_init__(self) -> None:
        _check_choice("filter", self.filter, FILTER_NAMES)
        _check_int("particles", self.particles, 1, 10_000_000)
        _check_number("bearing_sigma_deg", self.bearing_sigma_deg, 1e-6, 90.0)
        _check_number("process_noise", self.process_noise, 1e-12, 1e6)
        _check_number("prior_range_m", self.prior_range_m, 1.0, 1e8)
        _check_number("prior_range_sigma_m", self.prior_range_sigma_m, 1e-3, 1e8)
        _check_number("prior_velocity_sigma", self.prior_velocity_sigma, 1e-6, 1e4)
        if not isinstance(self.transition_weighting, bool):
            raise ValueError(
                f"transition_weighting must be a bool, got {self.transition_weighting!r}"
            )
        _check_choice("init_sampling", self.init_sampling, SAMPLINGS)
        _check_choice("prediction_sampling", self.prediction_sampling, SAMPLINGS)
        _check_choice("estimate", self.estimate, ESTIMATES)
        if not isinstance(self.world_frame, str) or not self.world_frame:
            raise ValueError(f"world_frame must be a non-empty string, got {self.world_frame!r}")
        _check_number("max_odom_age", self.max_odom_age, 0.0, 3600.0)
        _check_number("odom_wait_s", self.odom_wait_s, 0.0, 3600.0)
        _check_int("max_held_bearings", self.max_held_bearings, 1, 1_000_000)
        _check_number("odom_buffer_s", self.odom_buffer_s, 1e-3, 86_400.0)
        _check_number("contact_timeout", self.contact_timeout, 1e-3, 1e7)
        _check_int("max_contacts", self.max_contacts, 1, 100_000)
        _check_int("max_published_particles", self.max_published_particles, 0, 1_000_000)
        _check_int("seed", self.seed, 0, MAX_SEED)
        for name in ("odom_queue_depth", "bearing_queue_depth", "publish_queue_depth"):
            _check_int(name, getattr(self, name), 1, 100_000)

    def filter_config(self) -> FilterConfig:
        """The core :class:`FilterConfig` of every contact's filter."""
        sigma = math.radians(self.bearing_sigma_deg)
        return FilterConfig(
            particles=self.particles,
            bearing_sigma_rad=sigma,
            process_noise=self.process_noise,
            prior=PriorConfig(
                range_m=self.prior_range_m,
                range_sigma_m=self.prior_range_sigma_m,
                bearing_sigma_rad=sigma,
                velocity_sigma_mps=self.prior_velocity_sigma,
            ),
            ppf=PPFOptions(
                transition_weighting=self.transition_weighting,
                init_sampling=self.init_sampling,  # type: ignore[arg-type]
                prediction_sampling=self.prediction_sampling,  # type: ignore[arg-type]
                estimate=self.estimate,  # type: ignore[arg-type]
            ),
        )


@dataclass(frozen=True)
class OdometrySample:
    """The ownship's state at one stamp, in the world frame.

    :param time_s: stamp, s.
    :param ownship: ``[x, vx, y, vy]`` (ENU metres, m/s).
    :param heading_rad: heading, nautical (clockwise from true north), radians.
    """

    time_s: float
    ownship: tuple[float, float, float, float]
    heading_rad: float


@dataclass(frozen=True)
class BearingInput:
    """One bearing as received (not yet validated).

    :param time_s: stamp (time of the measurement), s.
    :param contact_id: the contact.
    :param bearing_rad: bearing, radians clockwise from north (or from the bow if RELATIVE).
    :param sigma_rad: 1-sigma, radians; 0 means the tracker's ``bearing_sigma_deg``.
    :param reference: :data:`TRUE_NORTH` or :data:`RELATIVE`.
    """

    time_s: float
    contact_id: str
    bearing_rad: float
    sigma_rad: float = 0.0
    reference: int = TRUE_NORTH


@dataclass(frozen=True)
class Rejection:
    """Why an input was dropped.

    :param kind: ``invalid``, ``no_odometry``, ``stale``, ``capacity`` or ``filter``
        (a key for throttled logging).
    :param reason: a readable sentence naming the field and the value.
    :param contact_id: the contact concerned, if any.
    """

    kind: str
    reason: str
    contact_id: str = ""


@dataclass(frozen=True)
class TrackOutput:
    """The tracker's output for one contact after one bearing.

    :param time_s: the bearing's stamp.
    :param contact_id: the contact.
    :param filter: ``ppf`` or ``pf``.
    :param state: absolute target state ``[x, vx, y, vy]`` (ENU metres, m/s), ``(4,)``.
    :param covariance: its covariance ``(4, 4)`` from the particle cloud.
    :param range_m: range from the ownship to the estimate, m.
    :param bearing_rad: bearing of the estimate from the ownship, nautical, in ``[0, 2 pi)``.
    :param course_rad: target course over ground, nautical, in ``[0, 2 pi)``.
    :param speed_mps: target speed over ground, m/s.
    :param particles: absolute particles ``(M, 4)``, ``M <= max_published_particles``.
    :param particle_count: particles in the filter ``N``.
    :param scans: bearings used by this contact's filter.
    :param valid: whether the estimate is finite.
    :param status: ``initialised`` (first bearing: the prior), ``tracking`` or the problem.
    :param ownship: the ownship state used, ``(4,)``.
    """

    time_s: float
    contact_id: str
    filter: str
    state: FloatArray
    covariance: FloatArray
    range_m: float
    bearing_rad: float
    course_rad: float
    speed_mps: float
    particles: FloatArray
    particle_count: int
    scans: int
    valid: bool
    status: str
    ownship: FloatArray = field(default_factory=lambda: np.zeros(4))


TrackResult = TrackOutput | Rejection
"""What the tracker returns for one bearing."""


def validate_bearing(bearing: BearingInput) -> str | None:
    """Check the fields of a bearing; return the reason it is invalid, or None.

    :param bearing: the received bearing.
    """
    t = bearing.time_s
    if not isinstance(t, int | float) or not math.isfinite(t) or t <= 0.0:
        return f"header.stamp must be a time > 0 (a zero stamp is unset), got {t!r} s"
    if not isinstance(bearing.contact_id, str) or not bearing.contact_id.strip():
        return f"contact_id must be a non-empty string, got {bearing.contact_id!r}"
    z = bearing.bearing_rad
    if not isinstance(z, int | float) or not math.isfinite(z):
        return f"bearing must be finite, got {z!r}"
    if abs(z) > MAX_BEARING_ABS_RAD:
        return f"bearing must be in [-2 pi, 2 pi] rad, got {z!r}"
    s = bearing.sigma_rad
    if not isinstance(s, int | float) or not math.isfinite(s):
        return f"sigma must be finite, got {s!r}"
    if s < 0.0:
        return f"sigma must be >= 0 (0 = the tracker's bearing_sigma_deg), got {s!r}"
    if s > MAX_SIGMA_RAD:
        return f"sigma must be <= pi rad, got {s!r}"
    if bearing.reference not in REFERENCES:
        return (
            f"reference must be TRUE_NORTH (0) or RELATIVE (1), got unknown {bearing.reference!r}"
        )
    return None


def validate_odometry(sample: OdometrySample) -> str | None:
    """Check an odometry sample; return the reason it is invalid, or None.

    :param sample: the received odometry.
    """
    t = sample.time_s
    if not isinstance(t, int | float) or not math.isfinite(t) or t <= 0.0:
        return f"odometry header.stamp must be a time > 0, got {t!r} s"
    names = ("position.x", "velocity.x", "position.y", "velocity.y")
    for name, value in zip(names, sample.ownship, strict=True):
        if not math.isfinite(value):
            return f"odometry {name} must be finite, got {value!r}"
    if not math.isfinite(sample.heading_rad):
        return f"odometry heading must be finite, got {sample.heading_rad!r}"
    return None


def contact_key(contact_id: str) -> tuple[int, ...]:
    """Stable spawn key of a contact: the id's SHA-256 as eight 32-bit words.

    :param contact_id: the contact id.
    """
    digest = hashlib.sha256(contact_id.encode("utf-8")).digest()
    return tuple(int.from_bytes(digest[i : i + 4], "little") for i in range(0, 32, 4))


def contact_rng(seed: int, contact_id: str) -> np.random.Generator:
    """The generator of a contact's filter, from the tracker seed and the contact id.

    :param seed: the tracker's seed.
    :param contact_id: the contact id.
    """
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=contact_key(contact_id)))


class OdometryBuffer:
    """Time-ordered ownship samples with interpolation and bounded extrapolation.

    :param max_age_s: largest distance from a query to the nearest sample, s.
    :param keep_s: samples older than the newest minus this are forgotten.
    """

    def __init__(self, max_age_s: float, keep_s: float) -> None:
        self.max_age_s = max_age_s
        self.keep_s = keep_s
        self._times: list[float] = []
        self._states: list[FloatArray] = []
        self._headings: list[float] = []

    def __len__(self) -> int:
        return len(self._times)

    @property
    def newest_time(self) -> float | None:
        """Stamp of the newest sample, or None when empty."""
        return self._times[-1] if self._times else None

    def clear(self) -> None:
        """Forget every sample."""
        self._times.clear()
        self._states.clear()
        self._headings.clear()

    def add(self, sample: OdometrySample) -> str | None:
        """Add a sample (must be newer than the newest); return a reason if it is dropped.

        :param sample: a validated sample.
        """
        if self._times and sample.time_s <= self._times[-1]:
            return (
                f"odometry stamp {sample.time_s:.9f} s is not after the newest "
                f"{self._times[-1]:.9f} s (out of order or duplicate)"
            )
        self._times.append(float(sample.time_s))
        self._states.append(np.asarray(sample.ownship, dtype=np.float64))
        self._headings.append(float(sample.heading_rad))
        cut = bisect.bisect_left(self._times, sample.time_s - self.keep_s)
        cut = min(cut, len(self._times) - 2) if len(self._times) >= 2 else 0
        if cut > 0:
            del self._times[:cut], self._states[:cut], self._headings[:cut]
        return None

    def at(self, time_s: float) -> tuple[FloatArray, float] | str:
        """Ownship state ``[x, vx, y, vy]`` and heading at *time_s*, or why not.

        :param time_s: the query stamp.
        :returns: ``(state, heading_rad)``, or a reason string.
        """
        if not self._times:
            return "no odometry received yet"
        i = bisect.bisect_left(self._times, time_s)
        if i < len(self._times) and self._times[i] == time_s:
            return self._states[i].copy(), self._headings[i]
        if 0 < i < len(self._times):
            t0, t1 = self._times[i - 1], self._times[i]
            nearest = min(time_s - t0, t1 - time_s)
            if nearest > self.max_age_s:
                return (
                    f"odometry around {time_s:.3f} s is {nearest:.3f} s away "
                    f"(> max_odom_age {self.max_age_s:g} s)"
                )
            a = (time_s - t0) / (t1 - t0)
            state = (1.0 - a) * self._states[i - 1] + a * self._states[i]
            h0, h1 = self._headings[i - 1], self._headings[i]
            heading = float(wrap_angle(h0 + a * float(wrap_angle(h1 - h0))))
            return state, heading
        j = 0 if i == 0 else len(self._times) - 1
        dt = time_s - self._times[j]
        if abs(dt) > self.max_age_s:
            side = "older than the oldest" if dt < 0 else "newer than the newest"
            return (
                f"bearing stamp {time_s:.3f} s is {abs(dt):.3f} s {side} odometry "
                f"(> max_odom_age {self.max_age_s:g} s)"
            )
        s = self._states[j]
        state = np.array([s[0] + dt * s[1], s[1], s[2] + dt * s[3], s[3]])
        return state, self._headings[j]


@dataclass(frozen=True)
class _Held:
    bearing: BearingInput
    since: float


@dataclass
class _Contact:
    flt: ParticleFilterBase
    last_time_s: float


def _nautical(angle_rad: float) -> float:
    """An angle in ``[0, 2 pi)``."""
    return float(np.mod(angle_rad, TWO_PI))


class Tracker:
    """One filter per contact, fed by odometry and bearings (see the module doc).

    :param config: the tracker's configuration.
    """

    def __init__(self, config: TrackerConfig) -> None:
        self.config = config
        self._filter_config = config.filter_config()
        self.odometry = OdometryBuffer(config.max_odom_age, config.odom_buffer_s)
        self._contacts: dict[str, _Contact] = {}
        self._held: list[_Held] = []
        self._newest_s = -math.inf

    @property
    def contacts(self) -> tuple[str, ...]:
        """Ids of the contacts being tracked."""
        return tuple(self._contacts)

    def filter_of(self, contact_id: str) -> ParticleFilterBase | None:
        """The filter of a contact, or None.

        :param contact_id: the contact id.
        """
        contact = self._contacts.get(contact_id)
        return contact.flt if contact else None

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

    def reset(self) -> int:
        """Forget every contact, held bearing and the odometry; return the contacts dropped."""
        count = len(self._contacts)
        self._contacts.clear()
        self._held.clear()
        self.odometry.clear()
        self._newest_s = -math.inf
        return count

    def expire(self, now_s: float) -> list[str]:
        """Drop contacts whose last bearing is older than ``now_s - contact_timeout``.

        :param now_s: the current stamp time.
        :returns: the ids dropped.
        """
        self._newest_s = max(self._newest_s, now_s)
        limit = self._newest_s - self.config.contact_timeout
        gone = [cid for cid, c in self._contacts.items() if c.last_time_s < limit]
        for cid in gone:
            del self._contacts[cid]
        return gone

    @property
    def held(self) -> int:
        """Bearings waiting for odometry."""
        return len(self._held)

    def add_odometry(self, sample: OdometrySample) -> list[TrackResult]:
        """Buffer an ownship sample and process the held bearings it makes usable.

        :param sample: the ownship odometry.
        :returns: a :class:`Rejection` if the sample was dropped, else the results of the
            released bearings (in stamp order).
        """
        reason = validate_odometry(sample)
        if reason is None:
            reason = self.odometry.add(sample)
        if reason is not None:
            return [Rejection("odometry", reason)]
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
        reason = validate_bearing(bearing)
        if reason is not None:
            cid = bearing.contact_id if isinstance(bearing.contact_id, str) else ""
            return [Rejection("invalid", reason, cid)]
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
        if contact is None and len(self._contacts) >= self.config.max_contacts:
            self.expire(t)
            if len(self._contacts) >= self.config.max_contacts:
                return Rejection(
                    "capacity",
                    f"new contact {cid!r} ignored: already tracking max_contacts = "
                    f"{self.config.max_contacts}",
                    cid,
                )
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
                contact = _Contact(flt, t)
            else:
                est = contact.flt.step(z, ownship, t, sigma_rad=sigma, with_covariance=True)
        except ValueError as exc:
            return Rejection("filter", f"bearing of {cid!r} rejected by the filter: {exc}", cid)
        contact.last_time_s = t
        self._contacts[cid] = contact
        self.expire(t)
        assert est.covariance is not None
        return self._output(cid, contact.flt, est.state[0], est.covariance[0], ownship, t)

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
        flt: ParticleFilterBase,
        relative: FloatArray,
        covariance: FloatArray,
        ownship: FloatArray,
        time_s: float,
    ) -> TrackOutput:
        state = relative + ownship
        valid = bool(np.isfinite(state).all() and np.isfinite(covariance).all())
        if not valid:
            status = "non-finite estimate"
        else:
            status = "initialised" if flt.scans == 1 else "tracking"
        return TrackOutput(
            time_s=time_s,
            contact_id=cid,
            filter=self.config.filter,
            state=state,
            covariance=covariance,
            range_m=float(math.hypot(relative[0], relative[2])),
            bearing_rad=_nautical(float(bearing_of(relative))),
            course_rad=_nautical(math.atan2(state[1], state[3])),
            speed_mps=float(math.hypot(state[1], state[3])),
            particles=self._published_particles(flt, ownship),
            particle_count=flt.n,
            scans=flt.scans,
            valid=valid,
            status=status,
            ownship=ownship,
        )

    def _published_particles(self, flt: ParticleFilterBase, ownship: FloatArray) -> FloatArray:
        """At most ``max_published_particles`` absolute particles, evenly strided."""
        limit = self.config.max_published_particles
        cloud = flt.particles[0]
        if limit <= 0:
            return np.zeros((0, 4))
        if cloud.shape[0] > limit:
            cloud = cloud[np.linspace(0, cloud.shape[0] - 1, limit).astype(np.intp)]
        return cloud + ownship

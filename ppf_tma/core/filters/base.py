"""The filters' common contract (:class:`BearingFilter`): validation of bearings, ownship
states and times (a later scan as one :class:`Scan`), initialisation from the first bearing,
one step per scan.

Vectorised over Monte Carlo runs (leading axis ``R``).  Each run has its own
:class:`numpy.random.Generator`, so a run's numbers do not depend on its batch.

Missed detections: :meth:`BearingFilter.step` takes a mask ``detected`` ``(R,)``; a run
without a bearing is predicted to the scan's time and not updated (its estimate is the
prediction).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ppf_tma.core.arrays import BoolArray, FloatArray
from ppf_tma.core.filters.config import FilterConfig
from ppf_tma.core.filters.moments import (
    Estimate,
    all_finite,
)
from ppf_tma.core.manoeuvre import LegRecord
from ppf_tma.core.models import STATE_DIM, check_interval, ownship_term


def _ownship_term(previous: FloatArray, now: FloatArray, dt: float) -> FloatArray:
    """:func:`~ppf_tma.core.models.ownship_term` ``U = x^o_k - F x^o_{k-1}``, ``(R, 4)``;
    for one run in Python floats (the same IEEE operations, without a dozen tiny numpy
    calls).

    :param previous: ownship states ``(R, 4)`` at the previous scan.
    :param now: ownship states ``(R, 4)`` at this scan.
    :param dt: the interval.
    """
    if previous.shape[0] != 1:
        return ownship_term(previous, now, dt)
    x, vx, y, vy = previous[0].tolist()
    nx, nvx, ny, nvy = now[0].tolist()
    return np.array([[nx - (x + dt * vx), nvx - vx, ny - (y + dt * vy), nvy - vy]])


@dataclass(frozen=True)
class Scan:
    """A later scan as :meth:`BearingFilter.step` checked it: what a filter's step reads.

    :param bearing_rad: ``(R,)`` the bearings (0 in the runs without one: never used).
    :param ownship: ``(R, 4)`` the ownship states at the scan.
    :param time_s: the scan's time.
    :param dt_s: the interval since the previous scan (> 0).
    :param ownship_u: ``(R, 4)`` the ownship term ``U`` of that interval (eq. 2-3).
    :param sigma_rad: the bearings' standard deviation.
    :param detected: ``(R,)`` the runs with a bearing (None: every run).
    """

    bearing_rad: FloatArray
    ownship: FloatArray
    time_s: float
    dt_s: float
    ownship_u: FloatArray
    sigma_rad: float
    detected: BoolArray | None

    def rows(self, lo: int, hi: int) -> Scan:
        """The scan of runs ``lo:hi`` (views).

        :param lo: first run.
        :param hi: past the last run.
        """
        return Scan(
            self.bearing_rad[lo:hi],
            self.ownship[lo:hi],
            self.time_s,
            self.dt_s,
            self.ownship_u[lo:hi],
            self.sigma_rad,
            None if self.detected is None else self.detected[lo:hi],
        )


class BearingFilter(ABC):
    """The public contract of every filter of bearings-only TMA, particle or Kalman.

    A filter runs ``R`` Monte Carlo runs at once (leading axis of every array); the number of
    generators fixes ``R`` (the Kalman filters accept them and draw nothing).  Call
    :meth:`initialise` with the first bearing, then :meth:`step` with each later scan; both
    return an :class:`Estimate` of the relative state ``[x, vx, y, vy]``.  A scan may miss
    the target in some runs (``detected`` of :meth:`step`): those runs are only predicted.

    :param config: filter configuration.
    :param rng: one generator (``R = 1``) or one per run.
    :ivar runs: number of runs ``R``.
    :ivar particle_count: particles per run (0 for the Kalman filters).
    :ivar scans: scans processed so far: :meth:`initialise` and every :meth:`step`, whether
        or not it had a detection (a missed scan counts: it moved the filter in time).
    :ivar time_s: time of the last scan (NaN before :meth:`initialise`).
    :ivar gated_scans: ``(R,)`` scans of each run whose bearing the innovation gate refused
        (``config.gate_sigma``; they were predicted across like missed detections).  Only
        the Kalman filters gate: always zeros for the particle filters.
    :ivar legs: ``(R,)`` leg changes (manoeuvres of the contact: a change of course or speed)
        each run's filter has accepted so far; the contact's current leg index.  A filter that
        does not detect manoeuvres keeps zeros.
    :ivar leg_start_s: ``(R,)`` the estimated time the current leg began (the first scan's
        time on leg 0).
    :ivar leg_record: the legs and the leg-change detector's schedule
        (:class:`~ppf_tma.core.manoeuvre.LegRecord`, of ``config.legs``).
    :ivar schedule_phase: the fraction in ``[0, 1)`` of each periodic schedule (the leg test's
        ``legs.test_s``, ``mle``'s restarts' ``mle.restart_s``, its young legs' mixture
        refresh :data:`~ppf_tma.core.filters.mle_leg_mixture.MIXTURE_REFRESH_S`) by which the
        filter's first period is cut short, set before :meth:`initialise` (0, the default:
        every schedule runs from the first scan).  A tracker gives each contact its own phase
        so that contacts initiated in the same second do not all run their periodic work in
        the same second of every period; a filter without periodic work ignores it.
    """

    name = "base"
    particle_count: int

    def __init__(
        self, config: FilterConfig, rng: np.random.Generator | Sequence[np.random.Generator]
    ) -> None:
        if not isinstance(config, FilterConfig):
            raise ValueError(f"config must be a FilterConfig, got {type(config).__name__}")
        self.config = config
        self.rngs: list[np.random.Generator] = (
            [rng] if isinstance(rng, np.random.Generator) else list(rng)
        )
        if not self.rngs or not all(isinstance(g, np.random.Generator) for g in self.rngs):
            raise ValueError("rng must be a numpy Generator or a non-empty sequence of them")
        self.runs = len(self.rngs)
        self.ownship: FloatArray = np.zeros((self.runs, STATE_DIM))
        self.time_s = math.nan
        self.scans = 0
        self.gated_scans: npt.NDArray[np.int64] = np.zeros(self.runs, dtype=np.int64)
        self.leg_record = LegRecord(config.legs, self.runs)
        self._schedule_phase = 0.0

    @property
    def schedule_phase(self) -> float:
        """The fraction of each periodic schedule the first period is cut short by (class
        doc)."""
        return self._schedule_phase

    @schedule_phase.setter
    def schedule_phase(self, value: float) -> None:
        """Set the phase, in ``[0, 1)``, before :meth:`initialise`.

        :raises ValueError: outside ``[0, 1)``, or once initialised (the schedules start at
            the first scan).
        """
        phase = float(value)
        if not 0.0 <= phase < 1.0:
            raise ValueError(f"schedule_phase must be in [0, 1), got {value!r}")
        if self.initialised:
            raise ValueError("schedule_phase must be set before initialise()")
        self._schedule_phase = phase

    @property
    def legs(self) -> npt.NDArray[np.int64]:
        """``(R,)`` the accepted leg changes (:attr:`leg_record`; class doc)."""
        return self.leg_record.legs

    @legs.setter
    def legs(self, value: npt.ArrayLike) -> None:
        """Set the leg counts (a filter with a detector of its own, e.g. the IMM's); a run
        whose count grows has accepted a leg change at this scan
        (:attr:`~ppf_tma.core.manoeuvre.LegRecord.accepted_s`)."""
        legs = np.asarray(value, dtype=np.int64)
        record = self.leg_record
        grown = legs > record.legs
        record.accepted_s = np.where(grown, self.time_s, record.accepted_s)
        record.legs = legs.copy()

    @property
    def leg_start_s(self) -> FloatArray:
        """``(R,)`` the current leg's start (:attr:`leg_record`; class doc)."""
        return self.leg_record.leg_start_s

    @leg_start_s.setter
    def leg_start_s(self, value: npt.ArrayLike) -> None:
        """Set the legs' starts (a filter with a detector of its own)."""
        self.leg_record.leg_start_s = np.array(value, dtype=np.float64)

    @classmethod
    def memory_bytes(cls, config: FilterConfig, runs: int = 1) -> int:
        """Bytes a filter of this class holds at its peak (its arrays and the largest
        temporaries of a step), for *runs* runs: what a memory budget counts per contact.

        Each filter class states its own (a new filter adds its arithmetic here, in one
        place); ``test_core_filters`` checks every estimate against ``tracemalloc``.

        :param config: the filter's configuration.
        :param runs: runs ``R`` stepped at once.
        :raises NotImplementedError: for a filter that does not state it.
        """
        raise NotImplementedError(f"filter {cls.name!r} does not state its memory_bytes")

    @property
    @abstractmethod
    def particles(self) -> FloatArray:
        """The particles ``(R, N, 4)`` (``(R, 0, 4)`` for a Kalman filter)."""

    @property
    def initialised(self) -> bool:
        """Whether :meth:`initialise` has been called."""
        return self.scans > 0

    def cloud_and_log_weights(self, run: int = 0) -> tuple[FloatArray, FloatArray]:
        """Run *run*'s particles, component-major ``(4, N)`` (a view), and log-weights ``(N,)``.

        ``exp`` of the log-weights is the probability of each particle for the PF, its
        possibility (max 1) for the PPF.  A Kalman filter has none: ``(4, 0)`` and ``(0,)``.

        :param run: the run.
        """
        return np.zeros((STATE_DIM, 0)), np.zeros(0)

    # -- validation -------------------------------------------------------------------------

    def _bearings(
        self, bearing_rad: npt.ArrayLike, detected: BoolArray | None = None
    ) -> FloatArray:
        """Bearings ``(R,)``; only the detected runs' must be finite, the others become 0.

        :param bearing_rad: scalar or ``(R,)``.
        :param detected: the mask of :meth:`_detections` (None: every run).
        """
        z = np.asarray(bearing_rad, dtype=np.float64)
        if z.shape not in ((), (self.runs,)):
            raise ValueError(
                f"bearing_rad must be a scalar or have shape ({self.runs},), got {z.shape}"
            )
        bearings = np.empty(self.runs)
        bearings[...] = z  # a copy, broadcast (cheaper than np.broadcast_to)
        if detected is None:
            if not all_finite(z):
                raise ValueError(f"bearing_rad must be finite, got {z!r}")
            return bearings
        if not np.isfinite(bearings[detected]).all():
            bad = np.flatnonzero(detected & ~np.isfinite(bearings)).tolist()
            raise ValueError(
                f"bearing_rad must be finite in the detected runs, got {z!r} (runs {bad})"
            )
        bearings[~detected] = 0.0  # a placeholder: a missed run's bearing is never used
        return bearings

    def _detections(self, detected: npt.ArrayLike | None) -> BoolArray | None:
        """The detection mask ``(R,)`` of a step (None: every run has a bearing).

        :param detected: None or a bool array-like ``(R,)``.
        :raises ValueError: for another dtype or shape.
        """
        if detected is None:
            return None
        mask = np.asarray(detected)
        if mask.dtype != np.bool_ or mask.shape != (self.runs,):
            raise ValueError(
                f"detected must be None or a bool array of shape ({self.runs},), "
                f"got dtype {mask.dtype} and shape {mask.shape}"
            )
        return np.array(mask)

    def _ownship(self, ownship: npt.ArrayLike) -> FloatArray:
        o = np.asarray(ownship, dtype=np.float64)
        if o.shape not in ((STATE_DIM,), (self.runs, STATE_DIM)):
            raise ValueError(
                f"ownship must have shape (4,) or ({self.runs}, 4) as [x, vx, y, vy], "
                f"got {o.shape}"
            )
        if not all_finite(o):
            raise ValueError(f"ownship state must be finite, got {o!r}")
        own = np.empty((self.runs, STATE_DIM))
        own[...] = o
        return own

    def _check_time(self, time_s: float) -> float:
        if not math.isfinite(time_s):
            raise ValueError(f"time_s must be finite, got {time_s!r}")
        return float(time_s)

    def _sigma(self, sigma_rad: float | None) -> float:
        if sigma_rad is None:
            return self.config.bearing_sigma_rad
        if not math.isfinite(sigma_rad) or sigma_rad <= 0.0:
            raise ValueError(f"sigma_rad must be finite and > 0, got {sigma_rad!r}")
        return float(sigma_rad)

    def _output(
        self, state: FloatArray, cov: FloatArray | None, map_state: FloatArray
    ) -> Estimate:
        """The :class:`Estimate` of the current scan (:attr:`time_s`, :attr:`scans`).

        :param state: ``(R, 4)`` the estimates.
        :param cov: ``(R, 4, 4)`` their covariances (None: not computed).
        :param map_state: ``(R, 4)`` the MAP estimates.
        """
        return Estimate(
            state=state, time_s=self.time_s, scans=self.scans, covariance=cov, map_state=map_state
        )

    # -- public steps -----------------------------------------------------------------------

    def initialise(
        self,
        bearing_rad: npt.ArrayLike,
        ownship: npt.ArrayLike,
        time_s: float = 0.0,
        with_covariance: bool = False,
    ) -> Estimate:
        """Initialise from the first bearing (checked, then :meth:`_initialise`).

        :param bearing_rad: first bearing, scalar or ``(R,)``, radians from north.
        :param ownship: ownship state ``[x, vx, y, vy]`` at the bearing's time, ``(4,)`` or
            ``(R, 4)``.
        :param time_s: time of the bearing.
        :param with_covariance: also return the covariance (the Kalman filters always do).
        :returns: the estimate after the first bearing.
        """
        z = self._bearings(bearing_rad)
        own = self._ownship(ownship)
        t = self._check_time(time_s)
        return self._initialise(z, own, t, with_covariance)

    def step(
        self,
        bearing_rad: npt.ArrayLike,
        ownship: npt.ArrayLike,
        time_s: float,
        sigma_rad: float | None = None,
        with_covariance: bool = False,
        detected: npt.ArrayLike | None = None,
    ) -> Estimate:
        """Process one scan: predict every run to ``time_s``, update the detected ones (the
        scan checked as one :class:`Scan`, then :meth:`_step`).

        :param bearing_rad: bearing, scalar or ``(R,)``, radians clockwise from north; only
            the detected runs' bearings are used (and must be finite), the others may be NaN.
        :param ownship: ownship state ``[x, vx, y, vy]`` at ``time_s``, ``(4,)`` or ``(R, 4)``.
        :param time_s: time of the scan, after the previous one.
        :param sigma_rad: bearing standard deviation for this bearing (default: the config's).
        :param with_covariance: also return the covariance (the Kalman filters always do).
        :param detected: None (every run has a bearing) or a bool array ``(R,)``: a run with
            ``False`` missed the target on this scan, and its estimate is the prediction.
            ``None`` and an all-true mask give the same numbers.
        :returns: the estimate after this scan.
        """
        if not self.initialised:
            raise RuntimeError("call initialise() with the first bearing before step()")
        mask = self._detections(detected)
        z = self._bearings(bearing_rad, mask)
        own = self._ownship(ownship)
        sigma = self._sigma(sigma_rad)
        t = self._check_time(time_s)
        dt = check_interval(t - self.time_s)
        u = _ownship_term(self.ownship, own, dt)
        return self._step(Scan(z, own, t, dt, u, sigma, mask), with_covariance)

    def _initialise(
        self, bearing_rad: FloatArray, ownship: FloatArray, time_s: float, with_covariance: bool
    ) -> Estimate:
        """The filter's own initialisation from the checked first bearing; it sets
        :attr:`ownship`, :attr:`time_s` and :attr:`scans` (1).

        :param bearing_rad: ``(R,)`` the first bearings.
        :param ownship: ``(R, 4)`` the ownship states.
        :param time_s: the bearings' time.
        :param with_covariance: also return the covariance.
        :raises NotImplementedError: for a filter that overrides :meth:`initialise` instead.
        """
        raise NotImplementedError(f"filter {self.name!r} does not implement _initialise")

    def _step(self, scan: Scan, with_covariance: bool) -> Estimate:
        """The filter's own step over the checked scan; it sets :attr:`ownship` and
        :attr:`time_s` to the scan's and counts it in :attr:`scans`.

        :param scan: the scan.
        :param with_covariance: also return the covariance.
        :raises NotImplementedError: for a filter that overrides :meth:`step` instead.
        """
        raise NotImplementedError(f"filter {self.name!r} does not implement _step")

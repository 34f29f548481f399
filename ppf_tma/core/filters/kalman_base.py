"""The skeleton of the Kalman-family filters: the :class:`BearingFilter` contract of the
particle filters with transactional steps (a step that fails leaves the filter as it was),
missed detections (a run without a bearing keeps its prediction) and the innovation gate's
bookkeeping (a gated scan is a missed detection, counted; see
:mod:`~ppf_tma.core.filters.kalman_robust`); a gated update's posterior, the held runs'
prediction (:meth:`KalmanFilterBase._posterior`); and the one-Gaussian Cartesian filter the
EKF and the UKF share (:class:`CartesianKalmanFilter`)."""

from __future__ import annotations

import math
from abc import abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ppf_tma.core.arrays import BoolArray, FloatArray, IndexArray
from ppf_tma.core.filters.base import BearingFilter, Scan
from ppf_tma.core.filters.config import FilterConfig
from ppf_tma.core.filters.kalman_common import (
    bad_runs,
    cv_predict,
    require,
)
from ppf_tma.core.filters.kalman_robust import UpdateRule
from ppf_tma.core.filters.moments import Estimate, prior_moments
from ppf_tma.core.models import (
    STATE_DIM,
    bearing_of,
    propagate_cv,
    wrap_angle,
)

KalmanState = tuple[FloatArray, ...]
"""A filter's state as arrays with the runs on the leading axis, means first and covariances
second (``(mean, cov)``; the RP-EKF adds its log-weights)."""
StateUpdate = tuple[KalmanState, BoolArray]
"""What :meth:`KalmanFilterBase._update` gives: the new state of the detected runs and the
runs whose bearing is beyond the gate."""


def take_runs(state: KalmanState, rows: IndexArray) -> KalmanState:
    """The given runs of every array of a state.

    :param state: arrays ``(R, ...)``.
    :param rows: run indices.
    """
    return tuple(part[rows] for part in state)


def where_held(held: BoolArray, predicted: KalmanState, updated: KalmanState) -> KalmanState:
    """Every array of a state: the prediction in the held runs, the update in the others.

    :param held: ``(R,)`` the runs that keep their prediction.
    :param predicted: their predicted state, arrays ``(R, ...)``.
    :param updated: their updated state, the same shapes.
    """
    return tuple(
        np.where(held.reshape((-1,) + (1,) * (new.ndim - 1)), old, new)
        for new, old in zip(updated, predicted, strict=True)
    )


@dataclass(frozen=True)
class DetectedRuns:
    """The runs of a scan that have a bearing, as :meth:`KalmanFilterBase._update` reads them.

    :param previous: their state before the step (where the RP-EKF freezes the components
        it prunes).
    :param bearing_rad: their bearings ``(k,)``.
    :param sigma_rad: the bearings' standard deviation.
    :param forced: ``(k,)`` the runs the lock-out guard makes take their bearing.
    :param runs: their indices in the batch, for the error messages (None: every run, row
        ``i`` is run ``i``).
    """

    previous: KalmanState
    bearing_rad: FloatArray
    sigma_rad: float
    forced: BoolArray
    runs: IndexArray | None


class KalmanFilterBase(BearingFilter):
    """A Gaussian filter over ``R`` runs with the particle filters' public contract.

    Subclasses implement :meth:`_initial_state`, :meth:`_state`, :meth:`_set_state`,
    :meth:`_predict`, :meth:`_update` and :meth:`_moments`.  A step predicts every run and
    updates the detected ones only (:meth:`_update` sees just their rows), so a run without a
    bearing keeps its prediction.  A step that would leave a run with a non-finite or
    non-positive-definite state raises a ``ValueError`` naming the runs and leaves the
    filter as it was (time, ownship, state).
    The generators are accepted for the contract (they fix ``R``) and never drawn from.
    The update follows ``config.likelihood`` (Gaussian, or the robust Student-t and Huber
    updates) and ``config.gate_sigma`` (:class:`~ppf_tma.core.filters.kalman_robust.UpdateRule`):
    a run whose bearing the gate refuses keeps its prediction, exactly as a missed detection,
    and is counted in :attr:`gated_scans`; :attr:`gated_in_a_row` and the last two gated
    bearings (:attr:`gated_bearings`, :attr:`gated_times_s`) feed the lock-out guard, which
    takes a bearing after ``gate_max_consecutive`` gated ones when it agrees with them
    (:meth:`_agrees_with_gated`): with an inflated covariance (``gate_guard = inflate``,
    done by the subclass's update) or by starting the run again from it (``restart``: the
    prior of the first bearing, done here).  A subclass's :meth:`_update` ends in
    :meth:`_posterior`: the runs the rule holds keep their prediction, and the result is
    checked.

    :param config: filter configuration.
    :param rng: one generator (``R = 1``) or one per run.
    :ivar rule: the update rule of ``config``.
    :ivar gated_in_a_row: ``(R,)`` gated scans since the last bearing taken (missed scans
        neither count nor end the row).
    :ivar guarded_scans: ``(R,)`` bearings beyond the gate taken by the guard.
    :ivar gated_bearings: ``(R, 2)`` the two last bearings of the current gated row, older
        first (NaN where the row is shorter).
    :ivar gated_times_s: ``(R, 2)`` their times.
    """

    particle_count = 0
    covariance_floor = True
    """Whether a robust update's covariance is bounded by a bearing's Fisher information
    (:func:`~ppf_tma.core.filters.kalman_robust.covariance_variance`)."""

    @classmethod
    def memory_bytes(cls, config: FilterConfig, runs: int = 1) -> int:
        """Peak bytes (see :meth:`BearingFilter.memory_bytes`): a few kB per run and per
        Gaussian component (measured with ``tracemalloc``: about 8 kB for one component,
        1.2 kB per component of the RP-EKF's bank), rounded up to 16 kB plus 2 kB per
        component.

        :param config: the filter's configuration.
        :param runs: runs ``R``.
        """
        return runs * (16 * 1024 + 2048 * cls.components(config))

    @classmethod
    def components(cls, config: FilterConfig) -> int:
        """Gaussian components per run (1; the RP-EKF's bank has more).

        :param config: the filter's configuration.
        """
        return 1

    def __init__(
        self, config: FilterConfig, rng: np.random.Generator | Sequence[np.random.Generator]
    ) -> None:
        super().__init__(config, rng)
        self.rule = UpdateRule.of(config, type(self).covariance_floor)
        self._reset_gate_counts()

    def _reset_gate_counts(self) -> None:
        """No gated bearing yet."""
        self.gated_scans = np.zeros(self.runs, dtype=np.int64)
        self.gated_in_a_row: npt.NDArray[np.int64] = np.zeros(self.runs, dtype=np.int64)
        self.guarded_scans: npt.NDArray[np.int64] = np.zeros(self.runs, dtype=np.int64)
        self.gated_bearings: FloatArray = np.full((self.runs, 2), np.nan)
        self.gated_times_s: FloatArray = np.full((self.runs, 2), np.nan)

    @property
    def last_gated_bearing(self) -> FloatArray:
        """``(R,)`` the last bearing of the current gated row (NaN: none)."""
        return np.asarray(self.gated_bearings[:, 1])

    @property
    def particles(self) -> FloatArray:
        """No particles: ``(R, 0, 4)``."""
        return np.zeros((self.runs, 0, STATE_DIM))

    def _initialise(
        self, bearing_rad: FloatArray, ownship: FloatArray, time_s: float, with_covariance: bool
    ) -> Estimate:
        """The prior of :func:`prior_moments` (see :meth:`BearingFilter._initialise`; the
        covariance is always given)."""
        self._set_state(self._initial_state(bearing_rad, ownship))
        self.ownship, self.time_s, self.scans = ownship, time_s, 1
        self._reset_gate_counts()
        return self._estimate()

    def _step(self, scan: Scan, with_covariance: bool) -> Estimate:
        """Predict every run and update the detected ones with their bearings (see
        :meth:`BearingFilter._step`; the covariance is always given).  A run without a
        bearing takes its prediction (for the RP-EKF, the components' predictions with the
        weights unchanged); so does a detected run whose bearing the gate refuses (counted).

        :raises ValueError: when a run's state would become non-finite or lose positive
            definiteness (the filter is then unchanged).
        """
        z, own, t, mask = scan.bearing_rad, scan.ownship, scan.time_s, scan.detected
        candidates = self.rule.forced(self.gated_in_a_row)
        if mask is not None:
            candidates &= mask
        forced = candidates & self._agrees_with_gated(
            z, scan.sigma_rad, t, scan.dt_s, scan.ownship_u, candidates
        )
        predicted = self._predict(scan.dt_s, scan.ownship_u)
        state, outside = self._update_detected(predicted, scan, forced)
        gated, guarded = outside & ~forced, outside & forced
        if self.rule.guard == "restart" and guarded.any():
            rows = np.flatnonzero(guarded)
            for full, fresh in zip(state, self._initial_state(z[rows], own[rows]), strict=True):
                full[rows] = fresh
        self._set_state(state)
        self.gated_scans = self.gated_scans + gated
        self.guarded_scans = self.guarded_scans + guarded
        self._record_gated(gated, z, t, mask)
        self.ownship, self.time_s = own, t
        self.scans += 1
        return self._estimate()

    def _record_gated(
        self, gated: BoolArray, bearing_rad: FloatArray, time_s: float, detected: BoolArray | None
    ) -> None:
        """Extend each gated run's row by its bearing and end the row of every run that took
        its bearing; a missed scan leaves the row as it is (the guard's comparison is made
        over the time since the row's bearings, so a gap does not fool it; ending the row
        at a gap was measured worse under missed scans: docs/filters.md).

        :param gated: ``(R,)`` the runs whose bearing the gate refused.
        :param bearing_rad: the scan's bearings ``(R,)``.
        :param time_s: the scan's time.
        :param detected: the scan's detection mask (None: every run).
        """
        keep = np.zeros(self.runs, dtype=bool) if detected is None else ~detected
        ended = ~(gated | keep)
        self.gated_in_a_row = np.where(gated, self.gated_in_a_row + 1, self.gated_in_a_row)
        self.gated_in_a_row[ended] = 0
        shifted = np.stack([self.gated_bearings[:, 1], bearing_rad], axis=1)
        times = np.stack([self.gated_times_s[:, 1], np.full(self.runs, time_s)], axis=1)
        self.gated_bearings = np.where(gated[:, None], shifted, self.gated_bearings)
        self.gated_times_s = np.where(gated[:, None], times, self.gated_times_s)
        self.gated_bearings[ended] = np.nan
        self.gated_times_s[ended] = np.nan

    def _agrees_with_gated(
        self,
        bearing_rad: FloatArray,
        sigma_rad: float,
        time_s: float,
        dt_s: float,
        ownship_u: FloatArray,
        candidates: BoolArray,
    ) -> BoolArray:
        """Runs whose bearing agrees with the gated row before it: the bearings agree with
        each other and not with the track, so the track is lost (not hit by spurious
        bearings).  The bearing is compared with the change the row itself predicts: the
        line through its last two bearings extrapolated to *time_s* (across missed scans
        too), within ``g sigma sqrt(1 + (1 + rho)^2 + rho^2)`` (``rho``: the time since the
        row's last bearing over the time between its two; the spread of a residual from a
        line through two noisy bearings); a row of one bearing (``gate_max_consecutive``
        1), with the change the filter predicts (its bearing rate over this interval, times
        the time since that bearing), within ``g sqrt(2) sigma``.  Either way the tolerance
        does not grow with the bearing rate, so a fast contact is taken as surely as a slow
        one, and a spurious bearing, uniform on the circle, agrees with probability
        ``tolerance / pi`` (5 % at 4 sigma of 1 degree).

        :param bearing_rad: the scan's bearings ``(R,)``.
        :param sigma_rad: their standard deviation.
        :param time_s: the scan's time.
        :param dt_s: the interval since the last scan (the row's last bearing, or a missed
            scan after it, whose prediction the filter holds).
        :param ownship_u: the ownship term of the interval ``(R, 4)``.
        :param candidates: ``(R,)`` the runs the guard may take (others are not computed).
        """
        agree = np.zeros(self.runs, dtype=bool)
        if not candidates.any():
            return agree
        g = self.rule.gate_sigma
        older, newer = self.gated_bearings[:, 0], self.gated_bearings[:, 1]
        t_old, t_new = self.gated_times_s[:, 0], self.gated_times_s[:, 1]
        with np.errstate(invalid="ignore", divide="ignore"):
            rho = (time_s - t_new) / (t_new - t_old)
            line = candidates & np.isfinite(older) & np.isfinite(rho)
            expected = newer + wrap_angle(newer - older) * rho
            tolerance = g * sigma_rad * np.sqrt(1.0 + (1.0 + rho) ** 2 + rho**2)
        single = candidates & ~line & np.isfinite(newer)
        if single.any():  # the filter's bearing rate over the interval, times the time
            rows = np.flatnonzero(single)  # since the row's bearing
            mean = self._moments()[0][rows]
            moved = propagate_cv(mean, dt_s) - ownship_u[rows]
            change = wrap_angle(bearing_of(moved) - bearing_of(mean))
            expected[rows] = newer[rows] + change * (time_s - t_new[rows]) / dt_s
            tolerance[rows] = g * math.sqrt(2.0) * sigma_rad
        ok = line | single
        with np.errstate(invalid="ignore"):
            agree[ok] = np.abs(wrap_angle(bearing_rad[ok] - expected[ok])) <= tolerance[ok]
        return agree

    def _update_detected(
        self, predicted: KalmanState, scan: Scan, forced: BoolArray
    ) -> tuple[KalmanState, BoolArray]:
        """The new state: the update of the detected runs, the prediction of the others
        (checked: finite and positive definite), and the runs whose bearing is beyond the
        gate (:meth:`_update`).

        :param predicted: the predicted state of every run.
        :param scan: the scan.
        :param forced: ``(R,)`` runs the lock-out guard makes take their bearing.
        """
        detected = scan.detected
        if detected is None:
            every = DetectedRuns(self._state(), scan.bearing_rad, scan.sigma_rad, forced, None)
            return self._update(predicted, every)
        state = tuple(np.array(part) for part in predicted)
        outside = np.zeros(self.runs, dtype=bool)
        missed = np.flatnonzero(~detected)
        if missed.size:
            mean, cov = state[0][missed], state[1][missed]
            require(~bad_runs(mean, cov), self.name, "non-finite or non-PD prediction", missed)
        rows = np.flatnonzero(detected)
        if rows.size:
            some = DetectedRuns(
                take_runs(self._state(), rows),
                scan.bearing_rad[rows],
                scan.sigma_rad,
                forced[rows],
                rows,
            )
            updated, outside[rows] = self._update(take_runs(predicted, rows), some)
            for full, part in zip(state, updated, strict=True):
                full[rows] = part
        return state, outside

    def _posterior(
        self,
        predicted: KalmanState,
        updated: KalmanState,
        outside: BoolArray,
        detected: DetectedRuns,
    ) -> KalmanState:
        """The state after a gated update: the prediction of the runs the rule holds
        (:meth:`~ppf_tma.core.filters.kalman_robust.UpdateRule.held`), the update of the
        others, checked (a mean and covariance finite and positive definite, every further
        array finite).

        :param predicted: the detected runs' predicted state.
        :param updated: their updated state.
        :param outside: ``(k,)`` the runs whose bearing is beyond the gate.
        :param detected: the detected runs.
        :raises ValueError: naming the runs of a bad state.
        """
        state = where_held(self.rule.held(outside, detected.forced), predicted, updated)
        good = ~bad_runs(state[0], state[1])
        for part in state[2:]:
            good &= np.isfinite(part).reshape(part.shape[0], -1).all(axis=1)
        require(good, self.name, "non-finite or non-PD posterior", detected.runs)
        return state

    def _estimate(self) -> Estimate:
        return self._output(*self._moments())

    @abstractmethod
    def _initial_state(self, bearing_rad: FloatArray, ownship: FloatArray) -> KalmanState:
        """The state of runs after their first bearing.

        :param bearing_rad: their first bearings ``(len,)``.
        :param ownship: their ownship states ``(len, 4)``.
        """

    @abstractmethod
    def _state(self) -> KalmanState:
        """The current state (the arrays themselves, not copies)."""

    @abstractmethod
    def _set_state(self, state: KalmanState) -> None:
        """Replace the state by ``state`` (arrays of :meth:`_state`'s structure)."""

    @abstractmethod
    def _predict(self, dt_s: float, ownship_u: FloatArray) -> KalmanState:
        """The state of every run predicted over ``dt_s``; raise before changing anything.

        :param dt_s: interval.
        :param ownship_u: ownship term ``U`` per run ``(R, 4)``.
        """

    @abstractmethod
    def _update(self, predicted: KalmanState, detected: DetectedRuns) -> StateUpdate:
        """The predicted state of the detected runs updated with their bearings under
        :attr:`rule`; raise (naming ``detected.runs``) before changing anything.

        :param predicted: their predicted state.
        :param detected: the runs, their bearings and the guard's forced runs.
        :returns: the new state, and the runs whose bearing is beyond the gate ``(k,)``
            (for a bank: beyond every live component's gate).  A run beyond the gate keeps
            its prediction (:meth:`UpdateRule.held`, :meth:`_posterior`), unless it is
            forced and the guard inflates (then it is updated with the inflated covariance).
        """

    @abstractmethod
    def _moments(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Cartesian relative mean ``(R, 4)``, covariance ``(R, 4, 4)`` and MAP ``(R, 4)``."""


class CartesianKalmanFilter(KalmanFilterBase):
    """One Gaussian on the Cartesian relative state per run, ``mean (R, 4)`` and
    ``cov (R, 4, 4)``: the prior of :func:`~ppf_tma.core.filters.moments.prior_moments`
    (eq. 13), the exact linear prediction (:func:`~ppf_tma.core.filters.kalman_common.cv_predict`,
    eq. 2-3) and the moments as they are (``map_state`` the mean); a subclass gives the
    bearing update (:meth:`_update`: the EKF's, the UKF's).

    :param config: filter configuration (``particles`` and ``ppf`` ignored).
    :param rng: one generator or one per run (never drawn from).
    """

    def _initial_state(self, bearing_rad: FloatArray, ownship: FloatArray) -> KalmanState:
        return prior_moments(bearing_rad, ownship[:, [1, 3]], self.config.prior)

    def _state(self) -> KalmanState:
        return self.mean, self.cov

    def _set_state(self, state: KalmanState) -> None:
        self.mean, self.cov = state

    def _predict(self, dt_s: float, ownship_u: FloatArray) -> KalmanState:
        return cv_predict(self.mean, self.cov, dt_s, ownship_u, self.config.process_noise)

    def _moments(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        return self.mean.copy(), self.cov.copy(), self.mean.copy()

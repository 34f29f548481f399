"""The skeleton of the Kalman-family filters: the :class:`BearingFilter` contract of the
particle filters with transactional steps (a step that fails leaves the filter as it was)
and missed detections (a run without a bearing keeps its prediction)."""

from __future__ import annotations

from abc import abstractmethod

import numpy as np
import numpy.typing as npt

from helpers.frozen_kalman.kalman_common import (
    BoolArray,
    FloatArray,
    IntArray,
    bad_runs,
    require,
)
from ppf_tma.core.filters.base import BearingFilter
from ppf_tma.core.filters.moments import Estimate
from ppf_tma.core.models import STATE_DIM, check_interval, ownship_term

KalmanState = tuple[FloatArray, ...]
"""A filter's state as arrays with the runs on the leading axis, means first and covariances
second (``(mean, cov)``; the RP-EKF adds its log-weights)."""


def take_runs(state: KalmanState, rows: IntArray) -> KalmanState:
    """The given runs of every array of a state.

    :param state: arrays ``(R, ...)``.
    :param rows: run indices.
    """
    return tuple(part[rows] for part in state)


class KalmanFilterBase(BearingFilter):
    """A Gaussian filter over ``R`` runs with the particle filters' public contract.

    Subclasses implement :meth:`_start`, :meth:`_state`, :meth:`_set_state`,
    :meth:`_predict`, :meth:`_update` and :meth:`_moments`.  A step predicts every run and
    updates the detected ones only (:meth:`_update` sees just their rows), so a run without a
    bearing keeps its prediction.  A step that would leave a run with a non-finite or
    non-positive-definite state raises a ``ValueError`` naming the runs and leaves the
    filter as it was (time, ownship, state).
    The generators are accepted for the contract (they fix ``R``) and never drawn from.
    The bearing noise is Gaussian with ``sigma`` (``config.likelihood`` is ignored).

    :param config: filter configuration.
    :param rng: one generator (``R = 1``) or one per run.
    """

    n = 0

    @property
    def particles(self) -> FloatArray:
        """No particles: ``(R, 0, 4)``."""
        return np.zeros((self.runs, 0, STATE_DIM))

    def initialise(
        self,
        bearing_rad: npt.ArrayLike,
        ownship: npt.ArrayLike,
        time_s: float = 0.0,
        with_covariance: bool = False,
    ) -> Estimate:
        """Initialise from the first bearing with the prior of :func:`prior_moments`.

        :param bearing_rad: first bearing, scalar or ``(R,)``, radians from north.
        :param ownship: ownship state ``[x, vx, y, vy]``, ``(4,)`` or ``(R, 4)``.
        :param time_s: time of the bearing.
        :param with_covariance: accepted for the contract; the covariance is always given.
        :returns: the estimate after the first bearing.
        """
        z = self._bearings(bearing_rad)
        own = self._ownship(ownship)
        t = self._check_time(time_s)
        self._start(z, own)
        self.ownship, self.time_s, self.scans = own, t, 1
        return self._estimate()

    def step(
        self,
        bearing_rad: npt.ArrayLike,
        ownship: npt.ArrayLike,
        time_s: float,
        sigma_rad: float | None = None,
        with_covariance: bool = False,
        detected: npt.ArrayLike | None = None,
    ) -> Estimate:
        """Predict to ``time_s`` and update the detected runs with their bearings.

        :param bearing_rad: bearing, scalar or ``(R,)``, radians clockwise from north; only
            the detected runs' bearings are used (and must be finite), the others may be NaN.
        :param ownship: ownship state ``[x, vx, y, vy]`` at ``time_s``, ``(4,)`` or ``(R, 4)``.
        :param time_s: time of the scan, after the previous one.
        :param sigma_rad: bearing standard deviation for this bearing (default: the config's).
        :param with_covariance: accepted for the contract; the covariance is always given.
        :param detected: None (every run has a bearing) or a bool array ``(R,)``, False for
            the runs without a bearing: their state becomes the prediction (for the RP-EKF,
            the components' predictions with the weights unchanged).
        :returns: the estimate after this scan.
        :raises ValueError: for bad input, or when a run's state would become non-finite or
            lose positive definiteness (the filter is then unchanged).
        """
        if not self.initialised:
            raise RuntimeError("call initialise() with the first bearing before step()")
        mask = self._detections(detected)
        z = self._bearings(bearing_rad, mask)
        own = self._ownship(ownship)
        sigma = self._sigma(sigma_rad)
        t = self._check_time(time_s)
        dt = check_interval(t - self.time_s)
        predicted = self._predict(dt, ownship_term(self.ownship, own, dt))
        self._set_state(self._update_detected(predicted, z, sigma, mask))
        self.ownship, self.time_s = own, t
        self.scans += 1
        return self._estimate()

    def _update_detected(
        self,
        predicted: KalmanState,
        bearing_rad: FloatArray,
        sigma_rad: float,
        detected: BoolArray | None,
    ) -> KalmanState:
        """The new state: the update of the detected runs, the prediction of the others
        (checked: finite and positive definite).

        :param predicted: the predicted state of every run.
        :param bearing_rad: bearings ``(R,)``.
        :param sigma_rad: bearing standard deviation.
        :param detected: the detection mask (None: every run).
        """
        if detected is None:
            return self._update(predicted, self._state(), bearing_rad, sigma_rad, None)
        state = tuple(np.array(part) for part in predicted)
        missed = np.flatnonzero(~detected)
        if missed.size:
            mean, cov = state[0][missed], state[1][missed]
            require(~bad_runs(mean, cov), self.name, "non-finite or non-PD prediction", missed)
        rows = np.flatnonzero(detected)
        if rows.size:
            updated = self._update(
                take_runs(predicted, rows),
                take_runs(self._state(), rows),
                bearing_rad[rows],
                sigma_rad,
                rows,
            )
            for full, part in zip(state, updated, strict=True):
                full[rows] = part
        return state

    def _estimate(self) -> Estimate:
        state, cov, map_state = self._moments()
        return Estimate(
            state=state,
            time_s=self.time_s,
            scans=self.scans,
            covariance=cov,
            map_state=map_state,
        )

    @abstractmethod
    def _start(self, bearing_rad: FloatArray, ownship: FloatArray) -> None:
        """Set the state from the first bearings ``(R,)`` and ownship states ``(R, 4)``."""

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
    def _update(
        self,
        predicted: KalmanState,
        previous: KalmanState,
        bearing_rad: FloatArray,
        sigma_rad: float,
        runs: IntArray | None,
    ) -> KalmanState:
        """The predicted state of some runs updated with their bearings; raise (naming
        ``runs``) before changing anything.

        :param predicted: their predicted state.
        :param previous: their state before the step (where the RP-EKF freezes the
            components it prunes).
        :param bearing_rad: their bearings ``(len,)``.
        :param sigma_rad: bearing standard deviation.
        :param runs: their indices in the batch, for the error messages (None: all runs).
        """

    @abstractmethod
    def _moments(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Cartesian relative mean ``(R, 4)``, covariance ``(R, 4, 4)`` and MAP ``(R, 4)``."""

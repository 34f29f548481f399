"""The scoring of leg advice (:mod:`ppf_tma.core.advice`, its module doc): one contact's
predicted range variance, ``log det J`` and position error at the horizon for each candidate
leg and each hypothesis of its state (:func:`score_contact`), from the Fisher information the
leg's bearings bring (:func:`leg_information`) at the contact's future scans
(:func:`prediction_times`), on the hypotheses of :func:`range_hypotheses`, and with
``rollout`` the refit's error (:func:`rollout_bias`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ppf_tma.core.advice_legs import Leg, OwnshipNow, ownship_states
from ppf_tma.core.arrays import FloatArray
from ppf_tma.core.filters.mle_cost import GaussianPrior, Window
from ppf_tma.core.filters.mle_solver import levenberg_marquardt
from ppf_tma.core.noise import Gaussian

MAX_PREDICTED_SCANS = 240
"""Most prediction points per contact; more scans are summed on a coarser grid."""
GAUSS_HERMITE_3 = ((0.0, 2.0 / 3.0), (-math.sqrt(3.0), 1.0 / 6.0), (math.sqrt(3.0), 1.0 / 6.0))
"""Nodes (in range sigmas) and weights of the three-point Gauss-Hermite rule."""
MIN_HYPOTHESIS_RANGE_FRACTION = 0.2
"""A range hypothesis is kept at least this fraction of the solution's range."""
ROLLOUT_ITERATIONS = 20
"""Most Levenberg-Marquardt iterations of a rollout's refit."""


@dataclass(frozen=True)
class ContactSolution:
    """A contact's present solution, what its legs are scored from.

    :param contact_id: the contact.
    :param time_s: the solution's time (its last bearing), s.
    :param state: absolute target state ``[x, vx, y, vy]`` (ENU metres, m/s), ``(4,)``.
    :param covariance: its covariance ``(4, 4)``.
    :param scan_interval_s: time between its bearings, s.
    :param bearing_information: Fisher information of one of its bearings, rad^-2.
    """

    contact_id: str
    time_s: float
    state: FloatArray
    covariance: FloatArray
    scan_interval_s: float
    bearing_information: float


def prediction_times(
    solution: ContactSolution, now_s: float, end_s: float
) -> tuple[FloatArray, float]:
    """The contact's future scan times in ``(now_s, end_s]`` at its scan interval (phase from
    its last bearing), thinned to at most :data:`MAX_PREDICTED_SCANS`, and the scans each
    stands for.

    :param solution: the contact.
    :param now_s: the present time, s.
    :param end_s: the end of the horizon, s.
    """
    dt = solution.scan_interval_s
    first = math.floor((now_s - solution.time_s) / dt) + 1
    last = math.floor((end_s - solution.time_s) / dt + 1e-9)
    count = max(last - first + 1, 0)
    stride = max(1, math.ceil(count / MAX_PREDICTED_SCANS))
    steps = np.arange(first, last + 1, stride, dtype=np.float64)
    return solution.time_s + dt * steps, float(stride)


def range_hypotheses(
    solution: ContactSolution, ownship: OwnshipNow, count: int
) -> tuple[FloatArray, FloatArray]:
    """The states a contact is scored on and their weights (module doc).

    :param solution: the contact.
    :param ownship: the ownship now (the solution's range is from its position then, the
        solution moved to the present time).
    :param count: 1 (the solution), 3 (range hypotheses) or 8 (cubature points).
    :returns: states ``(H, 4)`` at the solution's time and weights ``(H,)``.
    """
    x = np.asarray(solution.state, dtype=np.float64)
    if count == 1:
        return x[None, :], np.ones(1)
    p = np.asarray(solution.covariance, dtype=np.float64)
    rel = x.copy()  # the relative position at the solution's time
    rel[[0, 2]] -= (
        ownship.state[[0, 2]] - (ownship.time_s - solution.time_s) * ownship.state[[1, 3]]
    )
    r = math.hypot(rel[0], rel[2])
    g = np.array([rel[0] / r, 0.0, rel[2] / r, 0.0])
    variance = float(g @ p @ g)
    if not variance > 0.0:
        return x[None, :], np.ones(1)
    if count == 8:
        return _cubature_points(x, p, g, r)
    sigma = math.sqrt(variance)
    gain = p @ g / variance
    states, weights = [], []
    for node, weight in GAUSS_HERMITE_3:
        shift = max(node * sigma, (MIN_HYPOTHESIS_RANGE_FRACTION - 1.0) * r)
        states.append(x + gain * shift)
        weights.append(weight)
    return np.array(states), np.array(weights)


def _cubature_points(
    x: FloatArray, p: FloatArray, g: FloatArray, r: float
) -> tuple[FloatArray, FloatArray]:
    """The spherical cubature rule's ``2n`` points ``x +- sqrt(n) L e_i`` of ``N(x, P)``
    (``P = L L^T``; Arasaratnam and Haykin 2009), weights ``1 / 2n``; a point whose range
    (to first order, along ``g``) would fall below :data:`MIN_HYPOTHESIS_RANGE_FRACTION` of
    ``r`` is pulled in along its own direction to that range."""
    try:
        factor = np.linalg.cholesky(p)
    except np.linalg.LinAlgError:
        return x[None, :], np.ones(1)
    n = x.size
    offsets = math.sqrt(n) * np.concatenate([factor.T, -factor.T])  # (2n, n)
    along = offsets @ g
    floor = (MIN_HYPOTHESIS_RANGE_FRACTION - 1.0) * r
    scale = np.where(along < floor, floor / np.where(along < floor, along, 1.0), 1.0)
    return x + offsets * scale[:, None], np.full(2 * n, 1.0 / (2 * n))


def leg_information(
    states: FloatArray,
    time_s: float,
    own: FloatArray,
    times_s: FloatArray,
    bearing_information: float,
) -> tuple[FloatArray, FloatArray]:
    """The information the legs' bearings bring about the contact's state at *time_s*
    (module doc), and the ranges along them.

    :param states: the contact's hypotheses ``(H, 4)`` at *time_s*.
    :param time_s: their time, s.
    :param own: the ownship along each leg ``(C, K, 4)`` at *times_s*.
    :param times_s: the scan times ``(K,)``.
    :param bearing_information: the information per scan, rad^-2 (scaled by the scans each
        time stands for).
    :returns: ``(H, C, 4, 4)`` information (without the present information) and ``(H, C, K)``
        ranges, m.
    """
    dt = np.asarray(times_s, dtype=np.float64) - time_s  # (K,)
    east = states[:, None, None, 0] + states[:, None, None, 1] * dt - own[None, :, :, 0]
    north = states[:, None, None, 2] + states[:, None, None, 3] * dt - own[None, :, :, 2]
    r2 = east**2 + north**2
    hx, hy = north / r2, -east / r2  # dh/dx, dh/dy at the predicted relative state
    rows = np.stack([hx, hx * dt, hy, hy * dt], axis=-1)  # h_k F(t_k - t_c), (H, C, K, 4)
    info = bearing_information * np.einsum("hcki,hckj->hcij", rows, rows)
    return info, np.sqrt(r2)


@dataclass(frozen=True)
class ContactScores:
    """One contact's predictions for each leg, per hypothesis (module doc).

    :param weights: the hypotheses' weights ``(H,)``.
    :param range_variance: predicted range variance at the horizon ``(H, C)``, m^2.
    :param end_range_m: predicted range at the horizon ``(H, C)``, m.
    :param log_det: predicted ``log det J`` ``(H, C)``.
    :param position_variance: the predicted position bound's trace at the horizon
        ``(H, C)``, m^2 (with a rollout: the rollout's squared error).
    :param closest_m: the closest approach along each leg to the solution's track ``(C,)``,
        m (inf when no scan falls in the horizon).
    """

    weights: FloatArray
    range_variance: FloatArray
    end_range_m: FloatArray
    log_det: FloatArray
    position_variance: FloatArray
    closest_m: FloatArray

    @property
    def range_sigma_m(self) -> FloatArray:
        """The predicted range sigma ``(C,)``, m: ``exp`` of the weighted mean of
        ``log sigma_r`` over the hypotheses (the geometric mean)."""
        log_sigma = 0.5 * np.log(np.maximum(self.range_variance, 1e-300))
        return np.asarray(np.exp(self.weights @ log_sigma))

    @property
    def mean_log_det(self) -> FloatArray:
        """The expected ``log det J`` ``(C,)``."""
        return np.asarray(self.weights @ self.log_det)

    @property
    def position_error_m(self) -> FloatArray:
        """The predicted final position error ``(C,)``, m: the square root of the weighted
        mean of :attr:`position_variance` (an RMS over the hypotheses)."""
        return np.asarray(np.sqrt(self.weights @ self.position_variance))


def score_contact(
    solution: ContactSolution,
    ownship: OwnshipNow,
    legs: Sequence[Leg],
    end_s: float,
    hypotheses: int = 1,
    rollout: bool = False,
) -> ContactScores:
    """One contact's predicted range variance, ``log det J`` and position error at *end_s*
    for each leg and hypothesis, and the closest approach along each leg (module doc).

    :param solution: the contact.
    :param ownship: the ownship now.
    :param legs: the legs ``(C,)``.
    :param end_s: the end of the horizon, s.
    :param hypotheses: 1, 3 or 8 (:data:`~ppf_tma.core.advice_legs.HYPOTHESES`).
    :param rollout: the position error by a refit of each hypothesis's bearings
        (:func:`rollout_bias`) instead of the bound alone.
    :raises ValueError: when the solution's covariance is not positive definite or finite.
    """
    cov = np.asarray(solution.covariance, dtype=np.float64)
    if not np.isfinite(cov).all():
        raise ValueError("the covariance is not finite")
    try:
        factor = np.linalg.inv(np.linalg.cholesky(cov))
    except np.linalg.LinAlgError:
        raise ValueError("the covariance is not positive definite") from None
    present = factor.T @ factor  # P^-1 through its Cholesky factor
    states, weights = range_hypotheses(solution, ownship, hypotheses)
    times, scale = prediction_times(solution, ownship.time_s, end_s)
    own = ownship_states(ownship, legs, np.append(times, end_s))  # (C, K + 1, 4)
    per_scan = scale * solution.bearing_information
    info, ranges = leg_information(states, solution.time_s, own[:, :-1], times, per_scan)
    total = present + info  # (H, C, 4, 4)
    # the range at the end, and its gradient with respect to the state at the solution's time
    span = end_s - solution.time_s
    east = states[:, None, 0] + states[:, None, 1] * span - own[None, :, -1, 0]
    north = states[:, None, 2] + states[:, None, 3] * span - own[None, :, -1, 2]
    r_end = np.hypot(east, north)
    gx, gy = east / r_end, north / r_end
    grad = np.stack([gx, gx * span, gy, gy * span], axis=-1)  # (H, C, 4)
    inverse = np.linalg.inv(total)
    variance = np.einsum("hci,hcij,hcj->hc", grad, inverse, grad)
    to_end = np.array([[1.0, span, 0.0, 0.0], [0.0, 0.0, 1.0, span]])  # position at the end
    if rollout:
        bias = rollout_bias(solution.state, present, states, solution.time_s, own, times, per_scan)
        noise = inverse @ info @ inverse  # the bearings' share of the error's covariance
        position = np.einsum("ij,hcjk,ik->hc", to_end, noise, to_end)
        position = position + np.einsum("ij,hcj->hci", to_end, bias) ** 2 @ np.ones(2)
    else:
        position = np.einsum("ij,hcjk,ik->hc", to_end, inverse, to_end)
    sign, log_det = np.linalg.slogdet(total)
    closest = ranges[0].min(axis=-1) if ranges.shape[-1] else np.full(len(legs), np.inf)
    return ContactScores(
        weights, variance, r_end, np.where(sign > 0, log_det, -np.inf), position, closest
    )


def rollout_bias(
    solution_state: FloatArray,
    present: FloatArray,
    states: FloatArray,
    time_s: float,
    own: FloatArray,
    times_s: FloatArray,
    per_scan: float,
) -> FloatArray:
    """The error, at the solution's time, of refitting each hypothesis's noise-free bearings
    along each leg on top of the present solution (module doc): the minimum over ``s`` of
    ``(s - x)^T P^-1 (s - x) / 2 + sum_k I (z_k - h_k(s))^2 / 2`` (the batch estimator's
    cost, :func:`~ppf_tma.core.filters.mle_cost.evaluate`, with the present solution as its
    Gaussian prior and the Gaussian loss at the bearings' information), started from ``x``
    and solved by :func:`~ppf_tma.core.filters.mle_solver.levenberg_marquardt`, less the
    hypothesis.

    :param solution_state: ``x`` ``(4,)``.
    :param present: ``P^-1`` ``(4, 4)``.
    :param states: the hypotheses ``(H, 4)``.
    :param time_s: their time, s.
    :param own: the ownship along each leg ``(C, K + 1, 4)`` (the scans, then the end).
    :param times_s: the scan times ``(K,)``.
    :param per_scan: the information of one prediction point, rad^-2.
    :returns: ``(H, C, 4)``.
    """
    h, c, k = states.shape[0], own.shape[0], times_s.size
    if k == 0:
        return np.zeros((h, c, 4))
    tau = np.asarray(times_s, dtype=np.float64) - time_s
    own_x = np.broadcast_to(own[None, :, :-1, 0], (h, c, k)).reshape(h * c, k)
    own_y = np.broadcast_to(own[None, :, :-1, 2], (h, c, k)).reshape(h * c, k)
    truth = np.repeat(states, c, axis=0)  # (H C, 4), hypothesis-major
    east = truth[:, 0:1] + truth[:, 1:2] * tau - own_x
    north = truth[:, 2:3] + truth[:, 3:4] * tau - own_y
    bearing = np.arctan2(east, north)
    rows = h * c
    window = Window(
        tau,
        np.full(k, math.sqrt(per_scan)),
        np.sin(bearing),
        np.cos(bearing),
        np.ascontiguousarray(own_x),
        np.ascontiguousarray(own_y),
        np.ones((rows, k)),
        None,
        GaussianPrior(
            np.broadcast_to(solution_state, (rows, 4)).copy(),
            np.broadcast_to(present, (rows, 4, 4)).copy(),
        ),
    )
    start = np.broadcast_to(np.asarray(solution_state, dtype=np.float64), (rows, 4))
    fit = levenberg_marquardt(window, Gaussian(), start, ROLLOUT_ITERATIONS)
    return (fit.states - truth).reshape(h, c, 4)

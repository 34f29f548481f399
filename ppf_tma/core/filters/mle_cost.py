"""The cost of the batch maximum-likelihood TMA estimator (:mod:`~ppf_tma.core.filters.mle`)
and its derivatives, vectorised over rows (runs times starting points).

The unknown of a row is the *absolute* target state ``s = [X, VX, Y, VY]`` at a reference
time ``t_ref``; the target moves at constant velocity (Nardone, Lindgren and Gong, IEEE Trans.
AC 29(9), 1984).  Bearing ``k`` of the window sees the relative position
``p_k = [X + VX tau_k - ox_k, Y + VY tau_k - oy_k]`` with ``tau_k = t_k - t_ref``, and its
wrapped residual is ``r_k = wrap(z_k - atan2(p_x, p_y))`` (the single ``arctan2`` of
:func:`~ppf_tma.core.models.bearing_residual`).  The cost is

``C(s) = sum_k rho(r_k / sigma_k) + prior terms``

with ``rho = -log g`` of the likelihood (:mod:`~ppf_tma.core.noise`):
``u^2 / 2`` (Gaussian), ``(nu + 1)/2 log(1 + u^2 / nu)`` (Student-t) or Huber's loss.  Its
gradient is ``-sum_k w_k r_k / sigma_k^2 H_k`` and its Gauss-Newton (IRLS) Hessian
``N = sum_k w_k H_k H_k^T / sigma_k^2`` with the IRLS weight ``w = rho'(u) / u`` and
``H_k = [hx, hx tau_k, hy, hy tau_k]``, ``hx = p_y / |p|^2``, ``hy = -p_x / |p|^2``.

The prior terms are the initial possibility of eq. (13) split into what it says: the range at
the first scan is about ``R̄ ± sigma_R`` (log-normal: :func:`range_prior_terms`), each velocity
component of the target is ``N(0, sigma_v^2)`` (the relative velocity's mean ``-v_o`` is an
absolute velocity 0), and the first bearing is an ordinary bearing of the window (with the
prior's ``sigma`` and the robust loss).  Linearised at the prior's mean this is exactly ``P_1``
of eq. (13), which the CRLB recursion starts from (:mod:`~ppf_tma.core.crlb`); but a spurious
first bearing is then down-weighted like any other bearing instead of fixing the prior's line
of sight.  Scans folded out of the window leave a Gaussian prior on ``s``
(:class:`GaussianPrior`).

Every sum over the window runs along the last (contiguous) axis, so a row's numbers do not
depend on its batch.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, replace

import numpy as np

from ppf_tma.core.arrays import FloatArray, IndexArray
from ppf_tma.core.noise import LikelihoodModel

MIN_RANGE_M = 1.0
"""Ranges below this count as this in the gradient ``H ~ 1 / r`` and in the log-range prior
(the cost stays finite everywhere: a state on the ownship is merely a bad state)."""


def dot(u: FloatArray, v: FloatArray) -> FloatArray:
    """``u . v`` over the last axis (a reduction along a contiguous last axis: each row's sum
    is its own, whatever the batch).

    :param u: ``(..., n)``.
    :param v: ``(..., n)``.
    """
    return np.asarray(np.add.reduce(u * v, axis=-1))


def matvec(a: FloatArray, v: FloatArray) -> FloatArray:
    """``a @ v`` for stacked matrices, as :func:`dot` of each row.

    :param a: ``(..., n, n)``.
    :param v: ``(..., n)``.
    """
    return np.asarray(np.add.reduce(a * v[..., None, :], axis=-1))


@dataclass(frozen=True)
class GaussianPrior:
    """A Gaussian on ``s`` at the reference time: cost ``(s - m)^T L (s - m) / 2``.

    :param mean: ``m`` ``(B, 4)``.
    :param information: ``L`` ``(B, 4, 4)``, symmetric positive definite.
    """

    mean: FloatArray
    information: FloatArray

    def take(self, rows: IndexArray) -> GaussianPrior:
        """The given rows."""
        return GaussianPrior(self.mean[rows], self.information[rows])


@dataclass(frozen=True)
class RangePrior:
    """The prior of eq. (13) without its bearing: the range at the first scan and the
    target's velocity.

    :param tau_s: time of the first scan minus ``t_ref``.
    :param own_x: ownship east at the first scan ``(B,)``.
    :param own_y: ownship north at the first scan ``(B,)``.
    :param range_m: prior range ``R̄``.
    :param range_sigma_m: its standard deviation ``sigma_R``.
    :param velocity_sigma_mps: standard deviation of each target velocity component.
    :param weight: ``(B,)`` 1 where the prior applies, 0 where the row's first leg has been
        folded into its Gaussian prior (a leg change, :mod:`~ppf_tma.core.filters.mle_legs`);
        None: 1 everywhere.
    """

    tau_s: float
    own_x: FloatArray
    own_y: FloatArray
    range_m: float
    range_sigma_m: float
    velocity_sigma_mps: float
    weight: FloatArray | None = None

    def take(self, rows: IndexArray) -> RangePrior:
        """The given rows."""
        weight = None if self.weight is None else self.weight[rows]
        return replace(self, own_x=self.own_x[rows], own_y=self.own_y[rows], weight=weight)


@dataclass(frozen=True)
class Window:
    """The bearings a solve sees, for ``B`` rows over ``K`` scans.

    :param tau_s: scan times minus ``t_ref`` ``(K,)``.
    :param inv_sigma: ``1 / sigma_k`` ``(K,)``.
    :param sin_z: ``sin`` of the bearings ``(B, K)``.
    :param cos_z: ``cos`` of the bearings ``(B, K)``.
    :param own_x: ownship east ``(B, K)``.
    :param own_y: ownship north ``(B, K)``.
    :param present: 1 where the scan has a bearing, 0 where it was missed ``(B, K)``.
    :param range_prior: the range and velocity prior while the first scan is in the window.
    :param prior: the Gaussian left by the scans folded out of the window (cost side).
    """

    tau_s: FloatArray
    inv_sigma: FloatArray
    sin_z: FloatArray
    cos_z: FloatArray
    own_x: FloatArray
    own_y: FloatArray
    present: FloatArray
    range_prior: RangePrior | None
    prior: GaussianPrior | None

    @functools.cached_property
    def present_information(self) -> FloatArray:
        """``present / sigma^2`` ``(B, K)``."""
        return np.asarray(self.present * self.inv_sigma**2)

    @property
    def rows(self) -> int:
        """``B``."""
        return int(self.present.shape[0])

    @property
    def scans(self) -> int:
        """``K``."""
        return int(self.tau_s.shape[0])

    def take(self, rows: IndexArray) -> Window:
        """The given rows (copies)."""
        return Window(
            self.tau_s,
            self.inv_sigma,
            self.sin_z[rows],
            self.cos_z[rows],
            self.own_x[rows],
            self.own_y[rows],
            self.present[rows],
            None if self.range_prior is None else self.range_prior.take(rows),
            None if self.prior is None else self.prior.take(rows),
        )


@dataclass(frozen=True)
class Evaluation:
    """The cost of states and its derivatives.

    :param cost: ``C(s)`` ``(B,)`` (``inf`` where not finite).
    :param gradient: ``(B, 4)``.
    :param normal: Gauss-Newton Hessian ``N`` ``(B, 4, 4)``.
    """

    cost: FloatArray
    gradient: FloatArray
    normal: FloatArray


def relative_positions(window: Window, states: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Relative east and north ``(B, K)`` of the target at every scan of the window.

    :param window: the window.
    :param states: absolute target states at ``t_ref`` ``(B, 4)``.
    """
    tau = window.tau_s
    x = states[:, 0:1] + states[:, 1:2] * tau - window.own_x
    y = states[:, 2:3] + states[:, 3:4] * tau - window.own_y
    return x, y


def normal_equations(
    window: Window,
    weights: FloatArray,
    x: FloatArray,
    y: FloatArray,
    r: FloatArray | None = None,
    rho: FloatArray | None = None,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``N = sum_k weights_k H_k H_k^T``, ``sum_k weights_k r_k H_k`` and ``sum_k rho_k``
    (zeros without ``r`` and ``rho``), in one reduction over the scans.

    :param window: the window (its ``tau``).
    :param weights: per-bearing weights ``(B, K)`` (0 for a missed scan).
    :param x: relative east ``(B, K)``.
    :param y: relative north ``(B, K)``.
    :param r: residuals ``(B, K)`` or None.
    :param rho: per-bearing costs ``(B, K)`` (0 for a missed scan) or None.
    """
    r2 = np.maximum(x * x + y * y, MIN_RANGE_M**2)
    rows, scans = x.shape
    count = 3 if r is None or rho is None else 6
    # terms[:, :count] = the per-bearing products, then times tau, then the first three
    # times tau^2: one reduction over the scans gives every sum
    terms = np.empty((rows, 2 * count + 3, scans))
    hx = np.divide(y, r2)
    hy = np.divide(x, r2)
    np.negative(hy, out=hy)
    wx, wy = weights * hx, weights * hy
    np.multiply(wx, hx, out=terms[:, 0])
    np.multiply(wx, hy, out=terms[:, 1])
    np.multiply(wy, hy, out=terms[:, 2])
    if r is not None and rho is not None:
        np.multiply(wx, r, out=terms[:, 3])
        np.multiply(wy, r, out=terms[:, 4])
        terms[:, 5] = rho
    tau = window.tau_s
    np.multiply(terms[:, :count], tau, out=terms[:, count : 2 * count])
    np.multiply(terms[:, count : count + 3], tau, out=terms[:, 2 * count :])
    sums = np.add.reduce(terms, axis=-1)  # (B, 2 count + 3)
    s0, s1, s2 = sums[:, :count], sums[:, count : 2 * count], sums[:, 2 * count :]
    normal = np.empty((rows, 4, 4))
    normal[:, 0, 0], normal[:, 0, 1], normal[:, 1, 1] = s0[:, 0], s1[:, 0], s2[:, 0]
    normal[:, 0, 2], normal[:, 0, 3], normal[:, 1, 3] = s0[:, 1], s1[:, 1], s2[:, 1]
    normal[:, 1, 2] = s1[:, 1]
    normal[:, 2, 2], normal[:, 2, 3], normal[:, 3, 3] = s0[:, 2], s1[:, 2], s2[:, 2]
    for i, j in ((1, 0), (2, 0), (3, 0), (2, 1), (3, 1), (3, 2)):
        normal[:, i, j] = normal[:, j, i]
    weighted = np.zeros((rows, 4))
    cost = np.zeros(rows)
    if count == 6:
        weighted[:, 0], weighted[:, 1] = s0[:, 3], s1[:, 3]
        weighted[:, 2], weighted[:, 3] = s0[:, 4], s1[:, 4]
        cost = s0[:, 5]
    return normal, weighted, cost


def range_prior_terms(
    prior: RangePrior, states: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Cost, gradient and Gauss-Newton Hessian of the range and velocity prior.

    The range prior is log-normal, ``log(r / R̄) ~ N(0, (sigma_R / R̄)^2)``: linearised at
    ``r = R̄`` its information is ``1 / sigma_R^2`` along the line of sight, eq. (13)'s; unlike
    a Gaussian in ``r`` it does not reach range 0, where a target that starts at the ownship
    explains every bearing taken before the first ownship manoeuvre (the degenerate solution
    of bearings-only ML, measured: without it a Student-t run whose first bearing is
    spurious converged onto the ownship).

    :param prior: the prior.
    :param states: ``(B, 4)``.
    :returns: cost ``(B,)``, gradient ``(B, 4)`` and Hessian ``(B, 4, 4)``.
    """
    tau = prior.tau_s
    px = states[:, 0] + states[:, 1] * tau - prior.own_x
    py = states[:, 2] + states[:, 3] * tau - prior.own_y
    rng = np.hypot(px, py)
    safe = np.maximum(rng, MIN_RANGE_M)
    log_sigma = prior.range_sigma_m / prior.range_m
    error = np.log(safe / prior.range_m) / log_sigma
    scale = 1.0 / (log_sigma * safe * safe)  # d error / d p = p / (log_sigma r^2)
    ux, uy = px * scale, py * scale
    jac = np.stack([ux, ux * tau, uy, uy * tau], axis=-1)
    var_v = prior.velocity_sigma_mps**2
    cost = 0.5 * error * error + 0.5 * (states[:, 1] ** 2 + states[:, 3] ** 2) / var_v
    gradient = error[:, None] * jac
    gradient[:, 1] += states[:, 1] / var_v
    gradient[:, 3] += states[:, 3] / var_v
    hessian = jac[:, :, None] * jac[:, None, :]
    hessian[:, 1, 1] += 1.0 / var_v
    hessian[:, 3, 3] += 1.0 / var_v
    if prior.weight is not None:
        cost, gradient = cost * prior.weight, gradient * prior.weight[:, None]
        hessian = hessian * prior.weight[:, None, None]
    return cost, gradient, hessian


def range_prior_information(prior: RangePrior, states: FloatArray) -> FloatArray:
    """Fisher information ``(B, 4, 4)`` of the range and velocity prior at ``states``."""
    return range_prior_terms(prior, states)[2]


def evaluate(window: Window, loss: LikelihoodModel, states: FloatArray) -> Evaluation:
    """The cost, gradient and Gauss-Newton Hessian of every row.

    :param window: the window (``B`` rows).
    :param loss: the bearing likelihood.
    :param states: ``(B, 4)``.
    """
    x, y = relative_positions(window, states)
    r = np.arctan2(y * window.sin_z - x * window.cos_z, x * window.sin_z + y * window.cos_z)
    u = r * window.inv_sigma
    rho, w = loss.rho_and_weight(u)
    normal, weighted, cost = normal_equations(
        window, w * window.present_information, x, y, r, rho * window.present
    )
    gradient = -weighted
    if window.range_prior is not None:
        c0, g0, h0 = range_prior_terms(window.range_prior, states)
        cost, gradient, normal = cost + c0, gradient + g0, normal + h0
    if window.prior is not None:
        dev = states - window.prior.mean
        info_dev = matvec(window.prior.information, dev)
        cost = cost + 0.5 * dot(dev, info_dev)
        gradient = gradient + info_dev
        normal = normal + window.prior.information
    cost = np.where(np.isfinite(cost), cost, np.inf)
    return Evaluation(cost, gradient, normal)


def fisher_information(
    window: Window,
    information: float | FloatArray,
    states: FloatArray,
    prior: GaussianPrior | None,
) -> FloatArray:
    """Fisher information ``(B, 4, 4)`` of the window's bearings at ``states``: each present
    bearing ``information / sigma_k^2 H_k H_k^T``, plus the range prior and ``prior``.

    :param window: the window.
    :param information: the likelihood's information in units of ``1 / sigma^2``: one, or
        one per row ``(B, 1)``.
    :param states: ``(B, 4)``.
    :param prior: the Fisher side of the folded prior (or None).
    """
    x, y = relative_positions(window, states)
    total, _, _ = normal_equations(window, information * window.present_information, x, y)
    if window.range_prior is not None:
        total = total + range_prior_information(window.range_prior, states)
    if prior is not None:
        total = total + prior.information
    return total


SANDWICH_PRIOR_BEARINGS = 10.0
"""Pseudo-bearings at the model's moments that :func:`score_moments` starts from (a short
window's residuals alone would make a noisy covariance)."""


def score_moments(
    window: Window, loss: LikelihoodModel, states: FloatArray, parameters: float = 4.0
) -> tuple[FloatArray, FloatArray]:
    """The moments ``E[psi']`` and ``E[psi^2]`` of the loss's score over the noise that made
    the bearings, per row ``(B,)``: averages over the window's ``n`` normalised residuals at
    ``states`` that count as ``m = max(bearings - parameters, 0)`` (the fitted parameters take the
    rest), each beside :data:`SANDWICH_PRIOR_BEARINGS` pseudo-bearings at the model's value
    :meth:`~ppf_tma.core.noise.NoiseModel.information`.  When the loss is the noise's
    likelihood both are that information; under another noise (Gaussian bearings and the
    Student-t loss, spurious bearings) they are what the noise makes them; with no more
    bearings than parameters, the model's.

    :param window: the window.
    :param loss: the bearing likelihood.
    :param states: ``(B, 4)``.
    :param parameters: parameters fitted to the residuals.
    """
    x, y = relative_positions(window, states)
    r = np.arctan2(y * window.sin_z - x * window.cos_z, x * window.sin_z + y * window.cos_z)
    psi, slope = loss.score_and_slope(r * window.inv_sigma)
    bearings = np.add.reduce(window.present, axis=-1)
    m = np.maximum(bearings - parameters, 0.0)
    model, prior = loss.information(), SANDWICH_PRIOR_BEARINGS
    psi2 = (np.add.reduce(window.present * psi * psi, axis=-1) + prior * model) / (m + prior)
    share = m / np.maximum(bearings, 1.0)
    mean_slope = np.add.reduce(window.present * slope, axis=-1) * share
    mean_slope = (mean_slope + prior * model) / (m + prior)
    return np.maximum(mean_slope, 0.1 * model), psi2


def sandwich_information(window: Window, loss: LikelihoodModel, states: FloatArray) -> FloatArray:
    """Per-row information of one bearing ``(B, 1)`` in units of ``1 / sigma^2`` that makes
    the inverse Fisher information the sandwich covariance ``A^-1 B A^-1`` of the
    M-estimate (Huber 1967): ``E[psi']^2 / E[psi^2]`` (:func:`score_moments`).

    :param window: the window.
    :param loss: the bearing likelihood.
    :param states: ``(B, 4)``.
    """
    slope, psi2 = score_moments(window, loss, states)
    return np.asarray(slope**2 / psi2)[:, None]

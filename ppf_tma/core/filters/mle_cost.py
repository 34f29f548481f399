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

from ppf_tma.core.arrays import BoolArray, FloatArray, IndexArray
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
        """The given rows (copies; :attr:`present_information`'s rows too once it is made:
        the same numbers, not made again at each of the solver's selections)."""
        out = Window(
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
        take_cached(self, out, rows, "present_information")
        return out


def take_cached(source: object, target: object, rows: IndexArray, *names: str) -> None:
    """Give ``target`` (``source``'s ``rows``) the rows of ``source``'s cached properties
    ``names`` that are made (a ``functools.cached_property`` lives in the instance's
    ``__dict__``; rows of a row-wise result are that result of the rows).

    :param source: the object the rows are taken of.
    :param target: the object of those rows.
    :param rows: the rows.
    :param names: the cached properties, each an array whose first axis is the rows.
    """
    for name in names:
        value = source.__dict__.get(name)
        if value is not None:
            target.__dict__[name] = value[rows]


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


SEPARATE_SUMS_ELEMENTS = 3072
"""Rows times scans from which :func:`normal_equations` reduces each product on its own, in a
buffer of one ``(B, K)`` array that stays in the cache (measured: 200 instead of 280 us at
128 rows of 120 scans, 130 instead of 160 us at 64); below it every product goes into one
stacked array and one reduction (fewer numpy calls: a single contact's window).  Both are
the same pairwise sum along the contiguous last axis of the same products, so the same
numbers."""

_INFORMATION_SUMS = 9
"""``{hx^2, hx hy, hy^2} x {1, tau, tau^2}``: the sums of the Gauss-Newton matrix."""
_NORMAL_INDEX = np.array([[0, 3, 1, 4], [3, 6, 4, 7], [1, 4, 2, 5], [4, 7, 5, 8]]).reshape(-1)
"""Where each entry of ``N`` (row-major) is among the sums ``[hx^2, hx hy, hy^2]``, then
those times ``tau``, then times ``tau^2`` (``H = [hx, hx tau, hy, hy tau]``)."""
_SCORE_INDEX = np.array([9, 11, 10, 12])
"""Where each entry of ``sum w r H`` is among the sums (after the information's nine:
``w r hx``, ``w r hy``, those times ``tau``, then ``rho``)."""


def normal_equations(
    window: Window,
    weights: FloatArray,
    x: FloatArray,
    y: FloatArray,
    r: FloatArray | None = None,
    rho: FloatArray | None = None,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``N = sum_k weights_k H_k H_k^T``, ``sum_k weights_k r_k H_k`` and ``sum_k rho_k``
    (zeros without ``r`` and ``rho``): each a sum over the scans of a per-bearing product
    (:data:`SEPARATE_SUMS_ELEMENTS`: in one reduction or one each, the same numbers).

    :param window: the window (its ``tau``).
    :param weights: per-bearing weights ``(B, K)`` (0 for a missed scan).
    :param x: relative east ``(B, K)``.
    :param y: relative north ``(B, K)``.
    :param r: residuals ``(B, K)`` or None.
    :param rho: per-bearing costs ``(B, K)`` (0 for a missed scan) or None.
    """
    hx, hy = bearing_gradients(x, y)
    return weighted_sums(window.tau_s, weights, hx, hy, r, rho)


def bearing_gradients(x: FloatArray, y: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``hx = p_y / |p|^2`` and ``hy = -p_x / |p|^2`` ``(B, K)``, the range at least
    :data:`MIN_RANGE_M` (the bearing's gradient in the position is ``[hx, hy]``).

    :param x: relative east ``(B, K)``.
    :param y: relative north ``(B, K)``.
    """
    r2 = np.maximum(x * x + y * y, MIN_RANGE_M**2)
    hx = np.divide(y, r2)
    hy = np.divide(x, r2)
    np.negative(hy, out=hy)
    return hx, hy


def weighted_sums(
    tau: FloatArray,
    weights: FloatArray,
    hx: FloatArray,
    hy: FloatArray,
    r: FloatArray | None = None,
    rho: FloatArray | None = None,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """:func:`normal_equations` from the bearings' gradients (:func:`bearing_gradients`).

    :param tau: scan times minus ``t_ref`` ``(K,)``.
    :param weights: per-bearing weights ``(B, K)``.
    :param hx: ``(B, K)``.
    :param hy: ``(B, K)``.
    :param r: residuals ``(B, K)`` or None.
    :param rho: per-bearing costs ``(B, K)`` or None.
    """
    rows, scans = hx.shape
    wx, wy = weights * hx, weights * hy
    scores = None if r is None or rho is None else (r, rho)
    # the sums: [hx^2, hx hy, hy^2] times 1, tau, tau^2 (the information), then
    # [w r hx, w r hy] times 1, tau (the score), then rho
    width = _INFORMATION_SUMS + (0 if scores is None else 5)
    if rows * scans >= SEPARATE_SUMS_ELEMENTS:
        sums = np.empty((rows, width))
        product, scaled = np.empty((rows, scans)), np.empty((rows, scans))
        pairs = [(wx, hx), (wx, hy), (wy, hy)]
        if scores is not None:
            pairs += [(wx, scores[0]), (wy, scores[0])]
        for i, (a, b) in enumerate(pairs):
            np.multiply(a, b, out=product)
            information = i < 3
            first = i if information else _INFORMATION_SUMS + i - 3
            np.add.reduce(product, axis=-1, out=sums[:, first])
            np.multiply(product, tau, out=scaled)
            np.add.reduce(scaled, axis=-1, out=sums[:, first + (3 if information else 2)])
            if information:
                np.multiply(scaled, tau, out=scaled)
                np.add.reduce(scaled, axis=-1, out=sums[:, first + 6])
        if scores is not None:
            np.add.reduce(scores[1], axis=-1, out=sums[:, -1])
    else:
        # one stacked array: the products, then times tau, then the first three times tau^2
        terms = np.empty((rows, width, scans))
        np.multiply(wx, hx, out=terms[:, 0])
        np.multiply(wx, hy, out=terms[:, 1])
        np.multiply(wy, hy, out=terms[:, 2])
        np.multiply(terms[:, :3], tau, out=terms[:, 3:6])
        np.multiply(terms[:, 3:6], tau, out=terms[:, 6:9])
        if scores is not None:
            np.multiply(wx, scores[0], out=terms[:, 9])
            np.multiply(wy, scores[0], out=terms[:, 10])
            np.multiply(terms[:, 9:11], tau, out=terms[:, 11:13])
            terms[:, 13] = scores[1]
        sums = np.add.reduce(terms, axis=-1)  # (B, width)
    normal = sums[:, _NORMAL_INDEX].reshape(rows, 4, 4)
    if scores is None:
        return normal, np.zeros((rows, 4)), np.zeros(rows)
    return normal, sums[:, _SCORE_INDEX], sums[:, -1].copy()


_OUTER_ROWS, _OUTER_COLUMNS = (index.reshape(-1) for index in np.indices((4, 4)))
"""The row and the column of each entry of a 4 x 4 matrix, row-major."""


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
    # the arithmetic per row on contiguous (4, B) and (16, B) arrays: numpy's loops over the
    # columns of a (B, 4) array (and its (B, 4, 4) outer product) cost more than the numbers
    # (and in as few numpy calls as the numbers allow: on a few rows they are the cost)
    columns = np.ascontiguousarray(states.T)
    x, vx, y, vy = columns
    px = x + vx * tau - prior.own_x
    py = y + vy * tau - prior.own_y
    rng = np.hypot(px, py)
    safe = np.maximum(rng, MIN_RANGE_M)
    log_sigma = prior.range_sigma_m / prior.range_m
    error = np.log(safe / prior.range_m) / log_sigma
    scale = 1.0 / (log_sigma * safe * safe)  # d error / d p = p / (log_sigma r^2)
    jac = np.empty((4, states.shape[0]))  # the Jacobian's columns [ux, ux tau, uy, uy tau]
    np.multiply(px, scale, out=jac[0])
    np.multiply(py, scale, out=jac[2])
    np.multiply(jac[0::2], tau, out=jac[1::2])
    var_v = prior.velocity_sigma_mps**2
    cost = 0.5 * error * error + 0.5 * (vx**2 + vy**2) / var_v
    gradient = error * jac
    gradient[1::2] += columns[1::2] / var_v  # [vx, vy] / var_v
    hessian = jac[_OUTER_ROWS] * jac[_OUTER_COLUMNS]  # (16, B), row-major (i, j)
    hessian[5::10] += 1.0 / var_v  # (1, 1) and (3, 3)
    if prior.weight is not None:
        cost, gradient, hessian = (
            cost * prior.weight,
            gradient * prior.weight,
            hessian * prior.weight,
        )
    gradient = np.ascontiguousarray(gradient.T)
    hessian = np.ascontiguousarray(hessian.T).reshape(-1, 4, 4)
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
    return _with_priors(window, states, cost, -weighted, normal)


def evaluate_split(
    old: Window,
    new: Window,
    before: BoolArray,
    loss: LikelihoodModel,
    old_states: FloatArray,
    new_states: FloatArray,
) -> tuple[Evaluation, Evaluation]:
    """``evaluate(old, loss, old_states)`` and ``evaluate(new, loss, new_states)`` of the two
    parts of one window (the same scans and ownship; ``old``'s bearings are present only
    ``before``, ``new``'s only after): each scan's residual, loss and gradient computed once,
    at the state of the part it is present in (a masked scan's products are 0 either way), so
    the same numbers with half the work before the sums.

    :param old: the old part (``B`` rows).
    :param new: the new part (``B`` rows).
    :param before: ``(B, K)`` the scans of the old part.
    :param loss: the bearing likelihood.
    :param old_states: ``(B, 4)``.
    :param new_states: ``(B, 4)``.
    """
    tau = old.tau_s
    position_x = np.where(before, old_states[:, 0:1], new_states[:, 0:1])
    velocity_x = np.where(before, old_states[:, 1:2], new_states[:, 1:2])
    position_y = np.where(before, old_states[:, 2:3], new_states[:, 2:3])
    velocity_y = np.where(before, old_states[:, 3:4], new_states[:, 3:4])
    x = position_x + velocity_x * tau - old.own_x  # relative_positions' arithmetic
    y = position_y + velocity_y * tau - old.own_y
    r = np.arctan2(y * old.sin_z - x * old.cos_z, x * old.sin_z + y * old.cos_z)
    u = r * old.inv_sigma
    rho, w = loss.rho_and_weight(u)
    hx, hy = bearing_gradients(x, y)
    out = []
    for part, states in ((old, old_states), (new, new_states)):
        normal, weighted, cost = weighted_sums(
            tau, w * part.present_information, hx, hy, r, rho * part.present
        )
        out.append(_with_priors(part, states, cost, -weighted, normal))
    return out[0], out[1]


def _with_priors(
    window: Window,
    states: FloatArray,
    cost: FloatArray,
    gradient: FloatArray,
    normal: FloatArray,
) -> Evaluation:
    """The bearings' cost, gradient and Gauss-Newton Hessian plus the window's priors'."""
    if window.range_prior is not None:
        c0, g0, h0 = range_prior_terms(window.range_prior, states)
        cost, gradient, normal = cost + c0, gradient + g0, normal + h0
    if window.prior is not None:
        dev = states - window.prior.mean
        info_dev = matvec(window.prior.information, dev)
        cost = cost + 0.5 * dot(dev, info_dev)
        gradient = gradient + info_dev
        normal = normal + window.prior.information
    if not np.isfinite(cost).all():  # (np.where only when it changes a number: it is slow)
        cost = np.where(np.isfinite(cost), cost, np.inf)
    return Evaluation(cost, gradient, normal)


def fisher_information(
    window: Window,
    information: float | FloatArray,
    states: FloatArray,
    prior: GaussianPrior | None,
    positions: tuple[FloatArray, FloatArray] | None = None,
) -> FloatArray:
    """Fisher information ``(B, 4, 4)`` of the window's bearings at ``states``: each present
    bearing ``information / sigma_k^2 H_k H_k^T``, plus the range prior and ``prior``.

    :param window: the window.
    :param information: the likelihood's information in units of ``1 / sigma^2``: one, or
        one per row ``(B, 1)``.
    :param states: ``(B, 4)``.
    :param prior: the Fisher side of the folded prior (or None).
    :param positions: :func:`relative_positions` at ``states`` when already computed.
    """
    x, y = relative_positions(window, states) if positions is None else positions
    total, _, _ = normal_equations(window, information * window.present_information, x, y)
    if window.range_prior is not None:
        total = total + range_prior_information(window.range_prior, states)
    if prior is not None:
        total = total + prior.information
    return total


def covariance_information(
    window: Window,
    loss: LikelihoodModel,
    states: FloatArray,
    prior: GaussianPrior | None,
    sandwich: bool,
) -> FloatArray:
    """:func:`fisher_information` at ``states`` with one bearing's information the
    sandwich's (:func:`sandwich_information`, ``sandwich``) or the loss's, the relative
    positions computed once for both.

    :param window: the window.
    :param loss: the bearing likelihood.
    :param states: ``(B, 4)``.
    :param prior: the Fisher side of the folded prior (or None).
    :param sandwich: whether the information is the sandwich's.
    """
    positions = relative_positions(window, states)
    information = (
        sandwich_information(window, loss, states, positions) if sandwich else loss.information()
    )
    return fisher_information(window, information, states, prior, positions)


SANDWICH_PRIOR_BEARINGS = 10.0
"""Pseudo-bearings at the model's moments that :func:`score_moments` starts from (a short
window's residuals alone would make a noisy covariance)."""


def score_moments(
    window: Window,
    loss: LikelihoodModel,
    states: FloatArray,
    parameters: float = 4.0,
    positions: tuple[FloatArray, FloatArray] | None = None,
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
    :param positions: :func:`relative_positions` at ``states`` when already computed.
    """
    x, y = relative_positions(window, states) if positions is None else positions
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


def sandwich_information(
    window: Window,
    loss: LikelihoodModel,
    states: FloatArray,
    positions: tuple[FloatArray, FloatArray] | None = None,
) -> FloatArray:
    """Per-row information of one bearing ``(B, 1)`` in units of ``1 / sigma^2`` that makes
    the inverse Fisher information the sandwich covariance ``A^-1 B A^-1`` of the
    M-estimate (Huber 1967): ``E[psi']^2 / E[psi^2]`` (:func:`score_moments`).

    :param window: the window.
    :param loss: the bearing likelihood.
    :param states: ``(B, 4)``.
    :param positions: :func:`relative_positions` at ``states`` when already computed.
    """
    slope, psi2 = score_moments(window, loss, states, positions=positions)
    return np.asarray(slope**2 / psi2)[:, None]

"""The two-leg model of the batch estimator (:mod:`~ppf_tma.core.filters.mle`): a target that
changed its velocity once in the window, the turn between its legs, the model's cost, and the
fold of the old leg into the new leg's priors when a change is accepted (the test and the
search that decide it: :mod:`~ppf_tma.core.filters.mle_legs`,
:mod:`~ppf_tma.core.filters.mle_leg_search`).

**The two-leg model.**  The unknown ``s = [X, VX, Y, VY]`` stays the state of the current
leg at ``t_ref``; before the change time ``t_c`` the target moved with velocity ``v + d``
(``d = [dx, dy]``, the velocity the target changed by, negated).  A bearing at
``t_k < t_c`` then sees the target at ``p + v tau_k + d (t_k - t_c)``, which is the
constant-velocity track of the *old-leg state* ``s_old = s + B d`` with
``B = [[-tau_c, 0], [1, 0], [0, -tau_c], [0, 1]]`` (``tau_c = t_c - t_ref``).  Every old
term (the bearings before ``t_c``, the range prior, the folded prior) is the
constant-velocity cost of :mod:`~ppf_tma.core.filters.mle_cost` at ``s_old``; the bearings
from ``t_c`` on are that cost at ``s``.  So the two-leg cost, its gradient and its
Gauss-Newton matrix are two evaluations of the one-leg cost (:func:`two_leg_evaluate`; each
scan's residual is computed once, at the state of its part: :func:`~ppf_tma.core.filters.\
mle_cost.evaluate_split`).

**The turn.**  A target does not change its velocity in no time: it turns at some rate
``omega`` from ``v_old`` to ``v`` over ``theta / omega`` seconds (``theta`` the angle
between them), and its arc cuts the corner where the two legs' lines meet.  With ``t_c`` the
turn's middle, the old leg's line lies at ``p_old(t) = p(t_c) + v_old (t - t_c) + delta``
with ``delta = -(v_old + v) (tan(theta / 2) - theta / 2) / omega`` (the arc's chord against
the two half-legs of the corner; equal speeds; of order ``|v| theta^3 / (12 omega)`` for a
small turn), so ``s_old = s + B d + E delta`` (``E`` puts a position offset into the state)
and the two-leg model takes ``omega`` = the tracker option ``leg_turn_rate_deg_s``
(:attr:`~ppf_tma.core.manoeuvre.LegOptions.turn_rate_deg_s`, default
:data:`~ppf_tma.core.manoeuvre.LEG_TURN_RATE_DEG_S` 0.5 deg/s; 0: the corner;
:func:`turn_offset`).
Measured on issue 19's study (+111 deg at 0.5 deg/s): the corner alone left the fold's junction
150 m off, every run biased (RMS 2.3-2.6x the bound, median NEES 16-50).  ``delta`` and its
first derivative vanish at ``d = 0``, so the score statistic of
:mod:`~ppf_tma.core.filters.mle_legs` is the same.

**The fold of the old leg.**  When a change is accepted, the old terms are folded at the
two-leg solution's ``s_old`` into a Gaussian on ``s_old`` (marginalisation, the Gauss-Newton
quadratic of the old terms as :meth:`~ppf_tma.core.filters.mle.MaximumLikelihoodFilter.\
_fold` does), which is marginalised onto the target's position at ``t_c``: the new leg starts
where the old one ended, at any velocity.  The new leg's prior is that position information
(``A^T Lambda A`` with ``A`` the position at ``t_c`` of the state at ``t_ref``) plus the
velocity prior of a new track (each component ``N(0, sigma_v^2)``, eq. 13).  That is the
cost side, which the estimates come from: it conditions on the fitted change time.

**The change time as a nuisance parameter (the covariance).**  The Fisher side of the new
leg's prior, which only the covariance uses, does not condition on ``t_c``: the change time is
estimated, and a covariance that takes it as known is overconfident after every leg change
(issue 19's study: median NEES 10.5 on its turning cells).  The two-leg model's parameters
are ``theta = [s, d, tau_c]``; the old terms see ``s_old = s + B(tau_c) d``, so with
``Lambda`` the old terms' Fisher information on ``s_old`` and
``C = ds_old / d[d, tau_c] = [B, e]``, ``e = dB/dtau_c d = [-d_x, 0, -d_y, 0]``, the
information of ``theta`` is (the new bearings ``N_new`` see ``s`` only)

``J(theta) = [[N_new + Lambda, Lambda C], [C^T Lambda, C^T Lambda C]]``,          (J)

the Fisher information of non-random parameters (Van Trees, *Detection, Estimation and
Modulation Theory* I, section 2.4; :mod:`~ppf_tma.core.crlb_manoeuvre` bounds the truth with
the turn's start unknown the same way).  The covariance of ``s`` is the ``s`` block of
``J^-1``, the inverse of the Schur complement ``N_new + Lambda - Lambda C (C^T Lambda C)^-1
C^T Lambda``.  ``C`` has rank 3, so the old leg's share is the rank-one
``a a^T / (a^T Lambda^-1 a)`` with ``a`` orthogonal to ``C``'s columns:
``a^T s = d_y p_x(t_c) - d_x p_y(t_c)``, the position at the change across the velocity
change (:func:`junction_direction`, :func:`junction_information`).  Along ``d`` a later
change slides the junction along the old track and the old leg tells nothing; with ``t_c``
known it told both components.  The Fisher side of the new leg is this plus the new track's
velocity prior; it is moved and aged with the window like every prior (in information form:
it is singular).

"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace

import numpy as np

from ppf_tma.core.arrays import BoolArray, FloatArray, IndexArray
from ppf_tma.core.filters.mle_cost import (
    Evaluation,
    GaussianPrior,
    Window,
    evaluate,
    evaluate_split,
    fisher_information,
    matvec,
    take_cached,
)
from ppf_tma.core.filters.mle_solver import spd_inverse, spd_solve
from ppf_tma.core.noise import LikelihoodModel


def change_matrix(tau_c: FloatArray) -> FloatArray:
    """``B`` ``(..., 4, 2)``: the old-leg state is ``s + B d`` (module doc).

    :param tau_c: change times minus ``t_ref`` ``(...)``.
    """
    b = np.zeros((*np.shape(tau_c), 4, 2))
    b[..., 0, 0] = b[..., 2, 1] = -np.asarray(tau_c)
    b[..., 1, 0] = b[..., 3, 1] = 1.0
    return b


def position_matrix(tau_c: FloatArray) -> FloatArray:
    """``A`` ``(..., 2, 4)``: the position at ``t_c`` of the state at ``t_ref``.

    :param tau_c: change times minus ``t_ref`` ``(...)``.
    """
    a = np.zeros((*np.shape(tau_c), 2, 4))
    a[..., 0, 0] = a[..., 1, 2] = 1.0
    a[..., 0, 1] = a[..., 1, 3] = np.asarray(tau_c)
    return a


# -- the two-leg fit ------------------------------------------------------------------------


@dataclass(frozen=True)
class TwoLegWindow:
    """The two-leg cost's view of a window: its old terms and its new bearings.

    :param old: the bearings before each row's change (present masked), the range prior and the
        folded prior.
    :param new: the bearings from the change on (present masked), no prior.
    :param tau_c: each row's change time minus ``t_ref`` ``(B,)``.
    :param before: ``(B, K)`` each row's scans before its change (the old part's).
    :param turn_rate_rad_s: the turn rate between the legs (:func:`turn_offset`).
    """

    old: Window
    new: Window
    tau_c: FloatArray
    before: BoolArray
    turn_rate_rad_s: float = 0.0

    @property
    def rows(self) -> int:
        """``B``."""
        return self.old.rows

    @property
    def scans(self) -> int:
        """Scans of each of the two evaluations (the work of one is twice this)."""
        return 2 * self.old.scans

    @functools.cached_property
    def change_jacobian(self) -> FloatArray:
        """``[I, B]`` ``(B, 4, 6)``: the Jacobian of ``s + B d`` in ``[s, d]`` (the old-leg
        state without the turn's offset; :func:`change_matrix`)."""
        jac = np.empty((self.rows, 4, 6))
        jac[:, :, :4] = np.eye(4)
        jac[:, :, 4:] = change_matrix(self.tau_c)
        return jac

    def take(self, rows: IndexArray) -> TwoLegWindow:
        """The given rows (the new part shares the old part's bearings and ownship: one
        copy of them; the cached :attr:`change_jacobian` its rows)."""
        old, new = self.old.take(rows), self.new
        out = TwoLegWindow(
            old,
            replace(
                old,
                present=new.present[rows],
                range_prior=None if new.range_prior is None else new.range_prior.take(rows),
                prior=None if new.prior is None else new.prior.take(rows),
            ),
            self.tau_c[rows],
            self.before[rows],
            self.turn_rate_rad_s,
        )
        take_cached(self, out, rows, "change_jacobian")
        return out


def velocity_prior(rows: int, velocity_sigma_mps: float) -> GaussianPrior:
    """The velocity prior of a new leg (eq. 13's: each component ``N(0, sigma_v^2)``, the
    position free) as a Gaussian on ``s`` ``(rows,)``.

    :param rows: ``B``.
    :param velocity_sigma_mps: ``sigma_v``.
    """
    info = np.zeros((rows, 4, 4))
    info[:, 1, 1] = info[:, 3, 3] = 1.0 / velocity_sigma_mps**2
    return GaussianPrior(np.zeros((rows, 4)), info)


def split_window(
    window: Window, change: IndexArray, velocity_sigma_mps: float, turn_rate_rad_s: float = 0.0
) -> TwoLegWindow:
    """The two-leg view of a window with each row's change at scan ``change[b]``; the new
    leg's velocity has the prior of a new track (:func:`velocity_prior`: without it, a
    new leg of a few bearings leaves its velocity along the line of sight free).

    :param window: the one-leg window (``B`` rows).
    :param change: ``(B,)`` scan indices.
    :param velocity_sigma_mps: the prior's velocity sigma per component.
    :param turn_rate_rad_s: the turn rate of the manoeuvre between the legs (0: a change in
        no time, :func:`turn_offset`).
    """
    before = np.arange(window.scans)[None, :] < change[:, None]
    old = replace(window, present=np.where(before, window.present, 0.0))
    new = replace(
        window,
        present=np.where(before, 0.0, window.present),
        range_prior=None,
        prior=velocity_prior(window.rows, velocity_sigma_mps),
    )
    return TwoLegWindow(old, new, window.tau_s[change], before, turn_rate_rad_s)


MAX_TURN_RAD = math.radians(160.0)
"""The largest course change :func:`turn_offset` takes (its offset grows without bound towards
a reversal)."""


def turn_offset(
    velocity: FloatArray, change_velocity: FloatArray, rate_rad_s: float
) -> FloatArray:
    """``delta`` ``(B, 2)``: where the old leg's line lies, beyond the corner model, when the
    target turned from ``v_old = v + d`` to ``v`` at the constant rate ``omega`` (module doc,
    *the turn*): ``-(v_old + v) (tan(theta / 2) - theta / 2) / omega``, ``theta`` the angle
    between the two velocities; 0 when ``omega`` is 0 (a change in no time).

    :param velocity: ``v`` ``(B, 2)``, the new leg's ``[VX, VY]``.
    :param change_velocity: ``d`` ``(B, 2)``.
    :param rate_rad_s: ``omega`` (0: none).
    """
    if rate_rad_s <= 0.0:
        return np.zeros_like(velocity)
    old = velocity + change_velocity
    cross = old[:, 0] * velocity[:, 1] - old[:, 1] * velocity[:, 0]
    dot = np.add.reduce(old * velocity, axis=1)
    theta = np.minimum(np.arctan2(np.abs(cross), dot), MAX_TURN_RAD)
    shape = np.tan(0.5 * theta) - 0.5 * theta
    return np.asarray(-(old + velocity) * (shape / rate_rad_s)[:, None])


_TOTAL_JACOBIAN = np.array([[2.0, 0.0, 1.0, 0.0], [0.0, 2.0, 0.0, 1.0]])
"""``d (v_old + v) / d[VX, VY, dx, dy]`` (``v_old + v = 2 v + d``)."""


def _turn_jacobian(
    velocity: FloatArray, change_velocity: FloatArray, rate_rad_s: float
) -> FloatArray:
    """``d delta / d[VX, VY, dx, dy]`` ``(2, 4, B)`` (``delta``'s component, the unknown, the
    row) of :func:`turn_offset`: with ``c = d_x v_y - d_y v_x`` and ``p = |v|^2 + d . v`` (the
    cross and dot products of ``v_old`` and ``v``), ``theta = atan2(|c|, p)`` and
    ``g' = tan^2(theta / 2) / 2``."""
    # the arithmetic per row on contiguous (k, B) arrays (numpy's loops over the columns of
    # a (B, 4) array cost more than the numbers)
    vx, vy = np.ascontiguousarray(velocity.T)
    dx, dy = np.ascontiguousarray(change_velocity.T)
    # (and each number made once: on a few rows the numpy calls are the cost)
    c = dx * vy - dy * vx
    p = vx * vx + vy * vy + dx * vx + dy * vy
    size = np.abs(c)
    theta = np.arctan2(size, p)
    clipped = theta >= MAX_TURN_RAD
    theta = np.minimum(theta, MAX_TURN_RAD)
    half = 0.5 * theta
    tan = np.tan(half)
    g = tan - half
    dg = 0.5 * tan**2
    dc = np.array([-dy, dx, vy, -vx])  # d c / d[VX, VY, dx, dy]
    dp = np.array([2.0 * vx + dx, 2.0 * vy + dy, vx, vy])
    norm = c * c + p * p
    positive = norm > 0.0
    safe = norm if positive.all() else np.where(positive, norm, 1.0)
    dtheta = (p * np.sign(c) * dc - size * dp) / safe
    flat = clipped | (norm <= 0.0)
    if flat.any():
        dtheta[:, flat] = 0.0
    total = dp[:2]  # v_old + v = 2 v + d, dp's first two rows
    jac = _TOTAL_JACOBIAN[:, :, None] * g + total[:, None, :] * (dg * dtheta)[None, :, :]
    return np.asarray(-jac / rate_rad_s)


def _old_jacobian(window: TwoLegWindow, states: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``s_old`` ``(B, 4)`` of ``[s, d]`` and its Jacobian ``(B, 4, 6)``."""
    jac = window.change_jacobian.copy()
    s, d = states[:, :4], states[:, 4:]
    v = s[:, 1::2]
    s_old = s + matvec(jac[:, :, 4:], d)
    rate = window.turn_rate_rad_s
    if rate > 0.0:
        delta = turn_offset(v, d, rate)
        s_old[:, 0::2] += delta
        # the positions' rows, the columns of [VX, VY] and of [dx, dy]
        turn = _turn_jacobian(v, d, rate).transpose(2, 0, 1)
        jac[:, 0::2, 1:4:2] += turn[:, :, :2]
        jac[:, 0::2, 4:] += turn[:, :, 2:]
    return s_old, jac


def two_leg_evaluate(
    window: TwoLegWindow, loss: LikelihoodModel, states: FloatArray
) -> Evaluation:
    """Cost, gradient and Gauss-Newton matrix of the two-leg model at ``[s, d]`` ``(B, 6)``
    (module doc): ``C_old(s + B d + E delta) + C_new(s)``.

    :param window: the two-leg window.
    :param loss: the bearing likelihood.
    :param states: ``(B, 6)``.
    """
    s = states[:, :4]
    s_old, jac = _old_jacobian(window, states)
    ev_old, ev_new = evaluate_split(window.old, window.new, window.before, loss, s_old, s)
    jt = np.swapaxes(jac, -1, -2)
    gradient = np.einsum("bji,bj->bi", jac, ev_old.gradient)
    gradient[:, :4] += ev_new.gradient
    normal = jt @ ev_old.normal @ jac
    normal[:, :4, :4] += ev_new.normal
    normal = 0.5 * (normal + np.swapaxes(normal, -1, -2))
    return Evaluation(ev_old.cost + ev_new.cost, gradient, normal)


def old_states(window: TwoLegWindow, solution: FloatArray) -> FloatArray:
    """``s_old = s + B d (+ E delta)`` of two-leg solutions ``(B, 6)``."""
    return _old_jacobian(window, solution)[0]


# -- the fold of the old leg ----------------------------------------------------------------


@dataclass(frozen=True)
class NewLeg:
    """The priors a new leg starts from.

    :param prior: the cost side (mean and the old leg's IRLS-weighted information).
    :param fisher: the Fisher side (the old leg's expected information; for the covariance).
    :param ok: ``(B,)`` whether the fold gave finite, positive definite priors.
    """

    prior: GaussianPrior
    fisher: GaussianPrior
    ok: BoolArray


def _position_prior(
    mean: FloatArray, information: FloatArray, a: FloatArray, velocity_information: float
) -> tuple[FloatArray, FloatArray, BoolArray]:
    """The Gaussian ``(mean, information)`` on ``s_old`` marginalised onto ``A s_old``, then
    written on ``s`` (``A s`` is the same position) with the velocity prior added: mean and
    information ``(B, 4)``, ``(B, 4, 4)`` and whether each is positive definite."""
    cov, ok = spd_inverse(information)
    at = np.swapaxes(a, -1, -2)
    pos_cov = a @ cov @ at  # (B, 2, 2)
    pos_info, ok_pos = spd_inverse(pos_cov)
    lam = at @ pos_info @ a
    lam[:, 1, 1] += velocity_information
    lam[:, 3, 3] += velocity_information
    lam = 0.5 * (lam + np.swapaxes(lam, -1, -2))
    rhs = matvec(at @ pos_info, matvec(a, mean))  # A^T Lambda mu (velocity prior mean 0)
    new_mean, solved = spd_solve(lam, rhs)
    return new_mean, lam, ok & ok_pos & solved


def junction_direction(tau_c: FloatArray, change_velocity: FloatArray) -> FloatArray:
    """``a`` ``(B, 4)``: the one direction of ``s`` the old leg informs when the change time
    is unknown (module doc, *the change time as a nuisance parameter*): ``a^T C = 0`` for
    ``C = [B, dB d / dtau_c]``, i.e. ``a^T s = d_y p_x(t_c) - d_x p_y(t_c)``, the position
    at the change across the velocity change ``d``.

    :param tau_c: change times minus ``t_ref`` ``(B,)``.
    :param change_velocity: ``d`` ``(B, 2)`` of the two-leg solutions.
    """
    tau = np.asarray(tau_c)
    dx, dy = change_velocity[:, 0], change_velocity[:, 1]
    return np.stack([dy, tau * dy, -dx, -tau * dx], axis=-1)


def junction_information(
    information: FloatArray, direction: FloatArray, velocity_information: float
) -> tuple[FloatArray, BoolArray]:
    """The old leg's Fisher information on ``s_old`` ``(B, 4, 4)`` with ``d`` and the change
    time marginalised, as information on ``s`` (module doc): ``a a^T / (a^T Lambda^-1 a)``
    (the old leg's share of the Schur complement of eq. (J) there), plus the velocity prior
    of a new track.

    :param information: ``Lambda`` ``(B, 4, 4)``.
    :param direction: ``a`` ``(B, 4)`` (:func:`junction_direction`).
    :param velocity_information: ``1 / sigma_v^2``.
    :returns: the information on ``s`` and whether it could be formed.
    """
    cov, ok = spd_inverse(information)
    var = np.add.reduce(direction * matvec(cov, direction), axis=-1)
    good = ok & np.isfinite(var) & (var > 0.0)
    scale = np.where(good, 1.0 / np.where(good, var, 1.0), 0.0)
    lam = direction[:, :, None] * direction[:, None, :] * scale[:, None, None]
    lam[:, 1, 1] += velocity_information
    lam[:, 3, 3] += velocity_information
    return lam, good


def fold_old_leg(
    window: TwoLegWindow,
    loss: LikelihoodModel,
    information: float,
    solution: FloatArray,
    fisher_prior: GaussianPrior | None,
    velocity_sigma_mps: float,
) -> NewLeg:
    """The new leg's priors from the old terms folded at the two-leg solutions' ``s_old``
    (module doc): the cost side conditioned on the fitted change time (the position at it),
    the Fisher side with the change time a nuisance parameter (:func:`junction_information`).

    :param window: the two-leg window of the accepted changes.
    :param loss: the bearing likelihood.
    :param information: the loss's expected information in units of ``1 / sigma^2``.
    :param solution: the two-leg solutions ``[s, d]`` ``(B, 6)``.
    :param fisher_prior: the Fisher side of the window's folded prior (those rows) or None.
    :param velocity_sigma_mps: the prior's velocity sigma per component.
    """
    s_old = old_states(window, solution)
    terms = evaluate(window.old, loss, s_old)
    step, solved = spd_solve(terms.normal, terms.gradient)
    mean_old = s_old - step
    # the new leg's position at t_c is the old line's there less the turn's offset
    delta = turn_offset(solution[:, [1, 3]], solution[:, 4:], window.turn_rate_rad_s)
    mean_old[:, [0, 2]] -= delta
    a = position_matrix(window.tau_c)
    v_info = 1.0 / velocity_sigma_mps**2
    mean, info, ok = _position_prior(mean_old, terms.normal, a, v_info)
    fisher_old = fisher_information(window.old, information, s_old, fisher_prior)
    direction = junction_direction(window.tau_c, solution[:, 4:])
    fisher, ok_f = junction_information(fisher_old, direction, v_info)
    good = solved & ok & ok_f & np.isfinite(terms.cost) & np.isfinite(mean).all(axis=1)
    return NewLeg(GaussianPrior(mean, info), GaussianPrior(mean, fisher), good)

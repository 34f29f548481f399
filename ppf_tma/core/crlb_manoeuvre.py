"""The Cramér-Rao bound of a manoeuvring target whose manoeuvres are unknown parameters.

A target that turns is deterministic given ``theta``: its state at ``t = 0`` and, per turn,
the start time and the new leg's course and speed (:mod:`ppf_tma.core.path_jacobian`; the
turn's duration is its known shape, and a leg change in no time the limit of a short turn).
The bearings ``z_k = h(p(t_k; theta) - o_k) + w_k`` then carry the Fisher information

    ``J = [P_1^-1  0; 0  0] + J_z sum_{k >= 1} H_k^T H_k``,  ``H_k = dh/dp (t_k) dp(t_k)/d theta``

(the Cramér-Rao bound of non-random parameters: Van Trees, *Detection, Estimation and
Modulation Theory*, part I, section 2.4), with ``P_1`` the prior on
the first scan's state built from its bearing exactly as for a constant-velocity target (the
first bearing is counted through it, not again) and ``J_z`` the information of one scan about
its bearing (:mod:`ppf_tma.core.fisher`).  The bound on the position at ``t_k`` is the delta
method's ``G_k J^-1 G_k^T`` with ``G_k = dp(t_k)/d theta``.

Scan ``k``'s bound uses the bearings up to ``t_k`` only.  A turn that has not ended by
``t_k``, or has fewer bearings after its start than it has parameters, is not yet estimable
from them: scan ``k`` takes it as known (its columns are left out), which can only lower the
bound (``[J^-1]_AA >= (J_AA)^-1``), so the figure stays a lower bound, and the turn's
parameters enter from the first scan that can tell them.  Without turns this is the batch form
of the constant-velocity bound of :mod:`ppf_tma.core.crlb` (equal to it within rounding; the
recursion is what that module computes for such a target).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ppf_tma.core.arrays import FloatArray
from ppf_tma.core.path_jacobian import PER_TURN, position_jacobian
from ppf_tma.core.paths import Path


def bearing_gradient(relative_positions: npt.ArrayLike) -> FloatArray:
    """``dh / d[east, north] = [north, -east] / r^2`` of ``h = atan2(east, north)``.

    :param relative_positions: ``(K, 2)`` east and north of the target from the ownship.
    :returns: ``(K, 2)``.
    """
    rel = np.asarray(relative_positions, dtype=np.float64)
    r2 = rel[:, 0] ** 2 + rel[:, 1] ** 2
    return np.stack([rel[:, 1] / r2, -rel[:, 0] / r2], axis=-1)


def bearing_parameter_jacobian(
    target: Path, times_s: npt.ArrayLike, ownship_states: npt.ArrayLike
) -> FloatArray:
    """``H_k = dh_k / d theta`` of every scan (the module doc).

    :param target: the target's path (the truth).
    :param times_s: scan times ``(K,)``.
    :param ownship_states: ownship states ``(K, 4)`` at those times.
    :returns: ``(K, 4 + 3 M)``.
    """
    t = np.asarray(times_s, dtype=np.float64)
    own = np.asarray(ownship_states, dtype=np.float64)
    rel = target.state(t) - own
    grad = bearing_gradient(rel[:, [0, 2]])
    return np.einsum("ki,kij->kj", grad, position_jacobian(target, t))


def estimable_turns(target: Path, times_s: npt.ArrayLike, k: int) -> list[int]:
    """The turns whose parameters scan *k*'s bound leaves unknown: ended by ``t_k``, with at
    least as many bearings in ``(start_s, t_k]`` as parameters (the module doc).

    :param target: the target's path.
    :param times_s: scan times ``(K,)``.
    :param k: the scan.
    """
    t = np.asarray(times_s, dtype=np.float64)
    out = []
    for j, turn in enumerate(target.turns):
        after = int(np.count_nonzero(t[: k + 1] > turn.start_s))
        if t[k] >= turn.end_s and after >= len(PER_TURN):
            out.append(j)
    return out


def columns(turns: list[int]) -> list[int]:
    """The parameter columns of the initial state and of the given turns."""
    out = [0, 1, 2, 3]
    for j in turns:
        out += [4 + len(PER_TURN) * j + i for i in range(len(PER_TURN))]
    return out


def manoeuvre_bound(
    target: Path,
    times_s: npt.ArrayLike,
    ownship_states: npt.ArrayLike,
    prior_information: npt.ArrayLike,
    scan_information: float | npt.ArrayLike,
) -> FloatArray:
    """RMS position bound per scan of a target whose turns are unknown parameters.

    :param target: the target's path (the truth; turns optional).
    :param times_s: scan times ``(K,)``.
    :param ownship_states: ownship states ``(K, 4)`` at those times.
    :param prior_information: ``P_1^-1`` ``(4, 4)`` of the state at the first scan.
    :param scan_information: ``J_z``, the information of one scan about its bearing, rad^-2,
        or one per scan ``(K,)`` (a towed array's: :func:`ppf_tma.core.crlb.conical_bound`).
    :returns: ``(K,)`` metres.
    """
    t = np.asarray(times_s, dtype=np.float64)
    per_scan = np.broadcast_to(np.asarray(scan_information, dtype=np.float64), t.shape)
    jac = bearing_parameter_jacobian(target, t, ownship_states)
    positions = position_jacobian(target, t)
    n = jac.shape[1]
    info = np.zeros((t.shape[0], n, n))
    info[:, :4, :4] = np.asarray(prior_information, dtype=np.float64)
    terms = per_scan[1:, None, None] * np.einsum("ki,kj->kij", jac[1:], jac[1:])
    info[1:] += np.cumsum(terms, axis=0)
    out = np.empty(t.shape[0])
    for k in range(t.shape[0]):
        turns = estimable_turns(target, t, k)
        while True:
            cols = columns(turns)
            block = info[k][np.ix_(cols, cols)]
            grad = positions[k][:, cols]
            try:
                chol = np.linalg.cholesky(block)
            except np.linalg.LinAlgError:
                if not turns:
                    raise
                turns = turns[:-1]  # not estimable yet after all: known at this scan
                continue
            half = np.linalg.solve(chol, grad.T)
            out[k] = float(np.sqrt(np.sum(half * half)))
            break
    return out

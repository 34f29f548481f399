"""Cramér-Rao lower bound of bearings-only TMA: the bound of the truth that made the bearings.

Three truths, three bounds (:func:`truth_bound` chooses):

* **Constant velocity** (no turns, no process noise): Tichavský's recursion (``pfbook``)
  ``J_1 = P_1^-1``, ``J_{k+1} = F^-T J_k F^-1 + H^T R^-1 H`` with the bearing Jacobian
  ``H = [y / r^2, 0, -x / r^2, 0]`` on the true relative state.
* **A target that turns** (no process noise): the bound with every turn's start time and new
  leg as unknown parameters (:mod:`ppf_tma.core.crlb_manoeuvre`), equal to the recursion's
  within rounding when there is no turn.
* **Process noise in the truth** (nearly constant velocity, ``q > 0``, about a path that may
  turn): the posterior CRLB of Tichavský, Muravchik and Nehorai (1998, eq. 21-22 with
  eq. 34-35 for a linear Gaussian motion), ``J_{k+1} = (Q + F J_k^-1 F^T)^-1 +
  E[H^T R^-1 H]``, where the expectation is over the truth's trajectories: the mean of
  ``H H^T`` over :data:`PCRLB_TRUTHS` trajectories drawn from the truth's own model with the
  fixed seed :data:`PCRLB_SEED` (so a scenario's bound is one number), not ``H`` on the
  noise-free path.  A turn is then the motion's known input (the posterior bound does not
  take its time as unknown).

``R^-1`` is the information of one scan about its bearing: ``1 / sigma^2`` (Gaussian), or that
of the noise that made the data (:func:`noise_bound`, :mod:`ppf_tma.core.fisher`).
"""

from __future__ import annotations

import functools

import numpy as np
import numpy.typing as npt

from ppf_tma.core.arrays import FloatArray
from ppf_tma.core.conical import array_axes, cone_angle, information_fraction
from ppf_tma.core.crlb_manoeuvre import manoeuvre_bound
from ppf_tma.core.filters.config import PriorConfig
from ppf_tma.core.filters.moments import prior_moments
from ppf_tma.core.fisher import scan_information
from ppf_tma.core.models import BearingNoise, bearing_of, process_noise_cov, transition_matrix
from ppf_tma.core.scenario import Scenario, ncv_deviations

PCRLB_TRUTHS = 2000
"""Truth trajectories the posterior bound's ``E[H^T H]`` is averaged over."""
PCRLB_SEED = 19_980_501
"""Seed of those trajectories (fixed: the bound of a scenario does not change from call to
call)."""


def bearing_jacobian(relative_state: npt.ArrayLike) -> FloatArray:
    """Jacobian ``dh/dx = [y / r^2, 0, -x / r^2, 0]`` of ``h = atan2(x, y)``.

    :param relative_state: ``(..., 4)``.
    :returns: ``(..., 4)``.
    """
    s = np.asarray(relative_state, dtype=np.float64)
    r2 = s[..., 0] ** 2 + s[..., 2] ** 2
    zero = np.zeros_like(r2)
    return np.stack([s[..., 2] / r2, zero, -s[..., 0] / r2, zero], axis=-1)


def information_matrices(
    times_s: npt.ArrayLike,
    relative_states: npt.ArrayLike,
    ownship_velocity0: npt.ArrayLike,
    noise: BearingNoise,
    prior: PriorConfig,
    truth_process_noise: float = 0.0,
    student_t_information: bool = False,
    scan_information: float | None = None,
    expected_outer: npt.ArrayLike | None = None,
) -> FloatArray:
    """Fisher information matrices ``J_k`` along the truth.

    :param times_s: scan times ``(K,)``.
    :param relative_states: true relative states ``(K, 4)``.
    :param ownship_velocity0: ownship velocity ``[vx, vy]`` at the first scan (for ``P_1``).
    :param noise: the noise that generated the data (its ``sigma``).
    :param prior: the prior used to build ``P_1`` from the noise-free first bearing.
    :param truth_process_noise: ``q`` of the truth (0: deterministic truth, ``Q = 0``).
    :param student_t_information: use the Student-t Fisher information
        ``(nu + 1) / ((nu + 3) sigma^2)`` instead of ``1 / sigma^2``.
    :param scan_information: the information of one scan about its bearing, rad^-2, instead
        of either (:func:`ppf_tma.core.fisher.scan_information`: the noise's own, missed
        scans included).
    :param expected_outer: ``E[H_k H_k^T]`` ``(K, 4, 4)`` over the truth's trajectories
        (the posterior bound's measurement term) instead of ``H_k H_k^T`` on
        *relative_states*, which then give only the first bearing (for ``P_1``).
    :returns: ``(K, 4, 4)``.
    """
    t = np.asarray(times_s, dtype=np.float64)
    x = np.asarray(relative_states, dtype=np.float64)
    vel = np.asarray(ownship_velocity0, dtype=np.float64).reshape(1, 2)
    info = noise.fisher_information() if student_t_information else 1.0 / noise.sigma_rad**2
    if scan_information is not None:
        info = scan_information
    _, p1 = prior_moments(bearing_of(x[:1]), vel, prior)
    jac = bearing_jacobian(x)
    outer = (
        np.einsum("ki,kj->kij", jac, jac)
        if expected_outer is None
        else np.asarray(expected_outer, dtype=np.float64)
    )
    out = np.empty((t.shape[0], 4, 4))
    out[0] = np.linalg.inv(p1[0])
    for k in range(1, t.shape[0]):
        dt = float(t[k] - t[k - 1])
        f = transition_matrix(dt)
        if truth_process_noise > 0.0:
            pred = process_noise_cov(dt, truth_process_noise) + f @ np.linalg.solve(
                out[k - 1], f.T
            )
            out[k] = np.linalg.inv(pred)
        else:
            f_inv = np.linalg.inv(f)
            out[k] = f_inv.T @ out[k - 1] @ f_inv
        out[k] += info * outer[k]
    return out


def position_bound(information: npt.ArrayLike) -> FloatArray:
    """RMS position bound ``sqrt(J^-1[0, 0] + J^-1[2, 2])`` per scan.

    :param information: ``(K, 4, 4)`` Fisher information matrices.
    :returns: ``(K,)`` metres.
    """
    cov = np.linalg.inv(np.asarray(information, dtype=np.float64))
    return np.sqrt(cov[:, 0, 0] + cov[:, 2, 2])


def scenario_bound(
    scenario: Scenario, nu: float = np.inf, student_t_information: bool = False
) -> FloatArray:
    """RMS position CRLB per scan of a :class:`~ppf_tma.core.scenario.Scenario`.

    The bound is that of the truth that generated the data (:func:`truth_bound`) under
    Gaussian ``sigma`` (or the Student-t information on request).

    :param scenario: the scenario.
    :param nu: degrees of freedom of the data's noise (only with ``student_t_information``).
    :param student_t_information: use the Student-t Fisher information
        ``(nu + 1) / ((nu + 3) sigma^2)`` instead of ``1 / sigma^2``.
    """
    if not isinstance(scenario, Scenario):
        raise TypeError("scenario must be a Scenario")
    noise = scenario.noise(nu)
    info = noise.fisher_information() if student_t_information else 1.0 / noise.sigma_rad**2
    return truth_bound(scenario, info)


def noise_bound(scenario: Scenario, noise: BearingNoise) -> FloatArray:
    """RMS position CRLB per scan of the noise that made the bearings (the right bound).

    Each scan after the first adds ``P_D J H^T H`` with ``J`` the information of one bearing
    under *noise* (Gaussian, Student-t or contaminated: :mod:`ppf_tma.core.fisher`) and
    ``P_D`` its detection probability; the first scan is the prior ``P_1`` (it always has a
    bearing).  A Gaussian noise without missed scans gives :func:`scenario_bound` number for
    number.

    :param scenario: the scenario (trajectories, prior, ``Q`` of the truth).
    :param noise: the bearing noise of the data.
    """
    if not isinstance(scenario, Scenario):
        raise TypeError("scenario must be a Scenario")
    return truth_bound(scenario, scan_information(noise))


def truth_bound(scenario: Scenario, info: float) -> FloatArray:
    """RMS position bound per scan of the scenario's truth (the module doc's three cases).

    :param scenario: the scenario.
    :param info: the information of one scan about its bearing, rad^-2.
    :returns: ``(K,)`` metres (a fresh array).
    """
    return _truth_bound(scenario, float(info)).copy()


@functools.lru_cache(maxsize=256)
def _truth_bound(scenario: Scenario, info: float) -> FloatArray:
    return _weighted_bound(scenario, info, None)


def conical_bound(scenario: Scenario, noise: BearingNoise) -> FloatArray:
    """RMS position bound per scan of a towed array's bearings with the side known: the
    bound of :func:`truth_bound` with each scan's information ``J sin(theta_k)^2``, the cone
    angle ``theta_k`` of the truth's path about the ownship's heading
    (:func:`~ppf_tma.core.conical.information_fraction`: the array measures the direction
    cosine).  The best any estimator can do with the array once its ambiguity is resolved.

    :param scenario: the scenario (trajectories, prior, ``Q`` of the truth).
    :param noise: the bearing noise of the data (its sigma the broadside one).
    :returns: ``(K,)`` metres (a fresh array).
    """
    return _conical_bound(scenario, float(scan_information(noise))).copy()


@functools.lru_cache(maxsize=256)
def _conical_bound(scenario: Scenario, info: float) -> FloatArray:
    own = scenario.ownship.state(scenario.scan_times)
    rel = scenario.target.state(scenario.scan_times) - own
    return _weighted_bound(
        scenario, info, information_fraction(cone_angle(bearing_of(rel), array_axes(own)))
    )


def _weighted_bound(scenario: Scenario, info: float, weights: FloatArray | None) -> FloatArray:
    """The bound of the scenario's truth (the module doc's three cases) with scan ``k``'s
    information ``info`` times ``weights[k]`` (None: ``info`` at every scan).

    :param scenario: the scenario.
    :param info: the information of one scan about its bearing, rad^-2.
    :param weights: ``(K,)`` each scan's fraction of it (a towed array's ``sin^2`` of the
        cone angle), or None.
    :returns: ``(K,)`` metres (the cached array: callers copy it).
    """
    times = scenario.scan_times
    own = scenario.ownship.state(times)
    rel = scenario.target.state(times) - own
    if scenario.truth_process_noise <= 0.0 and scenario.target.turns:
        _, p1 = prior_moments(bearing_of(rel[:1]), own[:1, [1, 3]], scenario.prior)
        scan_info = info if weights is None else info * weights
        return manoeuvre_bound(scenario.target, times, own, np.linalg.inv(p1[0]), scan_info)
    outer = None
    if scenario.truth_process_noise > 0.0:
        outer = expected_jacobian_outer(scenario)
    if weights is not None:
        if outer is None:
            jac = bearing_jacobian(rel)
            outer = np.einsum("ki,kj->kij", jac, jac)
        outer = outer * weights[:, None, None]
    matrices = information_matrices(
        times,
        rel,
        own[0, [1, 3]],
        scenario.noise(),
        scenario.prior,
        scenario.truth_process_noise,
        scan_information=info,
        expected_outer=outer,
    )
    return position_bound(matrices)


def expected_jacobian_outer(scenario: Scenario, samples: int = PCRLB_TRUTHS) -> FloatArray:
    """``E[H_k H_k^T]`` per scan over the truth's nearly-constant-velocity trajectories.

    The mean over *samples* trajectories about the target's path
    (:func:`~ppf_tma.core.scenario.ncv_deviations`, generator seeded with
    :data:`PCRLB_SEED`), each from the path's state at the first scan.

    :param scenario: the scenario (``truth_process_noise > 0``).
    :param samples: trajectories.
    :returns: ``(K, 4, 4)``.
    """
    times = scenario.scan_times
    rng = np.random.default_rng(PCRLB_SEED)
    deviations = ncv_deviations(times, scenario.truth_process_noise, rng, samples)
    rel = scenario.target.state(times) - scenario.ownship.state(times) + deviations
    jac = bearing_jacobian(rel)
    return np.einsum("ski,skj->kij", jac, jac) / samples

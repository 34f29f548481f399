"""Cramér-Rao lower bound of bearings-only TMA (Tichavsky's recursion, ``pfbook``).

``J_1 = P_1^-1`` and ``J_{k+1} = (Q + F J_k^-1 F^T)^-1 + H^T R^-1 H`` with the bearing
Jacobian ``H = [y / r^2, 0, -x / r^2, 0]`` on the true relative state.  When the truth has no
process noise, ``Q = 0`` and the recursion is ``J_{k+1} = F^-T J_k F^-1 + H^T R^-1 H``.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ppf_tma.core.filters.config import PriorConfig
from ppf_tma.core.filters.moments import prior_moments
from ppf_tma.core.fisher import scan_information
from ppf_tma.core.models import BearingNoise, bearing_of, process_noise_cov, transition_matrix
from ppf_tma.core.scenario import Scenario

FloatArray = npt.NDArray[np.float64]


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
        out[k] += info * np.outer(jac[k], jac[k])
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

    The bound is that of the model that generated the data: Gaussian ``sigma`` (or the
    Student-t information on request), ``Q`` of the truth.  With truth process noise, ``H`` is
    evaluated on the noise-free trajectory.

    :param scenario: the scenario.
    :param nu: degrees of freedom of the data's noise (only with ``student_t_information``).
    :param student_t_information: see :func:`information_matrices`.
    """
    if not isinstance(scenario, Scenario):
        raise TypeError("scenario must be a Scenario")
    times = scenario.scan_times
    rel = scenario.target.state(times) - scenario.ownship.state(times)
    own0 = scenario.ownship.state(times[:1])[0]
    info = information_matrices(
        times,
        rel,
        own0[[1, 3]],
        scenario.noise(nu),
        scenario.prior,
        scenario.truth_process_noise,
        student_t_information,
    )
    return position_bound(info)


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
    times = scenario.scan_times
    rel = scenario.target.state(times) - scenario.ownship.state(times)
    own0 = scenario.ownship.state(times[:1])[0]
    info = information_matrices(
        times,
        rel,
        own0[[1, 3]],
        noise,
        scenario.prior,
        scenario.truth_process_noise,
        scan_information=scan_information(noise),
    )
    return position_bound(info)

"""Numerics shared by the Kalman-family filters: batch-stable small-matrix algebra, the
numerical checks, the linear constant-velocity prediction and the linearised bearing update
(the filter skeleton is :mod:`~ppf_tma.core.filters.kalman_base`).

Every array has leading batch axes (runs ``R``, and the components ``M`` of a bank).  The
4x4 and 4x1 products are written out element by element with the sum over ``k`` in a fixed
order, and the Cholesky factor is computed with explicit formulas, so a run's numbers are
bit-identical whatever the batch it is computed in (``np.matmul``, ``einsum`` and LAPACK
may change their summation order, hence the last bits, with the batch shape).
"""

from __future__ import annotations

import numpy as np

from ppf_tma.core.arrays import BoolArray, FloatArray, IndexArray
from ppf_tma.core.models import (
    check_interval,
    process_noise_cov,
    propagate_cv,
    wrap_angle,
)

# -- batch-stable small-matrix algebra ------------------------------------------------------


def matmul(a: FloatArray, b: FloatArray) -> FloatArray:
    """``a @ b`` over the last two axes, summed over ``k`` in the order 0, 1, ...

    :param a: ``(..., n, k)``.
    :param b: ``(..., k, m)`` (broadcast against ``a``'s batch axes).
    :returns: ``(..., n, m)``.
    """
    out = a[..., :, 0:1] * b[..., 0:1, :]
    for k in range(1, a.shape[-1]):
        out += a[..., :, k : k + 1] * b[..., k : k + 1, :]
    return out


def matvec(a: FloatArray, v: FloatArray) -> FloatArray:
    """``a @ v`` summed over ``k`` in order.

    :param a: stacked matrices ``(..., n, k)``.
    :param v: stacked vectors ``(..., k)``.
    :returns: ``(..., n)``.
    """
    out = a[..., :, 0] * v[..., 0:1]
    for k in range(1, a.shape[-1]):
        out += a[..., :, k] * v[..., k : k + 1]
    return out


def outer(u: FloatArray, v: FloatArray) -> FloatArray:
    """``u v^T``.

    :param u: ``(..., n)``.
    :param v: ``(..., m)``.
    :returns: ``(..., n, m)``.
    """
    return u[..., :, None] * v[..., None, :]


def dot(u: FloatArray, v: FloatArray) -> FloatArray:
    """``u . v`` over the last axis, summed in order.

    :param u: ``(..., n)``.
    :param v: ``(..., n)``.
    :returns: ``(...)``.
    """
    out = u[..., 0] * v[..., 0]
    for k in range(1, u.shape[-1]):
        out = out + u[..., k] * v[..., k]
    return out


def transpose(a: FloatArray) -> FloatArray:
    """Swap the last two axes.

    :param a: ``(..., n, m)``.
    """
    return np.swapaxes(a, -1, -2)


def sandwich(a: FloatArray, p: FloatArray) -> FloatArray:
    """``a p a^T``, symmetrised (a covariance mapped through a Jacobian ``a``).

    :param a: ``(..., m, n)``.
    :param p: ``(..., n, n)``.
    """
    return symmetrise(matmul(matmul(a, p), transpose(a)))


def symmetrise(p: FloatArray) -> FloatArray:
    """``(p + p^T) / 2``: covariances stay exactly symmetric.

    :param p: ``(..., n, n)``.
    """
    return 0.5 * (p + transpose(p))


def cholesky(p: FloatArray) -> tuple[FloatArray, BoolArray]:
    """Lower Cholesky factor of stacked symmetric matrices, with explicit formulas.

    :param p: ``(..., n, n)`` symmetric.
    :returns: ``L`` with ``L L^T = p`` and a mask ``(...)`` of the matrices that are
        positive definite (all pivots finite and > 0); where the mask is False, ``L`` holds
        NaN or zeros and must not be used.
    """
    n = p.shape[-1]
    chol = np.zeros_like(p)
    ok = np.ones(p.shape[:-2], dtype=bool)
    for j in range(n):
        pivot = p[..., j, j].copy()
        for k in range(j):
            pivot -= chol[..., j, k] * chol[..., j, k]
        ok &= np.isfinite(pivot) & (pivot > 0.0)
        diag = np.sqrt(np.where(pivot > 0.0, pivot, np.nan))
        chol[..., j, j] = diag
        for i in range(j + 1, n):
            entry = p[..., i, j].copy()
            for k in range(j):
                entry -= chol[..., i, k] * chol[..., j, k]
            chol[..., i, j] = entry / diag
    return chol, ok


REL_EIGEN_FLOOR = 1.0e-12
"""The smallest eigenvalue a published covariance keeps, relative to its largest
(:func:`representable_covariance`): a condition number of at most 1e12, where a double's
rounding (about 1e-16 of the largest) leaves every eigenvalue positive."""


def representable_covariance(cov: FloatArray) -> FloatArray:
    """The covariances as published: each whose smallest eigenvalue is above
    ``REL_EIGEN_FLOOR`` times its largest, unchanged (bit for bit); each other that is finite
    with a positive largest eigenvalue, with its eigenvalues raised to that floor and made
    exactly symmetric.

    A covariance converted from another state (the MP or log-polar means, a mixture) can be
    positive semi-definite in exact arithmetic yet lose its small eigenvalues to rounding:
    a modified-polar ``1 / r`` held near zero maps to a Cartesian variance of ~1e15 m^2 on
    the line of sight, and the eigenvalues across it (~1 m^2) are below the rounding of the
    product.  The floor says what the matrix can still say: those directions are known to
    within the precision the largest allows.

    :param cov: ``(..., n, n)`` symmetric.
    :returns: ``(..., n, n)``; a matrix with non-finite entries or no positive eigenvalue is
        returned as it is (the caller's checks name it).
    """
    if cov.ndim != 3:
        flat = cov.reshape(-1, *cov.shape[-2:])
        return representable_covariance(flat).reshape(cov.shape)
    finite = np.flatnonzero(np.isfinite(cov).all(axis=(-2, -1)))
    values = np.linalg.eigvalsh(cov[finite])
    repair = finite[values[:, 0] <= REL_EIGEN_FLOOR * values[:, -1]]
    if repair.size == 0:
        return cov
    values, vectors = np.linalg.eigh(symmetrise(cov[repair]))
    largest = values[:, -1]
    keep = largest > 0.0
    floored = np.maximum(values, (REL_EIGEN_FLOOR * largest)[:, None])
    rebuilt = symmetrise(np.einsum("rij,rj,rkj->rik", vectors, floored, vectors))
    out = np.array(cov)
    out[repair[keep]] = rebuilt[keep]
    return out


def bad_entries(mean: FloatArray, cov: FloatArray) -> BoolArray:
    """Flags ``(...)`` of the Gaussians whose mean or covariance is non-finite or whose
    covariance is not positive definite.

    :param mean: ``(..., n)``.
    :param cov: ``(..., n, n)``.
    """
    _, positive = cholesky(cov)
    good = np.isfinite(mean).all(axis=-1) & np.isfinite(cov).all(axis=(-2, -1)) & positive
    return np.asarray(~good)


def bad_runs(mean: FloatArray, cov: FloatArray) -> BoolArray:
    """Runs ``(R,)`` with any bad Gaussian (see :func:`bad_entries`; a bank's run fails if
    any of its components does).

    :param mean: ``(R, ..., n)``.
    :param cov: ``(R, ..., n, n)``.
    """
    bad = bad_entries(mean, cov)
    return np.asarray(bad.reshape(bad.shape[0], -1).any(axis=1))


def require(ok: BoolArray, filter_name: str, what: str, runs: IndexArray | None = None) -> None:
    """Raise a ``ValueError`` naming the runs where ``ok`` is False.

    :param ok: ``(R,)`` or ``(R, ...)`` flags (a run fails if any of its entries does).
    :param filter_name: the filter, for the message.
    :param what: what went wrong, for the message.
    :param runs: the batch index of each row of ``ok``, when ``ok`` covers some runs only
        (default: row ``i`` is run ``i``).
    :raises ValueError: when any run fails.
    """
    flags = np.asarray(ok).reshape(np.shape(ok)[0], -1).all(axis=1)
    if not flags.all():
        failed = np.flatnonzero(~flags)
        named = (failed if runs is None else np.asarray(runs)[failed]).tolist()
        shown = named[:10] + (["..."] if len(named) > 10 else [])
        raise ValueError(f"{filter_name}: {what} in run(s) {shown}; the filter is unchanged")


# -- models ---------------------------------------------------------------------------------


def wrap_innovation(angle_rad: FloatArray) -> FloatArray:
    """Wrap angle differences to ``(-pi, pi]``, the range of
    :func:`~ppf_tma.core.models.bearing_residual` (``wrap_angle`` gives ``[-pi, pi)``).

    :param angle_rad: angle differences, any shape.
    """
    return -wrap_angle(-angle_rad)


def cv_predict(
    mean: FloatArray, cov: FloatArray, dt_s: float, ownship_u: FloatArray, q: float
) -> tuple[FloatArray, FloatArray]:
    """Kalman prediction of the relative state, eq. (2)-(3): ``x = F x - U``,
    ``P = F P F^T + Q``.

    :param mean: ``(R, ..., 4)``.
    :param cov: ``(R, ..., 4, 4)``.
    :param dt_s: interval ``T``.
    :param ownship_u: ``U_{k,k-1}`` per run, ``(R, 4)`` (broadcast over a bank's axis).
    :param q: process noise intensity.
    :returns: predicted mean and covariance.
    """
    extra = mean.ndim - ownship_u.ndim
    u = ownship_u.reshape(ownship_u.shape[:1] + (1,) * extra + ownship_u.shape[1:])
    pred_cov = cv_sandwich(cov, dt_s) + process_noise_cov(dt_s, q)
    return propagate_cv(mean, dt_s) - u, pred_cov


def cv_sandwich(cov: FloatArray, dt_s: float) -> FloatArray:
    """``F P F^T`` for the CV ``F = I + T (E_01 + E_23)`` of eq. (3), as row then column
    operations (what ``propagate_cv`` does to a state), symmetrised.

    :param cov: ``(..., 4, 4)``.
    :param dt_s: interval ``T``.
    """
    dt = check_interval(dt_s)
    rows = np.array(cov, dtype=np.float64)
    rows[..., 0, :] += dt * cov[..., 1, :]
    rows[..., 2, :] += dt * cov[..., 3, :]
    out = rows.copy()
    out[..., :, 0] += dt * rows[..., :, 1]
    out[..., :, 2] += dt * rows[..., :, 3]
    return symmetrise(out)


def linearised_update(
    mean: FloatArray, cov: FloatArray, h_row: FloatArray, innovation: FloatArray, var: float
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Kalman update with one scalar measurement and gradient ``h``, Joseph form.

    ``S = h P h^T + var``, ``K = P h^T / S``, ``x + K nu``,
    ``P = (I - K h) P (I - K h)^T + var K K^T`` (Bar-Shalom, Li and Kirubarajan 2001, ch. 5):
    the Joseph form keeps ``P`` symmetric positive semi-definite even with round-off.

    :param mean: ``(..., 4)``.
    :param cov: ``(..., 4, 4)``.
    :param h_row: measurement gradient ``(..., 4)``.
    :param innovation: wrapped innovation ``(...)``.
    :param var: measurement variance ``sigma^2``.
    :returns: updated mean, updated covariance and the innovation variance ``S``.
    """
    p_h = matvec(cov, h_row)
    s = dot(h_row, p_h) + var
    gain = p_h / s[..., None]
    return mean + gain * innovation[..., None], joseph(cov, gain, h_row, p_h, var), s


def joseph(
    cov: FloatArray, gain: FloatArray, h_row: FloatArray, p_h: FloatArray, var: float | FloatArray
) -> FloatArray:
    """``A P A^T + var K K^T`` with ``A = I - K h``, by rank-one updates: ``P`` symmetric
    gives ``A P = P - K (P h)^T`` and ``(A P) A^T = A P - (A P h) K^T``.

    :param cov: ``P`` ``(..., 4, 4)``, symmetric.
    :param gain: ``K`` ``(..., 4)``.
    :param h_row: ``h`` ``(..., 4)``.
    :param p_h: ``P h^T`` ``(..., 4)``.
    :param var: measurement variance (a number, or ``(..., 1, 1)`` per matrix).
    """
    a_p = cov - outer(gain, p_h)
    a_p_a = a_p - outer(matvec(a_p, h_row), gain)
    return symmetrise(a_p_a + var * outer(gain, gain))

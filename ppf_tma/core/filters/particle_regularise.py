"""What keeps a particle filter's cloud from collapsing (``regularise``): the shrinkage kernel
that moves the resampled particles (:func:`kernel_move`) and the covariance floor of a cloud
whose weights fell on too few particles (:func:`degenerate_floor`), in the arrays of
:class:`~ppf_tma.core.filters.particle_base.ParticleFilterBase`.

Resampling copies the particles of large weight; with a small process noise the copies stay
together, the cloud collapses onto a few points and its covariance, the filter's, with it
(NEES in the hundreds on runs drawn from the filter's own model, docs/filters.md); the kernel
spreads them across the posterior.  Both work row by row where a run's numbers could depend on
its batch.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ppf_tma.core.arrays import BoolArray, FloatArray, IntArray
from ppf_tma.core.models import STATE_DIM

MIN_ESS = 20.0
"""Effective particles (``1 / sum p^2``) below which a regularised filter takes the linearised
update of its predicted cloud as the covariance (:func:`degenerate_floor`): the weighted
covariance of fewer, in four dimensions, is mostly sampling noise."""


@dataclass(frozen=True)
class Degenerate:
    """Runs whose weights fell on too few particles, and the covariance they take instead.

    :param rows: the runs ``(k,)``.
    :param cov: their covariances ``(k, 4, 4)``.
    """

    rows: IntArray
    cov: FloatArray


def kernel_bandwidth(particles: int, dim: int = STATE_DIM) -> float:
    """The optimal bandwidth of a Gaussian kernel over ``N`` particles in ``d`` dimensions,
    ``h = (4 / ((d + 2) N))^(1 / (d + 4))`` in units of the cloud's covariance (Silverman
    1986, eq. 4.14; Musso, Oudjane and Le Gland 2001): 0.33 at ``N = 5000``, capped at 0.9.

    :param particles: ``N``.
    :param dim: ``d``.
    """
    return min(0.9, (4.0 / ((dim + 2.0) * particles)) ** (1.0 / (dim + 4.0)))


def cloud_cholesky(cov: FloatArray) -> FloatArray:
    """Lower Cholesky factors ``(R, 4, 4)`` of cloud covariances, row by row (a run's factor
    does not depend on its batch); a factor that does not exist (a collapsed cloud) is the
    factor of the covariance with its negative pivots set to 0.

    :param cov: ``(R, 4, 4)``.
    """
    runs, dim, _ = cov.shape
    chol = np.zeros_like(cov)
    for r in range(runs):
        for j in range(dim):
            pivot = cov[r, j, j] - float(np.dot(chol[r, j, :j], chol[r, j, :j]))
            d = math.sqrt(pivot) if pivot > 0.0 else 0.0
            chol[r, j, j] = d
            for i in range(j + 1, dim):
                off = cov[r, i, j] - float(np.dot(chol[r, i, :j], chol[r, j, :j]))
                chol[r, i, j] = off / d if d > 0.0 else 0.0
    return chol


Estimate3 = tuple[FloatArray, FloatArray | None, FloatArray]
"""A step's state, covariance (None when not asked for) and MAP particle."""


def degenerate_floor(
    cloud: FloatArray,
    probabilities: FloatArray,
    estimate: Estimate3,
    sigma: float,
    detected: BoolArray | None,
) -> tuple[Estimate3, Degenerate | None]:
    """The covariance of the runs whose weights fell on fewer than :data:`MIN_ESS`
    effective particles in this update (``1 / sum p^2``): the linearised update of the
    predicted cloud's covariance, ``C - C h^T h C / (h C h^T + sigma^2)`` with ``h`` the
    bearing's gradient at the cloud's mean (the EKF's, eq. 4), instead of the weighted
    covariance of those few particles, which says the state is known to a few of them
    (a bearing far from the whole cloud: NEES of 1e7 on one run in 100 with 1000
    particles before).  The estimate's covariance takes it, and so does the kernel.

    :param cloud: the predicted cloud ``(R, 4, N)`` (an update moves no particle).
    :param probabilities: the update's probabilities ``(R, N)``.
    :param estimate: the step's state, covariance (None when not asked for) and MAP.
    :param sigma: the bearing's sigma.
    :param detected: the step's detection mask (None: every run).
    :returns: the estimate, and the floored runs with their covariances (None: none).
    """
    p = probabilities
    ess = 1.0 / np.add.reduce(p * p, axis=1)
    low = ess < MIN_ESS
    if detected is not None:
        low &= detected
    if not low.any():
        return estimate, None
    rows = np.flatnonzero(low)
    particles = cloud.shape[-1]
    floored = np.empty((rows.size, STATE_DIM, STATE_DIM))
    for k, r in enumerate(rows):  # row by row: a run's numbers do not depend on its batch
        run_cloud = cloud[r]
        mean = np.mean(run_cloud, axis=-1)
        dev = run_cloud - mean[:, None]
        cov = (dev @ dev.T) / particles
        x, y = float(mean[0]), float(mean[2])
        grad = np.array([y, 0.0, -x, 0.0]) / (x * x + y * y)
        c_h = cov @ grad
        floored[k] = cov - np.outer(c_h, c_h) / (float(grad @ c_h) + sigma * sigma)
    state, full, map_state = estimate
    if full is not None:
        full = full.copy()
        full[rows] = floored
    return (state, full, map_state), Degenerate(rows, floored)


def kernel_move(
    cloud: FloatArray,
    pre: FloatArray,
    mean: FloatArray,
    cov: FloatArray,
    eps: FloatArray,
    row: FloatArray,
    rngs: Sequence[np.random.Generator],
    detected: BoolArray | None,
) -> None:
    """Move every resampled particle by the shrinkage kernel of Liu and West (2001),
    ``x <- a x + (1 - a) m + h L e``, ``a = sqrt(1 - h^2)``, ``e ~ N(0, I)``, where ``m``
    and ``L L^T = C`` are the weighted mean and covariance of the cloud before the
    resampling and ``h`` the optimal Gaussian bandwidth :func:`kernel_bandwidth`: the
    regularised particle filter of Musso, Oudjane and Le Gland (2001, eq. 2.13) with the
    kernel shrunk so that the cloud keeps ``m`` and ``C`` (expected over the kernel)
    instead of growing by ``h^2 C`` a scan.  A run that missed the scan was not resampled
    and is left as it is.  The noise is drawn from each run's generator.

    :param cloud: the resampled cloud ``(R, 4, N)``, moved in place.
    :param pre: the cloud before the resampling ``(R, 4, N)``, overwritten (the kernel's
        noise).
    :param mean: ``m`` ``(R, 4)``.
    :param cov: ``C`` ``(R, 4, 4)``.
    :param eps: a free ``(R, 4, N)`` array (the standard normal draws).
    :param row: a free ``(R, N)`` array.
    :param rngs: the runs' generators.
    :param detected: the step's detection mask (None: every run).
    """
    chol = cloud_cholesky(cov)
    h = kernel_bandwidth(cloud.shape[-1])
    a = math.sqrt(1.0 - h * h)
    for r, rng in enumerate(rngs):
        rng.standard_normal(out=eps[r])
    moved = pre  # the pre-resampling cloud is not needed any more: the kernel's noise
    for i in range(STATE_DIM):  # h L e, a row at a time into preallocated rows
        np.multiply(eps[:, 0], h * chol[:, i, 0, None], out=moved[:, i])
        for j in range(1, i + 1):
            np.multiply(eps[:, j], h * chol[:, i, j, None], out=row)
            moved[:, i] += row
    shift = (1.0 - a) * mean
    for r in range(cloud.shape[0]):
        if detected is not None and not detected[r]:
            continue  # not resampled: left as it is
        cloud[r] *= a
        cloud[r] += shift[r, :, None]
        cloud[r] += moved[r]

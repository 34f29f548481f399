"""What every filter returns and the arithmetic they share: the :class:`Estimate`, the
prior of eq. (13), input checks, and the weighted moments and row resampling of a
component-major particle cloud ``(R, 4, N)``."""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ppf_tma.core.arrays import BoolArray, FloatArray, IntArray
from ppf_tma.core.filters.config import PriorConfig
from ppf_tma.core.models import STATE_DIM


@dataclass(frozen=True)
class Estimate:
    """A filter's output after one bearing, for every run.

    :param state: relative state estimates ``(R, 4)``.
    :param time_s: time of the scan.
    :param scans: scans processed so far: :meth:`BearingFilter.initialise` and every
        :meth:`BearingFilter.step`, with or without a detection.
    :param covariance: ``(R, 4, 4)`` covariance of the particle cloud, when requested (the
        Kalman filters always give theirs).
    :param map_state: ``(R, 4)`` the particle of largest weight (the MAP estimate of Alg. 1
        line 10), whatever ``state`` holds; for a Gaussian filter the mean, for the RP-EKF
        the mean of its component of largest weight.
    """

    state: FloatArray
    time_s: float
    scans: int
    covariance: FloatArray | None = None
    map_state: FloatArray | None = None


def prior_moments(
    bearing_rad: FloatArray, ownship_velocity: FloatArray, prior: PriorConfig
) -> tuple[FloatArray, FloatArray]:
    """Mean and covariance of the initial possibility from the first bearing (Section 5).

    Mean ``[R̄ sin z1, -vx_o, R̄ cos z1, -vy_o]``; the covariance is ``P_1`` of eq. (13)
    propagated from range and bearing to ``x = R sin z``, ``y = R cos z``:
    ``sigma_x^2 = sigma_R^2 sin^2 z + R̄^2 sigma^2 cos^2 z``,
    ``sigma_y^2 = sigma_R^2 cos^2 z + R̄^2 sigma^2 sin^2 z``,
    ``sigma_xy = (sigma_R^2 - R̄^2 sigma^2) sin z cos z``.  The paper prints ``sin`` and
    ``cos`` the other way round in the two variances, which with its own ``sigma_xy`` and
    ``h = atan2(x, y)`` would lay the range uncertainty across the line of sight.

    :param bearing_rad: first bearings ``(R,)``.
    :param ownship_velocity: ownship velocities ``(R, 2)`` as ``[vx, vy]``.
    :param prior: prior configuration.
    :returns: mean ``(R, 4)`` and covariance ``(R, 4, 4)``.
    """
    s, c = np.sin(bearing_rad), np.cos(bearing_rad)
    r_bar, s_r, s_b = prior.range_m, prior.range_sigma_m, prior.bearing_sigma_rad
    mean = np.stack(
        [r_bar * s, -ownship_velocity[:, 0], r_bar * c, -ownship_velocity[:, 1]], axis=-1
    )
    cross = (r_bar * s_b) ** 2
    cov = np.zeros((bearing_rad.shape[0], STATE_DIM, STATE_DIM))
    cov[:, 0, 0] = s_r**2 * s**2 + cross * c**2
    cov[:, 2, 2] = s_r**2 * c**2 + cross * s**2
    cov[:, 0, 2] = cov[:, 2, 0] = (s_r**2 - cross) * s * c
    cov[:, 1, 1] = cov[:, 3, 3] = prior.velocity_sigma_mps**2
    return mean, cov


def all_finite(values: FloatArray) -> bool:
    """Whether every value is finite (a Python pass over a few values is cheaper than
    ``np.isfinite(...).all()``).

    :param values: a float array.
    """
    if values.size <= 64:
        return all(map(math.isfinite, values.ravel().tolist()))
    return bool(np.isfinite(values).all())


def check_detections(detections: npt.ArrayLike | None, runs: int, scans: int) -> BoolArray | None:
    """Validate the detection history of a batch of runs: which run has a bearing on which
    scan (column ``k`` is the ``detected`` of scan ``k``'s :meth:`BearingFilter.step`).

    :param detections: None (every run has a bearing on every scan) or a bool array
        ``(runs, scans)``, True where the bearing is present; the first scan must be a
        detection in every run (it starts the track: :meth:`BearingFilter.initialise`).
    :param runs: number of runs.
    :param scans: number of scans.
    :returns: the mask, or None.
    :raises ValueError: for another dtype or shape, or a first scan without a bearing.
    """
    if detections is None:
        return None
    mask = np.asarray(detections)
    if mask.dtype != np.bool_ or mask.shape != (runs, scans):
        raise ValueError(
            f"detections must be None or a bool array of shape ({runs}, {scans}), "
            f"got dtype {mask.dtype} and shape {mask.shape}"
        )
    if not mask[:, 0].all():
        missed = np.flatnonzero(~mask[:, 0]).tolist()
        raise ValueError(
            "detections[:, 0] must be all True (the first bearing starts the track), "
            f"got False in rows {missed}"
        )
    return mask


def weighted_mean(
    probabilities: FloatArray, cloud: FloatArray, work: FloatArray | None = None
) -> FloatArray:
    """Mean of a weighted component-major cloud, ``(R, 4)``.

    A plain product and a sum along the particle axis: each run's result is bit-identical
    whatever the batch it is computed in (``einsum`` may reorder sums with the batch size).

    :param probabilities: ``(R, N)`` summing to 1 per run.
    :param cloud: ``(R, 4, N)``.
    :param work: an ``(R, 4, N)`` array for the products (overwritten), or None.
    """
    products = np.multiply(probabilities[:, None, :], cloud, out=work)
    return np.asarray(np.add.reduce(products, axis=-1))


ONE_PASS_PRODUCTS = 4096
"""Up to this many particles in a batch (runs times particles), :func:`weighted_moments`
forms the 16 products of the covariance in one ``(R, 4, 4, N)`` array (fewer numpy calls);
above it, four ``(R, 4, N)`` passes that stay in cache."""


def weighted_moments(
    probabilities: FloatArray,
    cloud: FloatArray,
    mean: FloatArray | None = None,
    work: Sequence[FloatArray] | None = None,
) -> tuple[FloatArray, FloatArray]:
    """Mean and covariance of a weighted component-major cloud.

    ``cov[r, i, j] = sum_n (p_n d_i,n) d_j,n`` with ``d = x - mean``: every entry is its own
    product and pairwise sum, so the matrix is symmetric up to rounding only (the two
    triangles round ``(p d_i) d_j`` and ``(p d_j) d_i``), and each run's numbers are
    independent of its batch.  However the products are laid out, each entry is the same
    pairwise sum of the same products.

    :param probabilities: ``(R, N)`` summing to 1 per run.
    :param cloud: ``(R, 4, N)``.
    :param mean: the run's weighted mean ``(R, 4)`` when it is already known (it must be
        :func:`weighted_mean` of the same arrays), or None to compute it.
    :param work: two ``(R, 4, N)`` arrays and one of ``R * 4 * 4 * N`` elements (or only
        ``R * 4 * N`` above :data:`ONE_PASS_PRODUCTS` particles) to compute in
        (overwritten), or None.
    :returns: mean ``(R, 4)`` and covariance ``(R, 4, 4)``.
    """
    runs, dim, n = cloud.shape
    one_pass = runs * n <= ONE_PASS_PRODUCTS
    if work is None:
        flat = np.empty(cloud.size * (4 if one_pass else 1))
        work = (np.empty(cloud.shape), np.empty(cloud.shape), flat)
    if mean is None:
        mean = weighted_mean(probabilities, cloud, work[0])
    dev = np.subtract(cloud, mean[:, :, None], out=work[0])
    weighted = np.multiply(probabilities[:, None, :], dev, out=work[1])
    if one_pass:
        outer = work[2][: runs * dim * dim * n].reshape(runs, dim, dim, n)
        np.multiply(weighted[:, :, None, :], dev[:, None, :, :], out=outer)
        return mean, np.asarray(np.add.reduce(outer, axis=-1))
    products = work[2][: runs * dim * n].reshape(runs, dim, n)
    cov = np.empty((runs, dim, dim))
    for i in range(dim):
        np.multiply(weighted[:, i : i + 1], dev, out=products)
        cov[:, i] = np.add.reduce(products, axis=-1)
    return mean, cov


def resample_rows(
    sources: Sequence[tuple[FloatArray, FloatArray]],
    counts: IntArray,
    detected: BoolArray | None = None,
) -> None:
    """Write ``source[r, ..., ancestors[r]]`` into ``target[r]`` for every run and every
    ``(source, target)`` pair, where the sorted ancestors of run ``r`` repeat its particle
    ``j`` ``counts[r, j]`` times; a run that missed the scan is copied as it is.

    :param sources: pairs ``(source, target)`` of arrays ``(R, ..., N)`` (the cloud
        ``(R, 4, N)``, log-weights ``(R, N)``), each target of its source's shape and
        overlapping no source.
    :param counts: ``(R, N)`` copies of each particle, each row summing to ``N``.
    :param detected: the step's detection mask (None: every run).
    """
    runs, particles = counts.shape
    index = particle_index(particles)
    for r in range(runs):
        if detected is not None and not detected[r]:
            for source, target in sources:
                target[r] = source[r]
            continue
        ancestors = np.repeat(index, counts[r])
        for source, target in sources:
            np.take(source[r], ancestors, axis=-1, out=target[r], mode="clip")


@functools.cache
def particle_index(particles: int) -> IntArray:
    """``arange(particles)``, read-only, made once per particle count.

    :param particles: the particle count ``N``.
    """
    index = np.arange(particles)
    index.flags.writeable = False
    return index

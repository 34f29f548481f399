"""Resampling schemes with a fixed contract: probabilities in, ancestor indices out."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

IntArray = npt.NDArray[np.int64]
FloatArray = npt.NDArray[np.float64]


def systematic(probabilities: npt.ArrayLike, uniforms: npt.ArrayLike) -> IntArray:
    """Systematic resampling, vectorised over runs, in O(N).

    Output ``m`` of a row takes the ancestor ``j`` whose cumulative interval
    ``[C_{j-1}, C_j)`` holds ``(u + m) / N``.  Particle ``j`` therefore owns the outputs from
    ``ceil(N C_{j-1} - u)`` on, and the ancestor of ``m`` is the number of particles whose
    first output is ``<= m``, minus one: a bincount and a cumulative sum, no binary search.
    A particle of probability 0 is never chosen; ancestors come out sorted.

    :param probabilities: ``(R, N)`` non-negative, each row summing to (about) 1.
    :param uniforms: ``(R,)`` draws from ``U[0, 1)``, one per row.
    :returns: ancestor indices ``(R, N)`` into each row.
    """
    p = np.asarray(probabilities, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] < 1:
        raise ValueError(f"probabilities must have shape (R, N) with N >= 1, got {p.shape}")
    runs, n = p.shape
    u = np.asarray(uniforms, dtype=np.float64).reshape(runs, 1)
    if not ((u >= 0.0) & (u < 1.0)).all():
        raise ValueError("uniforms must lie in [0, 1)")
    cdf = np.cumsum(p, axis=1)
    cdf *= n / cdf[:, -1:]
    first = np.empty((runs, n), dtype=np.int64)
    first[:, 0] = 0
    first[:, 1:] = np.ceil(cdf[:, :-1] - u)
    np.clip(first, 0, n, out=first)
    first += np.arange(runs)[:, None] * n
    owners = np.cumsum(np.bincount(first.ravel(), minlength=runs * n + 1)[: runs * n]) - 1
    return owners.reshape(runs, n) - np.arange(runs)[:, None] * n

"""Resampling schemes with a fixed contract: probabilities in, ancestor indices (or copy
counts) out."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ppf_tma.core.arrays import FloatArray, IntArray


def systematic(probabilities: npt.ArrayLike, uniforms: npt.ArrayLike) -> IntArray:
    """Systematic resampling, vectorised over runs, in O(N): the ancestor indices.

    Output ``m`` of a row takes the ancestor ``j`` whose cumulative interval
    ``[C_{j-1}, C_j)`` holds ``(u + m) / N`` (see :func:`systematic_counts`).  A particle of
    probability 0 is never chosen; ancestors come out sorted.

    :param probabilities: ``(R, N)`` non-negative, each row summing to (about) 1.
    :param uniforms: ``(R,)`` draws from ``U[0, 1)``, one per row.
    :returns: ancestor indices ``(R, N)`` into each row.
    """
    counts = systematic_counts(probabilities, uniforms)
    runs, n = counts.shape
    return np.repeat(np.tile(np.arange(n), runs), counts.ravel()).reshape(runs, n)


def systematic_counts(probabilities: npt.ArrayLike, uniforms: npt.ArrayLike) -> IntArray:
    """Systematic resampling as copy counts: how many outputs each particle gets.

    Particle ``j`` owns the outputs ``m`` with ``(u + m) / N`` in its cumulative interval
    ``[C_{j-1}, C_j)``, that is from ``ceil(N C_{j-1} - u)`` (clipped to ``[0, N]``; 0 for the
    first particle) up to the next particle's first output: it is copied the difference of
    the two times.  Repeating each particle by its count in order gives the sorted ancestors
    of :func:`systematic`, with no index arrays and no binary search.

    :param probabilities: ``(R, N)`` non-negative, each row summing to (about) 1.
    :param uniforms: ``(R,)`` draws from ``U[0, 1)``, one per row.
    :returns: counts ``(R, N)``, each row summing to ``N``.
    :raises ValueError: for another shape, or uniforms outside ``[0, 1)``.
    """
    p = np.asarray(probabilities, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] < 1:
        raise ValueError(f"probabilities must have shape (R, N) with N >= 1, got {p.shape}")
    u = np.asarray(uniforms, dtype=np.float64).reshape(p.shape[0], 1)
    if not ((u >= 0.0) & (u < 1.0)).all():
        raise ValueError("uniforms must lie in [0, 1)")
    return counts_from_cdf(np.cumsum(p, axis=1), u)


def counts_from_cdf(cdf: FloatArray, uniforms: FloatArray) -> IntArray:
    """The counts of :func:`systematic_counts` from the running sums of the probabilities.

    :param cdf: ``np.cumsum(p, axis=1)``, ``(R, N)``; overwritten.
    :param uniforms: ``(R, 1)`` in ``[0, 1)``.
    :returns: counts ``(R, N)``.
    """
    runs, n = cdf.shape
    cdf *= n / cdf[:, -1:]
    # edges[:, j] is particle j's first output, edges[:, N] = N: counts are the differences.
    edges = np.empty((runs, n + 1))
    edges[:, 0] = 0.0
    edges[:, n] = n
    first = edges[:, 1:n]
    np.subtract(cdf[:, :-1], uniforms, out=first)
    return _counts_from_first(edges, first)


def row_counts(probabilities: FloatArray, uniform: float) -> IntArray:
    """:func:`systematic_counts` of one row ``(N,)`` (the same numbers), in contiguous 1-D
    arrays: the running sums are accumulated straight into the first outputs' array.

    :param probabilities: ``(N,)``.
    :param uniform: in ``[0, 1)``.
    :returns: counts ``(N,)``.
    """
    n = probabilities.shape[0]
    edges = np.empty(n + 1)
    cdf = np.add.accumulate(probabilities, out=edges[1:])  # np.cumsum
    cdf *= n / float(cdf[-1])
    first = edges[1:n]
    first -= uniform
    edges[0] = 0.0
    edges[n] = n
    return _counts_from_first(edges, first)


def _counts_from_first(edges: FloatArray, first: FloatArray) -> IntArray:
    """Copy counts from the first outputs ``C - u`` (a view of ``edges``' inner columns).

    A first output is ``ceil(C - u)`` with ``C >= 0`` and ``u < 1``, so it is never below 0
    (-0.0 at the lowest); the outputs do not decrease, so the last tells whether the top
    needs clipping to ``N``.

    :param edges: ``(..., N + 1)``: 0, the first outputs, ``N``; completed in place.
    :param first: ``edges[..., 1:N]``, still ``C - u``.
    :returns: counts ``(..., N)``, the differences of the edges.
    """
    n = edges.shape[-1] - 1
    np.ceil(first, out=first)
    if n > 1 and np.maximum.reduce(edges[..., n - 1], axis=None) > n:
        np.minimum(first, n, out=first)
    counts = np.empty((*edges.shape[:-1], n), dtype=np.int64)
    np.subtract(edges[..., 1:], edges[..., :-1], out=counts, casting="unsafe")
    return counts

"""What a computed number guarantees across machines, and the comparison that checks it.

numpy picks its SIMD kernels for ``exp``, ``log``, ``arctan2``, ``tan``, ``power``, … on the
CPU at run time (``numpy.show_runtime()``), and OpenBLAS picks its LAPACK kernels the same way
(``inv``, ``cholesky``, ``solve``): an AVX-512 CPU and an AVX2 CPU give results that differ by
an ulp or a few in those functions, and the filters carry such differences along.  So:

* on the same CPU kind with the same numpy/scipy/OpenBLAS build, every result (a bag's CDR
  bytes, a study's ``results.json`` and report) is byte-identical, whatever the workers, the
  chunking, a Dask cluster or a cache;
* across CPUs, every integer and string is equal and two floats agree within a relative
  tolerance (:func:`close`): |a - b| <= rtol * max(1, scale), where the scale is the larger
  magnitude of the two, or of the whole array for an element of an array (a covariance, a
  per-scan list), because an element computed by cancellation (an off-diagonal covariance, a
  velocity component that is zero) carries the rounding of the array's largest elements.
  An integer that is computed from floats (a divergence count: final error > 1 km) can differ
  only when a float sits within that tolerance of the threshold.

:data:`BAG_RTOL` is the tolerance of the sample bags (one run of well-conditioned arithmetic:
measured 1.0e-15 relative, 8 ulp, between this package's AVX-512 and AVX2 dispatch) and
:data:`STUDY_RTOL` that of a study's results (aggregates over diverged runs and covariance
solves: measured 2.4e-13; see :mod:`ppf_tma.studies.compare` for the NEES, which is not
well-conditioned).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

BAG_RTOL = 1e-12
"""Relative tolerance of a bag's floats between CPUs (``ppf-tma bag compare --rtol``)."""
STUDY_RTOL = 1e-9
"""Relative tolerance of a study's floats between CPUs (``ppf-tma compare --rtol``)."""


def _as_float_array(value: npt.ArrayLike) -> np.ndarray:
    return np.asarray(value, dtype=np.float64)


def scale(a: npt.ArrayLike, b: npt.ArrayLike) -> float:
    """The magnitude a difference between *a* and *b* is measured against: max(1, |a|, |b|)
    over every finite element of both.

    :param a: a float or an array of floats.
    :param b: the other, of the same shape.
    """
    both = np.concatenate([_as_float_array(a).ravel(), _as_float_array(b).ravel()])
    finite = np.abs(both[np.isfinite(both)])
    return max(1.0, float(finite.max(initial=0.0)))


def relative_difference(a: npt.ArrayLike, b: npt.ArrayLike) -> float:
    """The largest |a - b| / :func:`scale` over the elements; ``inf`` when one element is
    NaN or infinite and the other is not the same.

    :param a: a float or an array of floats.
    :param b: the other, of the same shape.
    :raises ValueError: when the shapes differ.
    """
    x, y = _as_float_array(a), _as_float_array(b)
    if x.shape != y.shape:
        raise ValueError(f"shapes differ: {x.shape} != {y.shape}")
    same_special = (np.isnan(x) & np.isnan(y)) | (np.isinf(x) & (x == y))
    special = ~np.isfinite(x) | ~np.isfinite(y)
    if np.any(special & ~same_special):
        return math.inf
    finite = ~special
    if not finite.any():
        return 0.0
    return float(np.abs(x[finite] - y[finite]).max() / scale(x, y))


def close(a: npt.ArrayLike, b: npt.ArrayLike, rtol: float) -> bool:
    """Whether *a* and *b* agree within *rtol* (see the module doc; NaN equals NaN).

    :param a: a float or an array of floats.
    :param b: the other, of the same shape.
    :param rtol: the relative tolerance; 0 asks for equal values.
    """
    return relative_difference(a, b) <= rtol


def ulp_distance(a: npt.ArrayLike, b: npt.ArrayLike) -> float:
    """The largest |a - b| in units in the last place of :func:`scale` (for a scalar of
    magnitude above 1, its distance in ulp; an element of an array counts in ulp of the
    array's largest, so that a zero computed as 4e-16 is not 4e18 ulp from 0.0).

    :param a: a float or an array of floats.
    :param b: the other, of the same shape.
    """
    x, y = _as_float_array(a), _as_float_array(b)
    finite = np.isfinite(x) & np.isfinite(y)
    if not finite.any():
        return 0.0
    return float(np.abs(x[finite] - y[finite]).max() / np.spacing(scale(x, y)))

"""Possibility tools: water pouring and the maximum-entropy probability ``P*`` (Section 4).

For a possibility function ``pi`` (values in ``[0, 1]``, maximum 1), ``P*(pi)`` is the
maximum-entropy probability ``p`` subject to ``p <= pi`` and ``sum p = 1`` (or ``int p = 1``).
For a discrete set this is ``p = min(w, c)`` with the *water level* ``c`` chosen so that the
probabilities sum to one ("water pouring", paper Fig. 1).

scipy is imported where :class:`MaxEntropyGaussian` uses it, not here: ``scipy.special`` and
``scipy.optimize`` take about a second of CPU to import, on every start of a node or a command
that never needs them (only the max-entropy ``P*``, a non-default PPF option, does).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from ppf_tma.core.arrays import FloatArray

_MAX_NEWTON_ITERATIONS = 60


def water_pour(log_w: npt.ArrayLike) -> FloatArray:
    """Maximum-entropy probabilities ``p = min(w, c)`` of possibility log-weights.

    ``w = exp(log_w - max log_w)`` along the last axis; ``c`` is the exact water level with
    ``sum p = 1``.  Vectorised over all leading axes (Monte Carlo runs).  A row whose weights
    are all ``-inf`` is treated as uniform (ignorance) rather than producing NaN.

    :param log_w: log possibility weights ``(..., N)``, ``N >= 1``; ``-inf`` allowed, NaN and
        ``+inf`` not.
    :returns: probabilities ``(..., N)`` summing to 1 along the last axis.
    :raises ValueError: on an empty last axis or NaN / ``+inf`` values.
    """
    return pour_weights(possibility_weights(log_w))


def pour_weights(w: FloatArray) -> FloatArray:
    """``min(w, c)`` in place, with the water level ``c`` of :func:`water_level`.

    :param w: weights ``(..., N)`` in ``[0, 1]`` with maximum 1 along the last axis
        (overwritten).
    :returns: ``w``, now the probabilities.
    """
    n = w.shape[-1]
    level = _row_water_level(w.reshape(n)) if w.size == n else _rows_water_level(w)
    return np.minimum(w, level, out=w)


def possibility_weights(log_w: npt.ArrayLike) -> FloatArray:
    """Possibility weights ``w = exp(log_w - max log_w)`` (max-normalised, Alg. 1 lines 2, 11).

    One reduction checks the input and normalises it: the maximum of a row is NaN when the
    row holds a NaN and ``+inf`` when it holds ``+inf``.  Log-weights already normalised by
    their maximum (every row's maximum 0, as the PPF keeps them) are exponentiated as they
    are: subtracting 0 changes no value.

    :param log_w: log weights ``(..., N)``.
    :returns: a new array of weights in ``[0, 1]`` with maximum 1 along the last axis.
    :raises ValueError: on an empty last axis or NaN / ``+inf`` values.
    """
    lw = np.asarray(log_w, dtype=np.float64)
    if lw.ndim == 0 or lw.shape[-1] < 1:
        raise ValueError(f"log_w must have a non-empty last axis, got shape {lw.shape}")
    top = np.maximum.reduce(lw, axis=-1, keepdims=True)
    highest, lowest = _extremes(top)
    if not highest < math.inf:  # NaN fails the comparison, and so does +inf
        raise ValueError("log_w must not contain NaN or +inf")
    if lowest == -math.inf:  # a row of -inf only: ignorance, every weight 1
        empty = top == -np.inf
        lw = np.where(empty, 0.0, lw)
        top = np.where(empty, 0.0, top)
    elif highest == 0.0 and lowest == 0.0 and lw.flags.c_contiguous:
        return np.exp(lw)
    return np.exp(lw - top)


def _extremes(values: FloatArray) -> tuple[float, float]:
    """The largest and the smallest of ``values`` (NaN first if there is one).

    :param values: a non-empty array (the rows' maxima).
    """
    if values.size <= 64:  # a Python pass is cheaper than two reductions of a few values
        listed = values.ravel().tolist()
        if any(math.isnan(v) for v in listed):
            return math.nan, math.nan
        return max(listed), min(listed)
    return float(np.maximum.reduce(values, axis=None)), float(np.minimum.reduce(values, axis=None))


def water_level(w: npt.NDArray[np.float64]) -> FloatArray:
    """Exact water level ``c`` with ``sum min(w, c) = 1`` along the last axis.

    ``f(c) = sum min(w, c)`` is concave, piecewise linear and increasing, so Newton's method
    started below the root (``c = 1/N``, where ``f <= 1``) climbs monotonically and lands on the
    root exactly once it reaches the root's linear piece: ``c <- c + (1 - f(c)) / k(c)`` with
    the slope ``k = #{w > c}``.  It stops when ``k`` no longer changes, which
    takes a handful of O(N) passes instead of an O(N log N) sort (``f`` is not computed at the
    level that stops it).  Rows that have not settled after a fixed number of passes fall back
    to the sort-based solution.

    :param w: weights ``(..., N)`` in ``[0, 1]`` with maximum 1 along the last axis.
    :returns: the levels ``(..., 1)``.
    """
    n = w.shape[-1]
    if w.size == n:
        return np.full((*w.shape[:-1], 1), _row_water_level(w.reshape(n)))
    return _rows_water_level(w)


def _row_water_level(w: FloatArray) -> float:
    """:func:`water_level` of one row ``(N,)``, with scalar levels (the same numbers).

    :param w: weights ``(N,)``.
    """
    n = w.shape[0]
    above = np.empty(n, dtype=bool)
    low = np.empty(n)
    c, k_prev = 1.0 / n, -1
    for _ in range(_MAX_NEWTON_ITERATIONS):
        k = int(np.count_nonzero(np.greater(w, c, out=above)))
        if k in (k_prev, 0):
            return c
        # On the piece with k weights above c, f is linear with slope k: step to f = 1.
        c += (1.0 - float(np.add.reduce(np.minimum(w, c, out=low)))) / k
        k_prev = k
    return float(water_level_sorted(w[None])[0, 0])  # pragma: no cover - pathological only


def _rows_water_level(w: FloatArray) -> FloatArray:
    """:func:`water_level` of several rows ``(..., N)`` at once; a row stops moving when it
    settles.

    :param w: weights ``(..., N)``.
    """
    n = w.shape[-1]
    c = np.full((*w.shape[:-1], 1), 1.0 / n)
    k_prev = np.full(c.shape, -1, dtype=np.int64)
    active = np.ones(c.shape, dtype=bool)
    above = np.empty(w.shape, dtype=bool)
    low = np.empty(w.shape)
    for _ in range(_MAX_NEWTON_ITERATIONS):
        k = np.count_nonzero(np.greater(w, c, out=above), axis=-1, keepdims=True)
        active &= (k != k_prev) & (k != 0)
        if not active.any():
            return c
        f = np.add.reduce(np.minimum(w, c, out=low), axis=-1, keepdims=True)
        c = np.where(active, c + (1.0 - f) / np.maximum(k, 1), c)
        k_prev = k
    if active.any():  # pragma: no cover - pathological weight sets only
        c = np.where(active, water_level_sorted(w), c)
    return c


def water_level_sorted(w: npt.NDArray[np.float64]) -> FloatArray:
    """Water level by sorting (reference implementation, O(N log N)).

    With ``w`` sorted in decreasing order, the level on the piece with ``k`` weights above it
    is ``c_k = (1 - sum_{i > k} w_(i)) / k``; the root is ``c_k`` for the first ``k`` with
    ``c_k >= w_(k+1)``.

    :param w: weights ``(..., N)`` with maximum 1.
    :returns: the levels ``(..., 1)``.
    """
    desc = -np.sort(-w, axis=-1)
    n = w.shape[-1]
    k = np.arange(1, n + 1)
    tail = np.sum(desc, axis=-1, keepdims=True) - np.cumsum(desc, axis=-1)
    levels = (1.0 - tail) / k
    next_w = np.concatenate([desc[..., 1:], np.zeros((*w.shape[:-1], 1))], axis=-1)
    ok = levels >= next_w
    first = np.argmax(ok, axis=-1)[..., None]
    return np.take_along_axis(levels, first, axis=-1)


def log_gaussian_possibility(z_sq_norm: npt.ArrayLike) -> FloatArray:
    """Log of the Gaussian possibility ``N̄(x; mu, P)`` of eq. (7) from ``|L^-1 (x - mu)|^2``.

    :param z_sq_norm: squared Mahalanobis distances.
    :returns: ``-z_sq_norm / 2``.
    """
    return -0.5 * np.asarray(z_sq_norm, dtype=np.float64)


def log_possibility_integral(cov: npt.ArrayLike) -> float:
    """``log int N̄(x; mu, P) dx = (d/2) log(2 pi) + (1/2) log |P|``.

    The value depends on the length unit of ``P`` (metres by default in this package), and so
    does whether ``P*`` of the possibility is flat-topped.

    :param cov: positive-definite covariance ``(d, d)``.
    :returns: the log integral.
    """
    p = np.asarray(cov, dtype=np.float64)
    if p.ndim != 2 or p.shape[0] != p.shape[1]:
        raise ValueError(f"covariance must be a square matrix, got shape {p.shape}")
    try:
        chol = np.linalg.cholesky(p)
    except np.linalg.LinAlgError:
        raise ValueError("covariance must be positive definite") from None
    return 0.5 * p.shape[0] * math.log(2.0 * math.pi) + float(np.sum(np.log(np.diag(chol))))


@dataclass(frozen=True)
class MaxEntropyGaussian:
    """``P*`` of a Gaussian possibility ``N̄(x; mu, P)`` in whitened coordinates.

    With ``x = mu + L z`` (``L L^T = P``), ``N̄ = exp(-|z|^2 / 2)``.  When the possibility's
    integral ``I = (2 pi)^{d/2} |P|^{1/2}`` is at most 1, no density fits under ``N̄`` and ``P*``
    is taken to be the Gaussian density itself.  Otherwise ``P*`` is the flat-topped density
    ``min(N̄, c)`` with unit integral: uniform inside the ellipsoid ``|z| <= r_c``
    (``c = exp(-r_c^2 / 2)``) and Gaussian outside.  Because ``I`` has units of volume, whether
    the top is flat depends on the length unit (metres here).

    :param dim: dimension ``d``.
    :param log_integral: ``log I`` (see :func:`log_possibility_integral`).
    """

    dim: int
    log_integral: float
    radius: float = field(init=False)
    inside_mass: float = field(init=False)

    def __post_init__(self) -> None:
        if self.dim < 1:
            raise ValueError(f"dim must be >= 1, got {self.dim}")
        if self.log_integral <= 0.0:
            object.__setattr__(self, "radius", 0.0)
            object.__setattr__(self, "inside_mass", 0.0)
            return
        target = -self.log_integral

        def gap(r: float) -> float:
            return math.log(self._inside_term(r) + self._tail_term(r)) - target

        hi = 1.0
        while gap(hi) > 0.0:
            hi *= 2.0
        from scipy.optimize import brentq  # not at the top: see the module doc

        r_c = float(brentq(gap, 0.0, hi, xtol=1e-13, rtol=1e-13))
        object.__setattr__(self, "radius", r_c)
        object.__setattr__(
            self, "inside_mass", math.exp(self.log_integral) * self._inside_term(r_c)
        )

    @classmethod
    def from_cov(cls, cov: npt.ArrayLike) -> MaxEntropyGaussian:
        """Build from a covariance ``P``.

        :param cov: positive-definite ``(d, d)`` covariance.
        """
        p = np.asarray(cov, dtype=np.float64)
        return cls(dim=p.shape[0], log_integral=log_possibility_integral(p))

    @property
    def flat(self) -> bool:
        """Whether ``P*`` is flat-topped (``I > 1``)."""
        return self.log_integral > 0.0

    @property
    def level(self) -> float:
        """The level ``c`` of the flat top (1 when not flat)."""
        return math.exp(-0.5 * self.radius**2) if self.flat else 1.0

    def _inside_term(self, r: float) -> float:
        """``exp(-r^2/2) V_d r^d / (2 pi)^{d/2}``: the flat top's mass divided by ``I``."""
        d = self.dim
        log_vd = 0.5 * d * math.log(math.pi) - math.lgamma(0.5 * d + 1.0)
        if r <= 0.0:
            return 0.0
        return math.exp(-0.5 * r * r + log_vd + d * math.log(r) - 0.5 * d * math.log(2 * math.pi))

    def _tail_term(self, r: float) -> float:
        """``P(chi^2_d > r^2)``: the Gaussian tail's mass divided by ``I``."""
        from scipy.special import gammaincc  # not at the top: see the module doc

        return float(gammaincc(0.5 * self.dim, 0.5 * r * r))

    def sample_standard(self, rng: np.random.Generator, shape: tuple[int, ...]) -> FloatArray:
        """Draw whitened samples ``z`` whose image ``mu + L z`` follows ``P*``.

        Radius from the radial law (uniform-in-ball part with probability ``inside_mass``,
        truncated chi tail otherwise), direction uniform on the sphere.

        :param rng: generator.
        :param shape: leading shape; the result is ``(*shape, d)``.
        :returns: whitened samples.
        """
        normal = rng.standard_normal((*shape, self.dim))
        if not self.flat:
            return normal
        radius = self.sample_radius(rng, shape)
        norm = np.linalg.norm(normal, axis=-1, keepdims=True)
        norm = np.where(norm > 0.0, norm, 1.0)
        return normal * (radius[..., None] / norm)

    def sample_radius(self, rng: np.random.Generator, shape: tuple[int, ...]) -> FloatArray:
        """Draw ``|z|`` from the radial law of the flat-topped ``P*``.

        :param rng: generator.
        :param shape: output shape.
        """
        from scipy.special import gammaincc, gammainccinv  # not at the top: see the module doc

        d = self.dim
        choose = rng.random(shape)
        u = rng.random(shape)
        inside = self.radius * u ** (1.0 / d)
        tail_mass = gammaincc(0.5 * d, 0.5 * self.radius**2)
        # 1 - u lies in (0, 1], so the inverse stays finite.
        tail = np.sqrt(2.0 * gammainccinv(0.5 * d, (1.0 - u) * tail_mass))
        return np.where(choose < self.inside_mass, inside, tail)

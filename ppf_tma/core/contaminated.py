"""The contaminated bearing noise (:class:`Contaminated`: a Gaussian or Student-t core with
spurious bearings uniform on the circle, the noise of the simulator's spurious detections) and
its Fisher information, which has no closed form: composite Gauss-Legendre quadrature of the
wrapped mixture's density (:func:`mixture_information`).  A noise model of the data only: the
filters do not weigh bearings with it (:mod:`ppf_tma.core.noise` holds the likelihoods)."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from ppf_tma.core.arrays import FloatArray
from ppf_tma.core.noise import NoiseModel

GAUSS_NODES = 48
"""Gauss-Legendre nodes per panel of :func:`mixture_information`."""
PANEL_EDGES_SIGMA = (0.0, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0, 12.0, 16.0, 24.0, 32.0)
"""Panel edges in units of the core's scale; beyond the last, panels double in width up to
``pi``."""
WRAPS = 3
"""Copies of the core on each side added when wrapping it onto the circle."""


def core_density(w: FloatArray, sigma_rad: float, nu: float) -> tuple[FloatArray, FloatArray]:
    """Density of the Gaussian (``nu = inf``) or Student-t core on the line and its slope.

    :param w: deviations from the true bearing, radians.
    :param sigma_rad: standard deviation or scale.
    :param nu: degrees of freedom (``inf``: Gaussian).
    :returns: ``f(w)`` and ``f'(w)``.
    """
    u = w / sigma_rad
    if math.isinf(nu):
        f = np.exp(-0.5 * u * u) / (sigma_rad * math.sqrt(2.0 * math.pi))
        return f, -u / sigma_rad * f
    log_c = (
        math.lgamma((nu + 1.0) / 2.0)
        - math.lgamma(nu / 2.0)
        - 0.5 * math.log(nu * math.pi)
        - math.log(sigma_rad)
    )
    f = np.exp(log_c - (nu + 1.0) / 2.0 * np.log1p(u * u / nu))
    return f, -(nu + 1.0) * w / (nu * sigma_rad**2 + w * w) * f


def mixture_density(
    w: FloatArray, sigma_rad: float, nu: float, outlier_fraction: float
) -> tuple[FloatArray, FloatArray]:
    """Density on the circle of a contaminated bearing about the truth, and its slope.

    :param w: deviations in ``[-pi, pi]``, radians.
    :param sigma_rad: the core's standard deviation or scale.
    :param nu: the core's degrees of freedom (``inf``: Gaussian).
    :param outlier_fraction: ``eps``, the probability of a bearing uniform on the circle.
    :returns: ``p(w)`` and ``p'(w)``.
    """
    f = np.zeros_like(w)
    slope = np.zeros_like(w)
    for k in range(-WRAPS, WRAPS + 1):
        fk, dk = core_density(w + 2.0 * math.pi * k, sigma_rad, nu)
        f += fk
        slope += dk
    keep = 1.0 - outlier_fraction
    return keep * f + outlier_fraction / (2.0 * math.pi), keep * slope


def _panels(sigma_rad: float) -> FloatArray:
    """Edges of the quadrature panels on ``[0, pi]``."""
    edges = [e * sigma_rad for e in PANEL_EDGES_SIGMA if e * sigma_rad < math.pi]
    width = edges[-1] - edges[-2] if len(edges) > 1 else math.pi
    while edges[-1] + width < math.pi:
        edges.append(edges[-1] + width)
        width *= 2.0
    edges.append(math.pi)
    return np.asarray(edges)


@functools.cache
def mixture_information(sigma_rad: float, nu: float, outlier_fraction: float) -> float:
    """Location information ``int p'^2 / p`` of a contaminated bearing, rad^-2.

    :param sigma_rad: the core's standard deviation or scale, radians, > 0.
    :param nu: the core's degrees of freedom (``inf``: Gaussian).
    :param outlier_fraction: ``eps`` in ``[0, 1]`` (0 gives the core's own information, 1
        gives 0: a uniform bearing says nothing).
    """
    if outlier_fraction >= 1.0:
        return 0.0
    nodes, weights = np.polynomial.legendre.leggauss(GAUSS_NODES)
    edges = _panels(sigma_rad)
    lo, hi = edges[:-1, None], edges[1:, None]
    w = (0.5 * (hi - lo) * nodes + 0.5 * (hi + lo)).ravel()
    scale = np.broadcast_to(0.5 * (hi - lo) * weights, (lo.shape[0], GAUSS_NODES)).ravel()
    p, slope = mixture_density(w, sigma_rad, nu, outlier_fraction)
    # Where a Gaussian core underflows (eps = 0, far out) p' ^ 2 / p is 0 too.
    ratio = np.divide(slope * slope, p, out=np.zeros_like(p), where=p > 0.0)
    return 2.0 * float(np.sum(scale * ratio))  # p is even: twice [0, pi]


@dataclass(frozen=True)
class Contaminated(NoiseModel):
    """A Gaussian (``nu = inf``) or Student-t core contaminated by spurious bearings: with
    probability ``eps`` a bearing is uniform on the circle, so its density about the truth is
    ``p(w) = (1 - eps) f(w) + eps / (2 pi)`` on ``[-pi, pi)`` with ``f`` the core wrapped onto
    the circle.  Its location information ``J = int p'(w)^2 / p(w) dw`` (the uniform part has
    no slope) has no closed form; it is computed by composite Gauss-Legendre quadrature on
    panels that follow the core's scale (:func:`mixture_information`, checked against
    ``scipy.integrate.quad`` in the tests).  The filters do not weigh bearings with it.

    :param nu: the core's degrees of freedom (``inf``: Gaussian).
    :param outlier_fraction: ``eps`` in ``[0, 1]``.
    """

    nu: float
    outlier_fraction: float

    def information(self, sigma_rad: float = 1.0) -> float:
        """:func:`mixture_information` at the core's scale ``sigma_rad``."""
        return mixture_information(sigma_rad, self.nu, self.outlier_fraction)

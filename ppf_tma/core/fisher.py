"""Fisher information of one bearing about its true value, under every noise model of
:class:`~ppf_tma.core.models.BearingNoise`: the ``R^-1`` of the Cramér-Rao bound's recursion
(:mod:`ppf_tma.core.crlb`) for the noise that made the data.

* Gaussian ``sigma``: ``J = 1 / sigma^2``.
* Student-t, scale ``sigma``, ``nu`` degrees of freedom: ``J = (nu + 1) / ((nu + 3) sigma^2)``
  (Lange, Little & Taylor 1989).
* Contaminated: with probability ``eps`` the bearing is uniform on the circle, so its density
  about the truth is ``p(w) = (1 - eps) f(w) + eps / (2 pi)`` on ``[-pi, pi)`` with ``f`` the
  Gaussian or Student-t core wrapped onto the circle.  Its location information
  ``J = int p'(w)^2 / p(w) dw`` (the uniform part has no slope) has no closed form; it is
  computed by composite Gauss-Legendre quadrature on panels that follow the core's scale
  (:func:`mixture_information`, checked against ``scipy.integrate.quad`` in the tests).
* Missed scans: a scan has a bearing with probability ``P_D``, so the expected information
  of a scan is ``P_D J`` (the information-reduction-factor bound of Niu, Willett &
  Bar-Shalom 2001).  By Jensen's inequality it lies below the mean over detection sequences
  of the conditional bound, so it stays a lower bound, if a less tight one.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import numpy.typing as npt

from ppf_tma.core.models import BearingNoise

FloatArray = npt.NDArray[np.float64]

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


def location_information(noise: BearingNoise) -> float:
    """Fisher information of one bearing that is present, rad^-2 (see the module doc).

    :param noise: the noise that made the bearings.
    """
    if noise.outlier_fraction <= 0.0:
        return noise.fisher_information()
    return mixture_information(noise.sigma_rad, noise.nu, noise.outlier_fraction)


def scan_information(noise: BearingNoise) -> float:
    """Expected Fisher information of one scan, ``P_D J``, rad^-2.

    :param noise: the noise that made the bearings (with its detection probability).
    """
    return noise.detection_probability * location_information(noise)

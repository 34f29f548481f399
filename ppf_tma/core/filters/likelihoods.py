"""Bearing likelihoods shared by every filter: the log-likelihood of a normalised residual
``u = r / sigma`` (up to a constant, 0 at ``u = 0``) and the weight ``w(u)`` an iteratively
reweighted update gives a residual (``w = -d log g / du / u``, 1 for the Gaussian).

``gaussian``: ``log g = -u^2 / 2``, ``w = 1``.
``student-t``: ``log g = -(nu + 1)/2 log1p(u^2 / nu)``, ``w = (nu + 1) / (nu + u^2)``.
``huber``: ``log g = -rho(u)`` with ``rho(u) = u^2 / 2`` for ``|u| <= c`` and
``c |u| - c^2 / 2`` beyond (Huber 1964), ``w = min(1, c / |u|)``.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]


def huber_log_likelihood(u: FloatArray, c: float) -> FloatArray:
    """``-rho(u)`` of Huber's loss, in place.

    :param u: normalised residuals ``r / sigma``, any shape; overwritten.
    :param c: the threshold in standard deviations (> 0).
    :returns: ``u``, now holding ``-rho(u)``.
    """
    a = np.abs(u, out=u)
    quadratic = a <= c
    out = np.where(quadratic, -0.5 * a * a, -c * a + 0.5 * c * c)
    u[...] = out
    return u


def residual_log_likelihood(
    residual: FloatArray, sigma: float, likelihood: str, nu: float, huber_c: float
) -> FloatArray:
    """Log-likelihood of bearing residuals ``r`` in place, up to a constant (0 at ``r = 0``).

    ``gaussian``: ``-r^2 / (2 sigma^2)`` (eq. 6 with the Gaussian of Section 3).
    ``student-t``: ``-(nu + 1)/2 log1p(r^2 / (nu sigma^2))``, the log of the Student-t
    density with scale ``sigma`` divided by its maximum, so it is the PPF's max-normalised
    likelihood; for the PF the dropped constant cancels in the weights.
    ``huber``: :func:`huber_log_likelihood` of ``r / sigma`` (the least-favourable density of
    Huber 1964).

    :param residual: wrapped residuals, any shape (the particle filters' ``(R, N)``);
        overwritten.
    :param sigma: the bearing's standard deviation (Gaussian) or scale (Student-t, Huber).
    :param likelihood: ``gaussian``, ``student-t`` or ``huber``.
    :param nu: the Student-t degrees of freedom.
    :param huber_c: Huber's threshold in standard deviations.
    :returns: ``residual``, now holding the log-likelihood.
    """
    residual *= 1.0 / sigma
    if likelihood == "huber":
        return huber_log_likelihood(residual, huber_c)
    residual *= residual
    if likelihood == "gaussian":
        residual *= -0.5
        return residual
    residual *= 1.0 / nu
    np.log1p(residual, out=residual)
    residual *= -0.5 * (nu + 1.0)
    return residual


def huber_weight(u: FloatArray, c: float) -> FloatArray:
    """Huber's IRLS weight ``min(1, c / |u|)``.

    :param u: normalised residuals, any shape.
    :param c: the threshold (> 0).
    """
    a = np.abs(u)
    return np.where(a <= c, 1.0, c / np.maximum(a, c))


def student_t_weight(u: FloatArray, nu: float) -> FloatArray:
    """The Student-t IRLS weight ``(nu + 1) / (nu + u^2)`` (the posterior mean of the
    Gaussian scale mixture's precision multiplier).

    :param u: normalised residuals, any shape.
    :param nu: degrees of freedom (> 0).
    """
    return (nu + 1.0) / (nu + u * u)

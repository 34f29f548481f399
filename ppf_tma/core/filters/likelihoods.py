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

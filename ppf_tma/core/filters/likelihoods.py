"""The particle filters' bearing weight: the log-likelihood of residuals under the
configured likelihood model (:mod:`ppf_tma.core.noise`, which holds every likelihood's
formulas and the kernels named here too: :func:`huber_log_likelihood`, :func:`huber_weight`,
:func:`student_t_weight`).
"""

from __future__ import annotations

from ppf_tma.core.arrays import FloatArray
from ppf_tma.core.noise import (
    LikelihoodModel,
    huber_log_likelihood,
    huber_weight,
    student_t_weight,
)

__all__ = [
    "huber_log_likelihood",
    "huber_weight",
    "residual_log_likelihood",
    "student_t_weight",
]


def residual_log_likelihood(
    residual: FloatArray, sigma: float, model: LikelihoodModel
) -> FloatArray:
    """Log-likelihood of bearing residuals ``r`` in place, up to a constant (0 at ``r = 0``):
    :meth:`~ppf_tma.core.noise.LikelihoodModel.log_likelihood` of ``u = r / sigma`` (eq. 6;
    the PPF's max-normalised likelihood; for the PF the dropped constant cancels in the
    weights).

    :param residual: wrapped residuals, any shape (the particle filters' ``(R, N)``);
        overwritten.
    :param sigma: the bearing's standard deviation (Gaussian) or scale (Student-t, Huber).
    :param model: the likelihood.
    :returns: ``residual``, now holding the log-likelihood.
    """
    residual *= 1.0 / sigma
    return model.log_likelihood(residual)

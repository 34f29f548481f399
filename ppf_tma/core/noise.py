"""Bearing noise models: one object per model, holding everything a filter or a bound asks of
the noise (numpy only; the bottom of the core: it imports nothing of ours).

A :class:`NoiseModel` is the density of a bearing's error about its true value; its one
question is the **Fisher information** of a bearing (:meth:`NoiseModel.information`: the
``R^-1`` of the Cramér-Rao bound, :mod:`ppf_tma.core.crlb`, and the information behind the batch
estimator's covariance).  A :class:`LikelihoodModel` is a noise model a filter weighs bearings
with; it answers, as functions of the normalised residual ``u = r / sigma``,

* the particle filters' **log-likelihood** ``log g(u)`` up to a constant, 0 at ``u = 0``
  (:meth:`~LikelihoodModel.log_likelihood`, eq. 6: the PPF's max-normalised likelihood; the
  PF's dropped constant cancels in its weights);
* the batch estimator's **loss** ``rho = -log g`` and **IRLS weight** ``w = rho'(u) / u``
  (:meth:`~LikelihoodModel.rho_and_weight`, :mod:`ppf_tma.core.filters.mle_cost`), and its
  **score** ``psi = rho'`` with its slope (:meth:`~LikelihoodModel.score_and_slope`: the
  sandwich covariance);
* the Kalman filters' **robust update**: the effective noise variance ``sigma^2 / lambda``
  after which the ordinary update is applied (:meth:`~LikelihoodModel.kalman_variance`) and
  the bank's **predictive log-likelihood** of an innovation
  (:meth:`~LikelihoodModel.predictive_log_likelihood`; :mod:`ppf_tma.core.filters.kalman_robust`).

The models: :class:`Gaussian`, :class:`StudentT` and :class:`Huber` (the likelihoods of
:data:`LIKELIHOOD_MODELS`); the contaminated noise of the simulator's spurious detections, a
noise model of the data only, is :class:`~ppf_tma.core.contaminated.Contaminated`.
``FilterConfig.likelihood`` names a likelihood; :func:`likelihood_model` resolves the name
once into its object through the registry :data:`LIKELIHOOD_MODELS`.  A
new likelihood is one :class:`LikelihoodModel` subclass and one entry there.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ppf_tma.core.arrays import FloatArray

STUDENT_T_NU = 3.0
"""Degrees of freedom of the ``student-t`` likelihood unless configured."""
HUBER_C = 1.345
"""Huber's threshold in standard deviations: 95 % efficiency at the Gaussian (Huber 1981)."""
VB_ITERATIONS = 10
"""Variational-Bayes iterations of the Kalman filters' Student-t update."""


# -- the kernels the models share --------------------------------------------------------------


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


# -- the models -----------------------------------------------------------------------------------


class NoiseModel(ABC):
    """The density of a bearing's error about its true value."""

    @abstractmethod
    def information(self, sigma_rad: float = 1.0) -> float:
        """Fisher information of one bearing about its true value, rad^-2.

        :param sigma_rad: the noise's standard deviation or scale, radians; at the default
            1 the information is in units of ``1 / sigma^2``.
        """


@dataclass(frozen=True)
class LikelihoodSettings:
    """The numbers of a filter configuration a likelihood may read (the names of
    :class:`~ppf_tma.core.filters.config.FilterConfig`'s fields).

    :param likelihood_nu: degrees of freedom of ``student-t``.
    :param huber_c: Huber's threshold ``c`` in standard deviations.
    :param vb_iterations: variational-Bayes iterations of the Kalman filters' ``student-t``
        update.
    """

    likelihood_nu: float = STUDENT_T_NU
    huber_c: float = HUBER_C
    vb_iterations: int = VB_ITERATIONS


class LikelihoodModel(NoiseModel):
    """A noise model the filters weigh bearings with (module doc); ``u = r / sigma``.

    A subclass sets :attr:`name` (the spelling of ``FilterConfig.likelihood`` and of a cell's
    ``+name``), :attr:`settings` and :meth:`of`, and is entered in :data:`LIKELIHOOD_MODELS`.
    """

    name: ClassVar[str]
    """The likelihood's name."""
    gaussian: ClassVar[bool] = False
    """Whether it is the Gaussian, whose Kalman update is the plain one."""
    settings: ClassVar[tuple[str, ...]] = ()
    """The fields of :class:`LikelihoodSettings` it reads in every filter."""
    kalman_settings: ClassVar[tuple[str, ...]] = ()
    """The fields it reads only in the Kalman filters' update."""

    @classmethod
    @abstractmethod
    def of(cls, settings: LikelihoodSettings) -> LikelihoodModel:
        """The model with a configuration's settings.

        :param settings: the configuration's numbers.
        """

    @abstractmethod
    def log_likelihood(self, u: FloatArray) -> FloatArray:
        """``log g(u)`` in place, up to a constant (0 at ``u = 0``).

        :param u: normalised residuals, any shape; overwritten.
        :returns: ``u``, now holding the log-likelihood.
        """

    @abstractmethod
    def rho_and_weight(self, u: FloatArray) -> tuple[FloatArray, FloatArray]:
        """The loss ``rho(u) = -log g(u)`` and the IRLS weight ``w(u) = rho'(u) / u``.

        :param u: normalised residuals, any shape.
        """

    @abstractmethod
    def kalman_variance(
        self, innovation: FloatArray, prior_var: FloatArray, var: float
    ) -> FloatArray:
        """The effective noise variance ``sigma^2 / lambda`` of the robust Kalman update.

        :param innovation: wrapped innovations ``nu`` ``(R, ...)``.
        :param prior_var: predicted bearing variances without the noise ``a`` ``(R, ...)``.
        :param var: the bearing noise variance ``sigma^2``.
        :returns: ``(R, ...)``.
        """

    @abstractmethod
    def predictive_log_likelihood(
        self, innovation: FloatArray, innovation_var: FloatArray
    ) -> FloatArray:
        """Log predictive density of innovations, up to a constant shared by every
        component of a bank.

        :param innovation: innovations ``(R, M)``.
        :param innovation_var: their variances ``S = a + sigma^2`` ``(R, M)``.
        """

    def score_and_slope(self, u: FloatArray) -> tuple[FloatArray, FloatArray]:
        """The score ``psi(u) = rho'(u)`` and its slope ``psi'(u)``: the moments of the
        batch estimator's sandwich covariance
        (:func:`~ppf_tma.core.filters.mle_cost.score_moments`).  This default takes
        ``psi = w u`` from :meth:`rho_and_weight` and its slope by a central difference; a
        model with a closed form overrides it.

        :param u: normalised residuals, any shape.
        """
        step = 1e-5
        _, weight = self.rho_and_weight(u)
        _, w_up = self.rho_and_weight(u + step)
        _, w_down = self.rho_and_weight(u - step)
        slope = ((u + step) * w_up - (u - step) * w_down) / (2.0 * step)
        return u * weight, np.asarray(slope)

    def summary(self) -> str:
        """Its parameters for a log line (``nu = 3``), empty when it has none."""
        return ""


@dataclass(frozen=True)
class Gaussian(LikelihoodModel):
    """The Gaussian: ``log g = -u^2 / 2``, ``w = 1``, information ``1 / sigma^2``; its Kalman
    update is the ordinary one (``lambda = 1``) and its predictive ``N(nu; 0, S)``."""

    name: ClassVar[str] = "gaussian"
    gaussian: ClassVar[bool] = True

    @classmethod
    def of(cls, settings: LikelihoodSettings) -> Gaussian:
        """The Gaussian (it reads no setting)."""
        return cls()

    def information(self, sigma_rad: float = 1.0) -> float:
        """``1 / sigma^2``."""
        return 1.0 / sigma_rad**2

    def log_likelihood(self, u: FloatArray) -> FloatArray:
        """``-u^2 / 2`` in place (eq. 6 with the Gaussian of Section 3)."""
        u *= u
        u *= -0.5
        return u

    def rho_and_weight(self, u: FloatArray) -> tuple[FloatArray, FloatArray]:
        """``u^2 / 2`` and 1."""
        return 0.5 * u * u, np.ones_like(u)

    def score_and_slope(self, u: FloatArray) -> tuple[FloatArray, FloatArray]:
        """``u`` and 1."""
        return np.asarray(u), np.ones_like(u)

    def kalman_variance(
        self, innovation: FloatArray, prior_var: FloatArray, var: float
    ) -> FloatArray:
        """``sigma^2`` everywhere."""
        return np.full(innovation.shape, var)

    def predictive_log_likelihood(
        self, innovation: FloatArray, innovation_var: FloatArray
    ) -> FloatArray:
        """``log N(nu; 0, S)``."""
        return np.asarray(
            -0.5
            * (innovation * innovation / innovation_var + np.log(2.0 * math.pi * innovation_var))
        )


@dataclass(frozen=True)
class StudentT(LikelihoodModel):
    """Student-t with ``nu`` degrees of freedom and scale ``sigma``:
    ``log g = -(nu + 1)/2 log1p(u^2 / nu)`` (the log of the density divided by its maximum),
    ``w = (nu + 1) / (nu + u^2)``, information ``(nu + 1) / ((nu + 3) sigma^2)`` (Lange, Little
    & Taylor 1989).

    Its Kalman update is the variational-Bayes update of Agamennoni, Nieto and Nebot (2012),
    "Approximate inference in state-space models with heavy-tailed noise", IEEE TSP 60(10),
    for a noise ``N(0, sigma^2 / lambda)``, ``lambda ~ Gamma(nu/2, nu/2)``: alternate the
    Gaussian update with ``sigma^2 / E[lambda]`` and
    ``E[lambda] = (nu + 1) / (nu + E[(z - h x)^2] / sigma^2)``, the expectation over the updated
    Gaussian (``r^2 + h P^+ h^T`` of the linearised model), ``vb_iterations`` times from
    ``E[lambda] = 1``.  In normalised units ``u = nu / sigma``, ``k = a / sigma^2`` it is the
    scalar recursion ``E = u^2 / (1 + k l)^2 + k / (1 + k l)``, ``l = (nu + 1) / (nu + E)``.
    Its predictive is ``t_nu(nu; 0, S)`` with the scale ``S = a + sigma^2`` (Roth, Özkan and
    Gustafsson 2013, "A Student's t filter for heavy tailed process and measurement noise",
    ICASSP).

    :param nu: degrees of freedom (> 0).
    :param vb_iterations: variational-Bayes iterations of the Kalman update (>= 1).
    """

    name: ClassVar[str] = "student-t"
    settings: ClassVar[tuple[str, ...]] = ("likelihood_nu",)
    kalman_settings: ClassVar[tuple[str, ...]] = ("vb_iterations",)

    nu: float = STUDENT_T_NU
    vb_iterations: int = VB_ITERATIONS

    @classmethod
    def of(cls, settings: LikelihoodSettings) -> StudentT:
        """The Student-t of ``likelihood_nu`` and ``vb_iterations``."""
        return cls(settings.likelihood_nu, settings.vb_iterations)

    def information(self, sigma_rad: float = 1.0) -> float:
        """``(nu + 1) / ((nu + 3) sigma^2)``."""
        return (self.nu + 1.0) / ((self.nu + 3.0) * sigma_rad**2)

    def log_likelihood(self, u: FloatArray) -> FloatArray:
        """``-(nu + 1)/2 log1p(u^2 / nu)`` in place."""
        nu = self.nu
        u *= u
        u *= 1.0 / nu
        np.log1p(u, out=u)
        u *= -0.5 * (nu + 1.0)
        return u

    def rho_and_weight(self, u: FloatArray) -> tuple[FloatArray, FloatArray]:
        """``(nu + 1)/2 log1p(u^2 / nu)`` and :func:`student_t_weight`."""
        nu = self.nu
        return 0.5 * (nu + 1.0) * np.log1p(u * u / nu), student_t_weight(u, nu)

    def score_and_slope(self, u: FloatArray) -> tuple[FloatArray, FloatArray]:
        """``(nu + 1) u / (nu + u^2)`` and ``(nu + 1) (nu - u^2) / (nu + u^2)^2``."""
        nu = self.nu
        d = nu + u * u
        return (nu + 1.0) * u / d, (nu + 1.0) * (nu - u * u) / (d * d)

    def kalman_variance(
        self, innovation: FloatArray, prior_var: FloatArray, var: float
    ) -> FloatArray:
        """``sigma^2 / E[lambda]`` after ``vb_iterations`` of the recursion (class doc)."""
        u2 = innovation * innovation / var
        k = prior_var / var
        nu = self.nu
        scale = np.ones(innovation.shape)  # E[lambda]
        shrink = np.empty(innovation.shape)  # (sigma^2 / lambda) / S
        for _ in range(self.vb_iterations):
            np.multiply(k, scale, out=shrink)
            shrink += 1.0
            np.reciprocal(shrink, out=shrink)
            np.multiply(u2, shrink, out=scale)
            scale += k
            scale *= shrink  # E[(z - h x)^2] / sigma^2 = shrink (u^2 shrink + k)
            scale += nu
            np.divide(nu + 1.0, scale, out=scale)
        return np.asarray(var / scale)

    def predictive_log_likelihood(
        self, innovation: FloatArray, innovation_var: FloatArray
    ) -> FloatArray:
        """``log t_nu(nu; 0, S)`` up to a constant."""
        log_scale = 0.5 * np.log(innovation_var)
        nu = self.nu
        return np.asarray(
            -0.5 * (nu + 1.0) * np.log1p(innovation * innovation / (nu * innovation_var))
            - log_scale
        )

    def summary(self) -> str:
        """``nu = 3``."""
        return f"nu = {self.nu:g}"


@dataclass(frozen=True)
class Huber(LikelihoodModel):
    """Huber's least-favourable density (Huber 1964): ``log g = -rho(u)`` with
    ``rho(u) = u^2 / 2`` for ``|u| <= c`` and ``c |u| - c^2 / 2`` beyond,
    ``w = min(1, c / |u|)``.

    Its Fisher information is that of the density ``exp(-rho(u))`` (Gaussian centre, Laplace
    tails), ``E[rho''] = P(|u| <= c)`` under that density:
    ``sqrt(2 pi) (2 Phi(c) - 1) / (sqrt(2 pi) (2 Phi(c) - 1) + 2 exp(-c^2 / 2) / c)`` over
    ``sigma^2`` (0.774 at ``c = 1.345``).  Its Kalman update is the Huber M-estimate of the
    linearised measurement with the Gaussian prior (the regression form of Karlgaard and
    Schaub 2007, "Huber-based divided difference filtering", JGCD 30(3), with the prior's
    residuals left quadratic), i.e. IRLS run to its fixed point, which for one scalar bearing
    is closed: the weight is 1 when ``|u| <= c (1 + k)`` and ``c / (|u| - c k)`` beyond, so the
    state moves by ``c P h^T / sigma`` at most (Huber's bounded influence).  Its predictive is
    ``-rho(nu / sqrt(S)) - log(S) / 2``.

    :param c: the threshold in standard deviations (> 0).
    """

    name: ClassVar[str] = "huber"
    settings: ClassVar[tuple[str, ...]] = ("huber_c",)

    c: float = HUBER_C

    @classmethod
    def of(cls, settings: LikelihoodSettings) -> Huber:
        """The Huber loss of ``huber_c``."""
        return cls(settings.huber_c)

    def information(self, sigma_rad: float = 1.0) -> float:
        """The information of ``exp(-rho)`` (class doc)."""
        c = self.c
        inside = math.sqrt(2.0 * math.pi) * math.erf(c / math.sqrt(2.0))
        outside = 2.0 * math.exp(-0.5 * c * c) / c
        return inside / ((inside + outside) * sigma_rad**2)

    def log_likelihood(self, u: FloatArray) -> FloatArray:
        """:func:`huber_log_likelihood` in place."""
        return huber_log_likelihood(u, self.c)

    def rho_and_weight(self, u: FloatArray) -> tuple[FloatArray, FloatArray]:
        """``rho(u)`` and :func:`huber_weight`."""
        c = self.c
        a = np.abs(u)
        return np.where(a <= c, 0.5 * u * u, c * a - 0.5 * c * c), huber_weight(u, c)

    def score_and_slope(self, u: FloatArray) -> tuple[FloatArray, FloatArray]:
        """``clip(u, -c, c)`` and ``1`` inside ``|u| <= c``, 0 beyond."""
        c = self.c
        return np.clip(u, -c, c), (np.abs(u) <= c).astype(np.float64)

    def kalman_variance(
        self, innovation: FloatArray, prior_var: FloatArray, var: float
    ) -> FloatArray:
        """``sigma^2`` over the fixed point's weight (class doc)."""
        u2 = innovation * innovation / var
        k = prior_var / var
        c = self.c
        u = np.sqrt(u2)
        with np.errstate(divide="ignore"):
            weight = np.where(u > c * (1.0 + k), c / (u - c * k), 1.0)
        return np.asarray(var / weight)

    def predictive_log_likelihood(
        self, innovation: FloatArray, innovation_var: FloatArray
    ) -> FloatArray:
        """``-rho(nu / sqrt(S)) - log(S) / 2``."""
        log_scale = 0.5 * np.log(innovation_var)
        u = innovation / np.sqrt(innovation_var)
        return np.asarray(huber_log_likelihood(u, self.c) - log_scale)

    def summary(self) -> str:
        """``c = 1.345``."""
        return f"c = {self.c:g}"


# -- the registry ------------------------------------------------------------------------------

LIKELIHOOD_MODELS: dict[str, type[LikelihoodModel]] = {
    model.name: model for model in (Gaussian, StudentT, Huber)
}
"""Every likelihood by name: the one place ``FilterConfig.likelihood`` is resolved."""
DEFAULT_LIKELIHOOD = Gaussian.name
"""The likelihood of a filter that names none (left out of a cell's label)."""


def likelihood_type(name: str) -> type[LikelihoodModel]:
    """The class of a likelihood.

    :param name: a name of :data:`LIKELIHOOD_MODELS`.
    :raises ValueError: naming the likelihoods, for any other name.
    """
    model = LIKELIHOOD_MODELS.get(name)
    if model is None:
        raise ValueError(f"likelihood must be one of {', '.join(LIKELIHOOD_MODELS)}, got {name!r}")
    return model


def likelihood_model(name: str, settings: LikelihoodSettings | None = None) -> LikelihoodModel:
    """The likelihood *name* with a configuration's settings.

    :param name: a name of :data:`LIKELIHOOD_MODELS`.
    :param settings: the configuration's numbers (None: the defaults).
    :raises ValueError: for an unknown name.
    """
    return likelihood_type(name).of(settings or LikelihoodSettings())


def likelihood_suffix(name: str) -> str:
    """``+name`` of a cell's or a run's label; empty for :data:`DEFAULT_LIKELIHOOD`.

    :param name: a likelihood's name.
    """
    return "" if name == DEFAULT_LIKELIHOOD else f"+{name}"

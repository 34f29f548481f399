"""The possibility particle filter, Algorithm 1 of Ristic, Houssineau and Arulampalam."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ppf_tma.core.arrays import BoolArray, FloatArray, IntArray
from ppf_tma.core.filters.config import ESTIMATES_BY_NAME, FilterConfig
from ppf_tma.core.filters.moments import (
    all_finite,
    weighted_mean,
)
from ppf_tma.core.filters.particle_base import ParticleFilterBase
from ppf_tma.core.filters.sampling import SAMPLINGS_BY_NAME
from ppf_tma.core.models import process_noise_cov
from ppf_tma.core.possibility import pour_weights, water_pour


class PossibilityParticleFilter(ParticleFilterBase):
    """Possibility particle filter (PPF), vectorised over runs and particles.

    Weights are possibilities, kept in log space and normalised by their maximum.  Resampling
    draws ancestors from the water-poured probabilities ``P*({w})`` and *keeps* the ancestors'
    weights (Alg. 1 lines 12-18), so the weights carry the supremum-based posterior.

    :param config: filter configuration; ``config.ppf`` selects the variant.
    :param rng: one generator or one per run.
    """

    name = "ppf"
    extra_rows = 1  # the spare log-weights

    def __init__(
        self, config: FilterConfig, rng: np.random.Generator | Sequence[np.random.Generator]
    ) -> None:
        super().__init__(config, rng)
        # The resampled log-weights are written here; the two arrays swap.
        self._spare_log_w: FloatArray = np.empty((self.runs, self.particle_count))
        self._normalised = False
        self._init_sampling = SAMPLINGS_BY_NAME[self.config.ppf.init_sampling]
        self._prediction_sampling = SAMPLINGS_BY_NAME[self.config.ppf.prediction_sampling]
        self._point_estimate_kind = ESTIMATES_BY_NAME[self.config.ppf.estimate]

    def _draw_prior(self, cov: FloatArray) -> FloatArray:
        """Alg. 1 line 1: ``x_1 ~ P*(pi_1)`` (``max_entropy``) or the Gaussian ``N(mu, P_1)``
        (``config.ppf.init_sampling``, :mod:`~ppf_tma.core.filters.sampling`)."""
        return self._init_sampling.draw(self.rngs, self._noise, lambda: cov)

    def _draw_process_noise(self, dt: float) -> FloatArray:
        """Alg. 1 line 5: ``x_k- ~ P*(phi(. | x_{k-1}))`` or Gaussian process noise
        (``config.ppf.prediction_sampling``)."""
        q = self.config.process_noise
        return self._prediction_sampling.draw(
            self.rngs, self._noise, lambda: process_noise_cov(dt, q)
        )

    def _init_weights(self, prior_sq_dist: FloatArray) -> None:
        """Alg. 1 lines 1-2: ``w = pi_1(x) / max``, in log space."""
        self.log_w = -0.5 * prior_sq_dist
        self._normalise()

    def _predict(self, dt: float, ownship_term: FloatArray) -> FloatArray:
        white = super()._predict(dt, ownship_term)
        if self.config.ppf.transition_weighting:
            # Alg. 1 line 6: w_k- = phi(x_k- | x_{k-1}) w_{k-1}, phi = exp(-|white|^2 / 2).
            self.log_w -= 0.5 * (white * white).sum(axis=1)
        return white

    def _update(self, log_likelihood: FloatArray, detected: BoolArray | None) -> None:
        """Alg. 1 lines 7 and 11: ``w~ = w g(x, z)``, normalised by the maximum.

        A run without a bearing has ``g = 1``: its predicted weights are only renormalised
        by their maximum, which leaves them unchanged unless ``transition_weighting``
        (Alg. 1 line 6) scaled them in the prediction.
        """
        self.log_w += log_likelihood
        self._normalise()

    def _normalise(self) -> None:
        """``log_w -= max log_w`` per run (Alg. 1 lines 11, 18); records whether every
        maximum was finite (then every row's maximum is now exactly 0)."""
        top = np.maximum.reduce(self.log_w, axis=1, keepdims=True)
        self.log_w -= top
        self._normalised = all_finite(top)

    def probabilities(self) -> FloatArray:
        """Water-poured probabilities ``P*({w})`` of the weights (Alg. 1 line 13)."""
        return water_pour(self.log_w)

    def _step_probabilities(self) -> FloatArray:
        """:meth:`probabilities` into the buffer the resampling reads.

        When every row's maximum was finite at the update, the log-weights are normalised
        to a maximum of exactly 0 and hold no NaN or ``+inf``, so ``exp(log_w)`` are the
        weights :func:`~ppf_tma.core.possibility.water_pour` would compute (its checks and
        its maximum are skipped); otherwise :func:`water_pour` decides (and raises).
        """
        if not self._normalised:
            return water_pour(self.log_w)
        return pour_weights(np.exp(self.log_w, out=self._probabilities))

    def _point_estimate(self, probabilities: FloatArray) -> FloatArray:
        """MAP particle (Alg. 1 lines 9-10) or the mean under ``P*({w})``."""
        if not self._point_estimate_kind.is_mean:
            return self.map_particle()
        return weighted_mean(probabilities, self.cloud, self._spare)

    def _estimate_is_mean(self) -> bool:
        """The estimate is the mean unless ``config.ppf.estimate`` is ``map``."""
        return self._point_estimate_kind.is_mean

    def _resample(self, detected: BoolArray | None) -> None:
        """Alg. 1 lines 12-18: ``a_j ~ P*({w})``, keep the ancestors' weights, renormalise.

        A run without a bearing keeps its cloud and its weights (identity ancestors).  The
        renormalisation changes no number when every run kept its particle of weight 1 (log
        weight exactly 0, the MAP particle, always drawn unless rounding starves it), and is
        then skipped.
        """
        counts = self._resample_cloud(detected, (self.log_w, self._spare_log_w))
        self._swap_buffers()
        if not (self._normalised and self._kept_map_particle(counts, detected)):
            self._normalise()

    def _swap_buffers(self) -> None:
        """Swap the clouds and the log-weights with their spares."""
        super()._swap_buffers()
        self.log_w, self._spare_log_w = self._spare_log_w, self.log_w

    def _group(self, lo: int, hi: int) -> ParticleFilterBase:
        """:meth:`ParticleFilterBase._group`, with the spare log-weights sliced too."""
        part = super()._group(lo, hi)
        assert isinstance(part, PossibilityParticleFilter)
        part._spare_log_w = self._spare_log_w[lo:hi]
        return part

    def _kept_map_particle(self, counts: IntArray, detected: BoolArray | None) -> bool:
        """Whether every run's resampled cloud holds its MAP particle.

        :param counts: the resampling's copy counts ``(R, N)``.
        :param detected: the step's detection mask (a missed run keeps every particle).
        """
        if self.runs == 1:
            missed = detected is not None and not detected[0]
            return missed or bool(counts[0, self._map_index[0]] > 0)
        kept = counts[np.arange(self.runs), self._map_index] > 0
        if detected is not None:
            kept |= ~detected
        return bool(kept.all())

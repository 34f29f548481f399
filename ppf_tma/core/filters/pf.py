"""The standard bootstrap particle filter the paper compares against."""

from __future__ import annotations

import numpy as np

from ppf_tma.core.arrays import BoolArray, FloatArray
from ppf_tma.core.filters.moments import weighted_mean
from ppf_tma.core.filters.particle_base import ParticleFilterBase


class ParticleFilter(ParticleFilterBase):
    """Bootstrap PF: Gaussian prior, transition-prior proposal, Gaussian likelihood (or
    Student-t, ``config.likelihood``), systematic resampling every scan, weighted-mean
    estimate.

    Weights are probabilities, kept in log space and normalised by their sum.

    :param config: filter configuration (``config.ppf`` is ignored).
    :param rng: one generator or one per run.
    """

    name = "pf"

    def _init_weights(self, prior_sq_dist: FloatArray) -> None:
        """Samples from the prior carry equal weights."""
        self.log_w = np.full((self.runs, self.particle_count), -np.log(self.particle_count))

    def _update(self, log_likelihood: FloatArray, detected: BoolArray | None) -> None:
        """``w ∝ w g(x, z)``, normalised by the sum (log-sum-exp); the runs without a bearing
        keep their weights as they are.  Computed in the likelihood's rows."""
        log_w = np.add(self.log_w, log_likelihood, out=log_likelihood)
        top = log_w.max(axis=1, keepdims=True)
        shifted = np.subtract(log_w, top, out=self._rows[1])
        total = np.add.reduce(np.exp(shifted, out=shifted), axis=1, keepdims=True)
        log_w -= top + np.log(total)
        np.copyto(self.log_w, log_w, where=True if detected is None else detected[:, None])

    def probabilities(self) -> FloatArray:
        """Normalised weights ``exp(log_w)``."""
        return np.exp(self.log_w)

    def _step_probabilities(self) -> FloatArray:
        """:meth:`probabilities` into the buffer the resampling reads."""
        return np.exp(self.log_w, out=self._probabilities)

    def _point_estimate(self, probabilities: FloatArray) -> FloatArray:
        """Weighted mean of the particles."""
        return weighted_mean(probabilities, self.cloud, self._spare)

    def _estimate_is_mean(self) -> bool:
        """The estimate is the weighted mean."""
        return True

    def _resample(self, detected: BoolArray | None) -> None:
        """Systematic resampling; the weights become uniform.  A run without a bearing keeps
        its cloud, and its weights are uniform already (every step ends uniform)."""
        self._resample_cloud(detected)
        self._swap_buffers()
        self.log_w.fill(-np.log(self.particle_count))

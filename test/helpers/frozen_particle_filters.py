"""A frozen copy of the particle filters' numerics as of commit bea8047 (before the speed-ups).

``test_core_bit_identity`` runs these next to the package's filters on the same seeds and
requires every output (state, covariance, MAP particle, particles, weights) to be equal bit
for bit.  Nothing here may change: it is the yardstick, not code to maintain.  Input
validation is left out (the package's filters check their inputs); everything that touches a
number is copied as it was.  Only helpers the speed-ups leave alone are imported (the
configuration, the process-noise factor and covariance, the ownship term and ``P*`` of a
Gaussian possibility).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from ppf_tma.core.filters.config import FilterConfig, PriorConfig
from ppf_tma.core.models import ownship_term, process_noise_cov, process_noise_factor
from ppf_tma.core.possibility import MaxEntropyGaussian

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

_MAX_NEWTON_ITERATIONS = 60


# -- possibility.py ---------------------------------------------------------------------------


def water_pour(log_w: npt.ArrayLike) -> FloatArray:
    w = possibility_weights(log_w)
    return np.minimum(w, water_level(w))


def possibility_weights(log_w: npt.ArrayLike) -> FloatArray:
    lw = np.asarray(log_w, dtype=np.float64)
    top = lw.max(axis=-1, keepdims=True)
    empty = np.isneginf(top)
    if empty.any():
        lw = np.where(empty, 0.0, lw)
        top = np.where(empty, 0.0, top)
    return np.exp(lw - top)


def water_level(w: FloatArray) -> FloatArray:
    n = w.shape[-1]
    c = np.full((*w.shape[:-1], 1), 1.0 / n)
    k_prev = np.full(c.shape, -1, dtype=np.int64)
    active = np.ones(c.shape, dtype=bool)
    for _ in range(_MAX_NEWTON_ITERATIONS):
        f = np.minimum(w, c).sum(axis=-1, keepdims=True)
        k = np.count_nonzero(w > c, axis=-1, keepdims=True)
        settled = (k == k_prev) | (k == 0)
        active &= ~settled
        if not active.any():
            return c
        c = np.where(active, c + (1.0 - f) / np.maximum(k, 1), c)
        k_prev = k
    if active.any():
        c = np.where(active, water_level_sorted(w), c)
    return c


def water_level_sorted(w: FloatArray) -> FloatArray:
    desc = -np.sort(-w, axis=-1)
    n = w.shape[-1]
    k = np.arange(1, n + 1)
    tail = np.sum(desc, axis=-1, keepdims=True) - np.cumsum(desc, axis=-1)
    levels = (1.0 - tail) / k
    next_w = np.concatenate([desc[..., 1:], np.zeros((*w.shape[:-1], 1))], axis=-1)
    ok = levels >= next_w
    first = np.argmax(ok, axis=-1)[..., None]
    return np.take_along_axis(levels, first, axis=-1)


# -- resampling.py ----------------------------------------------------------------------------


def systematic(probabilities: npt.ArrayLike, uniforms: npt.ArrayLike) -> IntArray:
    p = np.asarray(probabilities, dtype=np.float64)
    runs, n = p.shape
    u = np.asarray(uniforms, dtype=np.float64).reshape(runs, 1)
    cdf = np.cumsum(p, axis=1)
    cdf *= n / cdf[:, -1:]
    first = np.empty((runs, n), dtype=np.int64)
    first[:, 0] = 0
    first[:, 1:] = np.ceil(cdf[:, :-1] - u)
    np.clip(first, 0, n, out=first)
    first += np.arange(runs)[:, None] * n
    owners = np.cumsum(np.bincount(first.ravel(), minlength=runs * n + 1)[: runs * n]) - 1
    return owners.reshape(runs, n) - np.arange(runs)[:, None] * n


# -- models.py --------------------------------------------------------------------------------


def bearing_residual(
    east_m: npt.ArrayLike, north_m: npt.ArrayLike, bearing_rad: npt.ArrayLike
) -> FloatArray:
    x = np.asarray(east_m, dtype=np.float64)
    y = np.asarray(north_m, dtype=np.float64)
    z = np.asarray(bearing_rad, dtype=np.float64)
    sin_z, cos_z = np.sin(z), np.cos(z)
    return np.arctan2(y * sin_z - x * cos_z, x * sin_z + y * cos_z)


# -- filters/base.py --------------------------------------------------------------------------


def prior_moments(
    bearing_rad: FloatArray, ownship_velocity: FloatArray, prior: PriorConfig
) -> tuple[FloatArray, FloatArray]:
    s, c = np.sin(bearing_rad), np.cos(bearing_rad)
    r_bar, s_r, s_b = prior.range_m, prior.range_sigma_m, prior.bearing_sigma_rad
    mean = np.stack(
        [r_bar * s, -ownship_velocity[:, 0], r_bar * c, -ownship_velocity[:, 1]], axis=-1
    )
    cross = (r_bar * s_b) ** 2
    cov = np.zeros((bearing_rad.shape[0], 4, 4))
    cov[:, 0, 0] = s_r**2 * s**2 + cross * c**2
    cov[:, 2, 2] = s_r**2 * c**2 + cross * s**2
    cov[:, 0, 2] = cov[:, 2, 0] = (s_r**2 - cross) * s * c
    cov[:, 1, 1] = cov[:, 3, 3] = prior.velocity_sigma_mps**2
    return mean, cov


def weighted_mean(probabilities: FloatArray, cloud: FloatArray) -> FloatArray:
    return np.asarray((probabilities[:, None, :] * cloud).sum(axis=-1))


def weighted_moments(
    probabilities: FloatArray, cloud: FloatArray
) -> tuple[FloatArray, FloatArray]:
    mean = weighted_mean(probabilities, cloud)
    dev = cloud - mean[:, :, None]
    weighted = probabilities[:, None, :] * dev
    cov = np.stack([(weighted * dev[:, j : j + 1]).sum(axis=-1) for j in range(4)], 2)
    return mean, cov


def gather_cloud(cloud: FloatArray, ancestors: IntArray) -> FloatArray:
    runs, dim, n = cloud.shape
    rows = (np.arange(runs * dim) * n).reshape(runs, dim, 1)
    return np.take(cloud.reshape(-1), ancestors[:, None, :] + rows)


class FrozenParticleFilterBase:
    """The old ``ParticleFilterBase`` numerics; ``initialise`` and ``step`` return the
    estimate's state, covariance and MAP particle as a dict."""

    def __init__(
        self, config: FilterConfig, rng: np.random.Generator | Sequence[np.random.Generator]
    ) -> None:
        self.config = config
        self.rngs = [rng] if isinstance(rng, np.random.Generator) else list(rng)
        self.runs = len(self.rngs)
        self.n = config.particles
        self.cloud: FloatArray = np.zeros((self.runs, 4, self.n))
        self.log_w: FloatArray = np.zeros((self.runs, self.n))
        self._noise: FloatArray = np.empty((self.runs, 4, self.n))
        self._probabilities: FloatArray = np.full((self.runs, self.n), 1.0 / self.n)
        self.ownship: FloatArray = np.zeros((self.runs, 4))
        self.time_s = 0.0

    def initialise(
        self, bearing_rad: npt.ArrayLike, ownship: npt.ArrayLike, time_s: float = 0.0
    ) -> dict[str, FloatArray]:
        z = np.array(np.broadcast_to(np.asarray(bearing_rad, dtype=np.float64), (self.runs,)))
        own = np.array(np.broadcast_to(np.asarray(ownship, dtype=np.float64), (self.runs, 4)))
        mean, cov = prior_moments(z, own[:, [1, 3]], self.config.prior)
        chol = np.linalg.cholesky(cov)
        white = self._draw_prior(cov)
        self.cloud = mean[:, :, None] + np.matmul(chol, white)
        self._init_weights((white * white).sum(axis=1))
        self.ownship, self.time_s = own, float(time_s)
        return self._finish()

    def step(
        self,
        bearing_rad: npt.ArrayLike,
        ownship: npt.ArrayLike,
        time_s: float,
        sigma_rad: float | None = None,
        detected: BoolArray | None = None,
    ) -> dict[str, FloatArray]:
        z = np.array(np.broadcast_to(np.asarray(bearing_rad, dtype=np.float64), (self.runs,)))
        if detected is not None:
            z[~detected] = 0.0
        own = np.array(np.broadcast_to(np.asarray(ownship, dtype=np.float64), (self.runs, 4)))
        sigma = self.config.bearing_sigma_rad if sigma_rad is None else float(sigma_rad)
        dt = float(time_s) - self.time_s
        self._predict(dt, ownship_term(self.ownship, own, dt))
        residual = bearing_residual(self.cloud[:, 0], self.cloud[:, 2], z[:, None])
        log_likelihood = self._log_likelihood(residual, sigma)
        if detected is not None:
            log_likelihood[~detected] = 0.0
        self._update(log_likelihood, detected)
        self.ownship, self.time_s = own, float(time_s)
        estimate = self._finish()
        self._resample(detected)
        return estimate

    def _log_likelihood(self, residual: FloatArray, sigma: float) -> FloatArray:
        residual *= 1.0 / sigma
        residual *= residual
        if self.config.likelihood == "gaussian":
            residual *= -0.5
            return residual
        nu = self.config.likelihood_nu
        residual *= 1.0 / nu
        np.log1p(residual, out=residual)
        residual *= -0.5 * (nu + 1.0)
        return residual

    def _draw_standard_normal(self) -> FloatArray:
        for r, rng in enumerate(self.rngs):
            rng.standard_normal(out=self._noise[r])
        return self._noise

    def _draw_prior(self, cov: FloatArray) -> FloatArray:
        return self._draw_standard_normal()

    def _draw_process_noise(self, dt: float) -> FloatArray:
        return self._draw_standard_normal()

    def _predict(self, dt: float, ownship_term: FloatArray) -> FloatArray:
        x = self.cloud
        x[:, 0] += dt * x[:, 1]
        x[:, 2] += dt * x[:, 3]
        x -= ownship_term[:, :, None]
        white = self._draw_process_noise(dt)
        a, b, c = process_noise_factor(dt, self.config.process_noise)
        for pos, vel in ((0, 1), (2, 3)):
            x[:, pos] += a * white[:, pos]
            x[:, vel] += b * white[:, pos]
            x[:, vel] += c * white[:, vel]
        return white

    def _uniforms(self) -> FloatArray:
        return np.array([rng.random() for rng in self.rngs])

    def _ancestors(self, detected: BoolArray | None) -> IntArray:
        ancestors = systematic(self._probabilities, self._uniforms())
        if detected is not None:
            ancestors[~detected] = np.arange(self.n)
        return ancestors

    def _finish(self) -> dict[str, FloatArray]:
        self._probabilities = self.probabilities()
        state = self._point_estimate(self._probabilities)
        cov = weighted_moments(self._probabilities, self.cloud)[1]
        return {
            "state": state,
            "covariance": cov,
            "map_state": self.map_particle(),
        }

    def map_particle(self) -> FloatArray:
        best = np.argmax(self.log_w, axis=1)
        return np.array(self.cloud[np.arange(self.runs), :, best])

    def probabilities(self) -> FloatArray:
        raise NotImplementedError

    def _init_weights(self, prior_sq_dist: FloatArray) -> None:
        raise NotImplementedError

    def _update(self, log_likelihood: FloatArray, detected: BoolArray | None) -> None:
        raise NotImplementedError

    def _point_estimate(self, probabilities: FloatArray) -> FloatArray:
        raise NotImplementedError

    def _resample(self, detected: BoolArray | None) -> None:
        raise NotImplementedError


class FrozenParticleFilter(FrozenParticleFilterBase):
    """The old bootstrap PF."""

    def _init_weights(self, prior_sq_dist: FloatArray) -> None:
        self.log_w = np.full((self.runs, self.n), -np.log(self.n))

    def _update(self, log_likelihood: FloatArray, detected: BoolArray | None) -> None:
        log_w = self.log_w + log_likelihood
        top = log_w.max(axis=1, keepdims=True)
        log_w -= top + np.log(np.exp(log_w - top).sum(axis=1, keepdims=True))
        self.log_w = log_w if detected is None else np.where(detected[:, None], log_w, self.log_w)

    def probabilities(self) -> FloatArray:
        return np.exp(self.log_w)

    def _point_estimate(self, probabilities: FloatArray) -> FloatArray:
        return weighted_mean(probabilities, self.cloud)

    def _resample(self, detected: BoolArray | None) -> None:
        self.cloud = gather_cloud(self.cloud, self._ancestors(detected))
        self.log_w = np.full((self.runs, self.n), -np.log(self.n))


class FrozenPossibilityParticleFilter(FrozenParticleFilterBase):
    """The old PPF."""

    def _draw_prior(self, cov: FloatArray) -> FloatArray:
        if self.config.ppf.init_sampling == "gaussian":
            return self._draw_standard_normal()
        for r, rng in enumerate(self.rngs):
            self._noise[r] = MaxEntropyGaussian.from_cov(cov[r]).sample_standard(rng, (self.n,)).T
        return self._noise

    def _draw_process_noise(self, dt: float) -> FloatArray:
        if self.config.ppf.prediction_sampling == "gaussian":
            return self._draw_standard_normal()
        sampler = MaxEntropyGaussian.from_cov(process_noise_cov(dt, self.config.process_noise))
        for r, rng in enumerate(self.rngs):
            self._noise[r] = sampler.sample_standard(rng, (self.n,)).T
        return self._noise

    def _init_weights(self, prior_sq_dist: FloatArray) -> None:
        self.log_w = -0.5 * prior_sq_dist
        self.log_w -= self.log_w.max(axis=1, keepdims=True)

    def _predict(self, dt: float, ownship_term: FloatArray) -> FloatArray:
        white = super()._predict(dt, ownship_term)
        if self.config.ppf.transition_weighting:
            self.log_w -= 0.5 * (white * white).sum(axis=1)
        return white

    def _update(self, log_likelihood: FloatArray, detected: BoolArray | None) -> None:
        self.log_w += log_likelihood
        self.log_w -= self.log_w.max(axis=1, keepdims=True)

    def probabilities(self) -> FloatArray:
        return water_pour(self.log_w)

    def _point_estimate(self, probabilities: FloatArray) -> FloatArray:
        if self.config.ppf.estimate == "map":
            return self.map_particle()
        return weighted_mean(probabilities, self.cloud)

    def _resample(self, detected: BoolArray | None) -> None:
        ancestors = self._ancestors(detected)
        self.cloud = gather_cloud(self.cloud, ancestors)
        self.log_w = np.take_along_axis(self.log_w, ancestors, axis=1)
        self.log_w -= self.log_w.max(axis=1, keepdims=True)


FROZEN = {"pf": FrozenParticleFilter, "ppf": FrozenPossibilityParticleFilter}
"""The frozen filters by name."""

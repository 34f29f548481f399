"""The machinery shared by the particle filters (:class:`ParticleFilterBase`): prior,
prediction, likelihood, resampling and the estimate, in arrays allocated once (with
``regularise``, the kernel move and the degenerate cloud's floor of
:mod:`~ppf_tma.core.filters.particle_regularise`).

The cloud is stored component-major, ``(R, 4, N)``, so that every arithmetic pass runs over
contiguous memory; :attr:`ParticleFilterBase.particles` exposes it as an ``(R, N, 4)`` view
of the relative state ``[x, vx, y, vy]``.  Log-weights are ``(R, N)``.
"""

from __future__ import annotations

import copy
from abc import abstractmethod
from collections.abc import Sequence

import numpy as np

from ppf_tma.core.arrays import BoolArray, FloatArray, IntArray
from ppf_tma.core.filters.base import BearingFilter, Scan
from ppf_tma.core.filters.config import FilterConfig
from ppf_tma.core.filters.likelihoods import residual_log_likelihood
from ppf_tma.core.filters.moments import (
    ONE_PASS_PRODUCTS,
    Estimate,
    prior_moments,
    resample_rows,
    weighted_moments,
)
from ppf_tma.core.filters.particle_memory import particle_filter_bytes
from ppf_tma.core.filters.particle_regularise import Degenerate, degenerate_floor, kernel_move
from ppf_tma.core.filters.sampling import standard_normal
from ppf_tma.core.models import (
    STATE_DIM,
    bearing_residual,
    process_noise_factor,
)
from ppf_tma.core.resampling import (
    counts_from_cdf,
    row_counts,
)

GROUP_PARTICLES = 40_000
"""A batch is stepped in groups of runs of about this many particles in all (runs times
``N``), each group from its prediction to its resampling before the next: a group's arrays
stay in cache, where one pass over a whole chunk of 50 runs of 5000 particles (8 MB a cloud)
streams through memory.  Runs never mix, so each run's numbers are the same whatever the
grouping.  Measured on the paper's chunks: about 25 % faster at ``N = 5000`` (groups of 8
runs), 10 % at 2000 (20 runs) and 30 % at 20000 (2 runs) than one pass over 50 runs."""


class ParticleFilterBase(BearingFilter):
    """Steppable particle filter over ``R`` runs; subclasses define weighting and resampling.

    Call :meth:`initialise` with the first bearing, then :meth:`step` with each later one.
    A step works in arrays allocated once: the noise, a spare cloud, which holds the
    products of the estimate and then receives the resampled cloud (the two clouds swap),
    and three ``(R, N)`` rows for the prediction's products and the likelihood.  A large
    batch is stepped in groups of runs (:data:`GROUP_PARTICLES`): each group is a shallow
    copy of the filter whose arrays are slices of the batch's (:meth:`_group`).

    :param config: filter configuration.
    :param rng: one generator (``R = 1``) or one per run.
    """

    name = "base"

    def __init__(
        self, config: FilterConfig, rng: np.random.Generator | Sequence[np.random.Generator]
    ) -> None:
        super().__init__(config, rng)
        self.particle_count = config.particles
        self.cloud: FloatArray = np.zeros((self.runs, STATE_DIM, self.particle_count))
        self.log_w: FloatArray = np.zeros((self.runs, self.particle_count))
        self._noise: FloatArray = np.empty((self.runs, STATE_DIM, self.particle_count))
        self._spare: FloatArray = np.empty((self.runs, STATE_DIM, self.particle_count))
        rows = np.empty((3, self.runs, self.particle_count))
        self._rows: tuple[FloatArray, FloatArray, FloatArray] = (rows[0], rows[1], rows[2])
        self._moments_work: FloatArray | None = None
        self._map_index: IntArray = np.zeros(self.runs, dtype=np.int64)
        self._probabilities: FloatArray = np.full(
            (self.runs, self.particle_count), 1.0 / self.particle_count
        )
        self._groups: list[tuple[int, int, ParticleFilterBase]] = []
        self.likelihood_model = config.likelihood_model

    extra_rows = 0
    """Float rows of ``N`` per run a subclass holds beyond
    :data:`~ppf_tma.core.filters.particle_memory.PARTICLE_ARRAYS`."""

    @classmethod
    def memory_bytes(cls, config: FilterConfig, runs: int = 1) -> int:
        """Peak bytes (see :meth:`BearingFilter.memory_bytes`): ``8 R N`` times the float
        rows and the fixed temporaries of
        :func:`~ppf_tma.core.filters.particle_memory.particle_filter_bytes`.

        :param config: the filter's configuration.
        :param runs: runs ``R``.
        """
        return particle_filter_bytes(config.particles, runs, cls.extra_rows, cls.group_particles)

    group_particles = GROUP_PARTICLES
    """Particles per group of runs stepped together (:data:`GROUP_PARTICLES`)."""

    @property
    def particles(self) -> FloatArray:
        """The particles ``(R, N, 4)`` (a view of the component-major cloud)."""
        return np.swapaxes(self.cloud, 1, 2)

    def cloud_and_log_weights(self, run: int = 0) -> tuple[FloatArray, FloatArray]:
        """Run *run*'s cloud ``(4, N)`` and log-weights ``(N,)`` (views, see the base class).

        :param run: the run.
        """
        return self.cloud[run], self.log_w[run]

    # -- public steps -----------------------------------------------------------------------

    def _initialise(
        self, bearing_rad: FloatArray, ownship: FloatArray, time_s: float, with_covariance: bool
    ) -> Estimate:
        """Draw the cloud of the first bearing's prior (Alg. 1 lines 1-2; see
        :meth:`BearingFilter._initialise`)."""
        mean, cov = prior_moments(bearing_rad, ownship[:, [1, 3]], self.config.prior)
        chol = np.linalg.cholesky(cov)
        white = self._draw_prior(cov)
        self.cloud = mean[:, :, None] + np.matmul(chol, white)
        self._init_weights((white * white).sum(axis=1))
        self.ownship, self.time_s, self.scans = ownship, time_s, 1
        self._groups = self._make_groups()
        return self._output(*self._estimate(with_covariance))

    def _step(self, scan: Scan, with_covariance: bool) -> Estimate:
        """Predict, update, estimate, resample (Alg. 1 lines 4-18; see
        :meth:`BearingFilter._step`).

        A run that missed the target (``detected[r]`` False) is predicted (its cloud moves
        and, for the PPF with ``transition_weighting``, its weights take the transition
        term) but neither updated nor resampled: its estimate is the prediction.  It draws
        the same random numbers as on a detected scan (the process noise and the one uniform
        of the resampling, then unused), so a run's numbers depend neither on the other runs
        of the batch nor on which of its own scans were missed.
        """
        advance = self._advance_groups if self._groups else self._advance
        state, cov, map_state = advance(scan, with_covariance)
        self.ownship, self.time_s = scan.ownship, scan.time_s
        self.scans += 1
        return self._output(state, cov, map_state)

    def _advance(
        self, scan: Scan, with_covariance: bool
    ) -> tuple[FloatArray, FloatArray | None, FloatArray]:
        """Predict, update, estimate and resample every run of this (group of) runs.

        :param scan: the scan of these runs.
        :param with_covariance: also compute the covariance.
        :returns: state, covariance (or None) and MAP particle.
        """
        z, sigma, mask = scan.bearing_rad, scan.sigma_rad, scan.detected
        self._predict(scan.dt_s, scan.ownship_u)
        residual = bearing_residual(self.cloud[:, 0], self.cloud[:, 2], z[:, None], self._rows)
        log_likelihood = self._log_likelihood(residual, sigma)
        if mask is not None:
            log_likelihood[~mask] = 0.0  # no bearing: g = 1
        self._update(log_likelihood, mask)
        estimate = self._estimate(with_covariance)
        floor = None
        if self.config.regularise:
            estimate, floor = degenerate_floor(
                self.cloud, self._probabilities, estimate, sigma, mask
            )
        self._resample(mask)
        if self.config.regularise:
            self._regularise(estimate, mask, floor)
        return estimate

    def _advance_groups(
        self, scan: Scan, with_covariance: bool
    ) -> tuple[FloatArray, FloatArray | None, FloatArray]:
        """:meth:`_advance` group after group (:meth:`_make_groups`); the scan is the
        whole batch's.  Every group swapped its slices of the buffers, so the batch swaps
        its arrays too."""
        states, covs, maps = [], [], []
        for lo, hi, part in self._groups:
            state, cov, map_state = part._advance(scan.rows(lo, hi), with_covariance)
            states.append(state)
            maps.append(map_state)
            if cov is not None:
                covs.append(cov)
        self._swap_buffers()
        cov_all = np.concatenate(covs) if with_covariance else None
        return np.concatenate(states), cov_all, np.concatenate(maps)

    def _regularise(
        self,
        estimate: tuple[FloatArray, FloatArray | None, FloatArray],
        detected: BoolArray | None,
        floor: Degenerate | None = None,
    ) -> None:
        """Move every resampled particle by the shrinkage kernel
        (:func:`~ppf_tma.core.filters.particle_regularise.kernel_move`) about the weighted
        mean and covariance of the cloud before the resampling: the estimate's when it is the
        weighted mean, else computed here; a degenerate run's is its floor.  The noise is
        drawn from each run's generator (after the resampling's uniform).

        :param estimate: the step's state, covariance (None when not asked for) and MAP.
        :param detected: the step's detection mask (None: every run).
        :param floor: the runs of
            :func:`~ppf_tma.core.filters.particle_regularise.degenerate_floor` and their
            covariances.
        """
        state, cov, _ = estimate
        pre = self._spare  # the cloud before the resampling (the buffers swapped)
        if cov is None or not self._estimate_is_mean():
            work = self._moment_buffers(self._noise)
            mean, cov = weighted_moments(self._probabilities, pre, None, work)
            if floor is not None:
                cov[floor.rows] = floor.cov
        else:
            mean = state
        kernel_move(self.cloud, pre, mean, cov, self._noise, self._rows[2], self.rngs, detected)

    # -- groups of runs ---------------------------------------------------------------------

    def _make_groups(self) -> list[tuple[int, int, ParticleFilterBase]]:
        """The groups ``(lo, hi, part)`` of runs stepped together (none for one group)."""
        size = max(1, self.group_particles // self.particle_count)
        if size >= self.runs:
            return []
        return [
            (lo, min(lo + size, self.runs), self._group(lo, min(lo + size, self.runs)))
            for lo in range(0, self.runs, size)
        ]

    def _group(self, lo: int, hi: int) -> ParticleFilterBase:
        """A shallow copy of the filter that owns runs ``lo:hi``: its arrays are slices of
        this filter's (contiguous blocks of the leading axis), so what it writes is the
        batch's.

        :param lo: first run.
        :param hi: past the last run.
        """
        part = copy.copy(self)
        part._groups = []
        part.rngs = self.rngs[lo:hi]
        part.runs = hi - lo
        part.cloud = self.cloud[lo:hi]
        part.log_w = self.log_w[lo:hi]
        part._noise = self._noise[lo:hi]
        part._spare = self._spare[lo:hi]
        part._rows = (self._rows[0][lo:hi], self._rows[1][lo:hi], self._rows[2][lo:hi])
        part._probabilities = self._probabilities[lo:hi]
        part._moments_work = None
        part._map_index = self._map_index[lo:hi]
        part.ownship = self.ownship[lo:hi]
        return part

    def _swap_buffers(self) -> None:
        """Swap the cloud and the spare cloud (after the resampling wrote into the spare)."""
        self.cloud, self._spare = self._spare, self.cloud

    # -- shared pieces ----------------------------------------------------------------------

    def _log_likelihood(self, residual: FloatArray, sigma: float) -> FloatArray:
        """Log-likelihood of the residuals ``(R, N)`` in place, by the configured likelihood
        (:func:`~ppf_tma.core.filters.likelihoods.residual_log_likelihood`)."""
        return residual_log_likelihood(residual, sigma, self.likelihood_model)

    def _draw_standard_normal(self) -> FloatArray:
        return standard_normal(self.rngs, self._noise)

    def _draw_prior(self, cov: FloatArray) -> FloatArray:
        return self._draw_standard_normal()

    def _draw_process_noise(self, dt: float) -> FloatArray:
        return self._draw_standard_normal()

    def _predict(self, dt: float, ownship_term: FloatArray) -> FloatArray:
        """``x_k = F x_{k-1} - U + v`` in place (eq. 2); returns the whitened noise ``n``.

        Written out one component at a time (``v = L n`` with the per-axis factor
        ``L = [[a, 0], [b, c]]`` of ``Q``), each product into one scratch row: contiguous
        rows are what numpy runs fastest (strided pairs of components and ``(4, 1)``
        broadcasts take its slow, buffered paths).
        """
        x = self.cloud
        scratch = self._rows[2]
        x[:, 0] += np.multiply(x[:, 1], dt, out=scratch)
        x[:, 2] += np.multiply(x[:, 3], dt, out=scratch)
        if self.runs == 1:
            for i, u in enumerate(ownship_term[0].tolist()):
                x[0, i] -= u
        else:
            x -= ownship_term[:, :, None]
        white = self._draw_process_noise(dt)
        a, b, c = process_noise_factor(dt, self.config.process_noise)
        for pos, vel in ((0, 1), (2, 3)):
            x[:, pos] += np.multiply(white[:, pos], a, out=scratch)
            x[:, vel] += np.multiply(white[:, pos], b, out=scratch)
            x[:, vel] += np.multiply(white[:, vel], c, out=scratch)
        return white

    def _uniforms(self) -> FloatArray:
        return np.array([rng.random() for rng in self.rngs])

    def _resample_counts(self) -> IntArray:
        """Systematic-resampling copy counts ``(R, N)`` from the kept probabilities (Alg. 1
        line 16, :func:`~ppf_tma.core.resampling.systematic_counts`), one uniform per run;
        a run that missed the scan draws its uniform all the same (and
        :func:`resample_rows` copies it as it is)."""
        if self.runs == 1:
            return row_counts(self._probabilities[0], self.rngs[0].random())[None]
        cdf = np.add.accumulate(self._probabilities, axis=1)  # np.cumsum
        return counts_from_cdf(cdf, self._uniforms()[:, None])

    def _resample_cloud(
        self, detected: BoolArray | None, log_w: tuple[FloatArray, FloatArray] | None = None
    ) -> IntArray:
        """Systematic resampling of the cloud into the spare cloud (and of ``log_w``'s first
        array into its second, when given); :meth:`_swap_buffers` then makes them current.

        :param detected: the step's detection mask (None: every run).
        :param log_w: ``(source, target)`` log-weights to resample along, or None.
        :returns: the copy counts ``(R, N)`` (a missed run's are not used).
        """
        pairs = [(self.cloud, self._spare)]
        if log_w is not None:
            pairs.append(log_w)
        counts = self._resample_counts()
        resample_rows(pairs, counts, detected)
        return counts

    def _estimate(self, with_covariance: bool) -> tuple[FloatArray, FloatArray | None, FloatArray]:
        """State, covariance (when asked for) and MAP particle of the current cloud; keeps
        the probabilities for the resampling.  The covariance reuses the estimate when the
        estimate is the weighted mean."""
        self._probabilities = self._step_probabilities()
        state = self._point_estimate(self._probabilities)
        cov = None
        if with_covariance:
            mean = state if self._estimate_is_mean() else None
            work = self._moment_buffers(self._spare)
            cov = weighted_moments(self._probabilities, self.cloud, mean, work)[1]
        self._map_index = self.log_w.argmax(axis=1)
        return state, cov, self._particle_at(self._map_index)

    def _moment_buffers(self, first: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The work arrays of :func:`~ppf_tma.core.filters.moments.weighted_moments`: *first*
        (a free ``(R, 4, N)`` array) and two slices of a buffer allocated once.

        :param first: an ``(R, 4, N)`` array the moments may overwrite.
        """
        if self._moments_work is None:
            size = self.cloud.size * (
                4 if self.runs * self.particle_count <= ONE_PASS_PRODUCTS else 1
            )
            self._moments_work = np.empty(self.cloud.size + size)
        return (
            first,
            self._moments_work[: self.cloud.size].reshape(self.cloud.shape),
            self._moments_work[self.cloud.size :],
        )

    def _step_probabilities(self) -> FloatArray:
        """The probabilities of the step's estimate and resampling (by default a fresh
        :meth:`probabilities`; a filter may compute them into a buffer of its own)."""
        return self.probabilities()

    def map_particle(self) -> FloatArray:
        """The particle of largest weight in each run, ``(R, 4)``."""
        return self._particle_at(self.log_w.argmax(axis=1))

    def _particle_at(self, index: IntArray) -> FloatArray:
        """A copy of particle ``index[r]`` of each run ``r``, ``(R, 4)``.

        :param index: ``(R,)`` particle indices.
        """
        if self.runs == 1:
            return self.cloud[:, :, index[0]].copy()
        return np.array(self.cloud[np.arange(self.runs), :, index])

    # -- to be defined by the filters -------------------------------------------------------

    @abstractmethod
    def probabilities(self) -> FloatArray:
        """Probabilities ``(R, N)`` of the current particles (sum to 1 per run)."""

    @abstractmethod
    def _init_weights(self, prior_sq_dist: FloatArray) -> None:
        """Weights of the initial particles from their squared whitened prior distance."""

    @abstractmethod
    def _update(self, log_likelihood: FloatArray, detected: BoolArray | None) -> None:
        """Fold one bearing's log-likelihood ``(R, N)`` into the weights.

        :param log_likelihood: ``(R, N)``; 0 in the rows of the runs without a bearing.
        :param detected: the step's detection mask (None: every run).
        """

    @abstractmethod
    def _point_estimate(self, probabilities: FloatArray) -> FloatArray:
        """The filter's state estimate ``(R, 4)``."""

    @abstractmethod
    def _estimate_is_mean(self) -> bool:
        """Whether :meth:`_point_estimate` is :func:`weighted_mean` of the probabilities."""

    @abstractmethod
    def _resample(self, detected: BoolArray | None) -> None:
        """Resample the cloud (after the estimate), except the runs without a bearing.

        :param detected: the step's detection mask (None: every run).
        """

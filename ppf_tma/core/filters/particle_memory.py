"""The peak memory of a particle filter's batch, from the float rows of ``N`` it holds.

What :meth:`~ppf_tma.core.filters.particle_base.ParticleFilterBase.memory_bytes` reports (the
hook the tracker's memory budget counts per contact): arrays allocated once, the covariance's
workspace, a step's largest temporaries, and what does not grow with ``N``.
"""

from __future__ import annotations

from ppf_tma.core.filters.moments import ONE_PASS_PRODUCTS

PARTICLE_ARRAYS = 17
"""Float rows of ``N`` a particle filter holds per run: the cloud, the noise and the spare
cloud (4 each), three scratch rows, the log-weights and the probabilities."""
STEP_TEMPORARIES = 6
"""Float rows of ``N`` of a step's largest temporaries (measured with ``tracemalloc``: 3 for
the resampling and the weights, 2 more with ``transition_weighting``, 1 with ``max_entropy``
sampling), rounded up."""
FIXED_TEMPORARIES = 256 * 1024
"""Bytes of temporaries that do not grow with ``N`` (measured: about 130 kB), rounded up."""


def _moments_rows(batch: int) -> int:
    """Float rows of ``N`` of :func:`~ppf_tma.core.filters.moments.weighted_moments`'
    workspace for *batch* particles in all."""
    return 4 + (16 if batch <= ONE_PASS_PRODUCTS else 4)


def particle_filter_bytes(particles: int, runs: int, extra_rows: int, group_particles: int) -> int:
    """Peak bytes of a particle filter of *particles* per run over *runs* runs: ``8 R N`` times
    the float rows (:data:`PARTICLE_ARRAYS`, *extra_rows*, the covariance's workspace of the batch
    and, when it is stepped in groups of about *group_particles* particles, each group's,
    :data:`STEP_TEMPORARIES`) plus :data:`FIXED_TEMPORARIES`.

    :param particles: particles per run ``N``.
    :param runs: runs ``R``.
    :param extra_rows: float rows per run the filter holds beyond :data:`PARTICLE_ARRAYS`.
    :param group_particles: particles per group of runs stepped together.
    """
    group = max(1, group_particles // particles)
    workspace = _moments_rows(runs * particles) + (
        _moments_rows(group * particles) if runs > group else 0
    )
    rows = PARTICLE_ARRAYS + extra_rows + workspace + STEP_TEMPORARIES
    return 8 * runs * particles * rows + FIXED_TEMPORARIES + 4096 * runs

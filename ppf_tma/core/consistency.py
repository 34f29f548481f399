"""Is a filter's covariance honest?  Its NEES against truths drawn from its own model.

A filter's covariance is consistent when it is the covariance of the error the filter makes:
then the normalised estimation error squared ``e^T P^-1 e`` is chi-square with 4 degrees of
freedom, its average over ``R`` independent runs at one scan in the ``chi2(4 R) / R``
interval (Bar-Shalom, Li and Kirubarajan 2001, sec. 5.4.2;
:func:`~ppf_tma.core.statistics.chi2_band`).  That holds for the truths the filter's model
describes, so the runs here are drawn from it (:func:`prior_drawn_runs`): the initial relative
state from the prior of eq. (13) about a nominal first bearing, on which the filter is
initialised (so its prior is the truth's distribution), the motion from the
nearly-constant-velocity model with the filter's own ``q`` (``q -> 0``: constant velocity), the
bearings with the scenario's sigma under the chosen noise.  A study's scenario is one truth
(the paper's target at the prior's mean range): its NEES says how the covariance does on that
truth, not whether it is the error's, and a filter whose ``q`` exceeds the truth's (the
scenario's ``5e-5`` against a constant-velocity truth) is conservative there by design.

What remains off 4 here is the filter's approximation: the linearisation of the bearing, a
robust update's covariance, a particle cloud's degeneracy (docs/filters.md, "A covariance
that tells the truth").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ppf_tma.core.arrays import FloatArray
from ppf_tma.core.cells import CellSpec
from ppf_tma.core.filters import make_filter, prior_moments
from ppf_tma.core.metrics import position_error
from ppf_tma.core.models import STATE_DIM, BearingNoise, bearing_of, measure_bearings
from ppf_tma.core.runs import run_seed
from ppf_tma.core.scenario import Scenario, with_process_noise
from ppf_tma.core.statistics import nees

MIN_RANGE_M = 1000.0
"""A drawn truth that comes closer than this to the ownship at any scan is drawn again (the
prior's range reaches 0 at 2.9 sigma; TMA at range is what is tested)."""
MAX_DRAWS = 100
"""Draws of one run's truth before giving up (a prior and a geometry where nearly every draw
comes within :data:`MIN_RANGE_M` of the ownship)."""


@dataclass(frozen=True)
class ConsistencyRuns:
    """Runs whose truth the filter's own model drew.

    :param times_s: scan times ``(K,)``.
    :param ownship: ownship states ``(K, 4)``.
    :param relative: true relative states ``(R, K, 4)``.
    :param bearings: bearings ``(R, K)`` (the first scan's is the nominal bearing).
    :param first_bearing_rad: the nominal first bearing the prior is built on.
    """

    times_s: FloatArray
    ownship: FloatArray
    relative: FloatArray
    bearings: FloatArray
    first_bearing_rad: float

    @property
    def runs(self) -> int:
        """Number of runs ``R``."""
        return int(self.relative.shape[0])


def prior_drawn_runs(
    scenario: Scenario,
    runs: int,
    seed: int,
    noise: BearingNoise | None = None,
    truth_q: float | None = None,
) -> ConsistencyRuns:
    """Truths drawn from the filters' prior and motion model on *scenario*'s ownship track.

    Run ``r`` draws from the sequences of :func:`~ppf_tma.core.runs.run_seed` ``(seed, r)``:
    its initial relative state from ``N(m, P_1)`` of eq. (13) about the scenario's true first
    bearing (``truth``; again while it comes within :data:`MIN_RANGE_M`), then its
    nearly-constant-velocity motion (``truth``), then its bearings (``noise``) and their
    spurious replacements (``outliers``, as :func:`~ppf_tma.core.runs.simulate_contacts`
    draws them; the first scan's bearing is the nominal one whatever the noise).

    :param scenario: the ownship's track, the scans, the prior, sigma and the filters' ``q``.
    :param runs: ``R``.
    :param seed: the seed.
    :param noise: the bearing noise (default: Gaussian with the scenario's sigma).
    :param truth_q: the truth's process noise (default: the filters' ``q``, the matched model;
        0: constant velocity).
    :raises ValueError: when a run cannot be drawn beyond :data:`MIN_RANGE_M`.
    """
    times = scenario.scan_times
    ownship = scenario.ownship.state(times)
    first = float(bearing_of(scenario.relative_states(scenario.target.state(times))[0]))
    mean, cov = prior_moments(np.array([first]), ownship[:1, [1, 3]], scenario.prior)
    chol = np.linalg.cholesky(cov[0])
    q = scenario.process_noise if truth_q is None else truth_q
    noise = noise or scenario.noise()
    relative = np.empty((runs, times.shape[0], STATE_DIM))
    bearings = np.empty((runs, times.shape[0]))
    for r in range(runs):
        seeds = run_seed(seed, r)
        rng = np.random.default_rng(seeds.truth)
        relative[r] = _draw_truth(mean[0], chol, times, ownship, q, rng)
        bearings[r] = measure_bearings(relative[r], noise, np.random.default_rng(seeds.noise))
        if noise.outlier_fraction > 0.0:
            bearings[r] = noise.outliers(np.random.default_rng(seeds.outliers), bearings[r])
    bearings[:, 0] = first
    return ConsistencyRuns(times, ownship, relative, bearings, first)


def _draw_truth(
    mean: FloatArray,
    chol: FloatArray,
    times: FloatArray,
    ownship: FloatArray,
    q: float,
    rng: np.random.Generator,
) -> FloatArray:
    """One run's relative track ``(K, 4)``: initial state from the prior, NCV motion."""
    for _ in range(MAX_DRAWS):
        start = ownship[0] + mean + chol @ rng.standard_normal(STATE_DIM)
        elapsed = (times - times[0])[:, None]
        track = start + elapsed * np.array([start[1], 0.0, start[3], 0.0])
        if q > 0.0:
            track = with_process_noise(track, times, q, rng)
        relative = track - ownship
        if np.hypot(relative[:, 0], relative[:, 2]).min() >= MIN_RANGE_M:
            return relative
    raise ValueError(
        f"no truth drawn from the prior stays beyond {MIN_RANGE_M:g} m of the ownship in "
        f"{MAX_DRAWS} draws"
    )


@dataclass(frozen=True)
class FilterConsistency:
    """What a filter made of :class:`ConsistencyRuns`.

    :param nees: NEES per run and scan ``(R, K)``.
    :param errors_m: position errors per run and scan ``(R, K)``.
    """

    nees: FloatArray
    errors_m: FloatArray

    @property
    def last_third(self) -> FloatArray:
        """Each run's NEES averaged over the last third of the scans ``(R,)`` (the statistic
        of a cell's ``nees_mean`` and ``nees_median``)."""
        third = max(1, self.nees.shape[1] // 3)
        return np.asarray(np.mean(self.nees[:, -third:], axis=1))


def filter_nees(
    spec: CellSpec, scenario: Scenario, data: ConsistencyRuns, seed: int
) -> FilterConsistency:
    """The NEES and errors of a cell's filter on runs drawn by :func:`prior_drawn_runs`.

    The filter is initialised on the nominal first bearing (its prior is then the
    distribution the truth was drawn from), then steps through the bearings; its generators
    are the runs' ``filter`` sequences.

    :param spec: the filter (its likelihood, gate, particles; the noise fields are ignored).
    :param scenario: the scenario the runs were drawn on (sigma, ``q``, the prior).
    :param data: the runs.
    :param seed: the seed the runs were drawn with.
    """
    rngs = [np.random.default_rng(run_seed(seed, r).filter) for r in range(data.runs)]
    flt = make_filter(spec.filter, spec.filter_config(scenario), rngs)
    out = np.full(data.bearings.shape, math.nan)
    errors = np.full(data.bearings.shape, math.nan)
    est = flt.initialise(data.first_bearing_rad, data.ownship[0], float(data.times_s[0]), True)
    for k in range(data.times_s.shape[0]):
        if k:
            est = flt.step(
                data.bearings[:, k], data.ownship[k], float(data.times_s[k]), with_covariance=True
            )
        assert est.covariance is not None
        out[:, k] = nees(est.state, est.covariance, data.relative[:, k])
        errors[:, k] = position_error(est.state, data.relative[:, k])
    return FilterConsistency(out, errors)

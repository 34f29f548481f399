"""The particle filters give, bit for bit, the numbers of the implementation they were
optimised from (a frozen copy in ``helpers/frozen_particle_filters.py``).

Every output is compared exactly: each scan's state, covariance and MAP particle, and the
cloud, log-weights and probabilities after each resampling; over both filters, every PPF
variant, both likelihoods, batches of one and several runs, missed scans, a per-scan sigma
and particle counts that are not multiples of a SIMD width.  Water pouring and systematic
resampling are also compared on their own, on random and degenerate inputs.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers import frozen_particle_filters as frozen

from ppf_tma.core.filters import PPF_VARIANTS, FilterConfig, ParticleFilterBase, make_filter
from ppf_tma.core.possibility import water_pour
from ppf_tma.core.presets import load_scenario
from ppf_tma.core.resampling import systematic

SCENARIO = load_scenario("paper")
SCANS = 12


def _inputs(runs: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Scan times, ownship states and noisy bearings ``(runs, K)`` of the paper scenario."""
    times = SCENARIO.scan_times[:SCANS]
    own = SCENARIO.ownship.state(times)
    rel = SCENARIO.relative_states(SCENARIO.target_states())[:SCANS]
    truth = np.arctan2(rel[:, 0], rel[:, 2])
    noise = np.random.default_rng(seed).normal(0.0, SCENARIO.bearing_sigma_rad, (runs, SCANS))
    return times, own, truth + noise


def _pair(
    name: str, config: FilterConfig, runs: int, seed: int, group_particles: int | None = None
) -> tuple[ParticleFilterBase, frozen.FrozenParticleFilterBase]:
    def rngs() -> list[np.random.Generator]:
        return [np.random.default_rng([seed, r]) for r in range(runs)]

    new = make_filter(name, config, rngs() if runs > 1 else rngs()[0])
    assert isinstance(new, ParticleFilterBase)
    if group_particles is not None:
        new.group_particles = group_particles
    return new, frozen.FROZEN[name](config, rngs())


def _assert_same_state(new: ParticleFilterBase, old: frozen.FrozenParticleFilterBase) -> None:
    np.testing.assert_array_equal(new.cloud, old.cloud, strict=True)
    np.testing.assert_array_equal(new.log_w, old.log_w, strict=True)
    np.testing.assert_array_equal(new.probabilities(), old.probabilities(), strict=True)


def _run_both(
    name: str,
    config: FilterConfig,
    runs: int,
    seed: int,
    detections: np.ndarray | None = None,
    sigmas: list[float | None] | None = None,
    with_covariance: bool = True,
    group_particles: int | None = None,
) -> None:
    new, old = _pair(name, config, runs, seed, group_particles)
    times, own, z = _inputs(runs, seed)
    bearing = z[:, 0] if runs > 1 else float(z[0, 0])
    est = new.initialise(bearing, own[0], float(times[0]), with_covariance=with_covariance)
    ref = old.initialise(z[:, 0], own[0], float(times[0]))
    kept = []
    for k in range(SCANS):
        if k > 0:
            mask = None if detections is None else detections[:, k]
            sigma = None if sigmas is None else sigmas[k]
            bearing = z[:, k] if runs > 1 else float(z[0, k])
            est = new.step(
                bearing,
                own[k],
                float(times[k]),
                sigma_rad=sigma,
                with_covariance=with_covariance,
                detected=mask,
            )
            ref = old.step(z[:, k], own[k], float(times[k]), sigma, mask)
        np.testing.assert_array_equal(est.state, ref["state"], strict=True)
        np.testing.assert_array_equal(est.map_state, ref["map_state"], strict=True)
        if with_covariance:
            np.testing.assert_array_equal(est.covariance, ref["covariance"], strict=True)
        else:
            assert est.covariance is None
        _assert_same_state(new, old)
        kept.append((est, ref))
    for est, ref in kept:  # no output shares memory with what the later steps overwrite
        np.testing.assert_array_equal(est.state, ref["state"], strict=True)
        np.testing.assert_array_equal(est.map_state, ref["map_state"], strict=True)
        if with_covariance:
            np.testing.assert_array_equal(est.covariance, ref["covariance"], strict=True)


@pytest.mark.parametrize("runs", [1, 3])
@pytest.mark.parametrize("particles", [257, 2000])
@pytest.mark.parametrize("name", ["pf", "ppf"])
def test_filters_equal_the_frozen_implementation(name: str, particles: int, runs: int) -> None:
    _run_both(name, SCENARIO.filter_config(particles), runs, seed=particles + runs)


@pytest.mark.parametrize("variant", sorted(PPF_VARIANTS))
def test_every_ppf_variant_equals_the_frozen_implementation(variant: str) -> None:
    config = SCENARIO.filter_config(301, ppf=PPF_VARIANTS[variant])
    _run_both("ppf", config, 2, seed=5)
    _run_both("ppf", config, 1, seed=6, with_covariance=False)


@pytest.mark.parametrize("name", ["pf", "ppf"])
def test_student_t_likelihood_equals_the_frozen_implementation(name: str) -> None:
    config = SCENARIO.filter_config(500, likelihood="student-t", likelihood_nu=3.0)
    _run_both(name, config, 2, seed=7)


@pytest.mark.parametrize("name", ["pf", "ppf"])
@pytest.mark.parametrize("variant", ["default", "transition"])
def test_missed_scans_and_sigmas_equal_the_frozen_implementation(name: str, variant: str) -> None:
    detections = np.random.default_rng(8).random((3, SCANS)) < 0.6
    detections[:, 0] = True
    detections[1, 1:] = False  # a run that never sees the target again
    sigmas: list[float | None] = [None if k % 3 else math.radians(1.5) for k in range(SCANS)]
    config = SCENARIO.filter_config(400, ppf=PPF_VARIANTS[variant])
    _run_both(name, config, 3, seed=9, detections=detections, sigmas=sigmas)
    _run_both(name, config, 1, seed=10, detections=detections[2:], with_covariance=False)


@pytest.mark.parametrize(
    ("name", "variant"), [("pf", "default")] + [("ppf", v) for v in sorted(PPF_VARIANTS)]
)
def test_runs_stepped_in_groups_equal_the_frozen_implementation(name: str, variant: str) -> None:
    """Groups of 2, 2 and 1 runs (``group_particles``), with missed scans and covariances."""
    detections = np.random.default_rng(12).random((5, SCANS)) < 0.7
    detections[:, 0] = True
    config = SCENARIO.filter_config(300, ppf=PPF_VARIANTS[variant])
    _run_both(name, config, 5, seed=13, detections=detections, group_particles=600)
    _run_both(name, config, 5, seed=14, with_covariance=False, group_particles=300)


@pytest.mark.parametrize("name", ["pf", "ppf"])
def test_a_single_particle_equals_the_frozen_implementation(name: str) -> None:
    _run_both(name, SCENARIO.filter_config(1), 2, seed=11)


def _log_weights(seed: int) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    cases = [
        rng.normal(0.0, s, (r, n))
        for s in (0.1, 3.0, 40.0)
        for r, n in ((1, 1), (1, 7), (2, 1000), (5, 333))
    ]
    tied = np.zeros((3, 50))
    tied[1, ::2] = -np.inf
    tied[2] = -np.inf
    spikes = np.full((2, 64), -800.0)
    spikes[:, 3] = 0.0
    return [*cases, tied, spikes, np.log(rng.random((1, 20000)) ** 8)]


@pytest.mark.parametrize("seed", [0, 1])
def test_water_pour_equals_the_frozen_implementation(seed: int) -> None:
    for log_w in _log_weights(seed):
        np.testing.assert_array_equal(water_pour(log_w), frozen.water_pour(log_w), strict=True)


@pytest.mark.parametrize("seed", [0, 1])
def test_systematic_equals_the_frozen_implementation(seed: int) -> None:
    rng = np.random.default_rng(seed)
    for log_w in _log_weights(seed):
        p = frozen.water_pour(log_w)
        for u in (rng.random(p.shape[0]), np.zeros(p.shape[0]), np.full(p.shape[0], 0.999)):
            np.testing.assert_array_equal(systematic(p, u), frozen.systematic(p, u), strict=True)

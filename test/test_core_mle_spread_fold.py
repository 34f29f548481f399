"""A refit widens the old leg's fold on the covariance's side by the change time's posterior
spread over the change scans it fitted (:func:`~ppf_tma.core.filters.mle_leg_steps.\
spread_fold`, :attr:`~ppf_tma.core.filters.mle_leg_search.LegFit.spread`): the covariance of the
posterior mixture over the change time, the estimates unchanged."""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers.mle_encounter import SIGMA, bearings, encounter, mle, run

from ppf_tma.core.filters import mle_leg_steps
from ppf_tma.core.filters.mle_cost import GaussianPrior
from ppf_tma.core.filters.mle_leg_steps import spread_fold
from ppf_tma.core.models import BearingNoise


def _spd(rng: np.random.Generator, n: int, rank: int = 4) -> np.ndarray:
    a = rng.normal(size=(n, 4, rank))
    return np.asarray(a @ np.swapaxes(a, -1, -2))


def test_the_widened_fold_is_the_information_of_the_covariance_plus_the_spread() -> None:
    rng = np.random.default_rng(5)
    info, spread = _spd(rng, 6), _spd(rng, 6, rank=2)
    prior = GaussianPrior(rng.normal(size=(6, 4)), info)
    widened = spread_fold(prior, spread)
    expected = np.linalg.inv(np.linalg.inv(info) + spread)
    np.testing.assert_allclose(widened.information, expected, rtol=1e-8, atol=1e-10)
    np.testing.assert_array_equal(widened.mean, prior.mean)
    # no spread: the fold as it was; a singular fold (after a change) stays finite, PSD and
    # below the unwidened information
    np.testing.assert_allclose(spread_fold(prior, np.zeros((6, 4, 4))).information, info)
    singular = _spd(rng, 6, rank=3)
    out = spread_fold(GaussianPrior(prior.mean, singular), spread).information
    assert np.isfinite(out).all()
    assert (np.linalg.eigvalsh(out) > -1e-9).all()
    assert (np.linalg.eigvalsh(singular - out) > -1e-9).all()


def test_a_refit_widens_the_covariance_and_keeps_the_estimates(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """+60 degrees (``manoeuvre60``), 10 runs, Gaussian bearings: at the last scan the
    covariance with the spread is no smaller than without it (Loewner order) and larger in
    some run, the estimates bit for bit the same."""
    times, own, target = encounter(60.0)
    z = bearings(target - own, 10, 12, BearingNoise(SIGMA, math.inf))
    est, legs = run(mle(10), z, times, own)[-1]
    assert (legs >= 1).all()
    monkeypatch.setattr(mle_leg_steps, "spread_fold", lambda fisher, spread: fisher)
    conditioned, _ = run(mle(10), z, times, own)[-1]
    np.testing.assert_array_equal(est.state, conditioned.state)
    gap = np.linalg.eigvalsh(est.covariance - conditioned.covariance)
    assert (gap > -1e-6 * np.abs(conditioned.covariance).max()).all()
    assert (gap.max(axis=1) > 0.0).any()

"""``benchmarks/mle_legs.py --noncentrality``: the score statistic of a noise-free track,
which says how soon any test can see issue 19's turns (docs/filters.md, *Detection delay*)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
mle_legs = pytest.importorskip("mle_legs")
imm_manoeuvre = pytest.importorskip("imm_manoeuvre")


def test_a_noise_free_turn_grows_the_statistic_and_a_straight_track_does_not() -> None:
    """On the true bearings the statistic is the prior's bias alone (about 2) while the target
    holds its course, and grows once it turns: on the +60 deg turn (3 scans of turn from scan
    0) it passes 16 only 10 scans after the turn's start (the delay an efficient test at the
    threshold 16 has on Gaussian bearings, noise aside), the -60 deg turn in 7."""
    scans = 10
    cv = np.array(mle_legs.noncentrality(imm_manoeuvre.scenario("cv"), scans))
    plus = np.array(mle_legs.noncentrality(imm_manoeuvre.scenario("turn60"), scans))
    minus = np.array(mle_legs.noncentrality(imm_manoeuvre.scenario("turn-60"), scans))
    assert cv.shape == plus.shape == (scans + 1,)
    assert np.all(cv < 3.0), cv
    assert np.all(np.diff(plus[5:]) > 0.0), plus
    assert int(np.argmax(plus > 16.0)) == 10 and plus[9] < 16.0, plus
    assert int(np.argmax(minus > 16.0)) == 7, minus

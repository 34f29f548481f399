"""The leg-advice study's conditions (:mod:`ppf_tma.studies.advice_conditions`): each run's
prior range drawn about the truth, the target that turns after the advice, and the trial's
runs tracked in batches by prior (:func:`ppf_tma.studies.advice_trials.fly_start`)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from ppf_tma.core.advice_legs import LegRequest
from ppf_tma.core.runs import run_seed
from ppf_tma.core.scenario import Scenario
from ppf_tma.interface.default_tracker import default_cell
from ppf_tma.studies.advice_conditions import (
    LATE_TURN_FRACTION,
    LATE_TURN_RATE_DEG_S,
    LATE_TURN_SIZE_DEG,
    PRIOR_STRATA,
    draw_priors,
    initial_range_m,
    late_turn_start,
    prior_seed,
    prior_strata_values,
    prior_with_range,
)
from ppf_tma.studies.advice_study import late_turn_results, study_starts
from ppf_tma.studies.advice_trials import fly_start


@pytest.fixture(scope="module")
def starts() -> list[tuple[Scenario, float]]:
    return study_starts(4)


def test_the_prior_seed_is_the_runs_own_child_and_moves_no_other_stream() -> None:
    seeds = run_seed(2023, 17)
    prior = prior_seed(2023, 17)
    own = [np.random.default_rng(child).random(4) for child in seeds]
    assert len(own) == 5
    drawn = np.random.default_rng(prior).random(4)
    assert all(not np.array_equal(drawn, o) for o in own)
    assert np.array_equal(drawn, np.random.default_rng(prior_seed(2023, 17)).random(4))
    assert not np.array_equal(drawn, np.random.default_rng(prior_seed(2023, 18)).random(4))
    with pytest.raises(ValueError, match="run must be >= 0"):
        prior_seed(2023, -1)


def test_the_strata_are_the_normals_equally_likely_midpoints() -> None:
    values = prior_strata_values(PRIOR_STRATA)
    assert values.shape == (PRIOR_STRATA,) and np.all(np.diff(values) > 0)
    assert values.mean() == pytest.approx(0.0, abs=1e-12)
    assert values.std() == pytest.approx(0.938, abs=1e-3)  # the module doc's 0.94
    assert prior_strata_values(1).tolist() == [0.0]
    with pytest.raises(ValueError, match="prior strata"):
        prior_strata_values(0)


def test_drawn_priors_put_the_truth_where_the_stated_prior_says(
    starts: list[tuple[Scenario, float]],
) -> None:
    """The truth is a draw from the prior the tracker states: log(R0 / R̄) / s is the
    discretised normal (mean 0, sd 0.94), each stratum about equally often, the prior's
    relative sigma kept; the same seed gives the same priors, another start offset others."""
    start = starts[1][0]
    r0 = initial_range_m(start)
    s = start.prior.range_sigma_m / start.prior.range_m
    runs = 4000
    priors = draw_priors(start, 2023, 10**6, runs)
    assert priors == draw_priors(start, 2023, 10**6, runs)
    assert priors[:50] != draw_priors(start, 2023, 2 * 10**6, 50)
    eps = np.array([math.log(p.range_m / r0) / s for p in priors])
    values = prior_strata_values()
    assert np.allclose(values[np.abs(eps[:, None] - values).argmin(axis=1)], eps)
    assert abs(eps.mean()) < 4 * 0.94 / math.sqrt(runs)
    assert eps.std() == pytest.approx(values.std(), abs=0.04)
    counts = np.bincount(np.abs(eps[:, None] - values).argmin(axis=1), minlength=PRIOR_STRATA)
    expected = runs / PRIOR_STRATA
    assert np.sum((counts - expected) ** 2 / expected) < 27.9  # chi^2_9 at 0.001
    for p in priors[:20]:
        assert p.range_sigma_m / p.range_m == pytest.approx(s)
        assert p.velocity_sigma_mps == start.prior.velocity_sigma_mps


def test_the_initial_range_is_the_noise_free_paths(starts: list[tuple[Scenario, float]]) -> None:
    paper = starts[0][0]
    own = paper.ownship.state(paper.scan_times[:1])[0]
    target = paper.target.state(paper.scan_times[:1])[0]
    assert initial_range_m(paper) == pytest.approx(
        math.hypot(target[0] - own[0], target[2] - own[2])
    )
    moved = prior_with_range(paper.prior, 5000.0)
    assert moved.range_m == 5000.0 and moved.range_sigma_m == pytest.approx(1750.0)


def test_runs_of_one_prior_fly_as_they_would_in_any_batch(
    starts: list[tuple[Scenario, float]],
) -> None:
    """A run's numbers depend on its own prior only: the runs of two priors flown together
    are the runs of each flown alone, to the bit; the start's prior on every run is the
    study before the draw; and a prior far from the fixed one changes the solution."""
    paper, at = starts[0]
    start = replace(paper, scans=22)
    spec = default_cell()
    request = LegRequest(courses=3)
    near, far = start.prior, prior_with_range(start.prior, 5000.0)
    alone_near = fly_start(start, spec, at, request, 7, 4, [near] * 4)
    alone_far = fly_start(start, spec, at, request, 7, 4, [far] * 4)
    mixed = fly_start(start, spec, at, request, 7, 4, [near, far, near, far])
    assert np.array_equal(mixed.final_errors_m[[0, 2]], alone_near.final_errors_m[[0, 2]])
    assert np.array_equal(mixed.final_errors_m[[1, 3]], alone_far.final_errors_m[[1, 3]])
    assert np.array_equal(mixed.states[[1, 3]], alone_far.states[[1, 3]])
    assert np.array_equal(mixed.covariances[[0, 2]], alone_near.covariances[[0, 2]])
    fixed = fly_start(start, spec, at, request, 7, 4)
    assert np.array_equal(fixed.final_errors_m, alone_near.final_errors_m)
    assert not np.allclose(alone_far.states, alone_near.states, rtol=0.0, atol=1.0)
    with pytest.raises(ValueError, match="priors: 3 given for 4 runs"):
        fly_start(start, spec, at, request, 7, 4, [near] * 3)


def test_the_late_turn_starts_after_the_advice_and_ends_before_the_last_scan(
    starts: list[tuple[Scenario, float]],
) -> None:
    for index, (start, at) in enumerate(starts):
        if start.target.turns:
            with pytest.raises(ValueError, match="turns already"):
                late_turn_start(start, at, 2023, index)
            continue
        late = late_turn_start(start, at, 2023, index)
        assert late == late_turn_start(start, at, 2023, index)
        (turn,) = late.target.turns
        end = float(start.scan_times[-1])
        fraction = (turn.start_s - at) / (end - at)
        assert LATE_TURN_FRACTION[0] <= fraction <= LATE_TURN_FRACTION[1]
        size = abs(turn.rate_deg_s) * turn.duration_s
        assert LATE_TURN_SIZE_DEG[0] <= size <= LATE_TURN_SIZE_DEG[1]
        assert abs(turn.rate_deg_s) == LATE_TURN_RATE_DEG_S and turn.end_s < end
        assert late.target_motion.startswith("turn") and "late target turn" in late.description
        # before the turn the target is where it was; after it, it is not
        times = np.array([turn.start_s, end])
        before, after = start.target.state(times), late.target.state(times)
        assert np.allclose(before[0], after[0]) and not np.allclose(before[1], after[1])
        assert late.ownship == start.ownship and late.prior == start.prior
    paper, at = starts[0]
    signs = [late_turn_start(paper, at, 2023, i).target.turns[0].rate_deg_s for i in range(400)]
    assert 0.4 < np.mean(np.array(signs) > 0) < 0.6  # port or starboard, equally likely


def test_the_late_turn_results_pair_each_start_with_itself_without_the_turn() -> None:
    def record(index: int, both: bool) -> dict[str, object]:
        advised = {"meets_best": both, "meets_median": both, "over_best": 1.0}
        return {
            "index": index,
            "attainable": True,
            "advised": {"range_sigma": dict(advised), "oracle": dict(advised)},
        }

    main = [record(0, True), record(1, True), record(2, False), record(3, True)]
    late = [record(0, False), record(1, False), record(3, True)]
    out = late_turn_results(late, main)
    assert out["paper"]["index"] == 0 and [r["index"] for r in out["starts"]] == [1, 3]
    assert out["summary"]["range_sigma"]["meets_both"]["count"] == 1
    assert out["without_turn"]["range_sigma"]["meets_both"]["count"] == 2
    assert out["summary"]["range_sigma"]["geometries"] == 2

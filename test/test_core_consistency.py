"""A covariance that tells the truth: every filter's NEES on runs drawn from its own model lies
in a chi-square interval around the state dimension, and on a turning target within the bound
its family states (docs/filters.md, "A covariance that tells the truth").

The runs are seeded and small (100-200 runs of the paper's 49 scans; particle filters of
1000 particles), so the intervals are the chi2(4 R) / R interval of a consistent filter's
average NEES at one scan widened by the family's stated tolerance, not a study: the numbers
behind the bounds are ``benchmarks/nees_census.py``'s.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ppf_tma.core.cells import CellSpec
from ppf_tma.core.consistency import filter_nees, prior_drawn_runs
from ppf_tma.core.filters import prior_moments
from ppf_tma.core.models import BearingNoise, bearing_of
from ppf_tma.core.montecarlo import StudyCell, run_cells
from ppf_tma.core.presets import load_scenario
from ppf_tma.core.spelling import parse_spelling
from ppf_tma.core.statistics import chi2_band

PAPER = load_scenario("paper")
SEED = 11
KALMAN_TOLERANCE = (0.8, 1.2)
"""The Kalman family's stated bound on runs of its own model: the average NEES at the last
scan within the chi2 interval widened by 20 % either way (the bearing's linearisation: the
textbook EKF sits 5-15 % above 4, the bank's mixture 10-15 % below)."""
PARTICLE_TOLERANCE = (0.75, 1.3)
"""The particle family's (regularised): 25-30 % either way (1000 particles carry Monte Carlo
error in the cloud's covariance too)."""
TURN_BOUND = {"kalman": 80.0, "particle": 200.0}
"""The stated bound on the median NEES of the last third of ``manoeuvre60`` (the target turns
60 degrees at 2400 s of 4800 s): the single-model filters do not know the target turned, so
their covariance is 10-50 times too small while they follow the new leg (docs/filters.md:
49-56 for the gated Kalman filters; 59-79 for the regularised particle filters at N = 5000,
which lose a quarter to a half of these turns, 120-130 at the 1000 particles here; the
paper's unregularised ones lose nearly all, NEES 300-900).  Use ``imm`` for manoeuvring
contacts."""


def _anees_in_band(nees: np.ndarray, tolerance: tuple[float, float]) -> tuple[float, float, float]:
    lo, hi = chi2_band(nees.shape[0])
    return float(np.mean(nees[:, -1])), lo * tolerance[0], hi * tolerance[1]


def test_drawn_runs_follow_the_filters_prior() -> None:
    data = prior_drawn_runs(PAPER, 400, SEED)
    assert data.relative.shape == (400, 49, 4) and data.bearings.shape == (400, 49)
    truth = PAPER.relative_states(PAPER.target_states())
    assert data.first_bearing_rad == pytest.approx(float(bearing_of(truth[0])))
    assert np.all(data.bearings[:, 0] == data.first_bearing_rad)
    mean, cov = prior_moments(
        np.array([data.first_bearing_rad]), data.ownship[:1, [1, 3]], PAPER.prior
    )
    start = data.relative[:, 0]
    sd = np.sqrt(np.diag(cov[0]))
    # the initial states: the prior's mean within 4 standard errors, its spread within 15 %
    assert np.all(np.abs(start.mean(axis=0) - mean[0]) < 4.0 * sd / math.sqrt(400))
    np.testing.assert_allclose(start.std(axis=0), sd, rtol=0.15)
    again = prior_drawn_runs(PAPER, 400, SEED)
    np.testing.assert_array_equal(again.bearings, data.bearings)  # seeded


@pytest.mark.parametrize(
    "spelling",
    [
        "ekf+huber:gate=4",
        "ekf+student-t:gate=4",
        "mpekf:gate=4",
        "mpekf+student-t:gate=4",
        "rpekf+student-t:gate=4",
        "ukf+huber:gate=4",
        "ukf+student-t:gate=4",
    ],
)
def test_a_kalman_filters_nees_is_chi_square_on_runs_of_its_own_model(spelling: str) -> None:
    data = prior_drawn_runs(PAPER, 200, SEED)
    made = filter_nees(parse_spelling(spelling).cell(1), PAPER, data, SEED)
    anees, lo, hi = _anees_in_band(made.nees, KALMAN_TOLERANCE)
    assert lo <= anees <= hi, (spelling, anees, lo, hi)


@pytest.mark.parametrize(
    "spelling",
    [
        "ekf+student-t:gate=4",
        "mpekf+student-t:gate=4",
        "rpekf+student-t:gate=4",
        "ukf+student-t:gate=4",
    ],
)
def test_a_student_t_filter_is_consistent_under_its_own_noise(spelling: str) -> None:
    """Under Student-t noise with the filter's nu = 3 the typical run's NEES (the median of
    each run's last third; the mean is a few heavy-tailed runs') is near 4: the robust
    update's covariance claims a Student-t bearing's information (it claimed a Gaussian
    one's, 1.5 times more, and the median was 5.0-6.4)."""
    noise = BearingNoise(PAPER.bearing_sigma_rad, 3.0)
    data = prior_drawn_runs(PAPER, 200, SEED, noise)
    made = filter_nees(parse_spelling(spelling).cell(1), PAPER, data, SEED)
    assert 2.5 <= float(np.median(made.last_third)) <= 4.9, spelling


@pytest.mark.parametrize("spelling", ["pf:reg=on", "ppf:reg=on", "pf+student-t:reg=on"])
def test_a_regularised_particle_filters_nees_is_chi_square(spelling: str) -> None:
    data = prior_drawn_runs(PAPER, 100, SEED)
    made = filter_nees(parse_spelling(spelling).cell(1000), PAPER, data, SEED)
    anees, lo, hi = _anees_in_band(made.nees, PARTICLE_TOLERANCE)
    assert lo <= anees <= hi, (spelling, anees, lo, hi)


def test_without_the_kernel_a_particle_cloud_collapses() -> None:
    """The paper's PF as written: copies of a few particles stay together and the cloud's
    covariance shrinks far below its error (the defect the kernel removes)."""
    data = prior_drawn_runs(PAPER, 100, SEED)
    made = filter_nees(parse_spelling("pf").cell(1000), PAPER, data, SEED)
    assert float(np.median(made.last_third)) > 12.0


@pytest.mark.parametrize(
    ("spelling", "family"),
    [
        ("ekf+student-t:gate=4:init=5", "kalman"),
        ("ukf+huber:gate=4:init=5", "kalman"),
        ("rpekf+student-t:gate=4:init=5", "kalman"),
        ("ppf+student-t:init=5:reg=on", "particle"),
    ],
)
def test_on_a_turning_target_the_nees_stays_within_the_familys_bound(
    spelling: str, family: str
) -> None:
    scenario = load_scenario("manoeuvre60")
    particles = 1000 if family == "particle" else 0
    spec = parse_spelling(spelling).cell(particles)
    (result,) = run_cells([StudyCell(scenario, spec)], 24, SEED, workers=1, with_nees=True)
    per_run = result.nees_per_run
    assert per_run is not None
    assert float(np.median(per_run)) <= TURN_BOUND[family], (spelling, np.median(per_run))


def test_the_cells_nees_median_is_the_consistency_runs_statistic() -> None:
    """``nees_median`` of a Monte Carlo cell and ``last_third`` here summarise the same
    per-run number (each run's NEES over the last third of the scans)."""
    spec = CellSpec("ekf", 0)
    (result,) = run_cells([StudyCell(PAPER, spec)], 5, SEED, workers=1, with_nees=True)
    per_run = result.nees_per_run
    assert per_run is not None and per_run.shape == (5,)
    assert result.nees_summary()["nees_median"] == pytest.approx(float(np.median(per_run)))

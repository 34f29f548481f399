"""A leg change the bearings no longer support at its refit is withdrawn
(:meth:`~ppf_tma.core.filters.mle_leg_steps.LegSteps.refit`,
:func:`~ppf_tma.core.filters.mle_legs.revisit_ratio`): the paper scenario's false leg changes
on young tracks that diverged, a real turn that keeps its leg, and the record of a
withdrawal (:meth:`~ppf_tma.core.manoeuvre.LegRecord.withdraw`)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from ppf_tma.core.batch_runs import cell_filter, run_chunk, simulate_batch, track_batch
from ppf_tma.core.cells import CellSpec
from ppf_tma.core.manoeuvre import LegOptions, LegRecord
from ppf_tma.core.metrics import position_error
from ppf_tma.core.presets import load_scenario
from ppf_tma.interface.default_tracker import default_cell

PAPER = load_scenario("paper")


@pytest.mark.parametrize(("nu", "seed", "run"), [(5.0, 2019, 58), (3.0, 3, 396)])
def test_a_false_leg_change_on_a_young_track_is_withdrawn(nu: float, seed: int, run: int) -> None:
    """Paper Table 1's ``default`` cell at ``nu = 5`` (seed 2019, run 58) accepted a leg change
    at scan 24, the ownship's turn's last, with the change at scan 11: the young track's
    one-leg solution had wandered 4.5 km off, the two-leg ratio was 18.9 (threshold 16), and
    the old leg's fold held the track 1.1-1.6 km off to the end (1143 m final, diverged); the
    same at ``nu = 3``, seed 3, run 396 (two changes, diverged).  At the refit (the new leg's
    bearings doubled, scan 38 for run 58) the two legs no longer beat one leg over both by the
    threshold (run 58: 15.8), and the change is withdrawn: one leg, converged."""
    out = run_chunk(PAPER, default_cell(nu=nu), seed, [run])
    assert out.legs is not None and out.first_leg_scan is not None
    assert int(out.first_leg_scan[0]) >= 0, "the false leg change is no longer accepted at all"
    assert int(out.legs[0]) == 0, "the false leg change was kept"
    assert out.errors_m[0, -1] < PAPER.divergence_threshold_m
    assert out.errors_m[0, -5:].max() < 500.0  # converged (run 58 was 1.0-1.5 km off)


def test_a_real_turn_keeps_its_leg() -> None:
    """Issue 19's encounter with a +60 deg turn (preset ``manoeuvre60``, Gaussian bearings,
    seed 1, run 0): the change is accepted after the turn, survives its refits and the track
    ends on leg 1, converged."""
    _assert_the_turn_keeps_its_leg(default_cell())


def _assert_the_turn_keeps_its_leg(spec: CellSpec) -> None:
    """``manoeuvre60``'s run 0 of seed 1 under ``spec``: refitted at least once, never
    withdrawn, on leg 1 at the end and converged."""
    sc = load_scenario("manoeuvre60")
    batch = simulate_batch(sc, spec, 1, [0])
    flt = cell_filter(sc, spec, 1, [0])
    times = sc.scan_times
    refits, error = 0, np.inf
    own = sc.ownship.state(times)
    for k, est in track_batch(flt, batch, times, own, spec.init_scans, False):
        refits += int(flt.leg_record.revised_s[0] == flt.time_s)
        error = float(position_error(est.state, batch.relative[:, k])[0])
    assert refits >= 1, "the change was never fitted again: the test does not test a refit"
    assert int(flt.leg_record.withdrawn[0]) == 0
    assert int(flt.legs[0]) == 1
    assert error < sc.divergence_threshold_m


def test_a_withdrawal_puts_the_run_back_on_its_previous_leg() -> None:
    """:meth:`LegRecord.withdraw`: the leg index one less, the previous leg's start, the scan's
    time as the revision's, the withdrawal counted; the estimate of the withdrawing scan says
    so (the leg index fell: a node's consumer must be told), later ones of a run back on leg 0
    have the caller's own status (None)."""
    record = LegRecord(LegOptions(threshold=16.0), 2)
    record.start(0.0)
    record.accept(np.array([0, 1]), np.array([400.0, 500.0]), 960.0)
    record.withdraw(np.array([1]), np.array([0.0]), 1520.0)
    assert record.legs.tolist() == [1, 0]
    assert record.leg_start_s.tolist() == [400.0, 0.0]
    assert record.withdrawn.tolist() == [0, 1]
    assert record.revised_s[1] == 1520.0 and np.isnan(record.revised_s[0])
    assert record.status(1, 1520.0) == "leg change withdrawn: leg 0 from 0.0 s"
    assert record.status(1, 1560.0) is None
    assert record.status(0, 1520.0) == "tracking: leg 1 from 400.0 s"
    record.start(0.0)
    assert record.withdrawn.tolist() == [0, 0]
    assert np.isnan(record.withdrawn_s).all()


@pytest.mark.parametrize(
    ("nu", "outliers", "seed", "run", "accepted_scan"),
    [(math.inf, 0.05, 2019, 51, 14), (3.0, 0.0, 1, 183, 42)],
)
def test_a_false_leg_change_is_withdrawn_under_the_tests_own_loss(
    nu: float, outliers: float, seed: int, run: int, accepted_scan: int
) -> None:
    """The withdrawal with ``leg_test_nu`` > 0: :func:`~ppf_tma.core.filters.mle_legs.\
revisit_ratio` then takes the ratio under the test's Student-t ``nu = 10`` loss
    (:func:`~ppf_tma.core.filters.mle_legs.test_ratio`), not the refit's cost.  The paper
    scenario at threshold 12 (``mle+student-t:legs=12:legnu=10``): with 5 % spurious bearings
    (seed 2019, run 51) a false change accepted at scan 14 is withdrawn at its refit (ratio
    0.35); under Student-t ``nu = 3`` bearings (seed 1, run 183) a change accepted at scan 42,
    which the filter's own loss does not accept at all, is withdrawn at its refit (ratio 4.1).
    Each run ends on one leg, its one withdrawal counted."""
    spec = replace(
        default_cell(nu=nu, outlier_fraction=outliers),
        leg_threshold=12.0,
        leg_test_nu=10.0,
        alias="",
    )
    batch = simulate_batch(PAPER, spec, seed, [run])
    flt = cell_filter(PAPER, spec, seed, [run])
    times = PAPER.scan_times
    own = PAPER.ownship.state(times)
    legs = []
    for k, est in track_batch(flt, batch, times, own, spec.init_scans, False):
        legs.append(int(flt.legs[0]))
        error = float(position_error(est.state, batch.relative[:, k])[0])
    assert legs.index(1) == accepted_scan, "the false change is not accepted as traced"
    assert legs[-1] == 0, "the false leg change was kept"
    assert int(flt.leg_record.withdrawn[0]) == 1
    assert error < PAPER.divergence_threshold_m


def test_a_real_turn_keeps_its_leg_under_the_tests_own_loss() -> None:
    """Issue 19's +60 deg turn (preset ``manoeuvre60``, Gaussian bearings, seed 1, run 0) with
    ``leg_test_nu = 10``: the refits' ratios under the test loss (27 and 185 against 16) keep
    the change; the track ends on leg 1, converged."""
    _assert_the_turn_keeps_its_leg(replace(default_cell(), leg_test_nu=10.0, alias=""))

"""A leg change keeps being fitted again across the window's folds
(:meth:`~ppf_tma.core.filters.mle_segments.Legs.folded_from`,
:meth:`~ppf_tma.core.filters.mle.MaximumLikelihoodFilter._fold_previous`): at 1 Hz the
600-scan window folds every 37 scans, and a change whose previous leg began before the window
used to lose its refits at the first fold after it."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ppf_tma.core.batch_runs import cell_filter, simulate_batch, track_batch
from ppf_tma.core.filters.mle_segments import Legs, zero_prior
from ppf_tma.core.metrics import position_error
from ppf_tma.core.presets import load_scenario
from ppf_tma.interface.default_tracker import default_cell


def test_a_1hz_change_is_refitted_after_the_first_fold() -> None:
    """Issue 19's +60 deg turn at 1 Hz (preset ``manoeuvre60`` at 1-s scans, Gaussian
    bearings, seed 1, run 0; the turn at 2400 s, the track's first scan folded at 600 s): the
    change is accepted at 2580 s and fitted again after the first fold that follows its
    acceptance (2598 s), at the new leg's doublings (2730 s, 3030 s), each refit's change
    inside the window; the track ends on leg 1 within 150 m (74 m; before: no refit after
    that fold, the refits ended there; 98 m)."""
    base = load_scenario("manoeuvre60")
    sc = replace(base, scan_interval_s=1.0, scans=round(base.scan_interval_s * base.scans))
    spec = default_cell()
    batch = simulate_batch(sc, spec, 1, [0])
    flt = cell_filter(sc, spec, 1, [0])
    times = sc.scan_times
    own = sc.ownship.state(times)
    accepted_s = first_fold_s = math.nan
    refits_after_fold, last_scans, error = 0, 0, math.inf
    for k, est in track_batch(flt, batch, times, own, spec.init_scans, False):
        t = float(times[k])
        folded = flt.window_scans < last_scans + 1
        last_scans = flt.window_scans
        if math.isnan(accepted_s) and int(flt.legs[0]) == 1:
            accepted_s = t
        elif folded and not math.isnan(accepted_s) and math.isnan(first_fold_s):
            first_fold_s = t
        if not math.isnan(first_fold_s) and flt.leg_record.revised_s[0] == t:
            refits_after_fold += 1
            assert flt.leg_record.leg_start_s[0] >= times[k - flt.window_scans + 1]
        error = float(position_error(est.state, batch.relative[:, k])[0])
    assert not math.isnan(first_fold_s), "no change accepted, or no fold after it"
    assert refits_after_fold >= 2, "the change was not fitted again after the fold"
    assert int(flt.legs[0]) == 1
    assert error < 150.0


def _pending(runs: int) -> Legs:
    """``runs`` runs on a second leg from 1000 s, their first from 0 s, refits pending."""
    legs = Legs.first(runs, 0.0)
    prior = zero_prior(runs)
    return legs.changed(
        np.arange(runs),
        np.full(runs, 1000.0),
        prior,
        prior,
        np.full(runs, 40.0),
        np.ones((runs, 4)),
    )


def test_a_fold_keeps_the_refits_of_a_change_in_the_window() -> None:
    """:meth:`Legs.folded_from`: a run whose previous leg's priors took the fold's scans keeps
    its refits (its priors replaced), another whose previous leg began before the fold's start
    loses them."""
    legs = _pending(3)
    info = np.broadcast_to(np.eye(4), (1, 4, 4)).copy()
    folded = replace(zero_prior(1), information=info)
    out = legs.folded_from(500.0, (np.array([1]), folded, folded))
    assert out.refits_left.tolist() == [0, 3, 0]
    assert out.previous_prior is not None and out.previous_fisher is not None
    np.testing.assert_array_equal(out.previous_prior.information[1], np.eye(4))
    np.testing.assert_array_equal(out.previous_prior.information[[0, 2]], 0.0)
    assert out.refit_at.tolist() == [80, 80, 80]

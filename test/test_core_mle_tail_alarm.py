"""A turn the score statistic does not see raises a tail alarm
(:func:`~ppf_tma.core.filters.mle_legs.tail_alarms`): the newest bearings all far out on one
side of the one-leg solution, confirmed by the two-leg ratio like the statistic's alarms."""

from __future__ import annotations

import numpy as np

from ppf_tma.core.batch_runs import run_chunk
from ppf_tma.core.filters.mle_cost import Window
from ppf_tma.core.filters.mle_history import History
from ppf_tma.core.filters.mle_legs import TAIL_BEARINGS, TAIL_SIGMAS, tail_alarms
from ppf_tma.core.filters.mle_segments import Legs
from ppf_tma.core.filters.mle_window import solver_window
from ppf_tma.core.presets import load_scenario
from ppf_tma.interface.default_tracker import default_cell
from ppf_tma.studies.robust import RUNS_PER_GEOMETRY, indexed_geometries

PAPER = load_scenario("paper")


def test_a_turn_after_spurious_bearings_is_followed() -> None:
    """Issue 19's study (``ppf-tma study --runs 50 --geometries 12 --seed 2026 --filters
    default --target-motions turn``), geometry-8 (the target turns +111 deg from 1991 s) under
    10 % spurious bearings, run 34: four of the eight bearings over the turn were spurious,
    the clean ones after it were already 8-13 sigma off the one-leg solution, where the
    Student-t loss's score redescends; the score statistic stayed at 6-8 (threshold 16) while
    the error grew by 165 m a scan, the first leg change came at scan 101, put 6 scans late,
    and the run ended 3.4 km off.  With the tail alarm the change is accepted at scan 61, at
    2120 s (the turn's middle 2101 s), and the run ends on track."""
    geometry = 8
    scenario = dict(indexed_geometries(12, 2026, ["turn"]))[geometry]
    spec = default_cell(outlier_fraction=0.10, run_offset=geometry * RUNS_PER_GEOMETRY)
    out = run_chunk(scenario, spec, 2026, [34])
    assert out.legs is not None and out.first_leg_scan is not None
    first = int(out.first_leg_scan[0])
    assert 0 < first <= 65, f"the first leg change at scan {first}"
    assert out.errors_m[0, -1] < 500.0
    assert out.errors_m[0, -20:].max() < scenario.divergence_threshold_m


def _window(residuals_sigma: np.ndarray, present: np.ndarray) -> tuple[Window, np.ndarray]:
    """A one-run window of the paper scenario's first scans whose bearings lie the given
    residuals (sigmas) off the truth, and the truth's state at the last scan."""
    scans = residuals_sigma.size
    times = PAPER.scan_times[:scans]
    own = PAPER.ownship.state(times)
    rel = PAPER.target_states()[:scans] - own
    z = np.arctan2(rel[:, 0], rel[:, 2]) + residuals_sigma * PAPER.bearing_sigma_rad
    history = History.empty(1, float(times[0]))
    for k in range(scans):
        history = history.append(
            float(times[k]), PAPER.bearing_sigma_rad, z[k : k + 1], own[k : k + 1], present[k]
        )
    legs = Legs.first(1, float(times[0]))
    window = solver_window(history, float(times[-1]), None, None, legs, PAPER.prior)
    return window, (rel[-1] + own[-1])[None, :]


def test_the_newest_bearings_all_far_on_one_side_raise_a_tail_alarm() -> None:
    """Four newest bearings beyond 3 sigma on one side raise it, either side; a missed scan
    among them is skipped; one of them inside, or one on the other side, does not."""
    scans = 20
    present = np.ones((scans, 1), dtype=bool)
    far = TAIL_SIGMAS + 0.5
    cases = {
        "above": ([far] * TAIL_BEARINGS, True),
        "below": ([-far] * TAIL_BEARINGS, True),
        "one inside": ([far, far, TAIL_SIGMAS - 0.5, far], False),
        "one on the other side": ([far, -far, far, far], False),
        "three": ([0.0] + [far] * (TAIL_BEARINGS - 1), False),
    }
    for name, (tail, expected) in cases.items():
        residuals = np.zeros(scans)
        residuals[-len(tail) :] = tail
        window, truth = _window(residuals, present)
        assert bool(tail_alarms(window, truth)[0]) is expected, name
    # a missed scan among the newest: the alarm looks at the newest bearings, not scans
    residuals = np.zeros(scans)
    residuals[-TAIL_BEARINGS - 1 :] = far
    residuals[-2] = 0.0
    missed = present.copy()
    missed[-2] = False
    window, truth = _window(residuals, missed)
    assert bool(tail_alarms(window, truth)[0])

"""The Kalman filters' innovation gate: a gated scan is a missed detection, counted; the bank
gates a bearing only when every live component does; the lock-out guard recovers a track
that a hard gate locks out."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ppf_tma.core.filters import FilterConfig, KalmanFilterBase, make_filter
from ppf_tma.core.filters.config import GATE_MAX_CONSECUTIVE
from ppf_tma.core.filters.kalman_robust import UpdateRule, gate_scan
from ppf_tma.core.metrics import position_error
from ppf_tma.core.models import bearing_of
from ppf_tma.core.presets import load_scenario

SCENARIO = load_scenario("paper")
KALMAN = ["ekf", "mpekf", "rpekf", "ukf", "imm"]
TIMES = SCENARIO.scan_times
OWNSHIP = SCENARIO.ownship.state(TIMES)
TRUTH = SCENARIO.relative_states(SCENARIO.target_states())
CLEAN = bearing_of(TRUTH)


def _filter(name: str, runs: int = 1, **kwargs: object) -> KalmanFilterBase:
    flt = make_filter(name, SCENARIO.filter_config(1, **kwargs), [np.random.default_rng(0)] * runs)
    assert isinstance(flt, KalmanFilterBase)
    return flt


def _noisy(runs: int, seed: int) -> np.ndarray:
    noise = np.random.default_rng(seed).normal(0.0, SCENARIO.bearing_sigma_rad, (runs, 49))
    return CLEAN + noise


@pytest.mark.parametrize("likelihood", ["gaussian", "student-t", "huber"])
@pytest.mark.parametrize("name", KALMAN)
def test_a_gated_scan_is_a_missed_detection_and_is_counted(name: str, likelihood: str) -> None:
    """Run 1 gets a 180-degree outlier at scan 10: with the gate on, its whole track equals
    a track where scan 10 was missed (bit for bit); run 0 is untouched; the count is 1."""
    z = _noisy(2, 3)
    z_outlier = z.copy()
    z_outlier[1, 10] += math.pi
    gated = _filter(name, 2, likelihood=likelihood, gate_sigma=4.0)
    missed = _filter(name, 2, likelihood=likelihood, gate_sigma=4.0)
    gated.initialise(z_outlier[:, 0], OWNSHIP[0])
    missed.initialise(z[:, 0], OWNSHIP[0])
    for k in range(1, 30):
        mask = np.array([True, k != 10])
        a = gated.step(z_outlier[:, k], OWNSHIP[k], float(TIMES[k]))
        b = missed.step(z[:, k], OWNSHIP[k], float(TIMES[k]), detected=mask)
        np.testing.assert_array_equal(a.state, b.state)
        np.testing.assert_array_equal(a.covariance, b.covariance)
        assert gated.gated_in_a_row.tolist() == [0, int(k == 10)]
    assert gated.gated_scans.tolist() == [0, 1] and missed.gated_scans.tolist() == [0, 0]
    assert not gated.guarded_scans.any()


@pytest.mark.parametrize("name", KALMAN)
def test_a_missed_scan_neither_counts_nor_resets_the_gated_run(name: str) -> None:
    flt = _filter(name, 1, gate_sigma=3.0, gate_max_consecutive=0)
    flt.initialise(CLEAN[0] + 2.5, OWNSHIP[0])  # a prior 143 degrees off: every bearing gated
    for k in range(1, 8):
        flt.step(CLEAN[k], OWNSHIP[k], float(TIMES[k]), detected=np.array([k % 2 == 0]))
    assert flt.gated_scans.tolist() == [3] and flt.gated_in_a_row.tolist() == [3]


@pytest.mark.parametrize("name", KALMAN)
def test_the_guard_compares_bearings_over_the_time_between_them(name: str) -> None:
    """A lost contact moving 8 degrees a scan, a scan missed inside the gated row: the row's
    line is extrapolated over the time since its bearings, so the guard takes the bearing
    after three gated ones (the old test compared it with the last gated bearing as if no
    time had passed, and never agreed)."""
    flt = _filter(name, 1, gate_sigma=4.0)
    still = np.zeros(4)
    flt.initialise(0.0, still, 0.0)
    rate = math.radians(8.0)
    for k in range(1, 6):
        flt.step(math.radians(150.0) + rate * k, still, 40.0 * k, detected=np.array([k != 3]))
    assert flt.gated_scans.tolist() == [3] and flt.guarded_scans.tolist() == [1]


@pytest.mark.parametrize("name", KALMAN)
@pytest.mark.parametrize("rate_deg", [-12.0, 8.0, 0.5])
def test_the_guard_takes_a_lost_contact_whatever_its_bearing_rate(
    name: str, rate_deg: float
) -> None:
    """A track lost on a contact whose bearing moves fast: its gated bearings are 8-12 degrees
    a scan apart, beyond the old fixed tolerance g sqrt(2) sigma (5.7 degrees at 4 sigma of
    1 degree), so the guard never took one and the track stayed gated forever.  The guard
    compares a bearing with the line of the gated ones before it (their own bearing
    change), so it restarts the run on the fourth."""
    flt = _filter(name, 1, gate_sigma=4.0)
    still = np.zeros(4)  # the ownship at rest at the origin
    flt.initialise(0.0, still, 0.0)
    rate = math.radians(rate_deg)
    for k in range(1, 5):
        flt.step(math.radians(150.0) + rate * k, still, 40.0 * k)
    assert flt.gated_scans.tolist() == [3] and flt.guarded_scans.tolist() == [1]


def test_the_bank_gates_only_when_every_live_component_does() -> None:
    """A bearing inside the gate of one component only is taken by the bank: the gate is the
    union of the components' validation regions."""
    flt = _filter("rpekf", 1, gate_sigma=3.0)
    flt.initialise(CLEAN[0], OWNSHIP[0])
    predicted = _filter("rpekf", 1, gate_sigma=3.0)
    predicted.initialise(CLEAN[0], OWNSHIP[0])
    predicted.step(0.0, OWNSHIP[1], float(TIMES[1]), detected=np.array([False]))
    sigma2 = SCENARIO.bearing_sigma_rad**2
    pred_bearing = bearing_of(predicted.means[0])  # (M,)
    h_spread = np.array(
        [
            _bearing_variance(m, p)
            for m, p in zip(predicted.means[0], predicted.covs[0], strict=True)
        ]
    )
    widest = int(np.argmax(h_spread))
    gate_width = 3.0 * math.sqrt(h_spread[widest] + sigma2)
    others = 3.0 * np.sqrt(np.delete(h_spread, widest) + sigma2)
    assert gate_width > 1.2 * others.max()  # the nearest component's gate is the widest
    bearing = pred_bearing[widest] + 0.95 * gate_width
    inside = np.abs(np.delete(pred_bearing, widest) - bearing) < others
    assert not inside.any()
    flt.step(bearing, OWNSHIP[1], float(TIMES[1]))
    assert flt.gated_scans.tolist() == [0]
    flt.step(bearing_of(flt.means[0, 0]) + math.pi, OWNSHIP[2], float(TIMES[2]))
    assert flt.gated_scans.tolist() == [1]


def _bearing_variance(mean: np.ndarray, cov: np.ndarray) -> float:
    x, y = mean[0], mean[2]
    r2 = x * x + y * y
    h = np.array([y / r2, 0.0, -x / r2, 0.0])
    return float(h @ cov @ h)


def test_gate_scan_decides_on_the_normalised_innovation() -> None:
    innovation = np.array([0.0, 3.9, 4.1, -4.1, 10.0])
    decision = gate_scan(innovation, np.full(5, 0.5), 0.5, 4.0, np.array([False] * 4 + [True]))
    assert decision.outside.tolist() == [False, False, True, True, True]
    # forced: lambda a + sigma^2 = nu^2 / g^2
    assert decision.inflation.tolist()[:4] == [1.0] * 4
    assert decision.inflation[4] * 0.5 + 0.5 == pytest.approx(100.0 / 16.0)


def test_the_guard_forces_the_scan_after_gate_max_consecutive() -> None:
    rule = UpdateRule(gate_sigma=3.0, gate_max_consecutive=3)
    assert rule.forced(np.array([0, 2, 3, 7])).tolist() == [False, False, True, True]
    # 0: a hard gate
    assert not UpdateRule(gate_sigma=3.0, gate_max_consecutive=0).forced(np.array([100])).any()


def test_the_update_rules_defaults_are_the_filter_configurations() -> None:
    assert UpdateRule() == UpdateRule.of(FilterConfig())


# -- lock-out -------------------------------------------------------------------------------


def _final_error(flt: KalmanFilterBase, first_offset_rad: float, noisy: np.ndarray) -> float:
    """Track the paper contact from a first bearing *first_offset_rad* off, then the noisy
    bearings; the final position error."""
    est = flt.initialise(noisy[:, 0] + first_offset_rad, OWNSHIP[0])
    for k in range(1, 49):
        est = flt.step(noisy[:, k], OWNSHIP[k], float(TIMES[k]))
    return float(position_error(est.state, TRUTH[-1])[0])


@pytest.mark.parametrize("name", KALMAN)
@pytest.mark.parametrize("offset_deg", [90.0, 150.0])
def test_a_hard_gate_locks_out_and_the_restart_guard_recovers(
    name: str, offset_deg: float
) -> None:
    """A spurious first bearing (the prior is built on it): a hard 4-sigma gate refuses the
    later bearings and never tracks; the guard restarts from the bearing after
    ``gate_max_consecutive`` gated ones and ends at the bound's scale."""
    noisy = _noisy(1, 11)
    offset = math.radians(offset_deg)
    hard = _filter(name, 1, gate_sigma=4.0, gate_max_consecutive=0)
    assert _final_error(hard, offset, noisy) > 3000.0
    assert hard.gated_scans[0] >= 15 and not hard.guarded_scans.any()
    guarded = _filter(name, 1, gate_sigma=4.0, gate_guard="restart")
    assert _final_error(guarded, offset, noisy) < 500.0
    assert GATE_MAX_CONSECUTIVE <= guarded.gated_scans[0] <= 2 * GATE_MAX_CONSECUTIVE
    assert guarded.guarded_scans.tolist() == [1]


@pytest.mark.parametrize("name", KALMAN)
def test_a_guard_after_one_gated_bearing_expects_the_filters_bearing_change(name: str) -> None:
    """With ``gate_max_consecutive`` 1 the row has one bearing, so the change expected of
    the next is the filter's own predicted bearing change (here 20 degrees a scan: the
    ownship crosses the line of sight at 10 m/s, 400 s between scans)."""
    moving = np.array([0.0, 10.0, 0.0, 0.0])
    predictor = _filter(name, 1)
    predictor.initialise(0.0, moving, 0.0)
    ahead = [0.0]
    for k in (1, 2):
        own = moving + np.array([4000.0 * k, 0.0, 0.0, 0.0])
        est = predictor.step(0.0, own, 400.0 * k, detected=np.array([False]))
        ahead.append(float(bearing_of(est.state[0])))
    assert abs(math.degrees(ahead[2] - ahead[1])) > 15.0
    flt = _filter(name, 1, gate_sigma=4.0, gate_max_consecutive=1)
    flt.initialise(0.0, moving, 0.0)
    for k in (1, 2):  # 150 degrees off the track, moving as its prediction does
        own = moving + np.array([4000.0 * k, 0.0, 0.0, 0.0])
        flt.step(ahead[k] + math.radians(150.0), own, 400.0 * k)
    assert flt.gated_scans.tolist() == [1] and flt.guarded_scans.tolist() == [1]


@pytest.mark.parametrize("name", KALMAN)
def test_the_guard_waits_for_bearings_that_agree(name: str) -> None:
    """Five spurious bearings in a row, each far from the others: every one is gated (none
    lies on the line of the two gated before it), the track is kept and the next clean
    bearing is taken as usual.  Three on a line after ``gate_max_consecutive`` gated ones
    restart the run."""
    noisy = _noisy(1, 13)
    spurious = noisy.copy()
    spurious[0, 20:25] += np.radians([100.0, -60.0, 150.0, -90.0, 60.0])
    kept = _filter(name, 1, gate_sigma=4.0)
    assert _final_error(kept, 0.0, spurious) < 500.0
    assert kept.gated_scans.tolist() == [5] and kept.guarded_scans.tolist() == [0]
    agreeing = noisy.copy()
    agreeing[0, 20:26] += np.radians([100.0, -60.0, 150.0, -90.0, -89.5, -89.0])
    restarted = _filter(name, 1, gate_sigma=4.0)
    _final_error(restarted, 0.0, agreeing)
    assert restarted.gated_scans[0] >= 5 and restarted.guarded_scans[0] >= 1


@pytest.mark.parametrize(
    ("name", "offset_deg"), [("ekf", 15.0)] + [("mpekf", d) for d in (15.0, 30.0, 90.0, 150.0)]
)
def test_the_inflation_guard_recovers_a_lock_out(name: str, offset_deg: float) -> None:
    """The inflated update pulls a locked-out track onto the bearings (the MP-EKF, whose
    update is linear in the bearing, from any offset; the Cartesian EKF from small ones:
    its linearisation breaks down across tens of degrees: the census of docs/filters.md)."""
    noisy = _noisy(1, 11)
    offset = math.radians(offset_deg)
    hard = _filter(name, 1, gate_sigma=3.0, gate_max_consecutive=0)
    assert _final_error(hard, offset, noisy) > 1000.0
    inflated = _filter(name, 1, gate_sigma=3.0, gate_guard="inflate")
    assert _final_error(inflated, offset, noisy) < 1000.0
    assert inflated.guarded_scans[0] >= 1


def test_gate_settings_are_checked() -> None:
    for bad in (
        {"gate_sigma": -1.0},
        {"gate_sigma": math.nan},
        {"gate_max_consecutive": -1},
        {"gate_max_consecutive": 2.5},
        {"gate_guard": "reset"},
        {"vb_iterations": 0},
    ):
        with pytest.raises(ValueError, match=next(iter(bad))):
            FilterConfig(**bad)  # type: ignore[arg-type]

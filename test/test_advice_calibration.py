"""The calibrated leg criterion (:mod:`ppf_tma.studies.advice_calibration`): leave one
geometry out, the features of a leg, a fixed leg judged by the goals."""

from __future__ import annotations

import numpy as np
import pytest

from ppf_tma.studies.advice_calibration import (
    FEATURES,
    calibrated_picks,
    fixed_leg_meets,
    leg_features,
    log_rms,
)


def test_a_second_feature_that_the_flown_error_follows_moves_the_pick() -> None:
    """log RMS = log sigma - 2 x (plus a geometry's own offset and a little noise): fitted on
    the other geometries, the model picks each geometry's truly best leg, which the sigma
    alone (any monotone calibration of it) misses on most."""
    rng = np.random.default_rng(5)
    features, targets, truth_best = [], [], []
    for g in range(12):
        x = rng.normal(size=(12, 2))
        y = 3.0 * g + x[:, 0] - 2.0 * x[:, 1] + rng.normal(scale=0.01, size=12)
        features.append(x)
        targets.append(y)
        truth_best.append(int(np.argmin(y)))
    picks = calibrated_picks(features, targets)
    assert picks == truth_best
    sigma_only = calibrated_picks([f[:, :1] for f in features], targets)
    assert sigma_only == [int(np.argmin(f[:, 0])) for f in features]  # monotone: the sigma's
    assert sum(p == b for p, b in zip(sigma_only, truth_best, strict=True)) < 6
    with pytest.raises(ValueError, match="at least two geometries"):
        calibrated_picks(features[:1], targets[:1])


def _record(rms: list[float], course0: float = 0.0) -> dict[str, object]:
    legs = []
    for c, value in enumerate(rms):
        scores = {name: 100.0 + c for name in FEATURES[:-1]}
        scores["det_fim"] = -20.0 - c
        legs.append(
            {
                "course_deg": course0 + 30.0 * c,
                "final_rms_m": value,
                "predicted_range_sigma_m_median": 100.0 + c,
                "predicted_score_median": scores,
            }
        )
    return {"legs": legs}


def test_a_legs_features_and_a_fixed_leg_against_the_goals() -> None:
    record = _record([100.0, 200.0, 300.0, 400.0, 500.0])
    x = leg_features(record, own_course_deg=90.0)
    assert x.shape == (5, len(FEATURES))
    assert x[:, 0] == pytest.approx(np.log(100.0 + np.arange(5)))
    assert x[:, FEATURES.index("det_fim")] == pytest.approx(-20.0 - np.arange(5))
    assert x[:, -1] == pytest.approx([0.5, 1 / 3, 1 / 6, 0.0, 1 / 6])  # 0..120 deg from 090
    assert log_rms(record) == pytest.approx(np.log([100.0, 200.0, 300.0, 400.0, 500.0]))
    best = fixed_leg_meets(record, 0)
    assert best.over_best == 1.0 and best.over_median == pytest.approx(1 / 3) and best.meets_both
    second = fixed_leg_meets(record, 1)
    assert second.over_median == pytest.approx(2 / 3) and not second.meets_both

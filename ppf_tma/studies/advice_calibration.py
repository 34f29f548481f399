"""Could the advice be judged by what it is for, the tracker's final error?  A criterion
calibrated on the leg-advice study's own Monte Carlo, checked on the geometries it was not
fitted on.

The advice ranks the legs by a predicted range sigma. Calibrating that prediction against
the final RMS the tracker flies, leg by leg, can change the advice only if the calibration
is *not* a monotone function of the sigma: any ``f`` increasing in sigma (one factor per
geometry, a power law over all of them) ranks the legs as the sigma does, so it picks the
same leg and meets the goals on the same geometries. What can change the pick is a model of
the flown error with more than the sigma in it; :func:`calibrated_picks` fits one: on every
geometry but one, ordinary least squares of ``log`` final RMS on the legs' features
(:data:`FEATURES`: the logs of every advice variant's median prediction and the turn's size)
with one intercept per geometry (the ranking within a geometry is all that matters), then
the left-out geometry's legs are ranked by the fitted prediction (leave one geometry out:
the geometry the pick is judged on never fitted the model).

The picks here are one leg per geometry (the per-leg medians of the runs' predictions are
what ``results.json`` keeps), flown by every run; :func:`fixed_leg_meets` judges such a leg
by the study's goals.  The per-run advice of the study is not that: its count is the
report's, and the uncalibrated median-sigma pick of this module is the like-for-like
baseline.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ppf_tma.core.arrays import FloatArray
from ppf_tma.studies.advice_study import BEST_FACTOR, MEDIAN_FACTOR
from ppf_tma.studies.advice_trials import VARIANTS

FEATURES = (*(variant.name for variant in VARIANTS), "turn")
"""The features of a leg: each advice variant's median predicted score (the log of a sigma
or an error; ``-log det J`` as it is) and ``turn``, the size of the leg's turn over 180
degrees.  Never the oracle's (it knows the truth)."""


def leg_features(record: dict[str, Any], own_course_deg: float) -> FloatArray:
    """``(C, F)`` the features of a start's legs (:data:`FEATURES`).

    :param record: a start's record from ``results.json``.
    :param own_course_deg: the ownship's course at the advice, degrees.
    :raises KeyError: for a record without every variant's median score.
    """
    rows = []
    for leg in record["legs"]:
        scores = leg["predicted_score_median"]
        row = []
        for name in FEATURES[:-1]:
            value = float(scores[name])
            row.append(value if name.startswith("det_fim") else math.log(max(value, 1e-9)))
        turn = abs((leg["course_deg"] - own_course_deg + 180.0) % 360.0 - 180.0)
        row.append(turn / 180.0)
        rows.append(row)
    return np.asarray(rows, dtype=np.float64)


def log_rms(record: dict[str, Any]) -> FloatArray:
    """``(C,)`` the log final RMS flown on each leg.

    :param record: a start's record.
    """
    return np.log(np.array([leg["final_rms_m"] for leg in record["legs"]]))


def _demeaned(values: FloatArray) -> FloatArray:
    return values - values.mean(axis=0, keepdims=True)


def calibrated_picks(
    features: Sequence[FloatArray], targets: Sequence[FloatArray], ridge: float = 1e-6
) -> list[int]:
    """Each geometry's leg by the model fitted on the others (module doc).

    :param features: per geometry ``(C, F)`` the legs' features.
    :param targets: per geometry ``(C,)`` the legs' log final RMS.
    :param ridge: a small ridge on the normal equations (collinear features).
    :raises ValueError: for fewer than two geometries.
    """
    if len(features) < 2:
        raise ValueError(f"calibration needs at least two geometries, got {len(features)}")
    xs = [_demeaned(np.asarray(x, dtype=np.float64)) for x in features]
    ys = [np.asarray(y, dtype=np.float64) - float(np.mean(y)) for y in targets]
    picks = []
    for g in range(len(xs)):
        x = np.vstack([xs[h] for h in range(len(xs)) if h != g])
        y = np.concatenate([ys[h] for h in range(len(ys)) if h != g])
        normal = x.T @ x + ridge * np.eye(x.shape[1])
        beta = np.linalg.solve(normal, x.T @ y)
        picks.append(int(np.argmin(xs[g] @ beta)))
    return picks


@dataclass(frozen=True)
class FixedLeg:
    """One leg flown by every run of a start, judged by the goals.

    :param over_best: its final RMS over the best candidate's.
    :param over_median: over the median candidate's.
    """

    over_best: float
    over_median: float

    @property
    def meets_both(self) -> bool:
        """Within both goals."""
        return self.over_best <= BEST_FACTOR and self.over_median <= MEDIAN_FACTOR


def fixed_leg_meets(record: dict[str, Any], leg: int) -> FixedLeg:
    """Leg *leg* of a start flown by all its runs, against the best and median candidates.

    :param record: a start's record.
    :param leg: the leg's index.
    """
    rms = [g["final_rms_m"] for g in record["legs"]]
    return FixedLeg(rms[leg] / min(rms), rms[leg] / float(np.median(rms)))

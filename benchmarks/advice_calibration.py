"""A criterion calibrated on the tracker's flown error: does it change the leg-advice study's
count?  (:mod:`ppf_tma.studies.advice_calibration`, leave one geometry out.)

    .venv/bin/python benchmarks/advice_calibration.py [--results docs/advice/results.json]

For each feature set (``--features``; default: the default's sigma alone, the sigma and the
turn, every variant's prediction, every variant's and the turn) the geometries' legs picked
by the model fitted on the other geometries, each flown by every run of its geometry, judged
by the study's goals; beside them the uncalibrated pick (the leg of the smallest median
predicted sigma, flown by every run), the study's per-run advice and the attainable count.
The geometries are drawn again from their seed (the ownship's course at the advice), so
``--results`` must be a default-seed run.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from scipy.stats import spearmanr

from ppf_tma.core.statistics import wilson_interval
from ppf_tma.studies.advice_calibration import (
    FEATURES,
    calibrated_picks,
    fixed_leg_meets,
    leg_features,
    log_rms,
)
from ppf_tma.studies.advice_study import study_starts

FEATURE_SETS = (
    ("range_sigma",),
    ("range_sigma", "turn"),
    FEATURES[:-1],
    FEATURES,
)


def _count(k: int, n: int) -> str:
    lo, hi = wilson_interval(k, n)
    return f"{k:2d} of {n} ({100 * k / n:.0f} % [{100 * lo:.0f}, {100 * hi:.0f}])"


def _set_name(names: tuple[str, ...]) -> str:
    """A feature set's name: every variant's prediction spelled once."""
    variants = FEATURES[:-1]
    if set(variants) <= set(names):
        return "+".join(["every variant", *(n for n in names if n not in variants)])
    return "+".join(names)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--results", type=Path, default=Path("docs/advice/results.json"))
    parser.add_argument(
        "--features",
        type=lambda text: tuple(text.split(",")),
        action="append",
        help=f"a feature set, comma-separated from {', '.join(FEATURES)} (repeatable)",
    )
    args = parser.parse_args()
    results = json.loads(args.results.read_text())
    records = results["starts"]
    starts = study_starts(len(records))[1:]
    courses = [start.ownship.course_deg for start, _ in starts]
    all_features = [leg_features(r, c) for r, c in zip(records, courses, strict=True)]
    targets = [log_rms(r) for r in records]
    n = len(records)
    default = results["default_variant"]
    per_run = sum(
        1
        for r in records
        if r["advised"][default]["meets_best"] and r["advised"][default]["meets_median"]
    )
    attainable = sum(1 for r in records if r["attainable"])
    sigma_picks = [int(np.argmin(f[:, 0])) for f in all_features]
    sigma_meets = sum(
        fixed_leg_meets(r, c).meets_both for r, c in zip(records, sigma_picks, strict=True)
    )
    print(f"{n} geometries, {results['runs']} runs, prior {results.get('prior', 'fixed')}")
    print(f"{'criterion':52} both goals")
    print(f"{'the study: per-run advice (range_sigma)':52} {_count(per_run, n)}")
    print(f"{'median predicted sigma, one leg per geometry':52} {_count(sigma_meets, n)}")
    for names in args.features or FEATURE_SETS:
        columns = [FEATURES.index(name) for name in names]
        chosen = [f[:, columns] for f in all_features]
        picks = calibrated_picks(chosen, targets)
        meets = [fixed_leg_meets(r, c) for r, c in zip(records, picks, strict=True)]
        k = sum(m.meets_both for m in meets)
        changed = sum(p != s for p, s in zip(picks, sigma_picks, strict=True))
        ratio = float(np.median([m.over_best for m in meets]))
        label = "calibrated: " + _set_name(names)
        print(f"{label:52} {_count(k, n)}; {changed} picks changed, median / best {ratio:.2f}")
    rho = [spearmanr(f[:, 0], y).statistic for f, y in zip(all_features, targets, strict=True)]
    print(f"median rank correlation of the sigma with the flown RMS: {np.median(rho):+.2f}")
    print(f"attainable (the best leg within 0.5 x the median): {_count(attainable, n)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""``benchmarks/mle_legs.py``'s table line: each figure once (a turn row printed the false
legs per 10 h twice, the rate in :func:`imm_manoeuvre.row` and again with its interval)."""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
mle_legs = pytest.importorskip("mle_legs")
imm_manoeuvre = pytest.importorskip("imm_manoeuvre")


@pytest.mark.parametrize("motion", ["cv", "turn60"])
def test_a_row_prints_the_false_leg_rate_once_with_its_interval(motion: str) -> None:
    """One run of the encounter's first 80 scans (the turn begins at scan 60) through
    :func:`mle_legs.run_cell` and the benchmark's line."""
    sc = dataclasses.replace(imm_manoeuvre.scenario(motion), scans=80)
    cell = mle_legs.run_cell(sc, "default", "gaussian", 1, 1)
    line = imm_manoeuvre.row(cell) + mle_legs.extra(cell)
    rate = f"{cell['false_per_10h']:.2f}"
    low, high = cell["false_per_10h_ci"]
    assert line.count(f"false/10h {rate}") + line.count(f"({rate} per 10 h)") == 1, line
    assert f"[{low:.2f}, {high:.2f}]" in line
    assert np.isfinite(cell["final_rms_m"])

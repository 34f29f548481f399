"""The small study the Dask and resume tests run: 2 geometries x 2 noises x 2 filters x 6 runs,
one run per chunk, and the ``ppf-tma`` executable beside this interpreter."""

from __future__ import annotations

import sys
from pathlib import Path

PPF_TMA = str(Path(sys.executable).with_name("ppf-tma"))
SMALL_STUDY = [
    "study",
    "--runs",
    "6",
    "--geometries",
    "1",
    "--filters",
    "ekf,ppf",
    "--particles",
    "200",
    "--noise",
    "gaussian,t3",
    "--chunk-runs",
    "1",
]
SMALL_STUDY_RUNS = 2 * 2 * 2 * 6
"""Runs (and chunks) of :data:`SMALL_STUDY`: geometries x noises x filters x runs."""

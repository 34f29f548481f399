"""Tracker settings that tests written against one filter spell out.

The tracker's default is the study's best all-rounder (``mle``, Student-t likelihood, a 4σ
gate for the Kalman filters).  A test of particle clouds, of particle memory or of the
tracker's bookkeeping with a cheap filter names the filter it means: ``PPF`` is the paper's
possibility particle filter with its Gaussian likelihood and no gate (the default before).
"""

from __future__ import annotations

from typing import Any

PPF: dict[str, Any] = {"filter": "ppf", "likelihood": "gaussian", "gate_sigma": 0.0}

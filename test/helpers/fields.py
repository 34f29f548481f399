"""Message field dicts made comparable with ``==``: NaN (a field that says "unknown", such as
``TrackEstimate.latitude`` without a datum) never equals itself, so it becomes a marker."""

from __future__ import annotations

import math
from typing import Any

NAN = "<nan>"
"""What a NaN float becomes."""


def nan_safe(value: Any) -> Any:
    """*value* with every NaN float (in nested dicts, lists and tuples) replaced by :data:`NAN`.

    :param value: a field dict, list or scalar.
    """
    if isinstance(value, float) and math.isnan(value):
        return NAN
    if isinstance(value, dict):
        return {k: nan_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [nan_safe(v) for v in value]
    return value

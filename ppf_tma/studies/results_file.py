"""Results as strict JSON: every NaN or infinite float is written as ``null``.

A study's ``results.json`` (which its report code reads back), ``bag track --json`` and
``ppf-tma run --json`` hold numbers that can be undefined (a sigma not known yet, an empty
interval); JSON has no NaN or infinity, so :func:`finite_json` puts None in their place and
:func:`write_finite_json` writes the file, indented one space.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any


def finite_json(value: Any) -> Any:
    """*value* with every non-finite float replaced by None (JSON has no NaN or infinity).

    :param value: nested dicts, lists, tuples and scalars.
    """
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: finite_json(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [finite_json(v) for v in value]
    return value


def write_finite_json(path: Path, value: Any) -> Path:
    """Write *value* (through :func:`finite_json`) as JSON indented one space; return *path*.

    :param path: the file (its directory must exist).
    :param value: nested dicts, lists, tuples and scalars.
    """
    text = json.dumps(finite_json(value), indent=1, allow_nan=False)
    path.write_text(text + "\n", encoding="utf-8")
    return path

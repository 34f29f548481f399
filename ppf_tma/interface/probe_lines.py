"""The line format of the probes (``ppf_tma.ros.probe``, ``ppf_tma.ros.bench_probe``) read by
the launch tools.

One message per line: a kind, a space and a JSON object::

    EST {"time_s": ..., "contact_id": ..., "state": [...], ..., "recv_wall": ...}
    TRUTH {"time_s": ..., "contact_id": ..., "state": [x, vx, y, vy]}
    BRG {"time_s": ..., "contact_id": ..., "bearing": ..., "reference": ...}
    CLOCK {"count": n, "first": t0, "last": t1, "monotonic": bool}
    WARMED {"bearings": ..., ...}   (the bench probe: its warm-up fed)
    RESULT {"contacts": ..., "latency_ms": {...}, ...}   (the bench probe's one result)
"""

from __future__ import annotations

import json
from typing import Any

KINDS = ("EST", "TRUTH", "BRG", "CLOCK", "WARMED", "RESULT")


def format_line(kind: str, record: dict[str, Any]) -> str:
    """One probe line.

    :param kind: one of :data:`KINDS`.
    :param record: JSON-ready values.
    """
    return f"{kind} {json.dumps(record)}"


def parse_line(line: str) -> tuple[str, dict[str, Any]] | None:
    """Split a probe output line into ``(kind, record)``; None for other lines.

    :param line: one line of the probe's output.
    """
    kind, _, rest = line.partition(" ")
    if kind not in KINDS or not rest.startswith("{"):
        return None
    try:
        return kind, json.loads(rest)
    except json.JSONDecodeError:
        return None

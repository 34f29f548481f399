"""The probes' line format (:mod:`ppf_tma.interface.probe_lines`): every kind round-trips, the
bench probe's ``WARMED`` and ``RESULT`` lines included, and other lines are not records."""

from __future__ import annotations

import pytest

from ppf_tma.interface.probe_lines import KINDS, format_line, parse_line


@pytest.mark.parametrize("kind", KINDS)
def test_every_kind_round_trips(kind: str) -> None:
    record = {"contacts": 5, "latency_ms": {"p99": 27.4}, "state": [1.0, -2.5]}
    assert parse_line(format_line(kind, record)) == (kind, record)


@pytest.mark.parametrize(
    "line", ["RESULTS {}", "RESULT", "RESULT not json", "EST {broken", "[INFO] RESULT {}", ""]
)
def test_other_lines_are_not_records(line: str) -> None:
    assert parse_line(line) is None

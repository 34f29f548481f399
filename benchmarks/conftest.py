"""The benchmarks' options (the sizes of each measurement) and the ``figures`` fixture: what a
benchmark measures besides its time (CPU seconds, percentiles, resident sizes), stored with its
pytest-benchmark record (``extra_info``, in ``--benchmark-json``) and printed after the table."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest
from support import Benchmark

FIGURES = pytest.StashKey[list[tuple[str, dict[str, Any]]]]()


def pytest_addoption(parser: pytest.Parser) -> None:
    """The sizes of the measurements (each default is docs/benchmarks.md's)."""
    group = parser.getgroup("ppf_tma benchmarks")
    group.addoption("--kalman-runs", type=int, default=500, help="runs of a Kalman cell")
    group.addoption("--track-hours", type=float, default=2.0, help="length of the long track")
    group.addoption("--marker-trail", type=int, default=100, help="marker_trail_length")
    group.addoption("--odom-samples", type=int, default=120_000, help="odometry buffer size")
    group.addoption("--tracker-filter", default="ppf", help="filter of the tracker processes")
    group.addoption("--tracker-pythonpath", help="run the tracker from this source tree")
    group.addoption("--bomb-particles", type=int, default=10_000_000)
    group.addoption("--bomb-contacts", type=int, default=4)
    group.addoption("--bomb-seconds", type=float, default=27.0)
    group.addoption("--flood-ids", type=int, default=5000, help="new contact ids of the flood")
    group.addoption("--odom-rate", type=float, default=1000.0, help="odometry Hz")
    group.addoption("--odom-seconds", type=float, default=20.0)
    group.addoption("--odom-contacts", type=int, default=1)
    group.addoption("--towed-contacts", type=int, default=10, help="contacts of bench_towed")


def pytest_configure(config: pytest.Config) -> None:
    config.stash[FIGURES] = []


@pytest.fixture
def figures(request: pytest.FixtureRequest, benchmark: Benchmark) -> Iterator[dict[str, Any]]:
    """A dict the benchmark fills with its figures."""
    out: dict[str, Any] = {}
    yield out
    benchmark.extra_info.update(out)
    request.config.stash[FIGURES].append((request.node.name, out))


def pytest_terminal_summary(terminalreporter: Any, config: pytest.Config) -> None:
    """Every benchmark's figures, one line each."""
    rows = config.stash.get(FIGURES, [])
    if not rows:
        return
    terminalreporter.section("figures")
    for name, values in rows:
        text = ", ".join(f"{k} {_text(v)}" for k, v in values.items())
        terminalreporter.write_line(f"{name}: {text}")


def _text(value: Any) -> str:
    return f"{value:.4g}" if isinstance(value, float) else str(value)

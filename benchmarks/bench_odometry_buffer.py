"""``OdometryBuffer.add`` and ``at`` with a long buffer (docs/benchmarks.md, "Odometry
buffer"): a buffer of ``--odom-samples`` (120 000) samples at 1 kHz, so that every later add
also forgets the oldest sample; 20 000 rounds of each, the sample or the query made outside
the timing."""

from __future__ import annotations

import itertools
from typing import Any

import pytest
from support import Benchmark

from ppf_tma.core.tracking import OdometrySample
from ppf_tma.core.tracking.odometry import OdometryBuffer

RATE_HZ = 1000.0
T0_S = 1.0e9


@pytest.fixture
def buffer(request: pytest.FixtureRequest) -> OdometryBuffer:
    """A full buffer."""
    samples = int(request.config.getoption("--odom-samples"))
    buffer = OdometryBuffer(max_age_s=2.0, keep_s=samples / RATE_HZ)
    for i in range(samples):
        buffer.add(OdometrySample(T0_S + i / RATE_HZ, (float(i), 1.0, 0.0, 0.0), 0.0))
    return buffer


ROUNDS = 20_000


def bench_add(benchmark: Benchmark, buffer: OdometryBuffer) -> None:
    count = itertools.count(len(buffer))

    def sample() -> tuple[tuple[OdometrySample], dict[str, Any]]:
        i = next(count)
        return (OdometrySample(T0_S + i / RATE_HZ, (float(i), 1.0, 0.0, 0.0), 0.0),), {}

    benchmark.pedantic(buffer.add, setup=sample, rounds=ROUNDS)


def bench_at(benchmark: Benchmark, buffer: OdometryBuffer) -> None:
    newest = buffer.newest_time or T0_S
    count = itertools.count()

    def query() -> tuple[tuple[float], dict[str, Any]]:
        return (newest - (0.5 + next(count) % 1000) / RATE_HZ,), {}

    benchmark.pedantic(buffer.at, setup=query, rounds=ROUNDS)

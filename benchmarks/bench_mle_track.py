"""Per-bearing processing time of the core tracker on a long track: the ``mle`` budget
(docs/benchmarks.md, "``mle``: one bearing on a long track").

:class:`~ppf_tma.core.tracking.Tracker` (what the ``tracker`` node and ``bag track`` call) with
one contact for ``--track-hours`` (2) at 1 Hz: a target at constant velocity 10 km away, an
ownship zig-zagging (a 60-degree turn every 20 minutes), 1-degree Gaussian bearings, odometry
with every bearing.  Every ``process_bearing`` is a round; the figures are its p90 and p99 in
ms, the window's length and the final position error.  The ``ekf`` shows what the machine's
load alone adds to the percentiles.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from support import Benchmark

from ppf_tma.core.arrays import FloatArray
from ppf_tma.core.filters.mle import MaximumLikelihoodFilter
from ppf_tma.core.scenario import Ownship, Target, Turn
from ppf_tma.core.tracking import BearingInput, OdometrySample, Tracker, TrackerConfig


def zigzag(hours: float) -> Ownship:
    """5 kn, course 140 degrees, a 60-degree turn (port and starboard in turn) every 20 min."""
    turns = []
    t, sign = 600.0, -1.0
    while t < hours * 3600.0:
        turns.append(Turn(t, t + 120.0, sign * 0.5))
        t, sign = t + 1200.0, -sign
    return Ownship(0.0, 0.0, 5.0, 140.0, tuple(turns))


def long_track(hours: float) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """The benchmark's track at 1 Hz: scan times, the :func:`zigzag` ownship's states, the
    target's states (10 km off, 4 kn on 220 degrees) and its bearings with 1 degree of
    Gaussian noise (seed 1), ``(times, ownship, truth, bearings)``.

    :param hours: the track's length.
    """
    times = np.arange(0.0, hours * 3600.0, 1.0)
    ownship = zigzag(hours).state(times)
    truth = Target(9840.0, 1700.0, 4.0, 220.0).state(times)
    rel = truth - ownship
    noise = math.radians(1.0) * np.random.default_rng(1).standard_normal(times.shape)
    return times, ownship, truth, np.arctan2(rel[:, 0], rel[:, 2]) + noise


def odometry_sample(time_s: float, state: FloatArray) -> OdometrySample:
    """The ownship's odometry at *time_s* from its state ``[x, vx, y, vy]``."""
    return OdometrySample(
        time_s, (state[0], state[1], state[2], state[3]), math.atan2(state[1], state[3])
    )


@pytest.mark.parametrize(
    ("filter_name", "likelihood"),
    [("mle", "gaussian"), ("mle", "student-t"), ("ekf", "gaussian")],
)
def bench_long_track(
    benchmark: Benchmark,
    figures: dict[str, Any],
    request: pytest.FixtureRequest,
    filter_name: str,
    likelihood: str,
) -> None:
    hours = float(request.config.getoption("--track-hours"))
    tracker = Tracker(TrackerConfig(filter=filter_name, likelihood=likelihood))
    times, ownship, truth, bearings = long_track(hours)
    scans = iter(range(times.size))
    last: list[Any] = []

    def next_bearing() -> tuple[tuple[BearingInput], dict[str, Any]]:
        k = next(scans)
        tracker.add_odometry(odometry_sample(float(times[k]), ownship[k]))
        return (BearingInput(float(times[k]), "c1", float(bearings[k])),), {}

    def process(bearing: BearingInput) -> None:
        last[:] = tracker.process_bearing(bearing)

    benchmark.pedantic(process, setup=next_bearing, rounds=times.size)
    ms = 1e3 * np.asarray(benchmark.stats.stats.data)
    state = getattr(last[0], "state", None) if last else None
    error = (
        math.hypot(state[0] - truth[-1, 0], state[2] - truth[-1, 2])
        if state is not None
        else math.nan
    )
    flt = tracker.filter_of("c1")
    figures.update(
        bearings=times.size,
        p90_ms=float(np.percentile(ms, 90)),
        p99_ms=float(np.percentile(ms, 99)),
        window_scans=flt.window_scans if isinstance(flt, MaximumLikelihoodFilter) else 0,
        final_error_m=error,
    )

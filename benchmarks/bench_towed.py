"""Per-bearing cost of a towed array's contact in the core tracker: a conical contact (two
mirror hypotheses until the turn resolves it, then one) against the same contact's true
bearings (docs/benchmarks.md, "Towed arrays").

:class:`~ppf_tma.core.tracking.Tracker` with the shipped configuration on the ``towed`` preset
(60 scans at 40 s, the ownship's 60-degree turn at 800 s), ``--towed-contacts`` contacts with
the same bearings under their own ids: every ``process_bearing`` is a round; the figures are
the mean CPU ms (``time.process_time``: what the machine's load does not inflate) and the
wall p50 and p99 before and after the turn, and the bytes the contacts' filters hold (two
filters each until resolved).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import pytest
from support import Benchmark

from ppf_tma.core.models import CONICAL, TRUE_NORTH
from ppf_tma.core.sim_config import SimConfig
from ppf_tma.core.simulation import BearingEvent, OdometryEvent, sim_events
from ppf_tma.core.tracking import BearingInput, OdometrySample, Tracker, TrackerConfig

TURN_START_S = 800.0
"""The towed preset's turn begins here (scenario time)."""


@pytest.mark.parametrize("reference", ["conical", "true_north"])
def bench_towed_contact(
    benchmark: Benchmark,
    figures: dict[str, Any],
    request: pytest.FixtureRequest,
    reference: str,
) -> None:
    contacts = int(request.config.getoption("--towed-contacts"))
    sim = SimConfig(preset="towed", bearing_reference=reference)
    tracker = Tracker(TrackerConfig())
    code = CONICAL if reference == "conical" else TRUE_NORTH
    events = list(sim_events(sim))
    rounds: list[tuple[float, BearingInput | OdometrySample]] = []
    for event in events:
        if isinstance(event, OdometryEvent):
            rounds.append(
                (event.time_s, OdometrySample(event.time_s, event.ownship, event.heading_rad))
            )
        elif isinstance(event, BearingEvent):
            for c in range(contacts):
                rounds.append(
                    (
                        event.time_s,
                        BearingInput(event.time_s, f"c{c}", event.bearing_rad, 0.0, code),
                    )
                )
    bearings = iter(rounds)
    times: list[float] = []
    memory: list[int] = []
    cpu: list[float] = []

    def next_bearing() -> tuple[tuple[BearingInput], dict[str, Any]]:
        while True:
            stamp, item = next(bearings)
            if isinstance(item, OdometrySample):
                tracker.add_odometry(item)
                continue
            times.append(stamp - sim.stamp_origin_s)
            memory.append(tracker.memory_used)
            return (item,), {}

    def process(bearing: BearingInput) -> None:
        start = time.process_time()
        tracker.process_bearing(bearing)
        cpu.append(time.process_time() - start)

    count = sum(isinstance(item, BearingInput) for _, item in rounds)
    benchmark.pedantic(process, setup=next_bearing, rounds=count)
    ms = 1e3 * np.asarray(benchmark.stats.stats.data)
    before = np.asarray(times) < TURN_START_S
    outputs = tracker.latest_outputs()
    cpu_ms = 1e3 * np.asarray(cpu)
    figures.update(
        contacts=contacts,
        bearings=count,
        cpu_ms_before_turn=float(np.mean(cpu_ms[before])),
        cpu_ms_after_turn=float(np.mean(cpu_ms[~before])),
        p50_ms_before_turn=float(np.percentile(ms[before], 50)),
        p99_ms_before_turn=float(np.percentile(ms[before], 99)),
        p50_ms_after_turn=float(np.percentile(ms[~before], 50)),
        p99_ms_after_turn=float(np.percentile(ms[~before], 99)),
        filter_bytes_before_turn=int(max(m for m, b in zip(memory, before, strict=True) if b)),
        filter_bytes_at_end=int(tracker.memory_used),
        resolved=sum(o.ambiguity_resolved for o in outputs.values()),
    )

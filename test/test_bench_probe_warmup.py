"""``ros-bench``'s warm-up goes on when bearings go unanswered (the load generator's loop).

The lock step sends a second's bearings once at most two seconds' worth are unanswered.  A
500-contact rung with full windows (300 000 warm-up bearings) sat idle for good once more than
1000 of them in all had gone unanswered: it waited out its 4-h timeout.  The loop is driven
here by a feeder that answers like a tracker which drops some bearings; the DDS side of the
probe is what ``ros-bench`` itself runs.
"""

from __future__ import annotations

import time
from typing import Any

import pytest

bench_probe = pytest.importorskip("ppf_tma.ros.bench_probe")  # rclpy: the ROS venvs only

pytestmark = pytest.mark.ros


class DroppingTracker:
    """Answers every bearing of the round before, but *dropped* of the first ones."""

    def __init__(self, dropped: int) -> None:
        self.dropped = dropped
        self.published = 0
        self.received = 0

    def publish_odometry(self, time_s: float) -> None:
        pass

    def publish_bearing(self, index: int, time_s: float) -> None:
        self.published += 1

    def spin_for(self, seconds: float) -> None:
        time.sleep(min(seconds, 0.001))
        self.received = max(0, self.published - self.dropped)


def _warm_up(feeder: Any, monkeypatch: pytest.MonkeyPatch) -> tuple[float, float, int]:
    monkeypatch.setattr(bench_probe, "WARMUP_STALL_S", 0.05)
    start = time.monotonic()
    wall_s, lost = bench_probe.warm_up(feeder, contacts=50, warmup_s=20, timeout_s=20.0)
    return time.monotonic() - start, wall_s, lost


def test_the_warm_up_counts_unanswered_bearings_lost_and_goes_on(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    feeder = DroppingTracker(dropped=130)  # more than the two seconds' (100) allowance
    took_s, wall_s, lost = _warm_up(feeder, monkeypatch)
    assert feeder.published == 50 * 20, "the warm-up stopped sending"
    assert lost == 130
    assert took_s < 5.0, f"the warm-up waited {took_s:.1f} s for answers that never come"
    assert wall_s == pytest.approx(took_s, abs=0.5)


def test_a_tracker_that_answers_everything_loses_nothing(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    feeder = DroppingTracker(dropped=0)
    took_s, _, lost = _warm_up(feeder, monkeypatch)
    assert (feeder.published, feeder.received, lost) == (1000, 1000, 0)
    assert took_s < 5.0

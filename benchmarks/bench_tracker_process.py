"""A real ``tracker`` node driven over DDS: its resident size under a memory bomb and after a
reset, and its CPU per odometry message (docs/benchmarks.md, "Tracker robustness").

Each benchmark starts a tracker with ``config/tracker.yaml`` and ``filter``
``--tracker-filter`` (``ppf``, N = 5000: the shipped ``mle`` has no particles for the bomb to
size) on a ROS domain of its own, measures once, and stops it; the time is the measurement's
wall time, the figures are what it measured.  ``--tracker-pythonpath TREE`` runs the tracker
from another source tree, to compare two versions on one machine state.  Marked ``ros``:
``make bench`` leaves them out, ``make bench BENCH_ARGS='-m ros'`` runs them.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import pytest
from support import TEST_HELPERS, Benchmark, cpu_s, rss_mb, run_helper, tracker_process

from ppf_tma.launch.procs import python_cmd, start_node, stop_all

pytestmark = pytest.mark.ros

PUBLISHER = Path(__file__).with_name("odom_publisher.py")


def _result(lines: list[str]) -> dict[str, Any]:
    """The ``RESULT {json}`` line of a test helper."""
    for line in reversed(lines):
        if line.startswith("RESULT "):
            data: dict[str, Any] = json.loads(line[len("RESULT ") :])
            return data
    return {}


def _tracker(request: pytest.FixtureRequest) -> tuple[str, str | None]:
    return request.config.getoption("--tracker-filter"), request.config.getoption(
        "--tracker-pythonpath"
    )


def bench_memory_bomb(
    benchmark: Benchmark, figures: dict[str, Any], request: pytest.FixtureRequest
) -> None:
    """Issue 16's bomb: ``particles`` set at run time to ``--bomb-particles``, then
    ``--bomb-contacts`` new contacts of 4 bearings each, ``VmRSS`` sampled every 0.2 s for
    ``--bomb-seconds``."""
    particles = int(request.config.getoption("--bomb-particles"))
    contacts = int(request.config.getoption("--bomb-contacts"))
    seconds = float(request.config.getoption("--bomb-seconds"))

    def bomb() -> None:
        with tracker_process("memory_bomb", *_tracker(request)) as (tracker, env):
            idle = rss_mb(tracker.pid)
            setter = run_helper(
                env, TEST_HELPERS / "ros_reliab.py", "set", f"particles={particles}"
            )
            accepted, reason = _result(setter.lines()).get("results", [[None, ""]])[0]
            feeder = start_node(
                python_cmd(
                    str(TEST_HELPERS / "ros_reliab.py"), "contacts", "--count", str(contacts)
                ),
                env,
                name="feed",
            )
            try:
                peak, end = idle, time.monotonic() + seconds
                while time.monotonic() < end and tracker.returncode is None:
                    peak = max(peak, rss_mb(tracker.pid))
                    time.sleep(0.2)
                figures.update(
                    particles=particles,
                    set_accepted=accepted,
                    reason=reason,
                    idle_rss_mb=idle,
                    peak_rss_mb=peak,
                    last_rss_mb=rss_mb(tracker.pid),
                    tracker_alive=tracker.returncode is None,
                )
            finally:
                stop_all([feeder])
            figures["contacts_answered"] = _result(feeder.lines()).get("estimates")

    benchmark.pedantic(bomb)


def bench_reset_after_a_flood_of_ids(
    benchmark: Benchmark, figures: dict[str, Any], request: pytest.FixtureRequest
) -> None:
    """What ``~/reset`` gives back: the tracker warmed (50 ids, then ``~/reset``), flooded with
    ``--flood-ids`` new contact ids (64 contacts at a time, the stalest unconfirmed one evicted
    for the next), then reset; the resident size 2 s after each step."""
    ids = int(request.config.getoption("--flood-ids"))

    def flood() -> None:
        with tracker_process("reset_rss", *_tracker(request)) as (tracker, env):
            run_helper(env, TEST_HELPERS / "ros_flood.py", "ids", "--count", "50", "--size", "20")
            run_helper(env, TEST_HELPERS / "ros_reliab.py", "reset")
            time.sleep(2.0)
            idle = rss_mb(tracker.pid)
            run_helper(
                env, TEST_HELPERS / "ros_flood.py", "ids", "--count", str(ids), "--size", "20"
            )
            time.sleep(2.0)
            flooded = rss_mb(tracker.pid)
            run_helper(env, TEST_HELPERS / "ros_reliab.py", "reset")
            time.sleep(2.0)
            after = rss_mb(tracker.pid)
        figures.update(
            ids=ids,
            idle_rss_mb=idle,
            after_flood_mb=flooded,
            after_reset_mb=after,
            kept_after_reset_mb=after - idle,
        )

    benchmark.pedantic(flood)


def bench_odometry_cpu(
    benchmark: Benchmark, figures: dict[str, Any], request: pytest.FixtureRequest
) -> None:
    """The tracker's CPU time (user + system) per odometry message: odometry at
    ``--odom-rate`` Hz for ``--odom-seconds`` and ``--odom-contacts`` contacts of one bearing
    a second each (``odom_publisher.py``), less the tracker's idle rate over a window as long."""
    rate = float(request.config.getoption("--odom-rate"))
    seconds = float(request.config.getoption("--odom-seconds"))
    contacts = int(request.config.getoption("--odom-contacts"))

    def measure() -> None:
        with tracker_process("odom_cpu", *_tracker(request)) as (tracker, env):
            time.sleep(2.0)
            idle0, t_idle = cpu_s(tracker.pid), time.monotonic()
            time.sleep(seconds)
            idle_rate = (cpu_s(tracker.pid) - idle0) / (time.monotonic() - t_idle)
            args = ("--rate", str(rate), "--seconds", str(seconds), "--contacts", str(contacts))
            publisher = start_node(python_cmd(str(PUBLISHER), *args), env, name="publisher")
            try:
                if publisher.wait_for("^START$", 60.0) is None:
                    raise RuntimeError("publisher did not start:\n" + publisher.output())
                busy0, t_busy = cpu_s(tracker.pid), time.monotonic()
                line = publisher.wait_for("^SENT ", seconds + 60.0)
                busy_s = cpu_s(tracker.pid) - busy0
                window = time.monotonic() - t_busy
            finally:
                stop_all([publisher])
            if line is None:
                raise RuntimeError("publisher did not finish:\n" + publisher.output())
        sent = int(line.split()[1])
        figures.update(
            rate_hz=rate,
            contacts=contacts,
            odometry_sent=sent,
            tracker_cpu_s=busy_s,
            idle_cpu_per_s=idle_rate,
            cpu_ms_per_odometry=1e3 * (busy_s - idle_rate * window) / max(sent, 1),
        )

    benchmark.pedantic(measure)

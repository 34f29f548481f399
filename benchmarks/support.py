"""What the benchmarks share: the ``benchmark`` fixture's type, and a real ``tracker`` node
started on a domain of its own (:func:`tracker_process`) with its resident size and CPU time
read from ``/proc``."""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Protocol, TypeVar

from ppf_tma.launch.nodes import config_file, node_command
from ppf_tma.launch.procs import (
    NodeProcess,
    pick_domain_id,
    python_cmd,
    release_domain_id,
    ros_env,
    start_node,
    stop_all,
)

T = TypeVar("T")

ROOT = Path(__file__).resolve().parents[1]
TEST_HELPERS = ROOT / "test" / "helpers"
"""The tracker-scripting programs the ROS tests run (``ros_reliab.py``, ``ros_flood.py``)."""
TICK_S = 1.0 / os.sysconf("SC_CLK_TCK")


class Benchmark(Protocol):
    """pytest-benchmark's ``benchmark`` fixture, as the benchmarks use it."""

    extra_info: dict[str, Any]
    stats: Any
    """After a run: ``stats.stats.data`` holds every round's seconds."""

    def __call__(self, function: Callable[..., T], *args: Any, **kwargs: Any) -> T:
        """Time *function* over as many rounds as the calibration asks."""

    def pedantic(
        self,
        target: Callable[..., T],
        args: tuple[Any, ...] = (),
        kwargs: Mapping[str, Any] | None = None,
        setup: Callable[[], Any] | None = None,
        rounds: int = 1,
        warmup_rounds: int = 0,
        iterations: int = 1,
    ) -> T:
        """Time *target* over exactly *rounds* rounds."""


def rss_mb(pid: int) -> float:
    """Resident size of a process, MB (``VmRSS``)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return float("nan")


def cpu_s(pid: int) -> float:
    """User + system CPU seconds of a process (``/proc/<pid>/stat``)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) * TICK_S


@contextmanager
def tracker_process(
    name: str, filter_name: str, pythonpath: str | None
) -> Iterator[tuple[NodeProcess, dict[str, str]]]:
    """A ``tracker`` with ``config/tracker.yaml`` (the installed copy first) and *filter_name*,
    started and waited for; yields it and the environment of its domain, then stops it.

    :param name: names the log directory.
    :param filter_name: the tracker's ``filter``.
    :param pythonpath: run the tracker from this source tree (an older commit's), or None.
    """
    domain = pick_domain_id()
    env = ros_env(domain, log_dir=Path("/tmp") / f"{name}_{os.getpid()}")
    tracker_env = {**env, "PYTHONPATH": pythonpath} if pythonpath else env
    command = node_command("tracker", config_file("tracker.yaml"), {"filter": filter_name})
    tracker = start_node(command, tracker_env)
    try:
        if tracker.wait_for("tracking with", 60.0) is None:
            raise RuntimeError("tracker did not start:\n" + tracker.output())
        yield tracker, env
    finally:
        stop_all([tracker])
        release_domain_id(domain)


def run_helper(env: dict[str, str], script: Path, *args: str) -> NodeProcess:
    """Run a program (a test helper, the odometry publisher) to its end, at most 300 s.

    :param env: its environment (the tracker's domain).
    :param script: the program.
    :param args: its arguments.
    """
    node = start_node(python_cmd(str(script), *args), env, name=script.stem)
    if node.wait(300.0) is None:
        stop_all([node])
    return node

"""Start the nodes of launch plans as processes, the way ``ros2 launch`` does, without rclpy.

Each node runs through :func:`ppf_tma.launch.procs.start_node` with the environment given
(:func:`~ppf_tma.launch.procs.ros_env`: loopback-only DDS and a domain id), in its own process
group; it is named like a ros2 launch process, ``<executable>-<n>`` with one counter for the
whole session (``sim-1``, ``tracker-2``).  Its output lines go to the screen as
``[tracker-2] line`` (``output="screen"`` or ``"both"``) and always to
``<log_dir>/<name>.log``; stdout and stderr are one stream here, so ``output="log"`` keeps
both off the screen (ros2 launch would still show stderr).  :meth:`LaunchSession.stop` (also on
leaving the ``with`` block) sends SIGINT to every node still running, waits, then SIGKILLs
(:func:`~ppf_tma.launch.procs.stop_all`), and reports each exit like ros2 launch.

A node with ``respawn`` is started again when its process exits, whatever its status (as
``launch.actions.ExecuteProcess`` does): the exit is reported, and after ``respawn_delay`` the
same command runs again under the same process name and log, at most
``respawn_max_retries`` times (-1: no limit); a session that is stopping respawns nothing.
The supervising loop (:meth:`LaunchSession.wait`) does the respawning.
"""

from __future__ import annotations

import shlex
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

from ppf_tma.core.closing import ClosesOnExit
from ppf_tma.launch.interpreter import LaunchPlan
from ppf_tma.launch.node_action import NodeLaunch
from ppf_tma.launch.procs import NodeProcess, start_node, stop_all


@dataclass
class Launched:
    """A started node.

    :param label: its process name (``tracker-2``).
    :param node: what the launch file said.
    :param process: the running process (after a respawn: the newest).
    :param reported: whether its exit was reported.
    :param respawns: how many times it was started again.
    :param respawn_at: when (``time.monotonic``) it starts again, or None.
    """

    label: str
    node: NodeLaunch
    process: NodeProcess
    reported: bool = False
    respawns: int = 0
    respawn_at: float | None = None


class LaunchSession(ClosesOnExit):
    """The processes started from one or more launch plans.

    :param env: the nodes' environment.
    :param log_dir: where the params files and each process's log go (default: a new
        temporary directory).
    :param screen: where screen output and launch messages go (None: nowhere).
    :param keep_lines: keep every output line in memory (tests and the demo read them;
        ``ppf-tma launch`` does not).
    :param all_output: show every node's output on the screen, whatever its ``output``.
    """

    def __init__(
        self,
        env: Mapping[str, str],
        *,
        log_dir: Path | None = None,
        screen: TextIO | None = sys.stdout,
        keep_lines: bool = True,
        all_output: bool = False,
    ) -> None:
        self.env = dict(env)
        self.log_dir = log_dir or Path(tempfile.mkdtemp(prefix="ppf_tma_launch_"))
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.screen = screen
        self.keep_lines = keep_lines
        self.all_output = all_output
        self.launched: list[Launched] = []
        self._lock = threading.Lock()
        self._logs: dict[str, TextIO] = {}
        self._stopping = False

    def say(self, source: str, message: str, level: str = "INFO") -> None:
        """Print a launch message: ``[INFO] [tracker-2]: process started ...``."""
        self._write(f"[{level}] [{source}]: {message}")

    def _write(self, line: str) -> None:
        if self.screen is None:
            return
        with self._lock:
            print(line, file=self.screen, flush=True)

    def start(self, plan: LaunchPlan) -> list[Launched]:
        """Start every node of *plan*, in order.

        :param plan: from :func:`ppf_tma.launch.interpreter.describe`.
        :returns: the nodes started.
        """
        for warning in plan.warnings:
            self.say("launch", warning, "WARNING")
        started = []
        for node in plan.nodes:
            item = self._start_node(node)
            self.launched.append(item)
            started.append(item)
        return started

    def _start_node(self, node: NodeLaunch) -> Launched:
        label = f"{node.executable.name}-{len(self.launched) + 1}"
        self._logs[label] = (self.log_dir / f"{label}.log").open("w", encoding="utf-8")
        return Launched(label, node, self._spawn(label, node))

    def _spawn(self, label: str, node: NodeLaunch) -> NodeProcess:
        on_screen = self.all_output or node.output in ("screen", "both")
        process = start_node(
            node.command(self.log_dir / "params"),
            self.env,
            name=label,
            on_line=self._sink(label, self._logs[label], on_screen),
            keep_lines=self.keep_lines,
        )
        self.say(label, f"process started with pid [{process.pid}]")
        return process

    def _sink(self, label: str, log: TextIO, on_screen: bool) -> Callable[[str], None]:
        def take(line: str) -> None:
            log.write(f"{time.time():.7f} {line}\n")
            log.flush()
            if on_screen:
                self._write(f"[{label}] {line}")

        return take

    def find(self, node_name: str) -> list[Launched]:
        """The started nodes named *node_name* (the ``name`` of their ``<node>``)."""
        return [item for item in self.launched if item.node.name == node_name]

    def process(self, node_name: str) -> NodeProcess:
        """The process of the one started node named *node_name*.

        :raises KeyError: when there is none or more than one.
        """
        found = self.find(node_name)
        if len(found) != 1:
            raise KeyError(f"{len(found)} started nodes are named {node_name!r}")
        return found[0].process

    def report_exits(self) -> list[Launched]:
        """Report the nodes that exited since the last call, and schedule the respawn of
        those that respawn; return them."""
        ended = [i for i in self.launched if not i.reported and i.process.returncode is not None]
        for item in ended:
            self._report(item)
            node = item.node
            retries_left = node.respawn_max_retries < 0 or item.respawns < node.respawn_max_retries
            if node.respawn and retries_left and not self._stopping:
                item.respawn_at = time.monotonic() + node.respawn_delay
                delay = f" in {node.respawn_delay:g} s" if node.respawn_delay > 0 else ""
                self.say(item.label, f"respawning{delay} (respawn {item.respawns + 1})")
        return ended

    def respawn_due(self) -> list[Launched]:
        """Start again the nodes whose respawn is due; return them."""
        now = time.monotonic()
        due = [i for i in self.launched if i.respawn_at is not None and i.respawn_at <= now]
        for item in due:
            item.respawn_at = None
            item.respawns += 1
            item.reported = False
            item.process = self._spawn(item.label, item.node)
        return due

    def _report(self, item: Launched) -> None:
        item.reported = True
        rc = item.process.returncode
        if rc == 0:
            self.say(item.label, f"process has finished cleanly [pid {item.process.pid}]")
        else:
            cmd = shlex.join(item.process.cmd)
            self.say(
                item.label,
                f"process has died [pid {item.process.pid}, exit code {rc}, cmd '{cmd}']",
                "ERROR",
            )

    def running(self) -> list[Launched]:
        """The nodes still running, whose exit is not yet reported, or waiting to be respawned.

        An exit not yet reported counts: the node may have died after the last
        :meth:`report_exits`, and its respawn is scheduled only when the exit is reported.
        """
        return [i for i in self.launched if not i.reported or i.respawn_at is not None]

    def wait(self, timeout: float | None = None, poll_s: float = 0.1) -> bool:
        """Wait until every node has exited (reporting each); True when they all have.

        :param timeout: longest wait, s (None: no limit).
        :param poll_s: how often to look.
        """
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            self.report_exits()
            self.respawn_due()
            if not self.running():
                return True
            if deadline is not None and time.monotonic() > deadline:
                return False
            time.sleep(poll_s)

    def stop(self, wait: float = 0.0) -> dict[str, int]:
        """Stop every node (SIGINT, then SIGKILL); exit status by process name.

        :param wait: seconds to let them exit on their own first.
        """
        self._stopping = True
        for item in self.launched:
            item.respawn_at = None
        codes = stop_all([i.process for i in self.launched], wait=wait)
        self.report_exits()
        for log in self._logs.values():
            log.close()
        self._logs.clear()
        return codes

    def codes(self) -> dict[str, int | None]:
        """Each node's exit status by process name (None: running)."""
        return {i.label: i.process.returncode for i in self.launched}

    def close(self) -> None:
        """Leaving a ``with`` block: :meth:`stop` with its default waits."""
        self.stop()

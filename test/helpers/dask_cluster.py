"""A real ``dask scheduler`` and ``dask worker`` processes on 127.0.0.1, for the tests.

Everything listens on loopback only, on ports the processes pick themselves (``--port 0``,
read back from their logs), with the dashboard on 127.0.0.1 too; every worker gets a local
directory of its own under the test's temporary directory.  Each process is in its own
process group and is stopped by its PID: SIGINT, then SIGTERM (to the PID: a nanny given
either stops its worker within a second, while a worker that gets SIGINT itself too hangs in
its close), then SIGKILL to the whole group.  The scheduler
stops by itself after :data:`IDLE_TIMEOUT_S` without a client and the workers
:data:`DEATH_TIMEOUT_S` after losing it, so nothing outlives a crashed test for long.
"""

from __future__ import annotations

import os
import re
import signal
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from types import TracebackType

from ppf_tma.launch.procs import NodeProcess, start_node

DASK = str(Path(sys.executable).with_name("dask"))
START_TIMEOUT_S = 60.0
IDLE_TIMEOUT_S = 300
DEATH_TIMEOUT_S = 30
STOP_STEPS = ((signal.SIGINT, 5.0), (signal.SIGTERM, 5.0), (signal.SIGKILL, 5.0))


def child_env() -> dict[str, str]:
    """This process's environment, unbuffered, with no Dask configuration of the user's."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("DASK_")}
    env["PYTHONUNBUFFERED"] = "1"
    return env


def stop_processes(procs: Sequence[NodeProcess]) -> list[int]:
    """Stop processes together: SIGINT, SIGTERM, then SIGKILL to their groups, each step
    given a few seconds.

    :param procs: started processes.
    :returns: their exit statuses.
    """
    for sig, wait in STOP_STEPS:
        running = [p for p in procs if p.returncode is None]
        for proc in running:
            try:
                if sig == signal.SIGKILL:
                    os.killpg(proc.pid, sig)
                else:
                    os.kill(proc.pid, sig)
            except ProcessLookupError:
                pass
        deadline = time.monotonic() + wait
        for proc in running:
            proc.wait(max(0.0, deadline - time.monotonic()))
    stuck = [p for p in procs if p.returncode is None]
    if stuck:
        raise RuntimeError(f"{stuck[0].name} (pid {stuck[0].pid}) survived SIGKILL")
    return [int(p.returncode or 0) for p in procs]


def stop_process(proc: NodeProcess) -> int:
    """Stop one process (:func:`stop_processes`).

    :param proc: a started process.
    """
    return stop_processes([proc])[0]


def kill_now(proc: NodeProcess) -> None:
    """SIGKILL *proc*'s process group (a worker and its nanny die at once).

    :param proc: a started process.
    """
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(10.0)


class LocalCluster:
    """A scheduler and *workers* single-threaded workers on 127.0.0.1.

    :param root: a temporary directory for the workers' local directories.
    :param workers: how many workers.
    """

    def __init__(self, root: Path, workers: int = 2) -> None:
        self.root = root
        self.scheduler = start_node(
            [
                DASK,
                "scheduler",
                "--host",
                "127.0.0.1",
                "--port",
                "0",
                "--dashboard-address",
                "127.0.0.1:0",
                "--idle-timeout",
                str(IDLE_TIMEOUT_S),
            ],
            child_env(),
            name="dask-scheduler",
        )
        self.workers: list[NodeProcess] = []
        try:
            line = self.scheduler.wait_for(r"Scheduler at:\s+tcp://", START_TIMEOUT_S)
            if line is None:
                raise RuntimeError(f"no scheduler address:\n{self.scheduler.output()}")
            match = re.search(r"tcp://127\.0\.0\.1:\d+", line)
            assert match is not None, line
            self.address = match.group(0)
            for _ in range(workers):
                self.add_worker()
        except BaseException:
            self.stop()
            raise

    def add_worker(self) -> NodeProcess:
        """Start one more worker and wait until the scheduler has registered it."""
        index = len(self.workers)
        worker = start_node(
            [
                DASK,
                "worker",
                self.address,
                "--host",
                "127.0.0.1",
                "--nworkers",
                "1",
                "--nthreads",
                "1",
                "--no-dashboard",
                "--name",
                f"w{index}",
                "--local-directory",
                str(self.root / f"worker-{index}"),
                "--death-timeout",
                str(DEATH_TIMEOUT_S),
            ],
            child_env(),
            name=f"dask-worker-{index}",
        )
        self.workers.append(worker)
        if worker.wait_for(r"Registered to:", START_TIMEOUT_S) is None:
            raise RuntimeError(f"worker {index} did not register:\n{worker.output()}")
        return worker

    @property
    def dashboard(self) -> str | None:
        """The dashboard's link, from the scheduler's log."""
        for line in self.scheduler.lines():
            match = re.search(r"dashboard at:\s+(http://\S+)", line)
            if match:
                return match.group(1)
        return None

    def alive(self) -> list[NodeProcess]:
        """The processes still running."""
        return [p for p in (self.scheduler, *self.workers) if p.returncode is None]

    def stop(self) -> None:
        """Stop the workers, then the scheduler."""
        stop_processes(self.workers)
        stop_process(self.scheduler)

    def __enter__(self) -> LocalCluster:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()

"""Chunks on a ``dask.distributed`` cluster (``--scheduler tcp://host:8786``).

Every task becomes one future (``client.submit`` with a unique key named after the function,
so the dashboard groups them, and ``retries``); :meth:`DaskExecutor.run` yields the results
in the order :func:`distributed.as_completed` gives them, so the progress bar follows the
futures.  A worker that dies takes its running tasks and the results it held with it; the
scheduler runs them again on the others (up to ``distributed.scheduler.allowed-failures``
deaths per task), and since a chunk's numbers depend only on its inputs the study's result is
the same.  A task that raises is retried :data:`TASK_RETRIES` times.

The workers must import the same ``ppf_tma`` (and numpy, scipy) as the client: the executor
checks every worker's :func:`~ppf_tma.core.code_version.code_version` when it connects, and
every task checks it again on the worker that runs it (a worker may join later).

Only :func:`ppf_tma.core.executors.make_executor` imports this module, and only when a
scheduler is given: importing ``distributed`` takes about a second.
"""

from __future__ import annotations

import asyncio
import logging
import uuid
from collections.abc import Callable, Iterator, Sequence
from typing import TypeVar

import dask.config
from dask.utils import parse_timedelta
from distributed import Client, Future, as_completed
from distributed.comm import connect as comm_connect

from ppf_tma.core.closing import ClosesOnExit
from ppf_tma.core.code_version import code_version

TaskT = TypeVar("TaskT")
ResultT = TypeVar("ResultT")

TASK_RETRIES = 3
"""Times a task that raised is submitted again before the study fails."""

log = logging.getLogger(__name__)


class CodeVersionError(ValueError):
    """A worker runs other code than the client (so its numbers could differ)."""


def run_checked(fn: Callable[[TaskT], ResultT], task: TaskT, version: str) -> ResultT:
    """``fn(task)`` on a worker whose code version is *version*.

    :param fn: the task function.
    :param task: its task.
    :param version: the client's :func:`code_version`.
    :raises CodeVersionError: when this worker's code differs.
    """
    mine = code_version()
    if mine != version:
        raise CodeVersionError(_mismatch("a Dask worker", mine, version))
    return fn(task)


def _mismatch(who: str, theirs: str, ours: str) -> str:
    return (
        f"{who} runs ppf_tma code {theirs}, this process {ours}: install the same ppf_tma, "
        "numpy and scipy on the workers"
    )


def connect_timeout_s() -> float:
    """Seconds to wait for the scheduler: Dask's ``distributed.comm.timeouts.connect``
    (``DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT``, 30 s by default)."""
    value = parse_timedelta(dask.config.get("distributed.comm.timeouts.connect"), "s")
    return float(value) if value is not None else 30.0


def probe_scheduler(address: str, timeout_s: float) -> None:
    """Open and close one connection to *address*.

    (A :class:`~distributed.Client` that fails to connect leaves an object whose finaliser
    times out noisily; this check fails cleanly first.)

    :param address: the scheduler's address.
    :param timeout_s: how long to try.
    :raises OSError: ``cannot reach the Dask scheduler at ADDRESS: reason``.
    """

    async def probe() -> None:
        comm = await comm_connect(address, timeout=timeout_s)
        await comm.close()

    try:
        asyncio.run(probe())
    except (OSError, ValueError, TypeError) as exc:
        raise OSError(f"cannot reach the Dask scheduler at {address}: {exc}") from None


class DaskExecutor(ClosesOnExit):
    """Tasks as futures of a ``dask.distributed`` client (see the module doc).

    :param client: a connected client (closed by :meth:`close`).
    :param address: the scheduler's address.
    :param retries: :data:`TASK_RETRIES`.
    """

    def __init__(self, client: Client, address: str, retries: int = TASK_RETRIES) -> None:
        self.client = client
        self.address = address
        self.retries = retries

    @classmethod
    def connect(cls, address: str, timeout_s: float | None = None) -> DaskExecutor:
        """Connect to the scheduler at *address* and check its workers' code.

        :param address: e.g. ``tcp://scheduler.example.org:8786``.
        :param timeout_s: connection timeout (default: :func:`connect_timeout_s`).
        :raises OSError: when the scheduler cannot be reached.
        :raises CodeVersionError: when a worker runs other code.
        """
        timeout = connect_timeout_s() if timeout_s is None else timeout_s
        probe_scheduler(address, timeout)
        try:
            client = Client(address, timeout=timeout, set_as_default=False)
        except OSError as exc:
            raise OSError(f"cannot reach the Dask scheduler at {address}: {exc}") from None
        executor = cls(client, address)
        try:
            executor.check_workers()
        except BaseException:
            executor.close()
            raise
        return executor

    def check_workers(self) -> None:
        """Check that every worker connected now runs this process's code version.

        :raises CodeVersionError: naming the first worker that does not.
        """
        ours = code_version()
        try:
            versions = self.client.run(code_version)
        except Exception as exc:  # the worker's own error, e.g. no module named ppf_tma
            raise CodeVersionError(f"a Dask worker cannot run ppf_tma: {exc}") from None
        for worker, theirs in sorted(versions.items()):
            if theirs != ours:
                raise CodeVersionError(_mismatch(f"Dask worker {worker}", theirs, ours))
        if not versions:
            log.warning("no Dask worker yet at %s: the chunks wait for one", self.address)

    @property
    def workers(self) -> int:
        """Worker threads of the cluster now (at least 1)."""
        return max(1, sum(self.client.nthreads().values()))

    def dashboard(self) -> str | None:
        """The scheduler's dashboard link, or None when it runs without one."""
        services = self.client.scheduler_info().get("services", {})
        return str(self.client.dashboard_link) if "dashboard" in services else None

    def describe(self) -> str:
        """The scheduler, its worker threads and its dashboard."""
        board = self.dashboard()
        text = f"Dask scheduler {self.address}, {self.workers} worker thread(s)"
        return text + (f", dashboard {board}" if board else ", no dashboard")

    def run(
        self, fn: Callable[[TaskT], ResultT], tasks: Sequence[TaskT]
    ) -> Iterator[tuple[TaskT, ResultT]]:
        """Submit every task as a future; yield ``(task, result)`` as they complete.

        :param fn: a module-level function the workers can import.
        :param tasks: the tasks, most urgent first (submitted in that order).
        """
        version = code_version()
        name = getattr(fn, "__name__", "task")
        pending: dict[Future, TaskT] = {}
        for task in tasks:
            future = self.client.submit(
                run_checked,
                fn,
                task,
                version,
                key=f"{name}-{uuid.uuid4().hex}",
                retries=self.retries,
            )
            pending[future] = task
        try:
            for future in as_completed(list(pending), loop=self.client.loop):
                result = future.result()
                yield pending.pop(future), result
        finally:
            if pending:  # interrupted, or a task failed: nothing more is wanted
                self.client.cancel(list(pending))

    def close(self) -> None:
        """Close the client (the cluster keeps running)."""
        self.client.close()

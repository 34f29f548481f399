"""Where the chunks of a study run: in this process, on a local process pool, or on a Dask
cluster.

An :class:`Executor` takes a picklable function and its tasks and yields ``(task, result)`` as
the results come in (in completion order, so a progress bar follows the work).  Results do not
depend on where a task ran: the caller stores each by the task's own indices.
:class:`LocalExecutor` (:func:`run_tasks`) is the default; :func:`make_executor` picks
:class:`~ppf_tma.core.dask_executor.DaskExecutor` when a scheduler address is given.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from types import TracebackType
from typing import Protocol, TypeVar

from ppf_tma.core.closing import ClosesOnExit

TaskT = TypeVar("TaskT")
ResultT = TypeVar("ResultT")


def worker_count(workers: int | None) -> int:
    """The number of workers: *workers*, or every core when None.

    :param workers: requested workers (>= 1) or None.
    :raises ValueError: for fewer than one worker.
    """
    count = workers if workers is not None else (os.cpu_count() or 1)
    if count < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    return count


def run_tasks(
    fn: Callable[[TaskT], ResultT], tasks: Sequence[TaskT], workers: int
) -> Iterator[tuple[TaskT, ResultT]]:
    """Run ``fn(task)`` for every task, in this process (1 worker) or on a process pool.

    :param fn: a module-level function (pickled to the workers).
    :param tasks: the tasks, in the order to submit them.
    :param workers: number of worker processes.
    :returns: ``(task, fn(task))`` pairs in completion order.
    """
    if workers == 1:
        for task in tasks:
            yield task, fn(task)
        return
    with ProcessPoolExecutor(max_workers=workers) as pool:
        pending: dict[Future[ResultT], TaskT] = {pool.submit(fn, t): t for t in tasks}
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for future in done:
                yield pending.pop(future), future.result()


class Executor(Protocol):
    """Runs tasks somewhere; a context manager that releases what it holds on exit."""

    @property
    def workers(self) -> int:
        """How many tasks run at once (what the chunks are balanced for)."""
        ...

    def run(
        self, fn: Callable[[TaskT], ResultT], tasks: Sequence[TaskT]
    ) -> Iterator[tuple[TaskT, ResultT]]:
        """``(task, fn(task))`` for every task, in completion order.

        :param fn: a module-level function (pickled to the workers).
        :param tasks: the tasks, most urgent first.
        """
        ...

    def describe(self) -> str:
        """Where the tasks run, for the log."""
        ...

    def close(self) -> None:
        """Release the workers or the connection."""
        ...

    def __enter__(self) -> Executor: ...

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None: ...


@dataclass(frozen=True)
class LocalExecutor(ClosesOnExit):
    """This process (one worker) or a local process pool (:func:`run_tasks`).

    :param workers: worker processes (>= 1).
    """

    workers: int = 1

    def run(
        self, fn: Callable[[TaskT], ResultT], tasks: Sequence[TaskT]
    ) -> Iterator[tuple[TaskT, ResultT]]:
        """See :meth:`Executor.run`.

        :param fn: a module-level function.
        :param tasks: the tasks.
        """
        return run_tasks(fn, tasks, self.workers)

    def describe(self) -> str:
        """``local, N worker(s)``."""
        return f"local, {self.workers} worker(s)"

    def close(self) -> None:
        """Nothing to release (each :meth:`run` closes its pool)."""


def make_executor(workers: int | None = None, scheduler: str | None = None) -> Executor:
    """The local pool, or a connection to the Dask scheduler at *scheduler*.

    :param workers: local worker processes (default: all cores); not with *scheduler*.
    :param scheduler: a ``dask.distributed`` scheduler address, e.g. ``tcp://host:8786``.
    :raises ValueError: for both *workers* and *scheduler*.
    :raises OSError: when the scheduler cannot be reached.
    """
    if scheduler is None:
        return LocalExecutor(worker_count(workers))
    if workers is not None:
        raise ValueError(
            "--workers sizes the local pool; with --scheduler the cluster's workers run the chunks"
        )
    # distributed takes about a second to import: only a study run on a cluster pays for it
    # (not `ppf-tma --help`, nor a local study).
    from ppf_tma.core.dask_executor import DaskExecutor

    return DaskExecutor.connect(scheduler)

"""Objects that hold something to release, used as ``with`` blocks.

:class:`ClosesOnExit` is the one ``__enter__``/``__exit__`` pair of the executors
(:mod:`ppf_tma.core.executors`, :mod:`ppf_tma.core.dask_executor`), node processes and launch
sessions: the block gets the object itself and leaving it, however it ends, calls the object's
``close()``.  :class:`OpensOnEnter` also opens it on entering (the bag reader and writer).
It computes nothing.
"""

from __future__ import annotations

from types import TracebackType
from typing import Self


class ClosesOnExit:
    """A context manager that is its own resource: ``with obj as same:`` gives ``obj`` and
    leaving the block calls :meth:`close` (through :meth:`_leave`, which a subclass may
    override to do otherwise when the block failed)."""

    def close(self) -> object:
        """Release what the object holds (each subclass says what)."""
        raise NotImplementedError

    def _leave(self, exc: BaseException | None) -> None:
        """What leaving the block does: :meth:`close`, however the block ended.

        :param exc: the exception that ends the block, or None.
        """
        self.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self._leave(exc)


class OpensOnEnter(ClosesOnExit):
    """A :class:`ClosesOnExit` whose ``with`` block calls :meth:`open` first."""

    def open(self) -> None:
        """Acquire what the object holds (each subclass says what)."""
        raise NotImplementedError

    def __enter__(self) -> Self:
        self.open()
        return self

"""A stop signal recorded, not raised: the one handler of SIGINT/SIGTERM for every process.

A Python handler that raises (``KeyboardInterrupt``, or an exception of ours) fires between two
bytecodes of the main thread, also between a lock's acquire and its try/finally (the output
writers, the ``logging`` module, rclpy): the process then hangs in its own clean-up.  So the
handler only records the signal, and each loop looks at it at points of its own choosing (the
nodes between callbacks, ``ppf-tma launch`` between looks at its nodes, ``bag play`` between
messages).  No rclpy here: the launcher, which never imports it, uses it too.
"""

from __future__ import annotations

import signal
import time
from collections.abc import Sequence
from types import FrameType
from typing import Any

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
SLEEP_POLL_S = 0.05
"""Longest sleep of :meth:`StopSignal.sleep` between two looks at the signal, s."""


class Stopped(Exception):
    """Raised by :meth:`StopSignal.check` once a stop signal arrived."""


class StopSignal:
    """Records the first of its signals; loops poll :attr:`requested` or :meth:`check`."""

    def __init__(self) -> None:
        self.signum: int | None = None
        self._previous: dict[int, Any] = {}

    def install(self, signals: Sequence[signal.Signals] = STOP_SIGNALS) -> StopSignal:
        """Handle *signals* from now on (main thread only); return self.

        :param signals: the signals that mean "stop" (default SIGINT and SIGTERM).
        """
        for sig in signals:
            self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def restore(self) -> None:
        """Give the signals :meth:`install` took their previous handlers back."""
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous.clear()

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if self.signum is None:
            self.signum = signum

    @property
    def requested(self) -> bool:
        """Whether a stop signal arrived."""
        return self.signum is not None

    @property
    def name(self) -> str | None:
        """The signal's name (``SIGINT``, …), or None."""
        return None if self.signum is None else signal.Signals(self.signum).name

    def check(self) -> None:
        """Raise :class:`Stopped` if a stop signal arrived.

        :raises Stopped: then.
        """
        if self.signum is not None:
            raise Stopped(signal.Signals(self.signum).name)

    def sleep(self, seconds: float) -> bool:
        """Sleep *seconds*, or less when a stop signal arrives; return :attr:`requested`.

        :param seconds: the longest sleep.
        """
        end = time.monotonic() + seconds
        while not self.requested:
            left = end - time.monotonic()
            if left <= 0:
                break
            time.sleep(min(left, SLEEP_POLL_S))
        return self.requested

"""Clean exits of node processes: SIGINT and SIGTERM stop the spin, then the node is destroyed.

rclpy's own signal handlers shut the context down from inside the signal, while the executor
may be building a wait set or a callback may be publishing: the process then dies with
``RCLError: failed to initialize wait set: the given context is not valid`` or ``publisher's
context is invalid`` (exit 1).  Here rclpy installs no handler
(``SignalHandlerOptions.NO``); :class:`~ppf_tma.interface.stop_signal.StopSignal` only
records the signal, the node's loop
(:func:`spin_until_stopped`, or the sim's own loop) checks it between callbacks and returns,
and only then is the node destroyed and the context shut down.  Further signals are ignored
from then on (a launcher may signal twice).

The clean-up (destroying the node, shutting the context down) runs under a watchdog
(:class:`CleanupWatchdog`): Fast DDS can hang in it on a loaded machine (this project's
clean-clone CI once saw a tracker whose work was done and whose spin had returned still alive
20 s after SIGINT, killed with exit -9).  After ``CLEANUP_TIMEOUT_S`` the process says so on
stderr and ends with status 0 (its work is done: only the library's teardown is left); if the
hang holds the GIL, so that no Python thread can run, faulthandler's C watchdog dumps every
thread's stack to stderr ``CLEANUP_BACKSTOP_S`` later and ends it with status 1.

Upstream: rclpy's deferred signal handler shuts the context down on another thread, which
races with the executor (https://github.com/ros2/rclpy/issues/1166, the wait-set race discussed
in https://github.com/ros2/ros2cli/pull/854; the same race in rclcpp gives "publisher's context
is invalid": https://github.com/ros2/rclcpp/issues/812).
"""

from __future__ import annotations

import faulthandler
import os
import signal
import sys
import threading
from collections.abc import Callable
from typing import Any, TypeVar

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from ppf_tma.interface.params import ConfigError
from ppf_tma.interface.stop_signal import STOP_SIGNALS, Stopped, StopSignal

NodeT = TypeVar("NodeT", bound=Any)
SPIN_PERIOD_S = 0.1
"""Longest wait of one executor turn: a signal is noticed within it (plus one callback)."""
CLEANUP_TIMEOUT_S = 8.0
"""Seconds the clean-up after the spin may take before the process exits without it: under
the 20 s a finished test run gives a node from SIGINT to SIGKILL, above the 1-5 s a clean-up
takes on a loaded machine."""
CLEANUP_BACKSTOP_S = 4.0
"""Seconds after ``CLEANUP_TIMEOUT_S`` at which faulthandler ends a clean-up that holds the GIL."""


class CleanupWatchdog:
    """Ends the process if the clean-up inside the ``with`` block takes too long (module doc).

    :param name: the executable's name, for the message.
    :param timeout_s: seconds before the process exits with status 0 (a Python thread).
    :param backstop_s: seconds after that before faulthandler dumps the stacks and exits 1
        (a C thread: it runs even if the hang holds the GIL).
    """

    def __init__(
        self,
        name: str,
        timeout_s: float = CLEANUP_TIMEOUT_S,
        backstop_s: float = CLEANUP_BACKSTOP_S,
    ) -> None:
        self.name, self.timeout_s, self.backstop_s = name, timeout_s, backstop_s
        self._timer = threading.Timer(timeout_s, self._expire)
        self._timer.daemon = True

    def _expire(self) -> None:
        print(
            f"{self.name}: the clean-up after the stop did not finish in {self.timeout_s:g} s "
            "(the DDS teardown hangs); exiting without it",
            file=sys.stderr,
            flush=True,
        )
        sys.stdout.flush()
        os._exit(0)

    def __enter__(self) -> CleanupWatchdog:
        faulthandler.dump_traceback_later(self.timeout_s + self.backstop_s, exit=True)
        self._timer.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._timer.cancel()
        faulthandler.cancel_dump_traceback_later()


def ignore_further_signals() -> None:
    """Ignore SIGINT and SIGTERM from now on (the process is already shutting down)."""
    for sig in STOP_SIGNALS:
        signal.signal(sig, signal.SIG_IGN)


def spin_until_stopped(
    node: Any, stop: StopSignal, done: Callable[[], bool] | None = None
) -> None:
    """Serve *node*'s callbacks on a single-threaded executor until a stop signal (or until
    *done* says the node is done, e.g. a managed node shut down).

    :param node: the node.
    :param stop: the process's stop signal.
    :param done: checked after every executor turn (None: never done).
    """
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    try:
        while not stop.requested and not (done is not None and done()):
            executor.spin_once(timeout_sec=SPIN_PERIOD_S)
    finally:
        executor.remove_node(node)
        executor.shutdown(timeout_sec=1.0)


def run_node(
    name: str,
    argv: list[str] | None,
    make: Callable[[], NodeT],
    serve: Callable[[NodeT, StopSignal], None],
    cleanup_timeout_s: float = CLEANUP_TIMEOUT_S,
) -> int:
    """The life of a node process: init, build, serve until done or a signal, clean up.

    :param name: executable name for messages.
    :param argv: command line (default ``sys.argv``), with ``--ros-args``.
    :param make: builds the node (raises :class:`ConfigError` for invalid parameters).
    :param serve: runs it until it is done or the stop signal is set
        (:func:`spin_until_stopped` or the node's own loop).
    :param cleanup_timeout_s: the clean-up's watchdog (:class:`CleanupWatchdog`).
    :returns: 0, or 2 for invalid parameters (also a ``--ros-args`` rcl cannot parse, e.g.
        ``-p "target_turns:=[600, 720.5, 1]"``, a list that mixes integers and doubles).
    """
    stop = StopSignal().install()
    try:
        rclpy.init(
            args=sys.argv if argv is None else argv,
            signal_handler_options=SignalHandlerOptions.NO,
        )
    except RuntimeError as exc:  # rcl's RCLError: the arguments, before any node exists
        print(f"{name}: invalid arguments: {exc}", file=sys.stderr, flush=True)
        return 2
    node: NodeT | None = None
    try:
        node = make()
        serve(node, stop)
    except ConfigError as exc:
        print(f"{name}: invalid parameters: {exc}", file=sys.stderr, flush=True)
        return 2
    except (Stopped, KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        ignore_further_signals()
        with CleanupWatchdog(name, cleanup_timeout_s):
            if node is not None:
                node.destroy_node()
            rclpy.try_shutdown()
    return 0

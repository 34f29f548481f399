"""Clean exits of node processes: SIGINT and SIGTERM stop the spin, then the node is destroyed.

rclpy's own signal handlers shut the context down from inside the signal, while the executor
may be building a wait set or a callback may be publishing: the process then dies with
``RCLError: failed to initialize wait set: the given context is not valid`` or ``publisher's
context is invalid`` (exit 1).  Here rclpy installs no handler
(``SignalHandlerOptions.NO``); :class:`~ppf_tma.interface.stop_signal.StopSignal` only
records the signal, the node's loop
(:func:`spin_until_stopped`, or the sim's own loop) checks it between callbacks and returns,
and only then is the node destroyed and the context shut down.  Further signals are ignored
from then on (a launcher may signal twice); a clean-up that hangs is still ended by the
launcher's SIGKILL.

Upstream: rclpy's deferred signal handler shuts the context down on another thread, which
races with the executor (https://github.com/ros2/rclpy/issues/1166, the wait-set race discussed
in https://github.com/ros2/ros2cli/pull/854; the same race in rclcpp gives "publisher's context
is invalid": https://github.com/ros2/rclcpp/issues/812).
"""

from __future__ import annotations

import signal
import sys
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
) -> int:
    """The life of a node process: init, build, serve until done or a signal, clean up.

    :param name: executable name for messages.
    :param argv: command line (default ``sys.argv``), with ``--ros-args``.
    :param make: builds the node (raises :class:`ConfigError` for invalid parameters).
    :param serve: runs it until it is done or the stop signal is set
        (:func:`spin_until_stopped` or the node's own loop).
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
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0

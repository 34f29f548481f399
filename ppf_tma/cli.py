"""The ``ppf-tma`` command: subcommands registered by the core, ROS and bag layers.

Each layer has a ``commands`` module with ``register(subparsers)``; importing it must be cheap
(no rclpy, no rosbags at import time), so that ``ppf-tma --help`` works everywhere.  The
modules are named here and imported by name so that a missing optional layer only removes its
subcommands.
"""

from __future__ import annotations

import argparse
import importlib
import signal
import sys
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from types import FrameType, ModuleType

import ppf_tma

COMMAND_MODULES = (
    "ppf_tma.commands",
    "ppf_tma.study_commands",
    "ppf_tma.launch.commands",
    "ppf_tma.bag.commands",
)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every registered subcommand."""
    parser = argparse.ArgumentParser(
        prog="ppf-tma",
        description="Robust bearings-only target motion analysis with the possibility "
        "particle filter.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {ppf_tma.__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name != name:
                raise
            continue
        module.register(sub)
    return parser


TERMINATING_SIGNALS = (signal.SIGTERM, signal.SIGHUP)
"""Signals that end a command the way Ctrl-C does, so that its nodes are stopped."""


class Terminated(KeyboardInterrupt):
    """A terminating signal arrived: unwinds the command like Ctrl-C's ``KeyboardInterrupt``."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def _raise_terminated(signum: int, frame: FrameType | None) -> None:
    # Once: a second signal must not interrupt the clean-up the first one started (the
    # nodes' SIGINT-then-SIGKILL takes at most a few seconds; SIGKILL still ends it all).
    for sig in TERMINATING_SIGNALS:
        signal.signal(sig, signal.SIG_IGN)
    raise Terminated(signum)


@contextmanager
def _terminating_signals_unwind() -> Iterator[None]:
    """SIGTERM and SIGHUP raise :class:`Terminated` while a command runs (main thread only).

    Python's default for them ends the process at once: the ``finally`` blocks that stop the
    nodes a command started (``demo``, ``ros-bench``) never ran, and those nodes, each in a
    process group of its own, ran on orphaned.  A command with its own handling (``launch``,
    ``bag play``: :class:`~ppf_tma.interface.stop_signal.StopSignal`) installs it over this.
    """
    previous = {}
    try:
        for sig in TERMINATING_SIGNALS:
            previous[sig] = signal.signal(sig, _raise_terminated)
    except ValueError:  # not the main thread: leave the defaults
        pass
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _launch_procs() -> ModuleType | None:
    """:mod:`ppf_tma.launch.procs` if this process has imported it (if not, no node was
    started: nothing else imports it, so it is looked up rather than imported)."""
    return sys.modules.get("ppf_tma.launch.procs")


@contextmanager
def _stopping_started_nodes() -> Iterator[None]:
    """Stop, on leaving, any node the command started and left running, not the ones that ran
    before it (of a caller in the same process: a test's)."""
    procs = _launch_procs()
    before = set() if procs is None else set(procs.running_started())
    try:
        yield
    finally:
        procs = _launch_procs()
        if procs is not None:
            procs.stop_started(before)


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``ppf-tma``.

    :param argv: arguments (default: ``sys.argv[1:]``).
    :returns: the exit status.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        with _terminating_signals_unwind(), _stopping_started_nodes():
            return int(args.handler(args) or 0)
    except (ValueError, OSError) as exc:
        print(f"ppf-tma {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except Terminated as exc:
        print(f"ppf-tma {args.command}: stopped by {exc}", file=sys.stderr)
        return 128 + exc.signum
    except KeyboardInterrupt:
        print(f"ppf-tma {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())

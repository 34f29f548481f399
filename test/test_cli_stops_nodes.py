"""``ppf-tma``'s safety net stops the nodes a command left running, and only those.

A command's own ``finally`` blocks stop its nodes; :func:`ppf_tma.cli.main` then stops any
it left (``launch.procs.stop_started``).  A caller's nodes in the same process (a test's Dask
cluster, which runs ``main`` in-process against it) ran before the command and are not its to
stop: the first version of the net stopped them too, and every ``test_dask`` test lost its
scheduler.
"""

from __future__ import annotations

import argparse
import os
import sys

import pytest

import ppf_tma.cli as cli
from ppf_tma.launch.procs import NodeProcess, start_node

SLEEPER = [sys.executable, "-c", "import time; time.sleep(60)"]


def test_main_stops_the_nodes_its_command_left_and_keeps_the_callers(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    left: list[NodeProcess] = []

    def leaky(args: argparse.Namespace) -> int:
        left.append(start_node(SLEEPER, dict(os.environ), name="left-by-the-command"))
        return 0

    def parser() -> argparse.ArgumentParser:
        p = argparse.ArgumentParser(prog="ppf-tma")
        sub = p.add_subparsers(dest="command", required=True)
        sub.add_parser("leaky").set_defaults(handler=leaky)
        return p

    monkeypatch.setattr(cli, "build_parser", parser)
    callers = start_node(SLEEPER, dict(os.environ), name="the-callers")
    try:
        assert cli.main(["leaky"]) == 0
        assert left and left[0].returncode is not None, "the command's node still runs"
        assert callers.returncode is None, "main stopped a node it did not start"
    finally:
        callers.stop()
        for node in left:
            node.stop()

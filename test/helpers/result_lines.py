"""The ``RESULT {json}`` line that the ROS test helpers print when they finish, read back.

Each helper process (``test/helpers/ros_*.py``) prints one line ``RESULT `` followed by a JSON
value; the tests read it here, in one place, instead of each slicing the prefix off again.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from typing import Any

from ppf_tma.launch.procs import NodeProcess

PREFIX = "RESULT "


def result_line(line: str) -> Any:
    """The JSON value of one ``RESULT`` line (as ``NodeProcess.wait_for`` returns it).

    :param line: a line that starts with :data:`PREFIX`.
    """
    if not line.startswith(PREFIX):
        raise AssertionError(f"not a RESULT line: {line!r}")
    return json.loads(line[len(PREFIX) :])


def results(lines: Iterable[str]) -> list[Any]:
    """The JSON values of every ``RESULT`` line, in order.

    :param lines: a process's output lines.
    """
    return [result_line(line) for line in lines if line.startswith(PREFIX)]


def last_result(lines: Iterable[str], context: str) -> Any:
    """The JSON value of the last ``RESULT`` line.

    :param lines: a process's output lines.
    :param context: what the failure says when there is none (the outputs to look at).
    :raises AssertionError: when no line is a ``RESULT`` line.
    """
    found = results(lines)
    if not found:
        raise AssertionError(context)
    return found[-1]


def node_result(node: NodeProcess) -> Any:
    """The last ``RESULT`` of a helper process; the failure shows its output's tail.

    :param node: the helper process.
    """
    return last_result(node.lines(), f"{node.name} gave no RESULT:\n{node.output()[-3000:]}")

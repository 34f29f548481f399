"""The ``tracker`` node: one filter per contact, fed fairly, watched through ``/diagnostics``.

A plain node: it reads its parameters, builds the tracker and tracks from the start (its
topics, services and callbacks: :mod:`ppf_tma.ros.tracker_runtime`, which the managed
``tracker_managed`` node, :mod:`ppf_tma.ros.tracker_managed`, shares).

Run: ``tracker --ros-args --params-file config/tracker.yaml -p particles:=20000``.
"""

from __future__ import annotations

import sys

from rclpy.node import Node

from ppf_tma.interface.params import TRACKER_SCHEMA, tracker_settings
from ppf_tma.ros.params import declare, watch
from ppf_tma.ros.shutdown import run_node, spin_until_stopped
from ppf_tma.ros.tracker_runtime import TrackerRuntime

NODE_NAME = "tracker"


class TrackerNode(Node):
    """The tracker node (see the module doc).

    :raises ConfigError: when a parameter is invalid at start-up.
    """

    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        settings = tracker_settings(declare(self, TRACKER_SCHEMA))
        self.runtime = TrackerRuntime(self, settings, self.create_publisher)
        watch(
            self,
            TRACKER_SCHEMA,
            tracker_settings,
            self.runtime.reconfigure,
            on_refused=self.runtime.refused,
        )
        self.runtime.open_inputs()
        self.get_logger().info(self.runtime.start_line())


def main(argv: list[str] | None = None) -> int:
    """Run the tracker node until SIGINT or SIGTERM.

    :param argv: command line (default ``sys.argv``), with ``--ros-args``.
    :returns: 0, or 2 for invalid parameters.
    """
    return run_node("tracker", argv, TrackerNode, spin_until_stopped)


if __name__ == "__main__":
    sys.exit(main())

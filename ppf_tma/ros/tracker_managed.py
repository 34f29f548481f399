"""The ``tracker_managed`` node: the tracker as a managed (lifecycle) node named ``tracker``.

The same tracker as :mod:`ppf_tma.ros.tracker_node` (:class:`~ppf_tma.ros.tracker_runtime.
TrackerRuntime`, shared), brought up by lifecycle transitions (``lifecycle_msgs/srv/
ChangeState`` on ``~/change_state``, ``~/get_state``; ``ros2 lifecycle set /tracker
configure``), as a vessel's software stack brings up its nodes:

* **unconfigured** (at start): the parameters are declared (settable, with their
  descriptors) and nothing else: no subscription, no publisher, no output;
* **configure**: reads and validates the parameters (the whole set, as at a plain tracker's
  start: a set that cannot work fails the transition with the reason, and the node stays
  unconfigured), builds the tracker, its publishers (lifecycle publishers: silent until
  active) and ``~/reset``;
* **activate**: subscribes to ``ownship/odom`` and ``bearing``, starts the timers (work,
  odometry hold, ``/diagnostics``) and publishes;
* **deactivate**: unsubscribes and stops every timer and publisher; the tracks, the queued
  bearings and the odometry stay, and a later activate goes on with them;
* **cleanup**: drops the tracks and destroys the publishers and services (back to
  unconfigured; the world frame adopted from odometry is forgotten);
* **shutdown** (from any state): releases everything; the node is finalized and the process
  exits 0.  SIGINT or SIGTERM shut it down the same way.

A transition that raises is logged with its traceback and ends in ``on_error``, which
releases what was built (back to unconfigured).  With the parameter ``autostart`` (read at
start, default false) the node configures and activates itself, as nav2's nodes without a
lifecycle manager do; ``launch/tracker_managed.launch.xml`` sets it (argument ``autostart``,
default true).

Run: ``tracker_managed --ros-args -p autostart:=true``.
"""

from __future__ import annotations

import sys
import traceback
from collections.abc import Callable
from typing import Any

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn

from ppf_tma.interface.params import TRACKER_SCHEMA, ConfigError, tracker_settings
from ppf_tma.interface.stop_signal import StopSignal
from ppf_tma.ros.params import current_values, declare, watch
from ppf_tma.ros.shutdown import run_node, spin_until_stopped
from ppf_tma.ros.tracker_runtime import Settings, TrackerRuntime

NODE_NAME = "tracker"
AUTOSTART = "autostart"
"""The managed node's own parameter: configure and activate at start."""

SUCCESS = TransitionCallbackReturn.SUCCESS
FAILURE = TransitionCallbackReturn.FAILURE
ERROR = TransitionCallbackReturn.ERROR


class ManagedTrackerNode(LifecycleNode):
    """The managed tracker node (see the module doc).

    :raises ConfigError: when a parameter has the wrong type or is out of range at start-up
        (the whole set is validated at ``configure``).
    """

    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        declare(self, TRACKER_SCHEMA)
        self.autostart = bool(
            self.declare_parameter(
                AUTOSTART,
                False,
                ParameterDescriptor(
                    description="Configure and activate at start (no lifecycle manager needed).",
                    read_only=True,
                ),
            ).value
        )
        self.runtime: TrackerRuntime | None = None
        self.finished = False
        watch(
            self,
            TRACKER_SCHEMA,
            tracker_settings,
            self._reconfigure,
            on_refused=self._refused,
        )
        self.get_logger().info(
            "unconfigured: configure and activate to track"
            + (" (autostart)" if self.autostart else " (ros2 lifecycle set ... configure)")
        )

    def _refused(self, reason: str) -> None:
        self.get_logger().warning(f"parameters refused: {reason}")

    def _reconfigure(self, settings: Settings) -> None:
        if self.runtime is not None:  # unconfigured: configure reads the new values
            self.runtime.reconfigure(settings)

    # -- transitions ----------------------------------------------------------------------

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Read and validate the parameters, build the tracker, its publishers and
        ``~/reset``."""
        try:
            settings = tracker_settings(current_values(self, TRACKER_SCHEMA))
        except ConfigError as exc:
            self.get_logger().error(f"configure failed: invalid parameters: {exc}")
            return FAILURE
        return self._guarded("configure", lambda: self._configure(settings, state))

    def _configure(self, settings: Settings, state: LifecycleState) -> TransitionCallbackReturn:
        self.runtime = TrackerRuntime(self, settings, self.create_lifecycle_publisher)
        self.get_logger().info(
            f"configured, inactive until activated: {self.runtime.start_line()}"
        )
        return super().on_configure(state)

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Activate the publishers, then subscribe and start the timers."""

        def activate() -> TransitionCallbackReturn:
            result = super(ManagedTrackerNode, self).on_activate(state)
            assert self.runtime is not None
            self.runtime.open_inputs()
            self.get_logger().info(
                f"active: {self.runtime.start_line()}; "
                f"{len(self.runtime.tracker.contacts)} contact(s)"
            )
            return result

        return self._guarded("activate", activate)

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Unsubscribe and stop the timers and publishers; keep the tracks."""

        def deactivate() -> TransitionCallbackReturn:
            assert self.runtime is not None
            self.runtime.close_inputs()
            self.get_logger().info(
                f"inactive: {len(self.runtime.tracker.contacts)} contact(s) kept"
            )
            return super(ManagedTrackerNode, self).on_deactivate(state)

        return self._guarded("deactivate", deactivate)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Drop the tracks and destroy the publishers and services."""

        def cleanup() -> TransitionCallbackReturn:
            dropped = self._release()
            self.get_logger().info(f"unconfigured: {dropped} contact(s) dropped")
            return super(ManagedTrackerNode, self).on_cleanup(state)

        return self._guarded("cleanup", cleanup)

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Release everything; the node is finalized (its process then exits)."""
        dropped = self._release()
        self.finished = True
        self.get_logger().info(f"finalized: {dropped} contact(s) dropped")
        return SUCCESS

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        """After a transition that raised: release what was built, back to unconfigured."""
        try:
            self._release()
        except Exception:  # what is left is destroyed with the node
            self.get_logger().error(f"clean-up after an error failed:\n{traceback.format_exc()}")
            return FAILURE
        self.get_logger().warning("unconfigured after an error")
        return SUCCESS

    def _release(self) -> int:
        runtime, self.runtime = self.runtime, None
        if runtime is None:
            return 0
        return runtime.close(self._destroy_publisher)

    def _destroy_publisher(self, publisher: Any) -> None:
        destroy = getattr(self, "destroy_lifecycle_publisher", None)
        (destroy or self.destroy_publisher)(publisher)

    def _guarded(
        self, what: str, transition: Callable[[], TransitionCallbackReturn]
    ) -> TransitionCallbackReturn:
        """Run a transition; one that raises is logged with its traceback (rclpy would only
        say the transition failed) and goes to ``on_error``."""
        try:
            return transition()
        except Exception:
            self.get_logger().error(f"{what} failed:\n{traceback.format_exc()}")
            return ERROR

    # -- process --------------------------------------------------------------------------

    def start(self) -> None:
        """With ``autostart``: configure and activate now."""
        if not self.autostart:
            return
        if self.trigger_configure() == SUCCESS:
            self.trigger_activate()

    def stop(self) -> None:
        """Shut down (the ``shutdown`` transition) unless finalized already."""
        if not self.finished:
            self.trigger_shutdown()


def serve(node: ManagedTrackerNode, stop: StopSignal) -> None:
    """Autostart, then serve the node until a stop signal or its shutdown transition; shut
    it down on the way out.

    :param node: the node.
    :param stop: the process's stop signal.
    """
    try:
        node.start()
        spin_until_stopped(node, stop, done=lambda: node.finished)
    finally:
        node.stop()


def main(argv: list[str] | None = None) -> int:
    """Run the managed tracker node until SIGINT, SIGTERM or its shutdown transition.

    :param argv: command line (default ``sys.argv``), with ``--ros-args``.
    :returns: 0, or 2 for a parameter of the wrong type or out of range.
    """
    return run_node("tracker_managed", argv, ManagedTrackerNode, serve)


if __name__ == "__main__":
    sys.exit(main())

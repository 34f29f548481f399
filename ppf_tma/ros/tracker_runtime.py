"""The tracker's work on a node: its core, its publishers, its inputs and every callback.

:class:`TrackerRuntime` is what the plain ``tracker`` node (:mod:`ppf_tma.ros.tracker_node`)
and the managed one (:mod:`ppf_tma.ros.tracker_managed`) share; they differ only in when its
parts exist.  Built, it has the tracker core (:class:`~ppf_tma.core.tracking.Tracker`, the
intake and the feed, the ``/diagnostics`` report), the publishers with the tactical picture
(:class:`~ppf_tma.ros.tracker_outputs.TrackerOutputs`) and the ``~/reset`` service;
:meth:`TrackerRuntime.open_inputs` adds the subscriptions, the timers and the clock-jump
callback (the node then tracks), :meth:`TrackerRuntime.close_inputs` takes them away again
(the tracks stay), :meth:`TrackerRuntime.close` destroys the rest.

Subscribes ``ownship/odom`` (``nav_msgs/Odometry``), ``ownship/fix``
(``sensor_msgs/NavSatFix``; not with ``ownship_source`` ``odometry``) and ``bearing``
(``ppf_tma_msgs/Bearing``) with the sensor-data QoS; publishes ``track/estimate``
(``ppf_tma_msgs/TrackEstimate``), ``track/odom`` (``nav_msgs/Odometry``), ``track/particles``
(``sensor_msgs/PointCloud2``: x, y, z = 0, weight), ``track/particle_poses``
(``geometry_msgs/PoseArray``, only with ``publish_particle_poses``), ``track/markers``
(``visualization_msgs/MarkerArray``: :mod:`ppf_tma.interface.markers`), ``track/fix``
(``sensor_msgs/NavSatFix``, once a datum is known), reliable, and
``/diagnostics`` (``diagnostic_msgs/DiagnosticArray``) every ``diagnostics_period_s``; serves
``~/reset`` (``std_srvs/Trigger``) and ``~/advise_leg`` (``ppf_tma_msgs/srv/AdviseLeg``: leg
advice on the contacts' solutions, :mod:`ppf_tma.ros.advice_service`).

Callbacks stay cheap and the work is fair (:mod:`ppf_tma.interface.feed`,
:mod:`ppf_tma.interface.intake`): a bearing is queued per contact and the queues are served
round-robin for at most ``work_slice_s``; before each bearing the node takes every message
waiting in DDS into its own bounded queues, so under overload the drops happen there, counted
by reason, not silently in the DDS queue.  Odometry is read raw
(:mod:`ppf_tma.interface.odometry_cdr`) and buffered at once (when in ``world_frame``, or in
the first odometry's frame when that is empty, or with ``accept_any_odom_frame``; else dropped
as ``frame_mismatch``); above 200 Hz it is polled every 10 ms instead of waking the executor
for each message (:mod:`ppf_tma.ros.polled`).  The timers (the odometry hold, the work, the
diagnostics) run on the steady clock, so they keep running with ``use_sim_time`` and a paused
or absent ``/clock``; a jump back of the node's clock (a looping replay with ``--clock``)
resets the tracker (``reset_on_time_jump``).

A callback is: convert the message, call the core (through the feed), convert the result,
publish.  A new service or output of the tracker is one more part here (created with the
others in ``__init__``, destroyed in :meth:`close`), and both nodes have it.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from nav_msgs.msg import Odometry
from ppf_tma_msgs.msg import Bearing
from rclpy.clock import Clock, ClockChange, ClockType, JumpHandle, JumpThreshold, TimeJump
from rclpy.duration import Duration
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import QoSProfile, qos_profile_sensor_data
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import NavSatFix
from std_srvs.srv import Trigger

from ppf_tma.core.cells import GATED_FILTERS, PARTICLE_FILTERS
from ppf_tma.core.tracking import Tracker, TrackerConfig, TrackOutput
from ppf_tma.interface import topics
from ppf_tma.interface.default_tracker import tracker_label
from ppf_tma.interface.diagnostics import DiagnosticsReport, status_prefix
from ppf_tma.interface.feed import TrackerFeed
from ppf_tma.interface.feed_inputs import FROM_ODOMETRY
from ppf_tma.interface.intake import BearingIntake
from ppf_tma.interface.markers import TacticalPicture
from ppf_tma.interface.memory_plan import reserved_bytes
from ppf_tma.interface.odometry_cdr import CdrError, odometry_view
from ppf_tma.interface.params import TRACKER_SCHEMA, TrackerNodeOptions
from ppf_tma.interface.reorder import sensor_log_contacts
from ppf_tma.interface.throttle import KindThrottle
from ppf_tma.ros.advice_service import serve_advice
from ppf_tma.ros.polled import PolledGroup, RateSwitch
from ppf_tma.ros.take import take_pending
from ppf_tma.ros.tracker_outputs import MakePublisher, TrackerOutputs

FLUSH_PERIOD_S = 0.05
ODOM_POLL_PERIOD_S = 0.01
"""Period of the odometry poll above 200 Hz, wall s: with ``odom_queue_depth`` 50, up to
5 kHz."""
LOG_PERIOD_S = 2.0
"""Shortest interval between two log lines of one kind (notices, dropped messages), s."""

Settings = tuple[TrackerConfig, TrackerNodeOptions]


def sensor_qos(depth: int) -> QoSProfile:
    """The sensor-data profile (best effort, volatile) with queue *depth*."""
    qos = QoSProfile(depth=depth)
    qos.reliability = qos_profile_sensor_data.reliability
    qos.durability = qos_profile_sensor_data.durability
    qos.history = qos_profile_sensor_data.history
    return qos


class TrackerRuntime:
    """The tracker on *node* (see the module doc): built with its core, publishers and
    ``~/reset``, tracking once :meth:`open_inputs` ran.

    :param node: the node (plain or lifecycle) whose entities these are.
    :param settings: the validated parameters (:func:`~ppf_tma.interface.params.
        tracker_settings`).
    :param make_publisher: how the node makes a publisher (a lifecycle node's publish only
        while it is active).
    """

    def __init__(self, node: Node, settings: Settings, make_publisher: MakePublisher) -> None:
        self.node = node
        self.config, self.options = settings
        cfg, opts = self.config, self.options
        self.tracker = Tracker(cfg, opts.max_published_particles, reserved_bytes(cfg, opts))
        self.tracker.mounts = opts.mounts()
        self.intake = BearingIntake(
            opts.contact_queue_depth,
            opts.new_contact_queue_depth,
            opts.max_bearing_rate_hz,
            lambda cid: self.tracker.scans_of(cid) > 0,
        )
        self.feed = TrackerFeed(
            self.tracker,
            self._publish,
            self._drop,
            self._expired,
            notice=self._notice,
            intake=self.intake,
            shard=opts.contact_shard,
            gone=self._gone,
            frame=opts.frame_rule(),
            reorder_window_s=opts.reorder_window_s,
            ownship_source=opts.ownship_source,
            datum=opts.datum_point,
        )
        self._throttle = KindThrottle(LOG_PERIOD_S)
        self.diagnostics = DiagnosticsReport(
            status_prefix(node.get_fully_qualified_name()), opts.diagnostic_limits()
        )
        self.outputs = TrackerOutputs(
            make_publisher,
            opts.publish_queue_depth,
            TacticalPicture(self.feed.world_frame, opts.marker_style()),
            lambda: self.node.get_clock().now().nanoseconds * 1e-9,
        )
        self._reset_service = node.create_service(Trigger, topics.RESET_SERVICE, self.on_reset)
        self._advice_service = serve_advice(node, lambda: self.tracker)
        self._inputs: list[Any] = []
        self._jump_handle: JumpHandle | None = None

    # -- life -----------------------------------------------------------------------------

    @property
    def tracking(self) -> bool:
        """Whether the inputs are open (:meth:`open_inputs`)."""
        return bool(self._inputs)

    def open_inputs(self) -> None:
        """Subscribe to the inputs, start the timers and watch the clock: the node tracks."""
        if self._inputs:
            return
        node, opts = self.node, self.options
        self.fix_sub: Any = None
        self._odom_group = PolledGroup()
        self.odom_sub = self._input(
            Odometry,
            topics.OWNSHIP_ODOM_TOPIC,
            self.on_odometry,
            opts.odom_queue_depth,
            "odometry",
            callback_group=self._odom_group,  # polled when fast (ros/polled.py)
            raw=True,  # read with odometry_cdr: no message objects built
        )
        self.bearing_sub = self._input(
            Bearing, topics.BEARING_TOPIC, self.on_bearing, opts.bearing_queue_depth, "bearing"
        )
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        flush = node.create_timer(FLUSH_PERIOD_S, self.on_flush_timer, clock=steady)
        poll = node.create_timer(ODOM_POLL_PERIOD_S, self.on_odometry_timer, clock=steady)
        self._odom_rate = RateSwitch(self._odom_group, poll)
        self._inputs = [self.odom_sub, self.bearing_sub, flush, poll]
        if opts.ownship_source != FROM_ODOMETRY:
            self.fix_sub = self._input(
                NavSatFix, topics.OWNSHIP_FIX_TOPIC, self.on_fix, opts.odom_queue_depth, "fix"
            )
            self._inputs.append(self.fix_sub)
        if opts.diagnostics_period_s > 0:
            self._inputs.append(
                node.create_timer(
                    opts.diagnostics_period_s, self.on_diagnostics_timer, clock=steady
                )
            )
        self._more_work = node.create_guard_condition(self._work)
        self._inputs.append(self._more_work)
        self._watch_clock_jumps()

    def _input(
        self,
        msg_type: Any,
        topic: str,
        callback: Callable[[Any], None],
        depth: int,
        what: str,
        **options: Any,
    ) -> Any:
        """A subscription of one input: sensor QoS, its lost messages counted and warned
        about (:meth:`_lost`).

        :param msg_type: the message type.
        :param topic: the topic.
        :param callback: called with each message.
        :param depth: the queue depth.
        :param what: the input's name in the counts and warnings.
        :param options: further ``create_subscription`` options (callback group, raw).
        """
        return self.node.create_subscription(
            msg_type,
            topic,
            callback,
            sensor_qos(depth),
            event_callbacks=SubscriptionEventCallbacks(message_lost=self._lost(what)),
            **options,
        )

    def close_inputs(self) -> None:
        """Unsubscribe, stop the timers and the clock watch: nothing comes in or goes out on
        its own any more; the tracks, the queued bearings and the odometry stay."""
        node = self.node
        for entity in self._inputs:
            if entity in (self.odom_sub, self.bearing_sub, self.fix_sub):
                node.destroy_subscription(entity)
            elif entity is self._more_work:
                node.destroy_guard_condition(entity)
            else:
                node.destroy_timer(entity)
        self._inputs = []
        if self._jump_handle is not None:
            self._jump_handle.unregister()
            self._jump_handle = None

    def close(self, destroy_publisher: Callable[[Any], Any] | None = None) -> int:
        """Destroy everything (inputs, publishers, ``~/reset``) and drop the tracks.

        :param destroy_publisher: how the node destroys one of its publishers (default:
            ``node.destroy_publisher``).
        :returns: the contacts dropped.
        """
        self.close_inputs()
        count = self.feed.reset(queues=True)
        self.outputs.close(destroy_publisher or self.node.destroy_publisher)
        self.node.destroy_service(self._reset_service)
        self.node.destroy_service(self._advice_service)
        return count

    def start_line(self) -> str:
        """What the node says when it starts tracking: the filter, the frame, the shard."""
        opts = self.options
        return (
            f"tracking with {_filter_summary(self.config)} in "
            + (f"frame {opts.world_frame!r}" if opts.world_frame else "the odometry's frame")
            + (" (odometry in any frame)" if opts.accept_any_odom_frame else "")
            + (f", shard {opts.shard}" if opts.shard != "0/1" else "")
        )

    def refused(self, reason: str) -> None:
        """Log a refused parameter set (throttled).

        :param reason: why it was refused.
        """
        self._warn("parameters:refused", f"parameters refused: {reason}")

    def _watch_clock_jumps(self) -> None:
        """(Re)install the jump callback of the node's clock with the current threshold."""
        if self._jump_handle is not None:
            self._jump_handle.unregister()
        threshold_ns = max(1, int(self.config.time_jump_threshold_s * 1e9))
        self._jump_handle = self.node.get_clock().create_jump_callback(
            JumpThreshold(
                min_forward=None,
                min_backward=Duration(nanoseconds=-threshold_ns),
                on_clock_change=True,
            ),
            post_callback=self._on_clock_jump,
        )

    def reconfigure(self, settings: Settings) -> None:
        """Apply a validated run-time parameter set (filter settings: to new contacts).

        :param settings: the new parameters.
        """
        old = TRACKER_SCHEMA.values_of(self.config, self.options)
        self.config, self.options = settings
        cfg, opts = self.config, self.options
        self.tracker.reconfigure(cfg)
        self.tracker.output_particles = opts.max_published_particles
        self.tracker.reserved_bytes = reserved_bytes(cfg, opts)
        self.tracker.mounts = opts.mounts()
        self.feed.reorder.window_s = opts.reorder_window_s
        self.feed.reorder.max_bearings = cfg.max_held_bearings
        self.feed.reorder.sensors.memory_s = cfg.contact_timeout
        self.feed.reorder.sensors.max_contacts = sensor_log_contacts(cfg.max_contacts)
        self.intake.configure(
            opts.contact_queue_depth, opts.new_contact_queue_depth, opts.max_bearing_rate_hz
        )
        self.diagnostics.limits = opts.diagnostic_limits()
        self.feed.frame.configure(opts.world_frame, opts.accept_any_odom_frame)
        self.outputs.picture.restyle(self.feed.world_frame, opts.marker_style())
        new = TRACKER_SCHEMA.values_of(cfg, opts)
        if new["time_jump_threshold_s"] != old["time_jump_threshold_s"] and self.tracking:
            self._watch_clock_jumps()
        changed = ", ".join(f"{k} = {v!r}" for k, v in new.items() if old.get(k) != v)
        self._notice(
            "parameters",
            f"parameters changed: {changed or 'none'} (filter settings apply to new contacts)",
        )

    # -- inputs ---------------------------------------------------------------------------

    def on_odometry_timer(self) -> None:
        """Take the odometry waiting in DDS while it is polled (fast odometry, see
        :mod:`ppf_tma.ros.polled`); the bearings waiting there first, so the odometry buffer
        keeps what they need."""
        take_pending(self.bearing_sub, lambda m: self.feed.enqueue(m, time.monotonic()))
        self._odom_rate.polled(take_pending(self.odom_sub, self._odometry), time.monotonic())

    def on_odometry(self, data: bytes) -> None:
        """One odometry message from the executor (slow odometry, see
        :mod:`ppf_tma.ros.polled`)."""
        self._odometry(data)
        self._odom_rate.count(1, time.monotonic())

    def _odometry(self, data: bytes) -> None:
        """Buffer the ownship state of one serialized ``nav_msgs/Odometry`` (read by
        :func:`~ppf_tma.interface.odometry_cdr.odometry_view`, else deserialized) and run
        the bearings that waited for it."""
        try:
            msg = odometry_view(data)
        except CdrError as exc:
            self.feed.unreadable_odometry(str(exc))
            return
        self.feed.odometry(msg if msg is not None else deserialize_message(data, Odometry))

    def on_fix(self, msg: NavSatFix) -> None:
        """Buffer the ownship position of one fix and run the bearings that waited for it."""
        self.feed.fix(msg)

    def on_bearing(self, msg: Bearing) -> None:
        """Queue the bearing on its contact, then work the queues."""
        self.feed.enqueue(msg, time.monotonic())
        self._work()

    def _take_pending(self) -> None:
        """Move every message waiting in DDS into the tracker's own buffers and queues (the
        bearings first: queued, they keep the odometry they need in the buffer)."""
        take_pending(self.bearing_sub, lambda m: self.feed.enqueue(m, time.monotonic()))
        self._odom_rate.count(take_pending(self.odom_sub, self._odometry), time.monotonic())

    def _work(self) -> None:
        """Run queued bearings for up to ``work_slice_s``; ask for another turn if some are
        left (the executor serves services, parameters and the clock in between)."""
        deadline = time.monotonic() + self.options.work_slice_s
        if self.feed.work(deadline, between=self._take_pending):
            self._more_work.trigger()

    def on_flush_timer(self) -> None:
        """Take what waits in DDS and queued, then apply the bearings whose reorder window
        (``reorder_window_s``) or odometry hold (``odom_wait_s``, wall time) passed."""
        self._work()
        self.feed.flush(time.monotonic())
        self.outputs.clear_markers_at_start(self.feed.world_frame)

    def _on_clock_jump(self, jump: TimeJump) -> None:
        if not self.config.reset_on_time_jump:
            return
        now_s = self.node.get_clock().now().nanoseconds * 1e-9
        if jump.clock_change in (ClockChange.ROS_TIME_ACTIVATED, ClockChange.ROS_TIME_DEACTIVATED):
            if self.tracker.contacts or len(self.tracker.odometry):
                self.feed.clock_jumped(now_s, f"the clock changed ({jump.clock_change.name})")
            return
        back_s = -jump.delta.nanoseconds * 1e-9
        self.feed.clock_jumped(now_s, f"the ROS clock jumped back by {back_s:.3f} s")

    def _lost(self, what: str) -> Callable[[Any], None]:
        def on_lost(info: Any) -> None:
            count = int(getattr(info, "total_count_change", 1))
            self.feed.stats.drop("dds_lost", count=count)
            self._warn(f"dds_lost:{what}", f"DDS lost {count} {what} message(s)")

        return on_lost

    # -- outputs --------------------------------------------------------------------------

    def _warn(self, key: str, message: str) -> None:
        text = self._throttle(key, message)
        if text is not None:
            self.node.get_logger().warning(text)

    def _drop(self, kind: str, key: str, text: str) -> None:
        self._warn(key, text)

    def _notice(self, kind: str, text: str) -> None:
        text_now = self._throttle(f"notice:{kind}", text)
        if text_now is not None:
            self.node.get_logger().info(text_now)

    def _expired(self, contact_id: str) -> None:
        self._notice("expired", f"contact {contact_id!r} dropped after contact_timeout")

    def _publish(self, output: TrackOutput) -> None:
        """Publish an estimate (:meth:`TrackerOutputs.estimate`)."""
        self.outputs.estimate(
            output, self.feed.world_frame, self.feed.geo, self.options.publish_particle_poses
        )

    def _gone(self, dropped: list[tuple[str, str]]) -> None:
        """Delete the markers of the contacts the tracker dropped (timeout, eviction, reset)."""
        self.outputs.gone([cid for cid, _ in dropped])

    def on_diagnostics_timer(self) -> None:
        """Publish ``/diagnostics``: the node's and each contact's status (and give the
        memory of the contacts dropped since the last period back to the system)."""
        self.feed.release_memory()
        scans = {cid: self.tracker.scans_of(cid) for cid in self.tracker.contacts}
        gated = {cid: self.tracker.gated_scans_of(cid) for cid in self.tracker.contacts}
        legs = {cid: self.tracker.legs_of(cid) for cid in self.tracker.contacts}
        fields = self.diagnostics(
            self.feed.stats,
            scans,
            len(self.intake),
            time.monotonic(),
            self.node.get_clock().now().nanoseconds * 1e-9,
            held=self.feed.held,
            memory_bytes=self.tracker.memory_used,
            gated=gated,
            legs=legs,
        )
        self.outputs.diagnostics(fields)

    def on_reset(self, request: Any, response: Any) -> Any:
        """Forget every contact, the queued and held bearings and the odometry buffer."""
        count = self.feed.reset(queues=True)
        self.outputs.cleared(self.feed.world_frame)  # after the contacts' DELETEs: the rest too
        response.success = True
        response.message = f"reset: dropped {count} contact(s) and the odometry buffer"
        self.node.get_logger().info(response.message)
        return response


def _filter_summary(cfg: TrackerConfig) -> str:
    """``mle+student-t legs=16 (nu = 3, sigma = 1 deg, q = 5e-05)``: the configuration's
    label (:func:`~ppf_tma.interface.default_tracker.tracker_label`: the study cell it is)
    and what sizes or gates it, for the start-up line."""
    parts = []
    if cfg.filter in PARTICLE_FILTERS:
        parts.append(f"N = {cfg.particles}")
    if cfg.filter in GATED_FILTERS:
        parts.append(f"gate {cfg.gate_sigma:g} sigma" if cfg.gate_sigma > 0 else "no gate")
    if likelihood := cfg.filter_config().likelihood_model.summary():
        parts.append(likelihood)
    if cfg.init_scans > 1:
        parts.append(f"init {cfg.init_scans} scans")
    parts += [f"sigma = {cfg.bearing_sigma_deg:g} deg", f"q = {cfg.process_noise:g}"]
    return f"{tracker_label(cfg)} ({', '.join(parts)})"

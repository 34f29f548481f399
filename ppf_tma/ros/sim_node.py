"""The ``sim`` node: replays a scenario preset as ROS messages.

Publishes (reliable) ``ownship/odom`` (``nav_msgs/Odometry``; not with ``publish_odometry``
false), ``ownship/fix`` (``sensor_msgs/NavSatFix``, with a ``datum``), ``bearing``
(``ppf_tma_msgs/Bearing``), ``target/truth`` (``nav_msgs/Odometry``, child frame = contact
id) and ``/clock`` when ``publish_clock``, from :class:`ppf_tma.core.simulation.Simulation`
(the same stream ``record-sim`` writes to a bag).  ``time_scale`` scenario seconds pass per
wall second.  At the end it exits 0, or loops (``loop``) with the stamps shifted by one
period and fresh noise.

With ``ownship_mode: advised`` the ownship follows the preset until ``advise_at_s``; then the
sim asks the tracker's ``advice_service`` (``ppf_tma_msgs/srv/AdviseLeg``, every cycle) for
the best leg and flies it: the turn the advice named, from ``advise_at_s``, then its course
(:func:`~ppf_tma.interface.simulated_advice.flown_ownship`).  With no service (empty) or no
answer the sim advises itself on its own bearings with the shipped tracker
(:func:`~ppf_tma.interface.simulated_advice.advise_simulation`), what ``bag record-sim``
does.

Run: ``sim --ros-args --params-file config/sim.yaml -p time_scale:=100``.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Iterator
from dataclasses import replace
from typing import Any

import rclpy
from nav_msgs.msg import Odometry
from ppf_tma_msgs.msg import Bearing
from ppf_tma_msgs.srv import AdviseLeg
from rclpy.client import Client
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import NavSatFix

from ppf_tma.core.sim_config import SimConfig
from ppf_tma.core.simulation import BearingEvent, SimEvent, Simulation
from ppf_tma.interface import messages, topics
from ppf_tma.interface.conversions import stamp_to_seconds
from ppf_tma.interface.default_tracker import default_tracker_config
from ppf_tma.interface.geodesy import LocalFrame
from ppf_tma.interface.params import SIM_SCHEMA, ConfigError, SimNodeOptions, sim_settings
from ppf_tma.interface.simulated_advice import (
    advise_simulation,
    flown_ownship,
    simulation_request,
)
from ppf_tma.interface.stop_signal import StopSignal
from ppf_tma.ros.dds import clock_publisher_qos
from ppf_tma.ros.msgfill import build
from ppf_tma.ros.params import declare, watch
from ppf_tma.ros.shutdown import run_node

NODE_NAME = "sim"
MESSAGE_CLASSES: dict[str, Any] = {
    topics.ODOMETRY_TYPE: Odometry,
    topics.BEARING_TYPE: Bearing,
    topics.CLOCK_TYPE: Clock,
    topics.NAVSAT_FIX_TYPE: NavSatFix,
}


class SimNode(Node):
    """The simulator node (see the module doc).

    :raises ConfigError: when a parameter is invalid at start-up.
    """

    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        self.config: SimConfig
        self.options: SimNodeOptions
        self.config, self.options = sim_settings(declare(self, SIM_SCHEMA))
        try:
            self.simulation = Simulation(self.config)
        except ValueError as exc:
            raise ConfigError(f"invalid sim parameter: {exc}") from None
        self._stop = StopSignal()  # run() gets the process's
        watch(self, SIM_SCHEMA, sim_settings, self._reconfigure)
        qos = QoSProfile(depth=self.options.queue_depth, reliability=ReliabilityPolicy.RELIABLE)
        self.publishers_by_topic = {
            topic: self.create_publisher(MESSAGE_CLASSES[type_name], topic, qos)
            for topic, type_name in topics.SIM_TOPIC_TYPES.items()
        }
        self.bearing_pub = self.publishers_by_topic[topics.BEARING_TOPIC]
        self.clock_pub = (
            self.create_publisher(Clock, topics.CLOCK_TOPIC, clock_publisher_qos())
            if self.config.publish_clock
            else None
        )
        if self.clock_pub is not None:
            self.publishers_by_topic[topics.CLOCK_TOPIC] = self.clock_pub
        self.advice_client: Client | None = None
        if self.config.ownship_mode == "advised" and self.options.advice_service:
            self.advice_client = self.create_client(AdviseLeg, self.options.advice_service)
        datum = self.config.datum_point
        self.fixes = LocalFrame(datum) if datum is not None else None
        if self.fixes is not None:
            self.publishers_by_topic[topics.OWNSHIP_FIX_TOPIC] = self.create_publisher(
                NavSatFix, topics.OWNSHIP_FIX_TOPIC, qos
            )
        cfg, noise = self.config, self.simulation.noise
        self.get_logger().info(
            f"preset {cfg.preset!r}, contacts {list(cfg.contact_ids)}, noise {cfg.noise}"
            f"{'' if noise.gaussian else f' (nu = {noise.nu:g})'}, "
            f"sigma {noise.sigma_rad:.6f} rad, seed {cfg.seed}, "
            f"time_scale {cfg.time_scale:g}, start stamp {cfg.start_time_s:.0f} s"
            + (f", target turns {list(cfg.target_turns)}" if cfg.target_turns else "")
            + (f", fixes at datum {cfg.datum!r}" if self.fixes is not None else "")
            + ("" if cfg.publish_odometry else ", no odometry")
        )

    def _reconfigure(self, settings: tuple[SimConfig, SimNodeOptions]) -> None:
        # Only time_scale can change (the others are read-only); keep the resolved start.
        self.config = replace(self.config, time_scale=settings[0].time_scale)
        self.get_logger().info(f"time_scale is now {self.config.time_scale:g}")

    def _sleep_until(self, wall_s: float) -> None:
        """Serve callbacks (parameter services) until the wall time *wall_s*.

        :raises Stopped: when a stop signal arrived.
        """
        while True:
            self._stop.check()
            left = wall_s - time.monotonic()
            if left <= 0.0:
                return
            rclpy.spin_once(self, timeout_sec=min(left, 0.05))

    def _wait_for_subscribers(self) -> None:
        wanted, timeout = self.options.wait_for_subscribers, self.options.wait_timeout_s
        if wanted <= 0:
            return
        deadline = time.monotonic() + timeout
        while self.bearing_pub.get_subscription_count() < wanted:
            self._stop.check()
            if time.monotonic() > deadline:
                self.get_logger().warning(
                    f"only {self.bearing_pub.get_subscription_count()} bearing subscriber(s) "
                    f"after {timeout:g} s; starting anyway"
                )
                return
            rclpy.spin_once(self, timeout_sec=0.05)

    def publish(self, event: SimEvent) -> None:
        """Publish one event."""
        cfg = self.config
        clock = self.clock_pub is not None
        for topic, type_name, fields in messages.sim_publications(
            event,
            cfg.world_frame,
            cfg.ownship_frame,
            clock,
            fixes=self.fixes,
            odometry=cfg.publish_odometry,
        ):
            self.publishers_by_topic[topic].publish(build(MESSAGE_CLASSES[type_name], fields))

    def run(self, stop: StopSignal) -> None:
        """Replay the scenario (once, or forever when ``loop``) until done or *stop*.

        :param stop: the process's stop signal.
        :raises Stopped: when it arrived.
        """
        self._stop = stop
        self._wait_for_subscribers()
        self._sleep_until(time.monotonic() + self.options.start_delay_s)
        cycle = 0
        while True:
            self._run_cycle(cycle)
            if not self.config.loop:
                break
            cycle += 1
            gap = self.config.loop_gap_s / self.config.time_scale
            self.get_logger().info(f"cycle {cycle - 1} done; next in {gap:.2f} s")
            self._sleep_until(time.monotonic() + gap)
        self.get_logger().info("scenario finished")
        self._sleep_until(time.monotonic() + self.options.linger_s)

    def _run_cycle(self, cycle: int) -> None:
        wall0 = time.monotonic()
        stamp0: float | None = None
        scale = self.config.time_scale
        bearings = 0
        for event in self._cycle_events(cycle):
            self._stop.check()
            if stamp0 is None:
                stamp0 = event.time_s
            if self.config.time_scale != scale:  # re-anchor after a run-time change
                wall0, stamp0, scale = time.monotonic(), event.time_s, self.config.time_scale
            self._sleep_until(wall0 + (event.time_s - stamp0) / scale)
            self.publish(event)
            bearings += isinstance(event, BearingEvent)
        self.get_logger().info(f"cycle {cycle}: published {bearings} bearings")

    def _cycle_events(self, cycle: int) -> Iterator[SimEvent]:
        """One cycle's events; with ``ownship_mode: advised``, after ``advise_at_s`` those of
        the advised leg (asked for once the events up to then are published)."""
        sim = self.simulation
        if self.config.ownship_mode != "advised":
            yield from sim.events(cycle)
            return
        at_s = self.config.advise_at_s
        limit = self.config.stamp_origin_s + cycle * sim.period_s + at_s
        for event in sim.events(cycle):
            if event.time_s > limit + 1e-9:
                break
            yield event
        course, rate, how = self._advised_leg(cycle, limit)
        self.get_logger().info(
            f"cycle {cycle}: advised leg at {at_s:g} s: course {math.degrees(course) % 360:.0f} "
            f"deg, turn {math.degrees(rate):+.2f} deg/s ({how})"
        )
        yield from sim.with_ownship(flown_ownship(sim, course, rate)).events(cycle, at_s)

    def _advised_leg(self, cycle: int, stamp_s: float) -> tuple[float, float, str]:
        """``(course_rad, turn_rate_rad_s, whose advice)``: the service's best leg, else the
        sim's own."""
        if self.advice_client is not None:
            answer = self._ask_service(stamp_s)
            if isinstance(answer, str):
                self.get_logger().warning(
                    f"no leg advice from {self.options.advice_service}: {answer}; the sim "
                    "advises itself"
                )
            else:
                return answer
        advice = advise_simulation(self.simulation, default_tracker_config(), cycle=cycle)
        best = advice.best
        return (
            best.leg.course_rad,
            best.leg.turn_rate_rad_s,
            f"the sim's own advice: predicted range sigma {best.range_sigma_m:.0f} m",
        )

    def _ask_service(self, stamp_s: float) -> tuple[float, float, str] | str:
        """The best leg of the service, once its advice starts at *stamp_s* (the tracker has
        the odometry of then), or why not."""
        assert self.advice_client is not None
        self._sleep_until(time.monotonic() + self.options.advice_wait_s)
        deadline = time.monotonic() + self.options.advice_timeout_s
        request = simulation_request(self.simulation)
        while time.monotonic() < deadline:
            if not self.advice_client.service_is_ready():
                self._sleep_until(time.monotonic() + 0.05)
                continue
            future = self.advice_client.call_async(
                AdviseLeg.Request(
                    horizon_s=request.horizon_s,
                    turn_rate_deg_s=request.turn_rate_deg_s,
                    courses=request.courses,
                )
            )
            while not future.done() and time.monotonic() < deadline:
                self._sleep_until(time.monotonic() + 0.01)
            response = future.result() if future.done() else None
            if response is None:
                break
            if not response.success:
                return f"the tracker says: {response.message}"
            if stamp_to_seconds(response.stamp) >= stamp_s - 1e-6:
                best = response.best
                return (
                    math.radians(best.course_deg),
                    math.radians(best.turn_rate_deg_s),
                    f"{self.options.advice_service}: predicted range sigma "
                    f"{best.predicted_range_sigma_m:.0f} m",
                )
            self._sleep_until(time.monotonic() + 0.1)  # its odometry is not there yet
        return f"no answer within advice_timeout_s = {self.options.advice_timeout_s:g} s"


def main(argv: list[str] | None = None) -> int:
    """Run the simulator node to the end of the scenario (or until SIGINT).

    :param argv: command line (default ``sys.argv``), with ``--ros-args``.
    :returns: 0, or 2 for invalid parameters.
    """
    return run_node("sim", argv, SimNode, SimNode.run)


if __name__ == "__main__":
    sys.exit(main())

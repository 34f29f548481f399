"""The ``tracker`` node's parameters: the core's :class:`TrackerConfig` and the node options."""

from __future__ import annotations

from dataclasses import dataclass

from ppf_tma.core.datum import GeoPoint
from ppf_tma.core.settings import check_settings, setting
from ppf_tma.core.tracking import TrackerConfig
from ppf_tma.core.tracking.mounts import SensorMount
from ppf_tma.interface.conversions import sensor_mounts
from ppf_tma.interface.diagnostics import DiagnosticLimits
from ppf_tma.interface.feed_inputs import OWNSHIP_SOURCES, WorldFrame
from ppf_tma.interface.intake import RATE_BURST_S
from ppf_tma.interface.markers import MarkerStyle
from ppf_tma.interface.memory_plan import memory_problem
from ppf_tma.interface.params.schema import ConfigError, NodeSchema
from ppf_tma.interface.shards import Shard


@dataclass(frozen=True)
class TrackerNodeOptions:
    """Settings that shape the ``tracker`` node (and ``bag track``'s output), not the filters."""

    world_frame: str = setting(
        "",
        "Frame of the odometry and of every output (ENU, REP 103); empty: the first odometry's "
        "header.frame_id (e.g. odom), after which odometry in another frame is dropped as if "
        "it had been set.",
    )
    accept_any_odom_frame: bool = setting(
        False,
        "Use odometry whatever its header.frame_id; by default odometry not in the world frame "
        "is dropped (frame_mismatch) with a throttled warning.",
    )
    ownship_source: str = setting(
        "auto",
        "Where the ownship's position comes from: odometry (ownship/odom), fix "
        "(ownship/fix, sensor_msgs/NavSatFix: WGS84 in the local ENU frame at the datum; "
        "velocity and heading from the odometry when it comes too, else from successive "
        "fixes), or auto: odometry until the first fix, fixes from then on (the tracker "
        "resets once at the switch when it had odometry).",
        choices=OWNSHIP_SOURCES,
        read_only=True,
    )
    datum: str = setting(
        "",
        "Origin of the local ENU frame on the earth, 'LAT, LON[, ALT]' (degrees north and "
        "east, WGS84; m): the fixes are converted to it and the estimates' latitude and "
        "longitude (and track/fix) from it; empty: the first fix (without fixes: no "
        "latitude and longitude). With odometry, the world frame's origin (an ENU frame, "
        "e.g. navsat_transform's map).",
        read_only=True,
    )
    sensor_mounts: tuple[str, ...] = setting(
        (),
        "Sensors mounted away from the ownship's reference point or turned: entries "
        "'FRAME:X:Y:YAW_DEG', FRAME a bearing's header.frame_id, X forward and Y to port of "
        "the odometry's child frame (m), YAW_DEG counter-clockwise from the bow (REP 103, as "
        "a static tf gives it); its bearings are taken from the sensor's position, and "
        "RELATIVE ones from its axis. A frame not listed is at the reference point, looking "
        "ahead.",
    )
    marker_velocity_horizon_s: float = setting(
        600.0,
        "Velocity arrow on track/markers: the motion over this many seconds (0: no arrow).",
        low=0.0,
        high=1e6,
    )
    marker_bearing_length_m: float = setting(
        0.0,
        "Length of the last bearing's line from the ownship on track/markers, m (0: to the "
        "estimate's range).",
        low=0.0,
        high=1e8,
    )
    marker_trail_length: int = setting(
        100,
        "Recent estimates in each contact's trail on track/markers (0: no trail).",
        low=0,
        high=10_000,
    )
    marker_scale_m: float = setting(
        200.0,
        "Size of the position sphere on track/markers, m; lines are a fifth of it wide, "
        "labels 1.5 times it high.",
        low=1e-3,
        high=1e6,
    )
    max_published_particles: int = setting(
        500,
        "Most particles on track/particles (0: do not publish particles).",
        low=0,
        high=1_000_000,
    )
    publish_particle_poses: bool = setting(
        False,
        "Also publish the particles as geometry_msgs/PoseArray on track/particle_poses "
        "(costly: one Python object per particle; track/particles is a PointCloud2).",
    )
    contact_queue_depth: int = setting(
        10,
        "Bearings queued per tracked contact; when full the oldest is dropped (queue_full).",
        low=1,
        high=100_000,
    )
    new_contact_queue_depth: int = setting(
        100,
        "Bearings queued for contacts not tracked yet, shared; when full the oldest is "
        "dropped (new_contact_queue_full).",
        low=1,
        high=1_000_000,
    )
    max_bearing_rate_hz: float = setting(
        20.0,
        "Most bearings per wall second accepted per contact and sensor (header.frame_id), "
        f"sustained (a burst of up to {RATE_BURST_S:g} s of it is taken, e.g. a backlog after "
        "a busy spell), "
        "the excess dropped on arrival (rate_limited); 0: no limit.",
        low=0.0,
        high=1e6,
    )
    reorder_window_s: float = setting(
        0.5,
        "Seconds (wall; bag time offline) a contact's bearings are held, while more than one "
        "sensor (header.frame_id) reports it, so that they are applied in stamp order (a "
        "bearing goes as soon as every sensor has reported past it); one arriving later than "
        "that after a bearing stamped after it is dropped (stale). A contact one sensor "
        "reports is not held. 0: none.",
        low=0.0,
        high=60.0,
    )
    work_slice_s: float = setting(
        0.05,
        "Longest wall time the filters run before the node serves its other callbacks, s.",
        low=1e-3,
        high=10.0,
    )
    diagnostics_period_s: float = setting(
        1.0,
        "Period of /diagnostics, wall s (0: not published).",
        low=0.0,
        high=3600.0,
        read_only=True,
    )
    diagnostics_max_contacts: int = setting(
        DiagnosticLimits.max_contacts,
        "Most contact statuses on /diagnostics, the worst levels first.",
        low=0,
        high=100_000,
    )
    diag_odom_age_warn_s: float = setting(
        DiagnosticLimits.odom_age_warn_s,
        "Diagnostics WARN: last odometry older than this, wall s.",
        low=0.0,
        high=1e6,
    )
    diag_odom_age_error_s: float = setting(
        DiagnosticLimits.odom_age_error_s,
        "Diagnostics ERROR: last odometry older than this, wall s.",
        low=0.0,
        high=1e6,
    )
    diag_estimate_age_warn_s: float = setting(
        DiagnosticLimits.estimate_age_warn_s,
        "Diagnostics WARN: a contact's last estimate older than this, wall s.",
        low=0.0,
        high=1e7,
    )
    diag_estimate_age_error_s: float = setting(
        DiagnosticLimits.estimate_age_error_s,
        "Diagnostics ERROR: a contact's last estimate older than this, wall s.",
        low=0.0,
        high=1e7,
    )
    diag_position_sigma_warn_m: float = setting(
        DiagnosticLimits.position_sigma_warn_m,
        "Diagnostics WARN: a contact's position sigma (sqrt of the trace) above this, m.",
        low=0.0,
        high=1e9,
    )
    diag_processing_warn_ms: float = setting(
        DiagnosticLimits.processing_warn_ms,
        "Diagnostics WARN: p99 processing time per bearing above this, ms.",
        low=0.0,
        high=1e6,
    )
    diag_processing_error_ms: float = setting(
        DiagnosticLimits.processing_error_ms,
        "Diagnostics ERROR: p99 processing time per bearing above this, ms.",
        low=0.0,
        high=1e6,
    )
    diag_backlog_warn: int = setting(
        DiagnosticLimits.backlog_warn,
        "Diagnostics WARN: this many bearings queued or more.",
        low=1,
        high=10_000_000,
    )
    shard: str = setting(
        "0/1",
        "Track only the contacts of shard i of n ('i/n'): n trackers with shards 0/n .. "
        "(n-1)/n share one bearing topic, each contact tracked by exactly one (stable "
        "SHA-256 hash of its id); 0/1: every contact.",
        read_only=True,
        non_empty=True,
    )
    odom_queue_depth: int = setting(
        2000,
        "Queue depth of ownship/odom: the odometry DDS holds while the node is busy with a "
        "bearing (2 s at 1 kHz); what overflows it leaves a gap bearings cannot be placed in.",
        low=1,
        high=100_000,
        read_only=True,
    )
    bearing_queue_depth: int = setting(
        100, "Queue depth of bearing.", low=1, high=100_000, read_only=True
    )
    publish_queue_depth: int = setting(
        50, "Queue depth of the track/* publications.", low=1, high=100_000, read_only=True
    )

    def __post_init__(self) -> None:
        check_settings(self)
        Shard.parse(self.shard)
        sensor_mounts(self.sensor_mounts)
        GeoPoint.parse(self.datum)

    @property
    def datum_point(self) -> GeoPoint | None:
        """The parsed :attr:`datum` (None: the first fix gives it)."""
        return GeoPoint.parse(self.datum)

    def mounts(self) -> dict[str, SensorMount]:
        """The parsed :attr:`sensor_mounts`, by sensor frame."""
        return sensor_mounts(self.sensor_mounts)

    @property
    def contact_shard(self) -> Shard:
        """The parsed :attr:`shard`."""
        return Shard.parse(self.shard)

    def frame_rule(self) -> WorldFrame:
        """A fresh :class:`WorldFrame` of :attr:`world_frame` and
        :attr:`accept_any_odom_frame` (nothing adopted yet)."""
        return WorldFrame(self.world_frame, self.accept_any_odom_frame)

    def marker_style(self) -> MarkerStyle:
        """What ``track/markers`` shows."""
        return MarkerStyle(
            velocity_horizon_s=self.marker_velocity_horizon_s,
            bearing_length_m=self.marker_bearing_length_m,
            trail_length=self.marker_trail_length,
            scale_m=self.marker_scale_m,
        )

    def diagnostic_limits(self) -> DiagnosticLimits:
        """The thresholds of ``/diagnostics``."""
        return DiagnosticLimits(
            odom_age_warn_s=self.diag_odom_age_warn_s,
            odom_age_error_s=self.diag_odom_age_error_s,
            estimate_age_warn_s=self.diag_estimate_age_warn_s,
            estimate_age_error_s=self.diag_estimate_age_error_s,
            position_sigma_warn_m=self.diag_position_sigma_warn_m,
            processing_warn_ms=self.diag_processing_warn_ms,
            processing_error_ms=self.diag_processing_error_ms,
            backlog_warn=self.diag_backlog_warn,
            max_contacts=self.diagnostics_max_contacts,
        )


TRACKER_SCHEMA = NodeSchema(
    node="tracker",
    core=TrackerConfig,
    node_options=TrackerNodeOptions,
    title="ppf_tma tracker node (ros2 run ppf_tma tracker --ros-args --params-file ...)",
)
"""The tracker's parameters: :class:`TrackerConfig`'s fields, then the node options."""


def tracker_settings(values: dict[str, object]) -> tuple[TrackerConfig, TrackerNodeOptions]:
    """The tracker's configuration and node options from parameter values.

    :param values: parameter name -> value (missing ones: defaults).
    :raises ConfigError: naming the parameter, its value and the reason, or the memory
        budget's arithmetic (:mod:`ppf_tma.interface.memory_plan`).
    """
    core, node = TRACKER_SCHEMA.build(values)
    problem = memory_problem(core, node)
    if problem is not None:
        raise ConfigError(problem)
    return core, node

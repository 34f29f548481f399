"""Topic and message type names: the one home of every name the nodes and bag tools share.

Node topics are relative names (they follow the node's namespace); :func:`absolute` gives the
name a node in the root namespace uses, which is what bags record.
"""

from __future__ import annotations

# -- message types (``pkg/msg/Name``) ---------------------------------------------------------
ODOMETRY_TYPE = "nav_msgs/msg/Odometry"
BEARING_TYPE = "ppf_tma_msgs/msg/Bearing"
TRACK_ESTIMATE_TYPE = "ppf_tma_msgs/msg/TrackEstimate"
POSE_ARRAY_TYPE = "geometry_msgs/msg/PoseArray"
POINT_CLOUD_TYPE = "sensor_msgs/msg/PointCloud2"
MARKER_ARRAY_TYPE = "visualization_msgs/msg/MarkerArray"
DIAGNOSTIC_ARRAY_TYPE = "diagnostic_msgs/msg/DiagnosticArray"
CLOCK_TYPE = "rosgraph_msgs/msg/Clock"
NAVSAT_FIX_TYPE = "sensor_msgs/msg/NavSatFix"

# -- the nodes' topics (relative) --------------------------------------------------------------
OWNSHIP_ODOM_TOPIC = "ownship/odom"
"""Ownship odometry: the sim publishes it, the tracker subscribes."""
OWNSHIP_FIX_TOPIC = "ownship/fix"
"""Ownship fixes (``sensor_msgs/NavSatFix``, WGS84): the sim publishes them with a datum, the
tracker subscribes."""
BEARING_TOPIC = "bearing"
"""Bearings: the sim publishes them, the tracker subscribes."""
TRUTH_TOPIC = "target/truth"
"""The simulated contacts' true states (child frame = contact id)."""
ESTIMATE_TOPIC = "track/estimate"
"""The tracker's estimates (``ppf_tma_msgs/TrackEstimate``)."""
TRACK_ODOM_TOPIC = "track/odom"
"""The tracker's estimates as ``nav_msgs/Odometry`` with covariance (RViz, Foxglove)."""
PARTICLES_TOPIC = "track/particles"
"""A thinned particle cloud per estimate (``sensor_msgs/PointCloud2``: x, y, z, weight)."""
PARTICLE_POSES_TOPIC = "track/particle_poses"
"""The same particles as ``geometry_msgs/PoseArray`` (orientation = course), when asked."""
TRACK_FIX_TOPIC = "track/fix"
"""The tracker's estimates as ``sensor_msgs/NavSatFix`` (with a datum)."""
MARKERS_TOPIC = "track/markers"
"""The tactical picture for RViz and Foxglove (``visualization_msgs/MarkerArray``)."""
DIAGNOSTICS_TOPIC = "/diagnostics"
"""``diagnostic_msgs/DiagnosticArray`` (absolute, as rqt and Foxglove expect)."""
CLOCK_TOPIC = "/clock"
"""Simulated time (absolute: it is global)."""
CLOCK_DEPTH = 1
"""History of a ``/clock`` publisher or subscription: the newest time only, as rclcpp's
``ClockQoS`` (keep last 1, volatile) that rosbag2's player and simulators publish with, and the
depth 1 every rclpy and rclcpp ``TimeSource`` subscribes with: a reader that fell behind gets
the time now, not a backlog of stale ones (a depth of 100 queued them)."""
CLOCK_PUBLISHER_RELIABLE = True
"""Our ``/clock`` publishers are reliable: a reliable writer matches reliable and best-effort
subscribers alike, a best-effort one (``ClockQoS``) leaves a reliable subscriber with nothing
(incompatible QoS); with depth 1 reliability resends only the newest time."""
CLOCK_SUBSCRIBER_RELIABLE = False
"""Our ``/clock`` subscriptions are best effort, as every ``TimeSource``'s: they match
``ClockQoS`` publishers (``ros2 bag play --clock``) and reliable ones (ours).  (The demo's
probe, which counts every clock, keeps a deeper history than :data:`CLOCK_DEPTH`.)"""
RESET_SERVICE = "~/reset"
"""The tracker's reset service (``std_srvs/Trigger``)."""
ADVISE_LEG_SERVICE = "~/advise_leg"
"""The tracker's leg advice (``ppf_tma_msgs/srv/AdviseLeg``)."""
ADVISE_LEG_CLIENT = "tracker/advise_leg"
"""Where the sim asks for its leg by default: the ``tracker`` node's ``~/advise_leg``
(relative: in the sim's namespace)."""

SIM_TOPIC_TYPES = {
    OWNSHIP_ODOM_TOPIC: ODOMETRY_TYPE,
    BEARING_TOPIC: BEARING_TYPE,
    TRUTH_TOPIC: ODOMETRY_TYPE,
}
"""The ``sim`` node's topics (relative names) and their types, ``/clock`` and
``ownship/fix`` (with a ``datum``) aside."""

ROS_INFRASTRUCTURE_TOPICS = ("/rosout", "/parameter_events")
"""Topics every ROS 2 graph has (recorded with ``--all``; not data)."""


def absolute(name: str) -> str:
    """``bearing`` -> ``/bearing`` (topics on the command line may omit the slash).

    :param name: a topic name.
    """
    return name if name.startswith("/") else "/" + name

"""What a tracker node publishes (:class:`TrackerOutputs`): its publishers, the per-bearing
topics serialised straight from their fields (``track/estimate`` and ``track/odom``,
:mod:`ppf_tma.ros.msgcdr`: no message object filled and read back) or one reused message
(``track/particles``, :mod:`ppf_tma.ros.msgfill`), and the tactical picture of
``track/markers`` (:class:`~ppf_tma.interface.markers.TacticalPicture`).

``track/estimate`` always; ``track/fix``, ``track/markers``, ``track/odom``,
``track/particles`` and ``track/particle_poses`` only to whoever subscribes (they cost more to
build than the filter step: nobody listening, nothing built); ``/diagnostics`` from the
runtime's report.  The fields come from :mod:`ppf_tma.interface.messages`, as ``bag track``'s.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseArray
from nav_msgs.msg import Odometry
from ppf_tma_msgs.msg import TrackEstimate
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import NavSatFix, PointCloud2
from visualization_msgs.msg import MarkerArray

from ppf_tma.core.tracking import TrackOutput
from ppf_tma.interface import messages, topics
from ppf_tma.interface.geodesy import LocalFrame
from ppf_tma.interface.markers import TacticalPicture
from ppf_tma.ros.msgcdr import CdrEncoder
from ppf_tma.ros.msgfill import Refill, build

MakePublisher = Callable[..., Any]
"""``node.create_publisher`` or ``node.create_lifecycle_publisher``: ``(type, topic, qos)``."""


def reliable_qos(depth: int) -> QoSProfile:
    """A reliable, volatile profile with queue *depth*."""
    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)


class TrackerOutputs:
    """A tracker node's publishers and what it publishes on them (module doc).

    :param make: how the node makes a publisher (a lifecycle node's publish only while it is
        active).
    :param depth: the queue depth of the ``track/*`` publications.
    :param picture: the tactical picture (its frame and marker style).
    :param clock: the node's clock, s (the stamp of the markers' ``DELETE``s).
    """

    def __init__(
        self,
        make: MakePublisher,
        depth: int,
        picture: TacticalPicture,
        clock: Callable[[], float],
    ) -> None:
        self.picture = picture
        self.clock = clock
        self.markers_cleared = False
        """Whether the start's ``DELETEALL`` went to the first subscriber of the markers."""
        self._publishers: list[Any] = []

        def publisher(msg_type: Any, topic: str, qos: QoSProfile) -> Any:
            made = make(msg_type, topic, qos)
            self._publishers.append(made)
            return made

        qos = reliable_qos(depth)
        self.estimate_pub = publisher(TrackEstimate, topics.ESTIMATE_TOPIC, qos)
        self.odom_pub = publisher(Odometry, topics.TRACK_ODOM_TOPIC, qos)
        self.particles_pub = publisher(PointCloud2, topics.PARTICLES_TOPIC, qos)
        self.poses_pub = publisher(PoseArray, topics.PARTICLE_POSES_TOPIC, qos)
        self.markers_pub = publisher(MarkerArray, topics.MARKERS_TOPIC, qos)
        self.fix_pub = publisher(NavSatFix, topics.TRACK_FIX_TOPIC, qos)
        self.diagnostics_pub = publisher(
            DiagnosticArray, topics.DIAGNOSTICS_TOPIC, QoSProfile(depth=10)
        )
        self._estimate_cdr = CdrEncoder(TrackEstimate)
        self._odom_cdr = CdrEncoder(Odometry)
        self._cloud_msg = Refill(PointCloud2)

    def estimate(
        self, output: TrackOutput, frame: str, geo: LocalFrame | None, poses: bool
    ) -> None:
        """Publish an estimate, and its fix, markers, odometry and particles to whoever
        subscribes.

        :param output: the tracker's output.
        :param frame: the world frame of the outputs.
        :param geo: the local ENU frame at the datum (None: no fix, no latitude).
        :param poses: ``publish_particle_poses``.
        """
        self.picture.world_frame = frame
        self.estimate_pub.publish(
            self._estimate_cdr(messages.track_estimate_fields(output, frame, geo))
        )
        if geo is not None and output.valid and self.fix_pub.get_subscription_count():
            self.fix_pub.publish(build(NavSatFix, messages.track_fix_fields(output, geo)))
        self.picture.record(output)
        if self.markers_pub.get_subscription_count():
            self.clear_markers_at_start(frame)
            self.markers_pub.publish(build(MarkerArray, self.picture.markers(output)))
        if self.odom_pub.get_subscription_count():
            self.odom_pub.publish(self._odom_cdr(messages.track_odometry_fields(output, frame)))
        if output.particles.shape[0] == 0:
            return
        if self.particles_pub.get_subscription_count():
            self.particles_pub.publish(self._cloud_msg(messages.pointcloud_fields(output, frame)))
        if poses and self.poses_pub.get_subscription_count():
            self.poses_pub.publish(build(PoseArray, messages.particles_fields(output, frame)))

    def gone(self, contact_ids: list[str]) -> None:
        """Delete the markers of the contacts the tracker dropped (timeout, eviction, reset).

        :param contact_ids: the contacts.
        """
        fields = self.picture.deleted(contact_ids, self.clock())
        if self.markers_pub.get_subscription_count():
            self.markers_pub.publish(build(MarkerArray, fields))

    def clear_markers_at_start(self, frame: str) -> None:
        """Send one ``DELETEALL`` on ``track/markers`` once its first subscriber matched and the
        world frame is known (before any other marker): a display keeps what an earlier run of
        the tracker drew.

        :param frame: the world frame ("" while unknown).
        """
        if self.markers_cleared or not frame:
            return
        if not self.markers_pub.get_subscription_count():
            return
        self.markers_cleared = True
        self.cleared(frame)

    def cleared(self, frame: str) -> None:
        """Publish the ``DELETEALL`` of every marker drawn.

        :param frame: the world frame.
        """
        self.picture.world_frame = frame
        self.markers_pub.publish(build(MarkerArray, self.picture.cleared(self.clock())))

    def diagnostics(self, fields: dict[str, Any]) -> None:
        """Publish ``/diagnostics``.

        :param fields: the ``DiagnosticArray`` fields.
        """
        self.diagnostics_pub.publish(build(DiagnosticArray, fields))

    def close(self, destroy: Callable[[Any], Any]) -> None:
        """Destroy every publisher.

        :param destroy: how the node destroys one.
        """
        for publisher in self._publishers:
            destroy(publisher)
        self._publishers = []

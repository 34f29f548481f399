"""Messages into the inputs of a :class:`~ppf_tma.interface.feed.TrackerFeed`, or why not:
each reader returns the core's input or the :class:`~ppf_tma.core.tracking.Rejection` the
feed counts (no rclpy: the messages may be rclpy's, rosbags' or the raw odometry view)."""

from __future__ import annotations

from typing import Any

from ppf_tma.core.tracking import BearingInput, OdometrySample, Rejection
from ppf_tma.core.tracking.inputs import contact_id_problem, sensor_problem
from ppf_tma.interface import conversions as conv

AUTO, FROM_ODOMETRY, FROM_FIXES = "auto", "odometry", "fix"
OWNSHIP_SOURCES = (AUTO, FROM_ODOMETRY, FROM_FIXES)
"""Where the ownship's position comes from (``ownship_source``)."""
FIX_FRAME = "map"
"""The world frame of positions from fixes when ``world_frame`` is empty: the local ENU frame
at the datum, earth-fixed (REP 105's ``map``)."""


class WorldFrame:
    """The frame the tracker holds its inputs to and publishes in (``world_frame``).

    Set (``map``, ``odom``): odometry must be in it.  Empty (the default): the first odometry
    message with a ``header.frame_id`` gives it (*adopted*), and odometry in any other frame is
    dropped from then on, as if it had been set; a robot's ``odom`` works with no parameter
    touched.  The adopted frame outlives ``~/reset`` and time jumps (the same robot); setting
    ``world_frame`` at run time replaces it (back to empty: adopt again).  With
    ``accept_any_odom_frame`` odometry in any frame is used as if in this one (the frame is
    still adopted from the first, for the outputs).

    :param configured: ``world_frame`` ("": adopt the first odometry's).
    :param accept_any: ``accept_any_odom_frame``.
    """

    def __init__(self, configured: str = "", accept_any: bool = False) -> None:
        self.configured = configured
        self.accept_any = accept_any
        self.adopted: str | None = None

    def configure(self, configured: str, accept_any: bool) -> None:
        """Use new parameters (a changed ``world_frame`` forgets the adopted frame).

        :param configured: ``world_frame``.
        :param accept_any: ``accept_any_odom_frame``.
        """
        if configured != self.configured:
            self.adopted = None
        self.configured, self.accept_any = configured, accept_any

    @property
    def name(self) -> str:
        """The frame of the outputs: ``world_frame``, else the adopted one ("" before any)."""
        return self.configured or self.adopted or ""

    def check(self, frame_id: str) -> str | None:
        """Why odometry in *frame_id* is not used (adopting it when no frame is known yet), or
        None.

        :param frame_id: the message's ``header.frame_id``.
        """
        if not self.name and frame_id:
            self.adopted = frame_id
        if self.accept_any:
            return None
        if not self.name:
            return (
                "odometry header.frame_id is empty: the tracker adopts the first odometry's "
                "frame (world_frame is empty) and needs one (set world_frame, or "
                "accept_any_odom_frame)"
            )
        return conv.frame_problem(frame_id, self.name, adopted=not self.configured)


def read_odometry(msg: Any, frame: WorldFrame | None) -> OdometrySample | Rejection:
    """The ownship sample of a ``nav_msgs/Odometry``, or why it is dropped: another frame than
    the tracker's (``frame_mismatch``) or an unusable orientation.

    :param msg: the message.
    :param frame: the tracker's frame (None: any frame).
    """
    problem = None if frame is None else frame.check(str(msg.header.frame_id))
    if problem is not None:
        return Rejection("frame_mismatch", problem, code="frame")
    try:
        return conv.odometry_sample(msg)
    except ValueError as exc:
        return Rejection("odometry", str(exc), code="orientation")


def read_fix(msg: Any) -> conv.GeoFix | Rejection:
    """The fix of a ``sensor_msgs/NavSatFix``, or why it is dropped: no fix (``no_fix``: the
    receiver says so), or an unusable field (``fix``).

    :param msg: the message.
    """
    try:
        fix = conv.geo_fix(msg)
    except Exception as exc:  # a malformed message must not stop the node
        return Rejection("fix", f"unreadable fix message: {exc!r}", code="read")
    problem = conv.geo_fix_problem(fix)
    if problem is None:
        return fix
    code, reason = problem
    return Rejection("no_fix" if code == "no_fix" else "fix", reason, code=code)


def stray_rejection(sample: OdometrySample, newest_s: float | None, confirm: int) -> Rejection:
    """The rejection of an odometry sample off the timeline that too few samples agreed with
    (``stray_stamp``).

    :param sample: the stray sample.
    :param newest_s: the newest buffered odometry stamp (None: none).
    :param confirm: ``time_jump_confirm``.
    """
    off = "" if newest_s is None else f" ({sample.time_s - newest_s:+.3f} s from the newest)"
    return Rejection(
        "stray_stamp",
        f"odometry stamped {sample.time_s:.3f} s dropped{off}: off the odometry's "
        f"timeline, and time_jump_confirm = {confirm} samples did not agree with it",
        code="odometry",
    )


def read_bearing(msg: Any) -> BearingInput | Rejection:
    """The bearing of a ``ppf_tma_msgs/Bearing`` (validated later by the tracker), or why it
    cannot be read.

    :param msg: the message.
    """
    try:
        return conv.bearing_input(msg)
    except Exception as exc:  # a malformed message must not stop the node
        return Rejection("invalid", f"unreadable bearing message: {exc!r}", code="read")


def queue_problem(bearing: BearingInput, max_bytes: int) -> Rejection | None:
    """Why a bearing may not be queued (stored): an over-long contact id or sensor frame.

    :param bearing: the bearing.
    :param max_bytes: ``max_contact_id_bytes``.
    """
    reason = contact_id_problem(bearing.contact_id, max_bytes)
    if reason is not None:
        return Rejection("invalid", reason, code="contact_id")
    reason = sensor_problem(bearing.sensor, max_bytes)
    if reason is not None:
        return Rejection("invalid", reason, code="frame_id")
    return None

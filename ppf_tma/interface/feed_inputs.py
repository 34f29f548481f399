"""Messages into the inputs of a :class:`~ppf_tma.interface.feed.TrackerFeed`, or why not:
each reader returns the core's input or the :class:`~ppf_tma.core.tracking.Rejection` the
feed counts (no rclpy: the messages may be rclpy's, rosbags' or the raw odometry view)."""

from __future__ import annotations

from typing import Any

from ppf_tma.core.tracking import BearingInput, OdometrySample, Rejection
from ppf_tma.core.tracking.inputs import contact_id_problem, sensor_problem
from ppf_tma.interface import conversions as conv


def read_odometry(msg: Any, odom_frame: str | None) -> OdometrySample | Rejection:
    """The ownship sample of a ``nav_msgs/Odometry``, or why it is dropped: another frame than
    *odom_frame* (``frame_mismatch``) or an unusable orientation.

    :param msg: the message.
    :param odom_frame: the ``header.frame_id`` it must have (None: any).
    """
    problem = conv.odometry_frame_problem(msg, odom_frame)
    if problem is not None:
        return Rejection("frame_mismatch", problem, code="frame")
    try:
        return conv.odometry_sample(msg)
    except ValueError as exc:
        return Rejection("odometry", str(exc), code="orientation")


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

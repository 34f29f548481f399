"""The ownship from ``sensor_msgs/NavSatFix``: WGS84 fixes as the tracker's odometry samples.

A marine navigation system gives fixes, not odometry.  :class:`OwnshipFromFixes` turns each
fix into an :class:`~ppf_tma.core.tracking.OdometrySample` in the local ENU frame at the datum
(:class:`~ppf_tma.interface.geodesy.LocalFrame`, pymap3d): the position from the fix; the
velocity and heading from the odometry when it is given too (its newest sample within
``max_odom_age`` of the fix; its pose is not used), else from successive fixes (the velocity
over the interval since the previous fix, the heading its course over ground).  The first
fix has neither: its velocity is 0 and its heading north until the second fix (harmless for
the filters, which model the contact's absolute motion whatever the observer's velocity,
and for ``TRUE_NORTH`` bearings; it moves a bearing extrapolated from it by its stamp's
distance to the second fix times the speed).  A heading from fixes is the course over ground,
not where the bow points: a ``RELATIVE`` bearing turned by it is off by the leeway and the
current's set, and by anything at the first fix: give odometry for its heading, or
``TRUE_NORTH`` bearings.

The feed (:meth:`~ppf_tma.interface.feed.TrackerFeed.fix`) buffers these samples as it
buffers odometry (the same time-jump and validity checks), so the tracker core never knows
where its ownship states came from.
"""

from __future__ import annotations

import math

from ppf_tma.core.datum import GeoPoint
from ppf_tma.core.tracking import OdometrySample, Rejection
from ppf_tma.interface import conversions as conv
from ppf_tma.interface.geodesy import LocalFrame

MIN_COURSE_SPEED_MPS = 0.1
"""Below this speed over ground the course of successive fixes is noise: the heading stays."""


class OwnshipFromFixes:
    """Odometry samples from fixes (see the module doc).

    :param max_odom_age_s: how far, s, the odometry whose velocity and heading a fix takes may
        be from it (``max_odom_age``).
    """

    def __init__(self, max_odom_age_s: float) -> None:
        self.max_odom_age_s = max_odom_age_s
        self._previous: tuple[float, float, float] | None = None  # time, east, north
        self._heading_rad = 0.0
        self._motion: OdometrySample | None = None

    def clear(self) -> None:
        """Forget the previous fix (a reset; the datum is the feed's, and the newest odometry
        is kept: it is used only within ``max_odom_age`` of a fix)."""
        self._previous = None

    def motion(self, sample: OdometrySample) -> None:
        """Keep an odometry sample's velocity and heading for the fixes.

        :param sample: a checked odometry sample (its position is not used).
        """
        if self._motion is None or sample.time_s > self._motion.time_s:
            self._motion = sample

    def sample(self, fix: conv.GeoFix, local: LocalFrame) -> OdometrySample | Rejection:
        """The ownship sample of a (checked) fix, or why it is refused.

        :param fix: the fix.
        :param local: the local frame at the datum.
        """
        altitude = fix.altitude_m if math.isfinite(fix.altitude_m) else local.datum.altitude_m
        east, north, _ = local.enu(fix.latitude_deg, fix.longitude_deg, altitude)
        previous, self._previous = self._previous, (fix.time_s, east, north)
        motion = self._motion
        if motion is not None and abs(motion.time_s - fix.time_s) <= self.max_odom_age_s:
            velocity = (motion.ownship[1], motion.ownship[3])
            self._heading_rad = motion.heading_rad
        elif previous is None:  # the first fix: no velocity yet (see the module doc)
            velocity = (0.0, 0.0)
        else:
            dt = fix.time_s - previous[0]
            if dt <= 0.0:
                self._previous = previous
                return Rejection(
                    "fix",
                    f"fix stamp {fix.time_s:.9f} s is not after the previous fix's "
                    f"{previous[0]:.9f} s (out of order or duplicate)",
                    code="order",
                )
            velocity = ((east - previous[1]) / dt, (north - previous[2]) / dt)
            if math.hypot(*velocity) >= MIN_COURSE_SPEED_MPS:
                self._heading_rad = conv.course_over_ground(*velocity)
        return OdometrySample(
            fix.time_s, (east, velocity[0], north, velocity[1]), self._heading_rad
        )


def datum_of(fix: conv.GeoFix) -> GeoPoint:
    """The datum a first fix gives (its altitude, or 0 without one).

    :param fix: a checked fix.
    """
    altitude = fix.altitude_m if math.isfinite(fix.altitude_m) else 0.0
    return GeoPoint(fix.latitude_deg, fix.longitude_deg, altitude)

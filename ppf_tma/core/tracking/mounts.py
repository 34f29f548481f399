"""Where a sensor sits on the ownship: the geometry that turns its bearings into the tracker's.

A :class:`SensorMount` is the sensor's place and axis in the ownship's body frame.  The core
keeps its own conventions here: lengths forward and to starboard, the axis clockwise from the
bow (nautical, like every angle of the core); the ROS convention (REP 103 body frame: x
forward, y to port, yaw counter-clockwise) is converted in
:func:`ppf_tma.interface.conversions.sensor_mount`.

The tracker (:func:`ppf_tma.core.tracking.scans.aligned`) uses a bearing's mount twice:

* the bearing is measured *from the sensor*, so the filter's observer is the sensor, not the
  ownship's reference point: :meth:`SensorMount.observer` moves the ownship state by the
  lever arm turned with the heading (and adds the lever arm's velocity in a turn);
* a ``RELATIVE`` bearing is relative to the sensor's axis: :meth:`SensorMount.true_bearing`
  adds the heading and the axis.

A towed array's conical bearings (issue 23) measure the angle from the array's axis:
:meth:`SensorMount.axis_heading` is that axis's true heading.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ppf_tma.core.arrays import FloatArray

MAX_LEVER_ARM_M = 1.0e5
"""Largest lever arm of a mount, m (a towed array streams a few kilometres behind)."""


@dataclass(frozen=True)
class SensorMount:
    """A sensor's place and axis on the ownship (body frame, nautical conventions).

    :param forward_m: metres forward of the ownship's reference point (negative: aft).
    :param starboard_m: metres to starboard (negative: to port).
    :param axis_rad: the sensor's axis, radians clockwise from the bow (0: looking ahead).
    :raises ValueError: for a non-finite value or a lever arm beyond
        :data:`MAX_LEVER_ARM_M`.
    """

    forward_m: float = 0.0
    starboard_m: float = 0.0
    axis_rad: float = 0.0

    def __post_init__(self) -> None:
        for name in ("forward_m", "starboard_m", "axis_rad"):
            value = getattr(self, name)
            if not isinstance(value, int | float) or not math.isfinite(value):
                raise ValueError(f"sensor mount {name} must be finite, got {value!r}")
        if math.hypot(self.forward_m, self.starboard_m) > MAX_LEVER_ARM_M:
            raise ValueError(
                f"sensor mount lever arm ({self.forward_m:g}, {self.starboard_m:g}) m is "
                f"longer than {MAX_LEVER_ARM_M:g} m"
            )

    @property
    def has_lever_arm(self) -> bool:
        """Whether the sensor sits away from the reference point."""
        return self.forward_m != 0.0 or self.starboard_m != 0.0

    def lever_arm(self, heading_rad: float) -> tuple[float, float]:
        """The sensor's offset from the reference point in the world, ``(east, north)``, m.

        :param heading_rad: the ownship heading, nautical.
        """
        s, c = math.sin(heading_rad), math.cos(heading_rad)
        # forward = (sin h, cos h), starboard = (cos h, -sin h) in (east, north)
        return (
            self.forward_m * s + self.starboard_m * c,
            self.forward_m * c - self.starboard_m * s,
        )

    def observer(
        self, ownship: FloatArray, heading_rad: float, heading_rate_rad_s: float = 0.0
    ) -> FloatArray:
        """The sensor's state ``[x, vx, y, vy]``: the ownship's moved by the lever arm, with
        the lever arm's velocity ``d/dt`` of :meth:`lever_arm` in a turn.

        :param ownship: the ownship state ``(4,)`` at the bearing's stamp.
        :param heading_rad: its heading, nautical.
        :param heading_rate_rad_s: its rate of turn, rad/s, clockwise positive.
        """
        if not self.has_lever_arm:
            return np.asarray(ownship, dtype=np.float64)
        east, north = self.lever_arm(heading_rad)
        s, c = math.sin(heading_rad), math.cos(heading_rad)
        rate = heading_rate_rad_s
        d_east = rate * (self.forward_m * c - self.starboard_m * s)
        d_north = rate * (-self.forward_m * s - self.starboard_m * c)
        x, vx, y, vy = (float(v) for v in ownship)
        return np.array([x + east, vx + d_east, y + north, vy + d_north])

    def axis_heading(self, heading_rad: float) -> float:
        """The true heading of the sensor's axis, radians (nautical, not wrapped).

        :param heading_rad: the ownship heading, nautical.
        """
        return heading_rad + self.axis_rad

    def true_bearing(self, relative_rad: float, heading_rad: float) -> float:
        """A bearing relative to the sensor's axis as a true bearing (not wrapped).

        :param relative_rad: clockwise from the sensor's axis, radians.
        :param heading_rad: the ownship heading, nautical.
        """
        return relative_rad + self.axis_heading(heading_rad)


AT_REFERENCE = SensorMount()
"""A sensor at the ownship's reference point, looking ahead (a bearing's frame without a
mount)."""

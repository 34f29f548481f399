"""A geodetic point (WGS84): the origin of a local ENU frame, and its parameter spelling.

The tracker and the sim work in a local ENU frame (x east, y north, metres, REP 103); a
``datum`` places that frame's origin on the earth.  This module only holds and checks the
numbers (pure Python, no geodesy): the conversions between latitude/longitude and the local
frame are :mod:`ppf_tma.interface.geodesy`'s, with a geodesy library.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

MAX_ALTITUDE_M = 1.0e5
"""Largest |altitude| of a datum, m."""
DATUM_FORM = "LAT, LON[, ALT]"
"""How a ``datum`` parameter is written: degrees north and east (WGS84), metres."""


@dataclass(frozen=True)
class GeoPoint:
    """A WGS84 point.

    :param latitude_deg: degrees north, in [-90, 90].
    :param longitude_deg: degrees east, in [-180, 180].
    :param altitude_m: metres above the ellipsoid.
    :raises ValueError: for a value that is not finite or out of range.
    """

    latitude_deg: float
    longitude_deg: float
    altitude_m: float = 0.0

    def __post_init__(self) -> None:
        for name, value, bound in (
            ("latitude", self.latitude_deg, 90.0),
            ("longitude", self.longitude_deg, 180.0),
            ("altitude", self.altitude_m, MAX_ALTITUDE_M),
        ):
            if not isinstance(value, int | float) or not math.isfinite(value):
                raise ValueError(f"{name} must be finite, got {value!r}")
            if abs(value) > bound:
                raise ValueError(f"{name} must be within +-{bound:g}, got {value!r}")

    @classmethod
    def parse(cls, text: str) -> GeoPoint | None:
        """A datum written ``LAT, LON`` or ``LAT, LON, ALT`` (commas or spaces), or None for
        an empty one.

        :param text: the parameter's value.
        :raises ValueError: naming the value and the form.
        """
        fields = [f for f in re.split(r"[,\s]+", str(text).strip()) if f]
        if not fields:
            return None
        try:
            numbers = [float(f) for f in fields]
            if len(numbers) not in (2, 3):
                raise ValueError(f"{len(numbers)} numbers")
            return cls(*numbers)
        except ValueError as exc:
            raise ValueError(
                f"datum {text!r} is not {DATUM_FORM} (degrees north and east, WGS84; metres): "
                f"{exc}"
            ) from None

    def spelled(self) -> str:
        """The parameter spelling of this point (:meth:`parse` reads it back)."""
        return f"{self.latitude_deg:.9f}, {self.longitude_deg:.9f}, {self.altitude_m:.3f}"

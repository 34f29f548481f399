"""WGS84 latitude/longitude to and from the tracker's local ENU frame, with pymap3d.

:class:`LocalFrame` is the tangent plane (east, north, up; REP 103's ENU) at a datum
(:class:`~ppf_tma.core.datum.GeoPoint`): ``pymap3d.geodetic2enu`` and ``enu2geodetic`` on
the WGS84 ellipsoid, not hand-written formulas.  The tracker is planar: it keeps east and
north and drops up (a point at sea level 10 km from the datum is 8 m below the plane); an
estimate goes back to the datum's altitude below its plane point (not to the plane itself,
which would move it 2 cm at 10 km, 10 cm at 20 km).  The plane's east and north are the
datum's: far from it they turn against the local ones (by the angle the distance subtends at
the earth's centre, 1.6 mrad at 10 km, 0.3 deg at 30 km), which is why a covariance stays in
the datum's ENU axes.
"""

from __future__ import annotations

from dataclasses import dataclass

import pymap3d  # type: ignore[import-untyped]

from ppf_tma.core.datum import GeoPoint

MAX_STEPS = 5
"""Most steps of :meth:`LocalFrame._up_at_datum_altitude`."""
ALTITUDE_TOLERANCE_M = 1e-4
"""Its altitude tolerance, m."""


@dataclass(frozen=True)
class LocalFrame:
    """The local ENU frame at a datum.

    :param datum: its origin.
    """

    datum: GeoPoint

    def enu(
        self, latitude_deg: float, longitude_deg: float, altitude_m: float
    ) -> tuple[float, float, float]:
        """East, north and up of a WGS84 point in this frame, m.

        :param latitude_deg: degrees north.
        :param longitude_deg: degrees east.
        :param altitude_m: metres above the ellipsoid.
        """
        d = self.datum
        east, north, up = pymap3d.geodetic2enu(
            latitude_deg, longitude_deg, altitude_m, d.latitude_deg, d.longitude_deg, d.altitude_m
        )
        return float(east), float(north), float(up)

    def geodetic(
        self, east_m: float, north_m: float, up_m: float | None = None
    ) -> tuple[float, float, float]:
        """Latitude, longitude (degrees) and altitude (m) of a point of this frame.

        :param east_m: east, m.
        :param north_m: north, m.
        :param up_m: up, m (None: the point at the datum's altitude below or above the plane's
            point, :meth:`_up_at_datum_altitude`).
        """
        d = self.datum
        if up_m is None:
            up_m = self._up_at_datum_altitude(east_m, north_m)
        lat, lon, alt = pymap3d.enu2geodetic(
            east_m, north_m, up_m, d.latitude_deg, d.longitude_deg, d.altitude_m
        )
        return float(lat), float(lon), float(alt)

    def _up_at_datum_altitude(self, east_m: float, north_m: float) -> float:
        """The up at which ``(east, north)`` is at the datum's altitude: pymap3d's up of the
        datum's altitude at the latitude and longitude of the point found so far, until the
        altitude is within 0.1 mm (at 10 km from the datum: 7.9 m, then 2e-5 m: one step; at
        100 km: 785 m, 0.19 m, 5e-5 m: two)."""
        d = self.datum
        up = 0.0
        for _ in range(MAX_STEPS):
            lat, lon, alt = pymap3d.enu2geodetic(
                east_m, north_m, up, d.latitude_deg, d.longitude_deg, d.altitude_m
            )
            if abs(float(alt) - d.altitude_m) < ALTITUDE_TOLERANCE_M:
                break
            _, _, up_new = pymap3d.geodetic2enu(
                lat, lon, d.altitude_m, d.latitude_deg, d.longitude_deg, d.altitude_m
            )
            up = float(up_new)
        return up

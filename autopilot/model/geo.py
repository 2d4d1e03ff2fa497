"""Local tangent-plane <-> geodetic conversion about a home point (design.md §6.2).

Flat-earth (equirectangular) projection on the WGS-84 equatorial radius, exact to well under
a millimetre over the few hundred metres a SITL flight covers. Local positions are NED here
because MAVLink's global messages pair with LOCAL_POSITION_NED; convert to the paper's W
frame with :func:`autopilot.model.frames.w_from_ned`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["Home", "EARTH_RADIUS_M"]

EARTH_RADIUS_M = 6378137.0


@dataclass(frozen=True)
class Home:
    """The local origin: latitude, longitude [deg] and altitude AMSL [m]."""

    lat_deg: float
    lon_deg: float
    alt_m: float

    def to_global(self, north_m: float, east_m: float, down_m: float) -> tuple[float, float, float]:
        """Local NED [m] -> (lat [deg], lon [deg], alt AMSL [m])."""
        lat = self.lat_deg + math.degrees(north_m / EARTH_RADIUS_M)
        lon = self.lon_deg + math.degrees(east_m / (EARTH_RADIUS_M * math.cos(math.radians(self.lat_deg))))
        return lat, lon, self.alt_m - down_m

    def to_local(self, lat_deg: float, lon_deg: float, alt_m: float) -> tuple[float, float, float]:
        """(lat [deg], lon [deg], alt AMSL [m]) -> local NED [m]."""
        north = math.radians(lat_deg - self.lat_deg) * EARTH_RADIUS_M
        east = math.radians(lon_deg - self.lon_deg) * EARTH_RADIUS_M * math.cos(math.radians(self.lat_deg))
        return north, east, self.alt_m - alt_m

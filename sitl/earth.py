"""The simulator's one earth: the plant's flat north/east/down mapped onto the WGS-84 ellipsoid, curvature included.

The plants integrate in a flat NED plane about the start point (no Coriolis, no transport rate: fine for a small
aircraft). Turning that plane into latitude, longitude and height with a tangent plane (``companion.geo.LocalFrame``)
would put a point ``d`` metres away ``d^2 / 2R`` metres higher than the plant's altitude (156 m after 45 km), so the
GPS and the truth would disagree and every long flight would fail its altitude. :class:`LocalLevelFrame` maps the
plane as curvilinear coordinates instead: north is distance along the meridian, east along the parallel, down is
height, all at the aircraft's height:

    lat = lat0 + n / (M_mean + h),   lon = lon0 + e / ((N(lat) + h) cos lat),   h = h0 - d

with ``M`` and ``N`` the meridian and prime-vertical radii of curvature (seed 1, eqs. 3.6-3.7) and ``M_mean`` the
mean of ``M`` between ``lat0`` and ``lat`` (Simpson's rule, so that ``n`` is the meridian arc at height ``h``, to
well under a millimetre over 100 km; a constant ``M`` would be 8 m off there). The height
is exactly the plant's (``h0 - d``), at any distance. Every geodetic output of the simulator (GPS, the FC's
GLOBAL_POSITION_INT, the truth's latitude and longitude) goes through this one mapping.

It keeps :class:`~companion.geo.LocalFrame`'s interface (``lat_deg``, ``lon_deg``, ``alt_m``, ``to_geodetic``,
``to_ned``), so the flight controller's encoders take it unchanged.
"""

from __future__ import annotations

import math

from companion.geo import WGS84_A_M, WGS84_E2, LocalFrame, Vec3

_ITERATIONS = 3  # lat = lat0 + n / (M_mean(lat) + h) contracts by ~1e-4 a step: converged to 1e-13 in two


def meridian_radius_m(lat_rad: float) -> float:
    """M: the radius of curvature of the meridian, a (1 - e^2) / (1 - e^2 sin^2 lat)^(3/2)."""
    s = math.sin(lat_rad)
    return WGS84_A_M * (1.0 - WGS84_E2) / math.pow(1.0 - WGS84_E2 * s * s, 1.5)


def prime_vertical_radius_m(lat_rad: float) -> float:
    """N: the radius of curvature in the prime vertical, a / sqrt(1 - e^2 sin^2 lat)."""
    s = math.sin(lat_rad)
    return WGS84_A_M / math.sqrt(1.0 - WGS84_E2 * s * s)


def mean_meridian_radius_m(lat0_rad: float, lat_rad: float) -> float:
    """The mean of M over [lat0, lat] (Simpson's rule): the meridian arc is (M_mean + h) (lat - lat0)."""
    return (meridian_radius_m(lat0_rad) + 4.0 * meridian_radius_m(0.5 * (lat0_rad + lat_rad))
            + meridian_radius_m(lat_rad)) / 6.0


def _wrap_deg(lon_deg: float) -> float:
    return (lon_deg + 180.0) % 360.0 - 180.0


class LocalLevelFrame(LocalFrame):
    """Curvilinear local-level coordinates about a geodetic origin: see the module's docstring."""

    __slots__ = ()

    def to_geodetic(self, north_m: float, east_m: float, down_m: float) -> Vec3:
        h = self.alt_m - down_m
        lat0 = math.radians(self.lat_deg)
        lat = lat0 + north_m / (meridian_radius_m(lat0) + h)
        for _ in range(_ITERATIONS):
            lat = lat0 + north_m / (mean_meridian_radius_m(lat0, lat) + h)
        lon = math.radians(self.lon_deg) + east_m / ((prime_vertical_radius_m(lat) + h) * math.cos(lat))
        return (math.degrees(lat), _wrap_deg(math.degrees(lon)), h)

    def to_ned(self, lat_deg: float, lon_deg: float, alt_m: float) -> Vec3:
        """The inverse of :meth:`to_geodetic`."""
        lat0, lat = math.radians(self.lat_deg), math.radians(lat_deg)
        north = (lat - lat0) * (mean_meridian_radius_m(lat0, lat) + alt_m)
        dlon = math.radians(_wrap_deg(lon_deg - self.lon_deg))
        east = dlon * (prime_vertical_radius_m(lat) + alt_m) * math.cos(lat)
        return (north, east, self.alt_m - alt_m)

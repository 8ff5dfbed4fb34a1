"""The local frame's origin from seed 1's quality-gated GPS averaging.

A fix counts when it is 3D, its HDOP is below ``max_hdop`` and it has at least ``min_satellites`` (seed 1: HDOP < 2,
more than 6 satellites); fixes without HDOP or satellite count do not count. The origin is the mean of the first
``n_fixes`` that count (latitude, longitude, AMSL height, and the geoid separation N = ellipsoid - AMSL when the
receiver reports it; 0 otherwise, as in the pass-through).
"""

from __future__ import annotations

from dataclasses import dataclass

from companion.geo import LocalFrame
from companion.types import GpsFix, HeightDatum, NavOrigin


@dataclass(frozen=True, slots=True)
class Origin:
    """The averaged origin, its local frame (on the ellipsoid) and the geoid separation used."""

    origin: NavOrigin
    frame: LocalFrame
    geoid_sep_m: float


class OriginAverager:
    def __init__(self, n_fixes: int, max_hdop: float, min_satellites: int) -> None:
        self.n_fixes, self.max_hdop, self.min_satellites = n_fixes, max_hdop, min_satellites
        self.reset()

    def reset(self) -> None:
        self._sum = [0.0, 0.0, 0.0, 0.0]
        self._count = 0
        self.result: Origin | None = None

    def good(self, fix: GpsFix) -> bool:
        return (fix.has_3d_fix and fix.hdop is not None and fix.hdop < self.max_hdop
                and fix.satellites is not None and fix.satellites >= self.min_satellites)

    @property
    def count(self) -> int:
        return self._count

    def add(self, fix: GpsFix) -> Origin | None:
        """Take a fix; the origin once ``n_fixes`` good ones have come in (then it stays fixed)."""
        if self.result is not None or not self.good(fix):
            return self.result
        sep = 0.0 if fix.alt_ellipsoid_m is None else fix.alt_ellipsoid_m - fix.alt_msl_m
        for i, v in enumerate((fix.lat_deg, fix.lon_deg, fix.alt_msl_m, sep)):
            self._sum[i] += v
        self._count += 1
        if self._count >= self.n_fixes:
            lat, lon, alt, sep = (v / self._count for v in self._sum)
            self.result = Origin(NavOrigin(lat, lon, alt, HeightDatum.AMSL), LocalFrame(lat, lon, alt + sep), sep)
        return self.result

"""The pass-through estimate: the newest GPS fix and the flight controller's own attitude, *not* a fused filter.

It exists so the loop can close before the INS EKF lands; every NavState it makes says ``source="passthrough"``.
The vertical velocity is the finite difference of successive GPS altitudes (seed 1, eq. 3.13; valid at near
constant climb rate), the horizontal one is the receiver's ground speed and course.

Origin and datums: the origin is the first 3D fix, its height AMSL (``NavOrigin.datum`` is AMSL). The local NED
frame (:class:`companion.geo.LocalFrame`) lives on the WGS-84 ellipsoid, so heights going into it are converted to
ellipsoidal ones with the fix's own geoid separation ``N = alt_ellipsoid - alt_msl``; a receiver that does not
report ``alt_ellipsoid`` gives N = 0 (the AMSL height is used as if ellipsoidal: the local frame's north/east then
scale by (R + h) / (R + h + N), a relative error below 2e-5 for |N| < 110 m).

Airspeed: the calibrated airspeed is taken from healthy, non-synthetic AirData no older than its own freshness limit.
The true airspeed is passed through when the source reports it; nobody computes it yet (TAS = CAS sqrt(rho0/rho)
needs the outside air temperature; SCALED_PRESSURE gives the baro chip's own temperature; the INS filter's
air-data model will), so ``airspeed_tas_mps`` is None with ArduPlane today.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from companion.geo import LocalFrame
from companion.types import (
    EMPTY_DIAGNOSTICS,
    AirData,
    FcAttitude,
    GpsFix,
    HeightDatum,
    NavOrigin,
    NavState,
    Sample,
)

SOURCE = "passthrough"
MAX_DIFF_INTERVAL_US = 2_000_000


def geoid_separation_m(fix: GpsFix) -> float:
    """N = ellipsoidal height - AMSL height, from the fix; 0 when the receiver does not say."""
    return 0.0 if fix.alt_ellipsoid_m is None else fix.alt_ellipsoid_m - fix.alt_msl_m


class PassThroughEstimator:
    clock_sample = FcAttitude

    def __init__(self, max_gps_age_s: float = 2.0, max_attitude_age_s: float = 0.5,
                 max_airspeed_age_s: float = 2.0) -> None:
        self._max_gps_age_us = int(max_gps_age_s * 1e6)
        self._max_att_age_us = int(max_attitude_age_s * 1e6)
        self._max_air_age_us = int(max_airspeed_age_s * 1e6)
        self.reset()

    def reset(self) -> None:
        self._origin: NavOrigin | None = None
        self._frame: LocalFrame | None = None
        self._gps: GpsFix | None = None
        self._att: FcAttitude | None = None
        self._air: AirData | None = None
        self._vel_d_mps = 0.0

    def update(self, sample: Sample) -> None:
        if isinstance(sample, GpsFix):
            self._on_gps(sample)
        elif isinstance(sample, FcAttitude):
            self._att = sample
        elif isinstance(sample, AirData) and sample.healthy and not sample.synthetic:
            self._air = sample

    def _on_gps(self, fix: GpsFix) -> None:
        if not fix.has_3d_fix or fix.instance != 0:
            return
        prev = self._gps
        if prev is not None and fix.time_us <= prev.time_us:
            return  # the same fix sent again, or an older one
        if self._origin is None:
            self._origin = NavOrigin(fix.lat_deg, fix.lon_deg, fix.alt_msl_m, HeightDatum.AMSL)
            self._frame = LocalFrame(fix.lat_deg, fix.lon_deg, fix.alt_msl_m + geoid_separation_m(fix))
        if prev is not None and fix.time_us - prev.time_us <= MAX_DIFF_INTERVAL_US:
            self._vel_d_mps = -(fix.alt_msl_m - prev.alt_msl_m) / ((fix.time_us - prev.time_us) * 1e-6)
        self._gps = fix

    def estimate(self, time_us: int) -> NavState | None:
        gps, att, origin, frame = self._gps, self._att, self._origin, self._frame
        if gps is None or att is None or origin is None or frame is None:
            return None
        speed = gps.ground_speed_mps or 0.0
        course = gps.course_rad if gps.course_rad is not None else att.yaw_rad
        air = self._air
        fresh_air = air if air is not None and time_us - air.time_us <= self._max_air_age_us else None
        healthy = (
            time_us - gps.time_us <= self._max_gps_age_us and time_us - att.time_us <= self._max_att_age_us
        )
        return NavState(
            time_us=time_us,
            lat_deg=gps.lat_deg,
            lon_deg=gps.lon_deg,
            alt_msl_m=gps.alt_msl_m,
            pos_ned_m=frame.to_ned(gps.lat_deg, gps.lon_deg, gps.alt_msl_m + geoid_separation_m(gps)),
            vel_ned_mps=(speed * math.cos(course), speed * math.sin(course), self._vel_d_mps),
            roll_rad=att.roll_rad,
            pitch_rad=att.pitch_rad,
            yaw_rad=att.yaw_rad,
            airspeed_cas_mps=None if fresh_air is None else fresh_air.cas_mps,
            airspeed_tas_mps=None if fresh_air is None else fresh_air.tas_mps,
            source=SOURCE,
            healthy=healthy,
            origin=origin,
        )

    def settle(self) -> None:
        pass  # nothing is left for later

    def diagnostics(self) -> Mapping[str, float]:
        return EMPTY_DIAGNOSTICS

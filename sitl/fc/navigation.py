"""The autopilot's own navigation: what it flies when nobody commands an axis (its modes, and GUIDED's lapse).

Lateral: an orbit round a centre (Beard & McLain 2012, eq. 10.11: course to a circle, clockwise) in the orbit modes,
a heading hold otherwise. Longitudinal: pitch and throttle about the configured trim from the altitude, climb-rate
and airspeed errors.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from companion.geo import wrap_pi
from sitl.atmosphere import G0_MPS2
from sitl.fc.profile import FcProfile
from sitl.plant import Truth


@dataclass(frozen=True, slots=True)
class NavTarget:
    heading_rad: float
    alt_msl_m: float
    airspeed_mps: float


def orbit_roll(truth: Truth, center_ne_m: tuple[float, float], radius_m: float, course_gain: float) -> float:
    dn, de = truth.north_m - center_ne_m[0], truth.east_m - center_ne_m[1]
    dist = math.hypot(dn, de)
    bearing = math.atan2(de, dn)
    course_t = bearing + math.pi / 2 + math.atan(2.0 * (dist - radius_m) / radius_m)
    ff = math.atan(truth.airspeed_tas_mps**2 / (G0_MPS2 * radius_m))
    return ff * min(1.0, radius_m / max(dist, 1.0)) + course_gain * wrap_pi(course_t - truth.course_air_rad)


def heading_roll(truth: Truth, heading_rad: float, gain: float) -> float:
    return gain * wrap_pi(heading_rad - truth.yaw_rad)


def own_demands(p: FcProfile, mode: str, truth: Truth, target: NavTarget, orbit_center: tuple[float, float] | None,
                trim_pitch_rad: float, trim_throttle: float) -> tuple[float, float, float]:
    """(roll, pitch, throttle) from the autopilot's own controllers in this mode."""
    nav = p.nav
    if mode in p.orbit_modes and orbit_center is not None:
        roll = orbit_roll(truth, orbit_center, nav.loiter_radius_m, nav.course_gain)
    else:
        roll = heading_roll(truth, target.heading_rad, nav.heading_gain)
    roll = max(-nav.bank_max_rad, min(nav.bank_max_rad, roll))
    climb = -truth.vel_ned_mps[2]
    pitch = trim_pitch_rad + nav.alt_to_pitch * (target.alt_msl_m - truth.alt_msl_m) - nav.climb_to_pitch * climb
    pitch = max(p.pitch_min_rad, min(p.pitch_max_rad, pitch))
    throttle = (trim_throttle + nav.speed_to_throttle * (target.airspeed_mps - truth.airspeed_tas_mps)
                + nav.alt_to_throttle * (target.alt_msl_m - truth.alt_msl_m))
    return roll, pitch, max(0.0, min(1.0, throttle))

"""The autopilot's own navigation: what it flies when nobody commands an axis (its modes, and GUIDED's lapse).

Lateral: an orbit round a centre (Beard & McLain 2012, eq. 10.11: course to a circle, clockwise or not) in the orbit
modes, a heading hold otherwise. Longitudinal: pitch and throttle about the configured trim from the altitude,
climb-rate and airspeed errors.

:class:`MissionNavigator` flies AUTO (the uploaded mission: an L1 path follower between waypoints, Park, Deyst & How
2004 as ArduPilot's AP_L1_Control has it: L1 = damping x period x V / pi, lateral acceleration 2 V^2 sin(eta) / L1,
bank = atan(a / g); a waypoint is reached inside its acceptance radius or once passed; NAV_LOITER_UNLIM / TURNS /
TIME circle their point; NAV_RETURN_TO_LAUNCH and the end of the mission switch to RTL on ArduPlane, PX4 holds round
the last point; ``loop`` starts the mission again) and RTL (home, then a loiter round it at the altitude RTL was
entered at).

Height and speed on a mission, as ArduPlane does: the altitude target ramps linearly along a leg from the previous
waypoint's altitude (the aircraft's own on a leg that starts where it is) to the next one's by the share of the leg
flown (``set_offset_altitude_location``), unless it climbs from less than 20 m above home (then a step:
``setup_glide_slope``; the rule is :func:`companion.guidance.follow.ramps`, the companion's too); a
``DO_CHANGE_SPEED`` with speed type 0 (airspeed) and a speed > 0 sets the airspeed held from the next item on, -2
the cruise airspeed again (other types and values change nothing); it lasts until the next change or a mode change
(MAVLink: "persists until it is overridden or there is a mode change").
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from companion.geo import wrap_pi
from companion.guidance.follow import ramps
from sitl.atmosphere import G0_MPS2
from sitl.fc.mission import MissionItem, MissionProtocol
from sitl.fc.profile import FcProfile
from sitl.plant import Truth

AUTO_MODES = frozenset({"AUTO", "AUTO.MISSION"})
POSITIONED = frozenset({mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_CMD_NAV_LOITER_UNLIM,
                        mavlink.MAV_CMD_NAV_LOITER_TURNS, mavlink.MAV_CMD_NAV_LOITER_TIME})
RTL_MODES = frozenset({"RTL", "AUTO.RTL"})
NAV_LAST = 95  # MAV_CMD_NAV_LAST: commands above it are DO_* and CONDITION_* (no place to fly to)


@dataclass(frozen=True, slots=True)
class NavTarget:
    heading_rad: float
    alt_msl_m: float
    airspeed_mps: float


def orbit_roll(truth: Truth, center_ne_m: tuple[float, float], radius_m: float, course_gain: float,
               clockwise: bool = True) -> float:
    dn, de = truth.north_m - center_ne_m[0], truth.east_m - center_ne_m[1]
    dist = math.hypot(dn, de)
    bearing = math.atan2(de, dn)
    sign = 1.0 if clockwise else -1.0
    course_t = bearing + sign * (math.pi / 2 + math.atan(2.0 * (dist - radius_m) / radius_m))
    ff = sign * math.atan(truth.airspeed_tas_mps**2 / (G0_MPS2 * radius_m))
    return ff * min(1.0, radius_m / max(dist, 1.0)) + course_gain * wrap_pi(course_t - truth.course_air_rad)


def heading_roll(truth: Truth, heading_rad: float, gain: float) -> float:
    return gain * wrap_pi(heading_rad - truth.yaw_rad)


def own_demands(p: FcProfile, mode: str, truth: Truth, target: NavTarget, orbit_center: tuple[float, float] | None,
                trim_pitch_rad: float, trim_throttle: float) -> tuple[float, float, float]:
    """(roll, pitch, throttle) from the autopilot's own controllers in this mode."""
    nav = p.nav
    if mode in p.orbit_modes and orbit_center is not None:
        roll = orbit_roll(truth, orbit_center, nav.loiter_radius_m, nav.course_gain, nav.loiter_clockwise)
    else:
        roll = heading_roll(truth, target.heading_rad, nav.heading_gain)
    roll = max(-nav.bank_max_rad, min(nav.bank_max_rad, roll))
    climb = -truth.vel_ned_mps[2]
    pitch = trim_pitch_rad + nav.alt_to_pitch * (target.alt_msl_m - truth.alt_msl_m) - nav.climb_to_pitch * climb
    pitch = max(p.pitch_min_rad, min(p.pitch_max_rad, pitch))
    throttle = (trim_throttle + nav.speed_to_throttle * (target.airspeed_mps - truth.airspeed_tas_mps)
                + nav.alt_to_throttle * (target.alt_msl_m - truth.alt_msl_m))
    return roll, pitch, max(0.0, min(1.0, throttle))


def l1_roll(pos_ne_m: tuple[float, float], vel_ne_mps: tuple[float, float], a_ne_m: tuple[float, float],
            b_ne_m: tuple[float, float], period_s: float, damping: float) -> float:
    """The L1 follower's bank for the leg a -> b: the L1 point on the leg (or its line ahead), eta the angle from
    the ground velocity to it, a = 2 V^2 sin(eta) / L1 with L1 = damping period V / pi; bank = atan(a / g)."""
    v = max(math.hypot(*vel_ne_mps), 1.0)
    l1 = damping * period_s * v / math.pi
    abn, abe = b_ne_m[0] - a_ne_m[0], b_ne_m[1] - a_ne_m[1]
    length = math.hypot(abn, abe)
    if length < 1e-3:
        tn, te = b_ne_m
    else:
        un, ue = abn / length, abe / length
        pn, pe = pos_ne_m[0] - a_ne_m[0], pos_ne_m[1] - a_ne_m[1]
        along = pn * un + pe * ue
        xtrack = pe * un - pn * ue  # > 0: right of the leg, seen along it
        ahead = math.sqrt(max(l1 * l1 - xtrack * xtrack, 0.0))
        s_l1 = along + ahead
        tn, te = a_ne_m[0] + un * s_l1, a_ne_m[1] + ue * s_l1
    dn, de = tn - pos_ne_m[0], te - pos_ne_m[1]
    eta = wrap_pi(math.atan2(de, dn) - math.atan2(vel_ne_mps[1], vel_ne_mps[0]))
    eta = max(-math.pi / 2, min(math.pi / 2, eta))
    accel = 2.0 * v * v * math.sin(eta) / l1
    return math.atan(accel / G0_MPS2)


@dataclass(frozen=True, slots=True)
class NavCommand:
    """What the navigator asks this loop: a bank, the height and speed to hold, and maybe a mode to switch to."""

    roll_rad: float
    alt_msl_m: float
    airspeed_mps: float
    mode: str | None = None


@dataclass(frozen=True, slots=True)
class L1Tuning:
    period_s: float = 17.0  # NAVL1_PERIOD
    damping: float = 0.75  # NAVL1_DAMPING
    wp_radius_m: float = 90.0  # WP_RADIUS


class MissionNavigator:
    """AUTO and RTL flown by the autopilot itself, on the mission in ``mission`` (positions through ``to_ne``)."""

    def __init__(self, p: FcProfile, mission: MissionProtocol, to_ne: Callable[[float, float], tuple[float, float]],
                 tuning: L1Tuning | None = None, *, loop: bool = False) -> None:
        self.p = p
        self.mission = mission
        self.to_ne = to_ne
        self.tuning = tuning or L1Tuning()
        self.loop = loop
        self._leg_start: tuple[float, float] | None = None
        self._leg_seq = -1
        self._loiter_since_s: float | None = None
        self._swept_rad = 0.0
        self._last_bearing: float | None = None
        self._rtl_alt_m: float | None = None
        self._leg_start_alt_m = 0.0
        self._leg_ramp = False
        self._speed_mps: float | None = None  # DO_CHANGE_SPEED's; None: the cruise airspeed
        self._hold: tuple[float, float, float] | None = None  # PX4 at the end: round the last point
        self.reached: list[tuple[float, int]] = []  # (time, seq) of every item done

    def _alt(self, it: MissionItem) -> float:
        if it.frame in (mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT):
            return self.mission.home.z + it.z
        return it.z

    def step(self, mode: str, truth: Truth, t: float) -> NavCommand | None:
        """The command in AUTO or RTL; None in any other mode."""
        if mode not in AUTO_MODES:
            self._speed_mps = None  # a mode change ends a speed change
        if mode not in RTL_MODES:
            self._rtl_alt_m = None
        if mode in RTL_MODES:
            return self._rtl(truth)
        if mode not in AUTO_MODES:
            self._leg_seq = -1
            self._hold = None
            return None
        if self._hold is not None:
            return self._orbit(truth, self._hold[:2], self.p.nav.loiter_radius_m, True, self._hold[2])
        items = self.mission.items
        seq = self.mission.current
        if not self.mission.mission_items or not 0 <= seq < len(items):
            return self._rtl(truth) if self.p.autopilot_type == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA else None
        if seq != self._leg_seq:  # a new item: the leg starts where the last one ended (or here)
            prev = next((items[k] for k in range(seq - 1, self.mission.offset - 1, -1)
                         if items[k].command in POSITIONED), None)  # the last navigation item before it
            if prev is not None and self._leg_seq >= 0:
                self._leg_start, self._leg_start_alt_m = self.to_ne(prev.lat_deg, prev.lon_deg), self._alt(prev)
            else:
                self._leg_start, self._leg_start_alt_m = (truth.north_m, truth.east_m), truth.alt_msl_m
            self._leg_ramp = ramps(self._leg_start_alt_m, self._alt(items[seq]), truth.alt_msl_m, self.mission.home.z)
            self._leg_seq = seq
            self._loiter_since_s = None
            self._swept_rad = 0.0
            self._last_bearing = None
        it = items[seq]
        cmd = it.command
        if cmd == mavlink.MAV_CMD_DO_CHANGE_SPEED:  # not a place to fly to: done at once, then the next item
            kind, speed = it.params[0], it.params[1]
            if kind == mavlink.SPEED_TYPE_AIRSPEED and (speed > 0 or speed == -2):
                self._speed_mps = speed if speed > 0 else None
            self._done(t, seq)
            if self.mission.advance():
                return self.step(mode, truth, t)
            target, alt = self._last_point(items, seq, truth)  # the mission's end: its last place, not 0/0
            return self._next(truth, t, seq, target, alt, already=True)
        target = self.to_ne(it.lat_deg, it.lon_deg)
        alt = self._alt(it)
        if cmd == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            self._done(t, seq)
            rtl = next((m for m in RTL_MODES if m in self.p.modes), None)
            return NavCommand(0.0, truth.alt_msl_m, self.p.cruise_airspeed_mps, rtl)
        if cmd == mavlink.MAV_CMD_NAV_WAYPOINT:
            assert self._leg_start is not None
            pos = (truth.north_m, truth.east_m)
            dist = math.hypot(target[0] - pos[0], target[1] - pos[1])
            ln, le = target[0] - self._leg_start[0], target[1] - self._leg_start[1]
            passed = (ln * (pos[0] - target[0]) + le * (pos[1] - target[1])) > 0.0 and math.hypot(ln, le) > 1.0
            if dist <= max(self.tuning.wp_radius_m, 1.0) or passed:
                return self._next(truth, t, seq, target, alt)
            vel = (truth.vel_ned_mps[0], truth.vel_ned_mps[1])
            roll = l1_roll(pos, vel, self._leg_start, target, self.tuning.period_s, self.tuning.damping)
            length = math.hypot(ln, le)
            share = 1.0 if length < 1.0 or not self._leg_ramp else min(max(
                (ln * (pos[0] - self._leg_start[0]) + le * (pos[1] - self._leg_start[1])) / length**2, 0.0), 1.0)
            return NavCommand(roll, self._leg_start_alt_m + (alt - self._leg_start_alt_m) * share, self._airspeed())
        if cmd in (mavlink.MAV_CMD_NAV_LOITER_UNLIM, mavlink.MAV_CMD_NAV_LOITER_TURNS, mavlink.MAV_CMD_NAV_LOITER_TIME):
            radius_param = it.params[2]  # param3 of all three: the radius, < 0 counter-clockwise
            radius = abs(radius_param) or self.p.nav.loiter_radius_m
            clockwise = radius_param >= 0.0
            dn, de = truth.north_m - target[0], truth.east_m - target[1]
            if self._loiter_since_s is None and math.hypot(dn, de) <= radius + 20.0:
                self._loiter_since_s = t
            if self._loiter_since_s is not None:
                bearing = math.atan2(de, dn)
                if self._last_bearing is not None:
                    self._swept_rad += abs(wrap_pi(bearing - self._last_bearing))
                self._last_bearing = bearing
                done = ((cmd == mavlink.MAV_CMD_NAV_LOITER_TURNS and self._swept_rad >= 2 * math.pi * it.params[0])
                        or (cmd == mavlink.MAV_CMD_NAV_LOITER_TIME and t - self._loiter_since_s >= it.params[0]))
                if done:
                    return self._next(truth, t, seq, target, alt)
            return self._orbit(truth, target, radius, clockwise, alt)
        self._done(t, seq)  # a command the emulator does not fly (DO_*, take-off, land): passed over
        if cmd > NAV_LAST:  # DO_* / CONDITION_*: its lat/lon/alt are no position; the end holds at the last one
            target, alt = self._last_point(items, seq, truth)
        return self._next(truth, t, seq, target, alt, already=True)

    def _last_point(self, items: list[MissionItem], seq: int, truth: Truth) -> tuple[tuple[float, float], float]:
        """The last positioned item at or before ``seq`` (north-east, altitude AMSL), else where the aircraft is."""
        prev = next((items[k] for k in range(seq, self.mission.offset - 1, -1) if items[k].command in POSITIONED),
                    None)
        if prev is None:
            return (truth.north_m, truth.east_m), truth.alt_msl_m
        return self.to_ne(prev.lat_deg, prev.lon_deg), self._alt(prev)

    def _airspeed(self) -> float:
        return self._speed_mps if self._speed_mps is not None else self.p.cruise_airspeed_mps

    def _done(self, t: float, seq: int) -> None:
        self.reached.append((t, seq))

    def _next(self, truth: Truth, t: float, seq: int, target: tuple[float, float], alt: float, *,
              already: bool = False) -> NavCommand:
        if not already:
            self._done(t, seq)
        if self.mission.advance():
            return NavCommand(0.0, alt, self._airspeed())
        if self.loop:
            self.mission.set_current(self.mission.offset)
            return NavCommand(0.0, alt, self._airspeed())
        if self.p.autopilot_type == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA:  # ArduPlane: mission end -> RTL
            rtl = next((m for m in RTL_MODES if m in self.p.modes), None)
            return NavCommand(0.0, truth.alt_msl_m, self.p.cruise_airspeed_mps, rtl)
        self._hold = (target[0], target[1], alt)  # PX4: holds round the last point
        return self._orbit(truth, target, self.p.nav.loiter_radius_m, True, alt)

    def _orbit(self, truth: Truth, center: tuple[float, float], radius: float, clockwise: bool,
               alt: float) -> NavCommand:
        roll = orbit_roll(truth, center, radius, self.p.nav.course_gain, clockwise)
        return NavCommand(roll, alt, self._airspeed())

    def _rtl(self, truth: Truth) -> NavCommand:
        if self._rtl_alt_m is None:
            self._rtl_alt_m = truth.alt_msl_m  # ALT_HOLD_RTL -1: the altitude RTL was entered at
        home = self.mission.home
        center = self.to_ne(home.lat_deg, home.lon_deg)
        return self._orbit(truth, center, self.p.nav.loiter_radius_m, self.p.nav.loiter_clockwise, self._rtl_alt_m)

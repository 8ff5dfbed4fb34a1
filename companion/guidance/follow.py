"""Fly a mission: :class:`MissionGuidance`, the :class:`~companion.guidance.Guidance` that follows the mission's
items with NPFG (:mod:`companion.guidance.lateral`) and TECS (:mod:`companion.guidance.energy`).

- The mission arrives as a :class:`~companion.types.MissionUpdate` (the mission client's download, or a file): a new
  mission keeps the item being flown when the same ``seq`` exists in it, else starts at its first item. A
  :class:`~companion.types.MissionCurrent` (the flight controller or a ground station changed the current item)
  jumps to that item, flying to it from where the aircraft is. Right after guidance moves on by itself the flight
  controller still reports the item just left until it is told (the shell sends our ``mission_seq``): that stale
  report is ignored until the flight controller reports the new item, or for ``STALE_CURRENT_S``.
- Legs: from the previous waypoint to the current one (the first leg, and any leg after a jump, an engagement, a
  loiter or a new mission, from where the aircraft is). A waypoint is passed when the aircraft is within the switch
  distance of it, or beyond the line through it square to the leg. The switch distance anticipates the turn onto the
  next leg: ``R tan(turn / 2)`` with ``R = V^2 / (g tan(bank_max))``, the turn angle limited to 120 deg, at least the
  item's acceptance radius (else ``[guidance] acceptance_radius_m``).
- Loiters: a circle about the item (its radius and direction, else ``loiter_radius_m`` clockwise; never tighter than
  1.25 turn radii at the target airspeed and bank limit, which the aircraft could not hold); turns are counted
  by the angle swept about the centre and time by the estimate's clock, both from the moment the aircraft is within
  ``loiter_capture_m`` of the circle. Unlimited loiters never end (a MissionCurrent moves on).
- Return to launch: to home at home + ``rtl_alt_rel_m``, then a loiter there. After the last item: a loiter about
  the last waypoint at its altitude. ``mission_seq`` stays the last item flown.
- Altitude: the item's (AMSL, or relative to the mission's home). On a leg the target is not a step: it ramps
  linearly from the altitude the leg starts at (the previous waypoint's; the aircraft's own when the leg starts where
  the aircraft is) to the waypoint's, by the fraction of the leg flown along track, as ArduPlane does
  (``set_offset_altitude_location``; PX4 likewise), except, as ArduPlane, a climb that starts less than
  ``RAMP_MIN_HEIGHT_M`` above home (or with no home known... then it ramps): that one is a step, so the aircraft
  climbs away from the ground at once (``setup_glide_slope``: "prevent situations where we try to slowly gain height
  at low altitudes"). A descent always ramps. Its rate is fed forward to TECS (``[tecs] height_rate_ff``). The
  ramp only moves the target: TECS' climb and sink limits (``climb_max_mps``, ``sink_max_mps``) still bound what is
  demanded of a steep leg. Loiters hold the item's altitude.
- Airspeed: the item's (a ``DO_CHANGE_SPEED`` before it in the mission, :mod:`companion.mavlink.mission_items`),
  else ``[guidance] airspeed_mps``; never outside ``airspeed_min_mps`` .. ``airspeed_max_mps`` (``companion mission
  check`` calls a mission that asks for more a problem). It is the TECS target from that item on, the final loiter
  keeping the last item's.
- Positions: the items in the estimate's local frame about its origin (recomputed when the origin changes).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from companion.config import GuidanceConfig, NpfgConfig, TecsConfig
from companion.geo import LocalFrame, wrap_pi
from companion.guidance.energy import Tecs
from companion.guidance.lateral import Circle, Line, Npfg, Path, turn_radius_m
from companion.guidance.mission import AltFrame, Mission, MissionCommand, MissionItem
from companion.types import (
    AttitudeSetpoint,
    GuidanceOutput,
    MissionCurrent,
    MissionUpdate,
    NavOrigin,
    NavState,
    Sample,
)

Vec2 = tuple[float, float]
STALE_CURRENT_S = 5.0
MAX_TURN_RAD = math.radians(120.0)
MIN_SPEED_MPS = 3.0
RAMP_MIN_HEIGHT_M = 20.0  # ArduPlane: a climb starting lower than this above home is a step, not a ramp
MIN_LOITER_TURN_RADII = 1.25  # a loiter circle tighter than this many turn radii is flown at this radius
LOITERS = (MissionCommand.LOITER_UNLIMITED, MissionCommand.LOITER_TURNS, MissionCommand.LOITER_TIME)


@dataclass(frozen=True, slots=True)
class _Target:
    """What the current item asks for: a path, an altitude, and whether the aircraft is on a loiter circle."""

    path: Path
    alt_msl_m: float
    wp_ne_m: Vec2
    airspeed_mps: float
    alt_rate_mps: float = 0.0  # how fast the altitude target moves (a leg's ramp, at the speed along the leg)


class MissionGuidance:
    def __init__(self, guidance: GuidanceConfig, npfg: NpfgConfig, tecs: TecsConfig) -> None:
        self.config = guidance
        self.npfg = Npfg(npfg)
        self.tecs = Tecs(tecs)
        self.mission: Mission | None = None
        self._index = 0
        self._frame_key: NavOrigin | None = None
        self._ne: list[Vec2] = []
        self._home_ne: Vec2 | None = None
        self._stale_seq: int | None = None
        self._stale_until_us = 0
        self._last_time_us = 0
        self.reset()

    # --- the Guidance protocol ---------------------------------------------------------------------------------
    def reset(self) -> None:
        self.tecs.reset()
        self._leg_from: Vec2 | None = None  # None: from where the aircraft is at the next update
        self._leg_from_alt_m = 0.0  # the altitude the leg starts at (the ramp's start)
        self._leg_ramp: bool | None = None  # whether this leg ramps (decided on its first update)
        self._loiter_since_us: int | None = None
        self._loiter_angle = 0.0
        self._loiter_last: float | None = None
        self._final: tuple[Vec2, float] | None = None  # the end-of-mission / after-RTL loiter: centre, altitude

    def observe(self, sample: Sample) -> None:
        if isinstance(sample, MissionUpdate):
            self._set_mission(sample.mission)
        elif isinstance(sample, MissionCurrent):
            self._on_current(sample)

    def not_ready(self) -> str | None:
        m = self.mission
        if m is None:
            return "no mission"
        if not m.items:
            return "mission has no navigation item"
        if m.home is None:
            if any(i.alt_frame is AltFrame.RELATIVE_HOME for i in m.items):
                return "mission altitudes relative to home and no home"
            if any(i.command is MissionCommand.RETURN_TO_LAUNCH for i in m.items):
                return "mission returns to launch and has no home"
        return None

    def mission_seq(self) -> int | None:
        if self.mission is None or not self.mission.items:
            return None
        return self.mission.items[self._index].seq

    def update(self, nav: NavState) -> GuidanceOutput:
        self._last_time_us = nav.time_us
        pos: Vec2 = (nav.pos_ned_m[0], nav.pos_ned_m[1])
        vel: Vec2 = (nav.vel_ned_mps[0], nav.vel_ned_mps[1])
        tas = nav.airspeed_tas_mps if nav.airspeed_tas_mps is not None else nav.airspeed_cas_mps
        synthetic = False
        if tas is None and nav.wind_ne_mps is not None:
            tas = math.hypot(vel[0] - nav.wind_ne_mps[0], vel[1] - nav.wind_ne_mps[1])
            synthetic = True
        v_lat = max(tas if tas is not None else math.hypot(*vel), MIN_SPEED_MPS)
        if self.not_ready() is not None:  # the engagement does not steer then; hold wings level, height as is
            return self._level(nav)
        self._frame(nav.origin)
        if self._leg_from is None:
            self._leg_from, self._leg_from_alt_m, self._leg_ramp = pos, nav.alt_msl_m, None
        target, diag = self._target(nav, pos, v_lat)
        lat = self.npfg.update(target.path, pos, vel, nav.yaw_rad, v_lat, nav.wind_ne_mps)
        en = self.tecs.update(nav.time_us, nav.alt_msl_m, -nav.vel_ned_mps[2], tas, target.alt_msl_m,
                              target.airspeed_mps, nav.pitch_rad, nav.roll_rad, synthetic=synthetic,
                              height_target_rate_mps=target.alt_rate_mps)
        sp = AttitudeSetpoint(nav.time_us, lat.bank_rad, en.pitch_rad, lat.heading_ref_rad, en.throttle)
        point = lat.point
        diag.update({
            "cross_track_m": point.cross_track_m,
            "dist_to_wp_m": math.hypot(target.wp_ne_m[0] - pos[0], target.wp_ne_m[1] - pos[1]),
            "wp_index": float(self._index),
            "bank_cmd_rad": lat.bank_rad,
            "lat_accel_mps2": lat.lateral_accel_mps2,
            "heading_ref_rad": lat.heading_ref_rad,
            "track_error_bound_m": lat.track_error_bound_m,
            "feasibility": lat.feasibility,
            "infeasible": float(lat.infeasible),
            "wind_known": float(nav.wind_ne_mps is not None),
            "alt_target_m": target.alt_msl_m,
            "alt_err_m": target.alt_msl_m - nav.alt_msl_m,
            "airspeed_target_mps": target.airspeed_mps,
            "pitch_cmd_rad": en.pitch_rad,
            "throttle_cmd": en.throttle,
        })
        diag.update(en.diagnostics())
        return GuidanceOutput(sp, diag)

    # --- mission bookkeeping -----------------------------------------------------------------------------------
    def _set_mission(self, mission: Mission | None) -> None:
        seq = self.mission_seq()
        self.mission = mission
        self._frame_key = None
        self._final = None
        self._stale_seq = None
        index = None if mission is None or seq is None else mission.index_of(seq)
        if index is None:
            self._index = 0
            self._leg_from = None
            self._loiter_since_us = None
        else:
            self._index = index  # same item: keep the leg and any loiter progress

    def _on_current(self, sample: MissionCurrent) -> None:
        m = self.mission
        if m is None:
            return
        if self._stale_seq is not None:
            if sample.seq == self.mission_seq() or sample.time_us >= self._stale_until_us:
                self._stale_seq = None
            elif sample.seq == self._stale_seq:
                return  # the flight controller has not heard that we moved on
        index = m.index_of(sample.seq)
        if index is None or index == self._index:
            return  # the item being flown (also its echo after the last waypoint, while loitering there)
        self._index = index
        self._leg_from = None
        self._final = None
        self._loiter_since_us = None

    def _advance(self, time_us: int) -> None:
        assert self.mission is not None
        self._stale_seq = self.mission_seq()
        self._stale_until_us = time_us + round(STALE_CURRENT_S * 1e6)
        self._index += 1
        self._loiter_since_us = None

    def _frame(self, origin: NavOrigin) -> None:
        if self._frame_key == origin:
            return
        assert self.mission is not None
        frame = LocalFrame(origin.lat_deg, origin.lon_deg, 0.0)
        self._ne = [_ne(frame, i.lat_deg, i.lon_deg) for i in self.mission.items]
        home = self.mission.home
        self._home_ne = None if home is None else _ne(frame, home.lat_deg, home.lon_deg)
        self._frame_key = origin

    def _alt(self, item: MissionItem) -> float:
        assert self.mission is not None
        return item.alt_msl_m(self.mission.home)

    def _target(self, nav: NavState, pos: Vec2, speed: float) -> tuple[_Target, dict[str, float]]:
        m = self.mission
        assert m is not None and self._leg_from is not None
        g = self.config
        diag: dict[str, float] = {}
        item = m.items[self._index]
        airspeed = self._airspeed_mps(item)
        if self._final is not None:
            centre, alt = self._final
            radius = self._loiter_radius_m(None, airspeed)
            return (_Target(Circle(centre, radius, True), alt, centre, airspeed),
                    {"final_loiter": 1.0, "loiter_radius_m": radius})
        if item.command is MissionCommand.RETURN_TO_LAUNCH:
            assert m.home is not None and self._home_ne is not None
            wp, alt = self._home_ne, m.home.alt_msl_m + g.rtl_alt_rel_m
        else:
            wp, alt = self._ne[self._index], self._alt(item)
        if item.command in LOITERS:
            radius = self._loiter_radius_m(item.loiter_radius_m, airspeed)
            circle = Circle(wp, radius, item.clockwise)
            done = self._loiter_progress(item, circle, pos, nav.time_us)
            diag.update({"loiter_radius_m": radius, "loiter_angle_rad": self._loiter_angle,
                         "loiter_turns": abs(self._loiter_angle) / (2.0 * math.pi),
                         "loiter_time_s": 0.0 if self._loiter_since_us is None
                         else (nav.time_us - self._loiter_since_us) * 1e-6})
            if done:
                self._leave(pos, nav.time_us)
                return self._target(nav, pos, speed)
            return _Target(circle, alt, wp, airspeed), diag
        line = Line(self._leg_from, wp)
        along = line.along_track_m(pos)
        leg = math.hypot(wp[0] - self._leg_from[0], wp[1] - self._leg_from[1])
        switch = self._switch_distance_m(item, wp, line, speed)
        dist = math.hypot(wp[0] - pos[0], wp[1] - pos[1])
        diag.update({"along_track_m": along, "leg_m": leg, "switch_dist_m": switch})
        if dist <= switch or along >= leg:
            if item.command is MissionCommand.RETURN_TO_LAUNCH or self._index + 1 >= len(m.items):
                self._final = (wp, alt)
            else:
                self._leave(wp, nav.time_us)
            return self._target(nav, pos, speed)
        if self._leg_ramp is None:
            self._leg_ramp = ramps(self._leg_from_alt_m, alt, nav.alt_msl_m, None if m.home is None
                                   else m.home.alt_msl_m)
        if not self._leg_ramp:
            return _Target(line, alt, wp, airspeed), diag
        rate = 0.0
        if leg >= 1.0 and 0.0 < along < leg:
            t = line.tangent()
            rate = (alt - self._leg_from_alt_m) / leg * (nav.vel_ned_mps[0] * t[0] + nav.vel_ned_mps[1] * t[1])
        return _Target(line, ramp_alt_m(self._leg_from_alt_m, alt, along, leg), wp, airspeed, rate), diag

    def _airspeed_mps(self, item: MissionItem) -> float:
        """The item's airspeed (else the configured one), within the configured limits."""
        g = self.config
        v = item.airspeed_mps if item.airspeed_mps is not None else g.airspeed_mps
        return min(max(v, g.airspeed_min_mps), g.airspeed_max_mps)

    def _leave(self, leg_from: Vec2, time_us: int) -> None:
        """Move on from the current item; the next leg starts at ``leg_from``. After the last item: a loiter."""
        assert self.mission is not None
        if self._index + 1 >= len(self.mission.items):
            self._final = (self._ne[self._index], self._alt(self.mission.items[self._index]))
            return
        left = self.mission.items[self._index]
        self._leg_from_alt_m = (self.mission.home.alt_msl_m + self.config.rtl_alt_rel_m
                                if left.command is MissionCommand.RETURN_TO_LAUNCH and self.mission.home is not None
                                else self._alt(left))
        self._advance(time_us)
        self._leg_from = leg_from
        self._leg_ramp = None

    def _loiter_radius_m(self, radius_m: float | None, airspeed_mps: float) -> float:
        """The item's radius (else the default), at least 1.25 turn radii at the airspeed flown there (the item's,
        after a DO_CHANGE_SPEED) and the bank limit."""
        radius = radius_m if radius_m is not None else self.config.loiter_radius_m
        tightest = MIN_LOITER_TURN_RADII * turn_radius_m(airspeed_mps, self.npfg.config.max_bank_rad)
        return max(radius, tightest)

    def _switch_distance_m(self, item: MissionItem, wp: Vec2, line: Line, speed: float) -> float:
        m = self.mission
        assert m is not None
        accept = item.acceptance_radius_m if item.acceptance_radius_m is not None else self.config.acceptance_radius_m
        nxt = self._index + 1
        if item.command is MissionCommand.RETURN_TO_LAUNCH or nxt >= len(m.items):
            return accept
        after = m.items[nxt]
        if after.command is MissionCommand.RETURN_TO_LAUNCH:
            if self._home_ne is None:
                return accept
            to = self._home_ne
        elif after.command in LOITERS:
            return accept
        else:
            to = self._ne[nxt]
        dn, de = to[0] - wp[0], to[1] - wp[1]
        if math.hypot(dn, de) < 1e-3:
            return accept
        t = line.tangent()
        turn = abs(wrap_pi(math.atan2(de, dn) - math.atan2(t[1], t[0])))
        radius = turn_radius_m(speed, self.npfg.config.max_bank_rad)
        return max(accept, radius * math.tan(min(turn, MAX_TURN_RAD) / 2.0))

    def _loiter_progress(self, item: MissionItem, circle: Circle, pos: Vec2, time_us: int) -> bool:
        """Count turns and time on the circle; True when the loiter is done."""
        rn, re = pos[0] - circle.centre_ne_m[0], pos[1] - circle.centre_ne_m[1]
        angle = math.atan2(re, rn)
        if self._loiter_since_us is None:
            if abs(math.hypot(rn, re) - circle.radius_m) > self.config.loiter_capture_m:
                return False
            self._loiter_since_us = time_us
            self._loiter_angle = 0.0
            self._loiter_last = angle
            return False
        assert self._loiter_last is not None
        self._loiter_angle += wrap_pi(angle - self._loiter_last)
        self._loiter_last = angle
        if item.command is MissionCommand.LOITER_TURNS and item.loiter_turns is not None:
            return abs(self._loiter_angle) >= 2.0 * math.pi * item.loiter_turns
        if item.command is MissionCommand.LOITER_TIME and item.loiter_time_s is not None:
            return (time_us - self._loiter_since_us) * 1e-6 >= item.loiter_time_s
        return False

    def _level(self, nav: NavState) -> GuidanceOutput:
        t = self.tecs.config
        return GuidanceOutput(AttitudeSetpoint(nav.time_us, 0.0, 0.0, nav.yaw_rad, t.throttle_trim),
                              {"not_ready": 1.0})


def ramps(from_alt_m: float, to_alt_m: float, alt_msl_m: float, home_alt_msl_m: float | None) -> bool:
    """Whether a leg's altitude target ramps (ArduPlane's rule): a descent does, and a climb does when the aircraft is
    more than ``RAMP_MIN_HEIGHT_M`` above home as the leg starts (or home is not known)."""
    return (to_alt_m <= from_alt_m or home_alt_msl_m is None
            or alt_msl_m - home_alt_msl_m > RAMP_MIN_HEIGHT_M)


def ramp_alt_m(from_alt_m: float, to_alt_m: float, along_m: float, leg_m: float) -> float:
    """The altitude target on a leg: linear from its start's altitude to its end's by the share flown along track."""
    if leg_m < 1.0:
        return to_alt_m
    share = min(max(along_m / leg_m, 0.0), 1.0)
    return from_alt_m + (to_alt_m - from_alt_m) * share


def _ne(frame: LocalFrame, lat_deg: float, lon_deg: float) -> Vec2:
    n, e, _ = frame.to_ned(lat_deg, lon_deg, 0.0)
    return (n, e)

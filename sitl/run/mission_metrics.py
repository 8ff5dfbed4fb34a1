"""Mission metrics: the truth against the mission's legs, whoever flies it (the companion, or the FC in AUTO).

The tracker walks the mission itself, from the truth alone (it does not ask the FC or the daemon which item is
current), so it judges both the same way:

- a **straight leg** runs from the previous waypoint (the first: from where the aircraft was at the first sample) to
  the item's waypoint. Its waypoint is **reached** when the aircraft comes within the acceptance radius (the item's
  param2 where it is not 0, else the scenario's, else the FC's WP_RADIUS / NAV_ACC_RAD) or passes the leg's end
  plane (along-track beyond the leg's length) within that radius of the leg's line. A leg whose waypoint is never
  reached, while the aircraft flies the next leg (within the acceptance radius of its line, on its course) for the
  capture time, is **missed** (counted, and the tracker moves on);
- **capture**: cross-track within ``CAPTURE_XTRACK_M`` and ground course within ``CAPTURE_COURSE_DEG`` of the leg's
  bearing, both for ``CAPTURE_S`` without a break. From capture to the point where the remaining along-track
  distance falls below the acceptance radius (where a turn may begin), every loop is a sample of cross-track,
  altitude error and airspeed error (calibrated). The altitude target is the one ArduPlane and the companion fly:
  linear along the leg from the previous waypoint's altitude (the first leg: the aircraft's at the first sample) to
  the waypoint's, by the share of the leg flown, except a climb begun less than 20 m above home, a step (ArduPlane's
  rule, :func:`companion.guidance.follow.ramps`); the airspeed target is the one a ``DO_CHANGE_SPEED`` (speed type 0,
  speed > 0; -2 back) before the item set, else the scenario's;
- a **loiter** (NAV_LOITER_UNLIM / TURNS / TIME) is captured when the radius error (distance to the centre minus the
  radius) stays within ``CAPTURE_XTRACK_M`` for ``CAPTURE_S``; then it samples the radius error, altitude and
  airspeed. It is reached when captured, and left when the aircraft is farther than the acceptance radius off the
  circle (its turns or time as the flyer counted them: the tracker does not judge them); the next leg starts at the
  last point where it was on the circle (within ``CAPTURE_XTRACK_M``);
- **progress**: on each straight leg the tracker spent at least ``PROGRESS_MIN_S`` on, the along-track distance
  gained per second on it (the wind-80% case: into wind it must stay positive, or near zero when holding);
- bank and airspeed extremes over every sample in the window, captured or not (loss of control).

Samples count only in the evaluated window (``in_window``); waypoints reached count from the first sample on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from companion.geo import LocalFrame, wrap_pi
from companion.guidance.follow import ramps
from sitl.plant import Truth

CAPTURE_XTRACK_M = 5.0
CAPTURE_COURSE_DEG = 15.0
CAPTURE_S = 3.0
PROGRESS_MIN_S = 10.0
LOITERS = frozenset({mavlink.MAV_CMD_NAV_LOITER_UNLIM, mavlink.MAV_CMD_NAV_LOITER_TURNS,
                     mavlink.MAV_CMD_NAV_LOITER_TIME})
RELATIVE = frozenset({mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT})


@dataclass(frozen=True, slots=True)
class Leg:
    """One item of the mission to fly: a waypoint (``radius_m`` None) or a loiter round ``ne_m``."""

    seq: int  # the item's index in the mission (home excluded)
    ne_m: tuple[float, float]
    alt_msl_m: float
    accept_m: float
    radius_m: float | None = None
    clockwise: bool = True
    command: int = mavlink.MAV_CMD_NAV_WAYPOINT
    airspeed_mps: float | None = None  # set by a DO_CHANGE_SPEED before the item (None: the scenario's)


def legs_from_items(items: list[Any], frame: LocalFrame, home_alt_msl_m: float, accept_m: float,
                    loiter_radius_m: float) -> list[Leg]:
    """The flyable items (sitl.fc.mission.MissionItem, home excluded) as legs; other commands are passed over
    (a DO_CHANGE_SPEED sets the airspeed of the legs after it)."""
    out = []
    speed: float | None = None
    for seq, it in enumerate(items):
        if it.command == mavlink.MAV_CMD_DO_CHANGE_SPEED and it.params[0] == mavlink.SPEED_TYPE_AIRSPEED:
            if it.params[1] > 0 or it.params[1] == -2:
                speed = it.params[1] if it.params[1] > 0 else None
            continue
        if it.command != mavlink.MAV_CMD_NAV_WAYPOINT and it.command not in LOITERS:
            continue
        n, e, _ = frame.to_ned(it.lat_deg, it.lon_deg, frame.alt_m)
        alt = home_alt_msl_m + it.z if it.frame in RELATIVE else it.z
        if it.command == mavlink.MAV_CMD_NAV_WAYPOINT:
            out.append(Leg(seq, (n, e), alt, it.params[1] if it.params[1] > 0 else accept_m, airspeed_mps=speed))
        else:
            r = it.params[2]
            out.append(Leg(seq, (n, e), alt, accept_m, abs(r) or loiter_radius_m, r >= 0.0, it.command, speed))
    return out


@dataclass
class _Stat:
    n: int = 0
    sum_sq: float = 0.0
    max_abs: float = 0.0

    def add(self, v: float) -> None:
        self.n += 1
        self.sum_sq += v * v
        self.max_abs = max(self.max_abs, abs(v))

    def rms(self) -> float | None:
        return math.sqrt(self.sum_sq / self.n) if self.n else None

    def max(self) -> float | None:
        return self.max_abs if self.n else None


@dataclass
class MissionTracker:
    legs: list[Leg]
    airspeed_target_mps: float
    loop: bool = False
    idx: int = 0
    leg_from: tuple[float, float] | None = None
    leg_from_alt_m: float = 0.0  # the altitude the leg starts at (the ramp's start)
    home_alt_msl_m: float | None = None  # for the ramp's rule
    leg_ramp: bool | None = None  # whether this leg's altitude target ramps (decided on its first sample)
    captured: bool = False
    ending: bool = False
    capture_since_s: float | None = None
    next_since_s: float | None = None  # captured on the next leg while this one is not reached (a miss)
    entered_s: float | None = None
    entered_along_m: float = 0.0
    loiter_captured_s: float | None = None
    loiter_exit: tuple[float, float] | None = None  # the last point on the circle
    loiter_pending: list[tuple[float, float, float]] = field(default_factory=list)
    reached: set[int] = field(default_factory=set)
    missed: int = 0
    legs_captured: int = 0
    xtrack: _Stat = field(default_factory=_Stat)
    alt_err: _Stat = field(default_factory=_Stat)
    airspeed_err: _Stat = field(default_factory=_Stat)
    loiter_err: _Stat = field(default_factory=_Stat)
    bank_deg: _Stat = field(default_factory=_Stat)
    progress_mps: list[float] = field(default_factory=list)
    airspeed_min_mps: float | None = None
    done: bool = False

    # -- geometry -----------------------------------------------------------------------------------------------
    @staticmethod
    def _line(a: tuple[float, float], b: tuple[float, float],
              p: tuple[float, float]) -> tuple[float, float, float, float]:
        """(along, cross-track (> 0 right), length, bearing) of p on the line a -> b."""
        dn, de = b[0] - a[0], b[1] - a[1]
        length = math.hypot(dn, de)
        if length < 1e-6:
            return 0.0, 0.0, 0.0, 0.0
        un, ue = dn / length, de / length
        pn, pe = p[0] - a[0], p[1] - a[1]
        return pn * un + pe * ue, pe * un - pn * ue, length, math.atan2(de, dn)

    def _next_index(self) -> int | None:
        if self.idx + 1 < len(self.legs):
            return self.idx + 1
        return 0 if self.loop and len(self.legs) > 1 else None

    def _advance(self, t: float, pos: tuple[float, float], *, reached: bool) -> None:
        leg = self.legs[self.idx]
        if reached:
            self.reached.add(leg.seq)
        else:
            self.missed += 1
        self._close_progress(t, pos)
        nxt = self._next_index()
        if nxt is None:
            self.done = True
            return
        self.leg_from = leg.ne_m
        self.leg_from_alt_m = leg.alt_msl_m
        self.leg_ramp = None
        self.idx = nxt
        self.captured = self.ending = False
        self.capture_since_s = self.next_since_s = self.entered_s = self.loiter_captured_s = None
        self.loiter_exit = None

    def _close_progress(self, t: float, pos: tuple[float, float]) -> None:
        leg = self.legs[self.idx]
        if leg.radius_m is not None or self.entered_s is None or self.leg_from is None:
            return
        if t - self.entered_s >= PROGRESS_MIN_S:
            along, _, _, _ = self._line(self.leg_from, leg.ne_m, pos)
            self.progress_mps.append((along - self.entered_along_m) / (t - self.entered_s))

    # -- each loop ----------------------------------------------------------------------------------------------
    def sample(self, t: float, s: Truth, in_window: bool) -> None:
        if not self.legs:
            return
        pos = (s.north_m, s.east_m)
        vn, ve = s.vel_ned_mps[0], s.vel_ned_mps[1]
        course = math.atan2(ve, vn)
        if in_window:
            self.bank_deg.add(math.degrees(s.roll_rad))
            cas = s.airspeed_cas_mps
            self.airspeed_min_mps = cas if self.airspeed_min_mps is None else min(self.airspeed_min_mps, cas)
        if self.done:
            return
        if self.leg_from is None:
            self.leg_from, self.leg_from_alt_m = pos, s.alt_msl_m
        leg = self.legs[self.idx]
        if leg.radius_m is None:
            self._straight(t, s, pos, course, leg, in_window)
        else:
            self._loiter(t, s, pos, leg, in_window)

    def _airspeed_target(self, leg: Leg) -> float:
        return leg.airspeed_mps if leg.airspeed_mps is not None else self.airspeed_target_mps

    def _course_ok(self, course: float, bearing: float) -> bool:
        return abs(math.degrees(wrap_pi(course - bearing))) < CAPTURE_COURSE_DEG

    def _straight(self, t: float, s: Truth, pos: tuple[float, float], course: float, leg: Leg,
                  in_window: bool) -> None:
        assert self.leg_from is not None
        along, xt, length, bearing = self._line(self.leg_from, leg.ne_m, pos)
        if self.entered_s is None:
            self.entered_s, self.entered_along_m = t, along
        if self.leg_ramp is None:
            self.leg_ramp = ramps(self.leg_from_alt_m, leg.alt_msl_m, s.alt_msl_m, self.home_alt_msl_m)
        if math.dist(pos, leg.ne_m) <= leg.accept_m or (along >= length and abs(xt) <= leg.accept_m):
            self._advance(t, pos, reached=True)
            return
        if self._missed_to_next(t, pos, course, leg):
            self._advance(t, pos, reached=False)
            return
        if not self.captured:
            if abs(xt) < CAPTURE_XTRACK_M and self._course_ok(course, bearing):
                if self.capture_since_s is None:
                    self.capture_since_s = t
                if t - self.capture_since_s >= CAPTURE_S:
                    self.captured = True
                    self.legs_captured += 1
            else:
                self.capture_since_s = None
        if self.captured and length - along < leg.accept_m:
            self.ending = True
        if self.captured and not self.ending and in_window:
            share = 1.0 if length < 1.0 or not self.leg_ramp else min(max(along / length, 0.0), 1.0)
            self.xtrack.add(xt)
            self.alt_err.add(s.alt_msl_m - (self.leg_from_alt_m + (leg.alt_msl_m - self.leg_from_alt_m) * share))
            self.airspeed_err.add(s.airspeed_cas_mps - self._airspeed_target(leg))

    def _missed_to_next(self, t: float, pos: tuple[float, float], course: float, leg: Leg) -> bool:
        nxt = self._next_index()
        if nxt is None or self.legs[nxt].radius_m is not None:
            self.next_since_s = None
            return False
        along, xt, length, bearing = self._line(leg.ne_m, self.legs[nxt].ne_m, pos)
        on_next = abs(xt) < leg.accept_m and self._course_ok(course, bearing) and 0.0 < along < length
        if not on_next:
            self.next_since_s = None
            return False
        if self.next_since_s is None:
            self.next_since_s = t
        return t - self.next_since_s >= CAPTURE_S

    def _loiter(self, t: float, s: Truth, pos: tuple[float, float], leg: Leg, in_window: bool) -> None:
        assert leg.radius_m is not None
        dn, de = pos[0] - leg.ne_m[0], pos[1] - leg.ne_m[1]
        err = math.hypot(dn, de) - leg.radius_m
        if self.loiter_captured_s is None:
            if abs(err) < CAPTURE_XTRACK_M:
                if self.capture_since_s is None:
                    self.capture_since_s = t
                if t - self.capture_since_s >= CAPTURE_S:
                    self.loiter_captured_s = t
                    self.legs_captured += 1
                    self.reached.add(leg.seq)
            else:
                self.capture_since_s = None
            return
        sample = (err, s.alt_msl_m - leg.alt_msl_m, s.airspeed_cas_mps - self._airspeed_target(leg))
        if abs(err) < CAPTURE_XTRACK_M:
            self.loiter_exit = pos
            self._flush_loiter()
        elif abs(err) > leg.accept_m and self._next_index() is not None:
            # it has left the circle (after its turns or time, as the flyer counted them): the way out is no error
            # of the circle's, and the next leg starts where it was last on the circle
            self.loiter_pending.clear()
            exit_ne = self.loiter_exit or pos
            self._advance(t, pos, reached=True)
            self.leg_from = exit_ne
            return
        if in_window:  # off the band: held until it is back on the circle (an error) or gone (the way out)
            (self.loiter_pending.append(sample) if abs(err) >= CAPTURE_XTRACK_M else self._add_loiter(sample))

    def _add_loiter(self, sample: tuple[float, float, float]) -> None:
        self.loiter_err.add(sample[0])
        self.alt_err.add(sample[1])
        self.airspeed_err.add(sample[2])

    def _flush_loiter(self) -> None:
        for sample in self.loiter_pending:
            self._add_loiter(sample)
        self.loiter_pending.clear()

    def finish(self, t: float, s: Truth) -> None:
        """The flight's end: the leg being flown closes its progress."""
        if self.legs and not self.done:
            self._flush_loiter()  # still on the circle at the end: its errors are the circle's
            self._close_progress(t, (s.north_m, s.east_m))
            self.done = True

    def result(self) -> dict[str, float | int | None]:
        if not self.legs:
            return {}
        return {
            "xtrack_rms_m": self.xtrack.rms(),
            "xtrack_max_m": self.xtrack.max(),
            "alt_err_rms_m": self.alt_err.rms(),
            "alt_err_max_m": self.alt_err.max(),
            "airspeed_err_rms_mps": self.airspeed_err.rms(),
            "waypoints_reached": len(self.reached),
            "waypoints_total": len({leg.seq for leg in self.legs}),
            "waypoints_missed": self.missed,
            "legs_captured": self.legs_captured,
            "loiter_radius_err_rms_m": self.loiter_err.rms(),
            "loiter_radius_err_max_m": self.loiter_err.max(),
            "progress_min_mps": min(self.progress_mps) if self.progress_mps else None,
            "bank_max_deg": self.bank_deg.max(),
            "airspeed_min_mps": self.airspeed_min_mps,
            "heading_err_rms_deg": None,  # no held heading on a mission
            "heading_err_max_deg": None,
        }

"""Lateral path following to a bank angle, after NPFG (Stastny & Siegwart, IROS 2019; PX4 ``src/lib/npfg``).

All vectors are horizontal, (north, east) in metres or m/s in the navigation frame; a positive bank or lateral
acceleration turns right (clockwise seen from above). One step:

1. The path (:class:`Line` or :class:`Circle`) gives the closest point, the unit tangent there, the unit vector from
   the aircraft towards it and the signed curvature (positive: a right turn).
2. The track-error bound is ``max(ground speed, floor) * period * damping``; the normalised track error ``e`` (0 on
   the path, 1 at or beyond the bound) gives the look-ahead angle ``pi/2 (e - 1)^2`` from the direction to the path,
   and the bearing ``cos(look-ahead) * towards-path + sin(look-ahead) * tangent``: straight at the path when far,
   along it when on.
3. The wind triangle gives the air velocity that makes the ground velocity point along that bearing:
   ``sqrt(V^2 - w_perp^2) * bearing - w_perp * normal``. The bearing is feasible when the wind's cross component is
   below the airspeed (tail-wind side) or the whole wind is (head-wind side); the feasibility fades from 1 to 0 over
   ``airspeed_buffer`` (a sin^2 ramp, as PX4's ``bearingFeasibility``). Where it is not feasible the reference blends
   to PX4's ``infeasibleAirVelRef``: ``sqrt(w^2 - V^2) * bearing - w`` normalised to V, i.e. into the wind, leaning
   towards the bearing, so the aircraft holds (or loses the least ground) into a wind it cannot beat.
4. Lateral acceleration ``p * V * sin(heading error)`` with ``p = 4 pi damping / period`` (the error between the air
   velocity and its reference; ``p * V`` at errors beyond 90 deg), plus on circles the curvature feed-forward
   ``V * k * Vg^2 / sqrt(V^2 - w_perp^2)`` (the air-heading rate that keeps the ground track on the circle in wind),
   faded out with the track error and the feasibility.
5. Bank ``atan(a / g)``, limited.

With no wind estimate (``wind_ne_mps`` None) the law flies as in calm air and reports ``wind_known`` = 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from companion.config import NpfgConfig

G_MPS2 = 9.80665
Vec2 = tuple[float, float]


@dataclass(frozen=True, slots=True)
class PathPoint:
    """What a path says about the aircraft's position: the closest point and the geometry there."""

    closest_ne_m: Vec2
    tangent_ne: Vec2  # unit, in the direction of travel
    track_error_m: float  # distance to the closest point, >= 0
    towards_ne: Vec2  # unit vector from the aircraft to the closest point (the left/right normal when on it)
    curvature_per_m: float  # signed: positive turns right (clockwise)
    cross_track_m: float  # signed: positive when the aircraft is right of the path


@dataclass(frozen=True, slots=True)
class Line:
    """The infinite line through ``from_ne_m`` and ``to_ne_m``, flown from the first towards the second."""

    from_ne_m: Vec2
    to_ne_m: Vec2

    def tangent(self) -> Vec2:
        dn, de = self.to_ne_m[0] - self.from_ne_m[0], self.to_ne_m[1] - self.from_ne_m[1]
        d = math.hypot(dn, de)
        return (1.0, 0.0) if d < 1e-6 else (dn / d, de / d)

    def along_track_m(self, pos_ne_m: Vec2) -> float:
        """Distance along the line from ``from_ne_m`` (negative before it)."""
        t = self.tangent()
        return (pos_ne_m[0] - self.from_ne_m[0]) * t[0] + (pos_ne_m[1] - self.from_ne_m[1]) * t[1]

    def locate(self, pos_ne_m: Vec2) -> PathPoint:
        t = self.tangent()
        s = self.along_track_m(pos_ne_m)
        cn, ce = self.from_ne_m[0] + s * t[0], self.from_ne_m[1] + s * t[1]
        rn, re = pos_ne_m[0] - cn, pos_ne_m[1] - ce  # from the path to the aircraft
        cross = t[0] * re - t[1] * rn  # > 0: right of the path
        err = abs(cross)
        right = (-t[1], t[0])
        towards = (-right[0], -right[1]) if cross > 0 else right  # on the path: either normal, it does not matter
        return PathPoint((cn, ce), t, err, towards, 0.0, cross)


@dataclass(frozen=True, slots=True)
class Circle:
    """A loiter circle about ``centre_ne_m``; ``clockwise`` seen from above."""

    centre_ne_m: Vec2
    radius_m: float
    clockwise: bool = True

    def locate(self, pos_ne_m: Vec2) -> PathPoint:
        rn, re = pos_ne_m[0] - self.centre_ne_m[0], pos_ne_m[1] - self.centre_ne_m[1]
        d = math.hypot(rn, re)
        un, ue = (1.0, 0.0) if d < 1e-6 else (rn / d, re / d)  # outwards
        closest = (self.centre_ne_m[0] + self.radius_m * un, self.centre_ne_m[1] + self.radius_m * ue)
        # clockwise (seen from above, north up, east right): the tangent is the outward normal turned right
        tangent = (-ue, un) if self.clockwise else (ue, -un)
        outside = d - self.radius_m  # > 0 outside the circle
        towards = (-un, -ue) if outside > 0 else (un, ue)
        # right of the path: outside a clockwise circle, inside an anticlockwise one
        cross = outside if self.clockwise else -outside
        curvature = (1.0 if self.clockwise else -1.0) / self.radius_m
        return PathPoint(closest, tangent, abs(outside), towards, curvature, cross)


Path = Line | Circle


@dataclass(frozen=True, slots=True)
class LateralCommand:
    bank_rad: float
    lateral_accel_mps2: float  # before the bank limit
    air_vel_ref_ne_mps: Vec2
    bearing_ne: Vec2
    track_error_bound_m: float
    feasibility: float  # 1: the bearing can be flown; 0: the wind is too strong for it
    point: PathPoint

    @property
    def heading_ref_rad(self) -> float:
        """The heading of the air-velocity reference (from north, clockwise)."""
        return math.atan2(self.air_vel_ref_ne_mps[1], self.air_vel_ref_ne_mps[0])

    @property
    def infeasible(self) -> bool:
        return self.feasibility < 1.0


def _cross(a: Vec2, b: Vec2) -> float:
    """> 0 when b points to the right of a (north-east axes)."""
    return a[0] * b[1] - a[1] * b[0]


def _dot(a: Vec2, b: Vec2) -> float:
    return a[0] * b[0] + a[1] * b[1]


class Npfg:
    """The path-following law; stateless apart from its parameters."""

    def __init__(self, config: NpfgConfig) -> None:
        self.config = config
        lower = 4.0 * math.pi * config.damping * config.roll_time_const_s  # p_gain <= 1 / roll time constant
        self.period_s = max(config.period_s, lower)
        self.p_gain = 4.0 * math.pi * config.damping / self.period_s

    def bearing_feasibility(self, wind_ne: Vec2, bearing_ne: Vec2, airspeed_mps: float) -> float:
        """1 when the wind leaves a margin of ``airspeed_buffer`` for flying along ``bearing_ne``, 0 when none."""
        w_par = _dot(wind_ne, bearing_ne)
        w_perp = abs(_cross(bearing_ne, wind_ne))
        limiting = w_perp if w_par >= 0.0 else math.hypot(w_par, w_perp)  # tail-wind side: only the cross part
        x = min(max((airspeed_mps - limiting) / self.config.airspeed_buffer_mps, 0.0), 1.0)
        return math.sin(0.5 * math.pi * x) ** 2

    def air_velocity_ref(self, wind_ne: Vec2, bearing_ne: Vec2, airspeed_mps: float) -> tuple[Vec2, float]:
        """The air velocity (magnitude ``airspeed_mps``) to fly along ``bearing_ne``, and its feasibility."""
        v = airspeed_mps
        normal = (-bearing_ne[1], bearing_ne[0])  # the bearing turned right (east of north)
        w_perp = _dot(wind_ne, normal)
        feas = self.bearing_feasibility(wind_ne, bearing_ne, v)
        wind_speed = math.hypot(*wind_ne)
        # into the wind, leaning towards the bearing (PX4 infeasibleAirVelRef)
        k = math.sqrt(max(wind_speed * wind_speed - v * v, 0.0))
        inf_n, inf_e = k * bearing_ne[0] - wind_ne[0], k * bearing_ne[1] - wind_ne[1]
        m = math.hypot(inf_n, inf_e)
        infeasible = (bearing_ne[0] * v, bearing_ne[1] * v) if m < 1e-9 else (inf_n / m * v, inf_e / m * v)
        if feas <= 0.0:
            return infeasible, 0.0
        along = math.sqrt(max(v * v - w_perp * w_perp, 0.0))
        feasible = (along * bearing_ne[0] - w_perp * normal[0], along * bearing_ne[1] - w_perp * normal[1])
        bn = feas * feasible[0] + (1.0 - feas) * infeasible[0]
        be = feas * feasible[1] + (1.0 - feas) * infeasible[1]
        m = math.hypot(bn, be)
        return ((bn / m * v, be / m * v) if m > 1e-9 else feasible), feas

    def update(self, path: Path, pos_ne_m: Vec2, ground_vel_ne_mps: Vec2, heading_rad: float, airspeed_mps: float,
               wind_ne_mps: Vec2 | None) -> LateralCommand:
        """The bank for an aircraft at ``pos_ne_m`` flying ``heading_rad`` at ``airspeed_mps`` (true)."""
        c = self.config
        wind = wind_ne_mps if wind_ne_mps is not None else (0.0, 0.0)
        v = max(airspeed_mps, 0.1)
        point = path.locate(pos_ne_m)
        ground_speed = math.hypot(*ground_vel_ne_mps)
        bound = max(ground_speed, c.min_ground_speed_mps) * self.period_s * c.damping
        e = min(point.track_error_m / bound, 1.0)
        look_ahead = 0.5 * math.pi * (e - 1.0) ** 2
        ca, sa = math.cos(look_ahead), math.sin(look_ahead)
        t, n = point.tangent_ne, point.towards_ne
        bearing = (ca * n[0] + sa * t[0], ca * n[1] + sa * t[1])
        bm = math.hypot(*bearing)
        bearing = (bearing[0] / bm, bearing[1] / bm)
        air_ref, feas = self.air_velocity_ref(wind, bearing, v)

        air_vel = (v * math.cos(heading_rad), v * math.sin(heading_rad))
        cross, dot = _cross(air_vel, air_ref), _dot(air_vel, air_ref)
        # p V sin(error); p V beyond 90 deg of error
        accel = self.p_gain * cross / v if dot >= 0.0 else self.p_gain * v * (1.0 if cross >= 0.0 else -1.0)
        if point.curvature_per_m != 0.0:
            w_par = _dot(wind, t)
            w_perp = _cross(t, wind)
            root = math.sqrt(max(v * v - w_perp * w_perp, 0.0))
            if root > 1e-3:
                ground_along = max(root + w_par, 0.0)
                accel += (1.0 - e) * feas * v * point.curvature_per_m * ground_along * ground_along / root
        bank = math.atan(accel / G_MPS2)
        bank = min(max(bank, -c.max_bank_rad), c.max_bank_rad)
        return LateralCommand(bank, accel, air_ref, bearing, bound, feas, point)


def turn_radius_m(speed_mps: float, max_bank_rad: float) -> float:
    """The radius of a level coordinated turn at ``max_bank_rad``: V^2 / (g tan(bank))."""
    return speed_mps * speed_mps / (G_MPS2 * math.tan(max_bank_rad))

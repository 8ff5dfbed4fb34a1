"""The plant's contract: :class:`Surfaces` in, :class:`Truth` out.

Surfaces are normalised deflections, -1..1 (full travel either way), with the usual signs: aileron +1 rolls right,
elevator +1 pitches up (nose up; the servo sign is the flight controller's business), rudder +1 yaws right.
Throttle is 0..1. What a full deflection does is airframe data, held by each plant.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Protocol

import numpy as np

from companion.geo import Quat, body_rates_from_euler_rates, euler_to_dcm, euler_to_quat
from sitl.atmosphere import G0_MPS2, calibrated_airspeed

Vec3 = tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class Surfaces:
    aileron: float = 0.0  # -1..1, +1 rolls right
    elevator: float = 0.0  # -1..1, +1 pitches the nose up
    rudder: float = 0.0  # -1..1, +1 yaws right
    throttle: float = 0.5  # 0..1


@dataclass(frozen=True)
class Truth:
    """What the aircraft is doing at ``time_s``: the one record sensors, flight controller and metrics read.

    One record for every plant: the point mass fills the kinematic fields and the rest follows from them; a
    rigid-body plant (the 6-DOF) also gives the body rates, specific force, quaternion and actuator positions it
    integrates (the ``known_*`` fields, read through the same properties).

    Position is NED about the start point, ``alt_msl_m`` the height above mean sea level (the start altitude less
    ``pos_ned_m[2]``). Attitude is ZYX Euler (body FRD to NED). Air data: true and calibrated airspeed, angle of
    attack and sideslip where the plant knows them (``None`` otherwise), the flight-path angle and the air-relative
    course. Body rates, specific force (what an ideal accelerometer reads, body FRD) and calibrated airspeed follow
    from the record's own fields by kinematic identities and the ISA; they are worked out when first read (a plant
    steps several times per loop and most of its intermediate records are never measured).
    """

    time_s: float
    pos_ned_m: Vec3
    alt_msl_m: float
    vel_ned_mps: Vec3  # ground velocity
    accel_ned_mps2: Vec3
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    euler_rates_radps: Vec3  # roll, pitch, yaw angle rates
    airspeed_tas_mps: float
    alpha_rad: float | None
    beta_rad: float | None
    gamma_rad: float  # flight-path angle, air-relative
    course_air_rad: float  # air-relative course
    wind_ned_mps: Vec3
    # What a rigid-body plant integrates itself (the 6-DOF); None where they follow from the fields above.
    known_rates_frd_radps: Vec3 | None = None
    known_specific_force_frd_mps2: Vec3 | None = None
    quat_body_to_ned: Quat | None = None
    surfaces_rad: Vec3 | None = None  # actual aileron, elevator, rudder deflections (plants with actuators)
    throttle: float | None = None

    @property
    def alt_rel_m(self) -> float:
        """Height above the start point."""
        return -self.pos_ned_m[2]

    @property
    def north_m(self) -> float:
        return self.pos_ned_m[0]

    @property
    def east_m(self) -> float:
        return self.pos_ned_m[1]

    @property
    def down_m(self) -> float:
        return self.pos_ned_m[2]

    def stamped(self, time_s: float) -> Truth:
        """The same state at this time (the simulation owns the clock); faster than ``dataclasses.replace``."""
        return Truth(time_s, self.pos_ned_m, self.alt_msl_m, self.vel_ned_mps, self.accel_ned_mps2, self.roll_rad,
                     self.pitch_rad, self.yaw_rad, self.euler_rates_radps, self.airspeed_tas_mps, self.alpha_rad,
                     self.beta_rad, self.gamma_rad, self.course_air_rad, self.wind_ned_mps,
                     self.known_rates_frd_radps, self.known_specific_force_frd_mps2, self.quat_body_to_ned,
                     self.surfaces_rad, self.throttle)

    @cached_property
    def body_rates_frd_radps(self) -> Vec3:
        """p, q, r."""
        if self.known_rates_frd_radps is not None:
            return self.known_rates_frd_radps
        return body_rates_from_euler_rates(self.roll_rad, self.pitch_rad, *self.euler_rates_radps)

    @cached_property
    def specific_force_frd_mps2(self) -> Vec3:
        """R^T (a - g): acceleration less gravity, in body axes."""
        if self.known_specific_force_frd_mps2 is not None:
            return self.known_specific_force_frd_mps2
        r = euler_to_dcm(self.roll_rad, self.pitch_rad, self.yaw_rad)
        f = r.T @ (np.array(self.accel_ned_mps2) - np.array([0.0, 0.0, G0_MPS2]))
        return (float(f[0]), float(f[1]), float(f[2]))

    @cached_property
    def airspeed_cas_mps(self) -> float:
        return calibrated_airspeed(self.airspeed_tas_mps, self.alt_msl_m)

    @property
    def quat(self) -> Quat:
        """Body-to-NED attitude quaternion (w, x, y, z)."""
        if self.quat_body_to_ned is not None:
            return self.quat_body_to_ned
        return euler_to_quat(self.roll_rad, self.pitch_rad, self.yaw_rad)

    @property
    def heading_deg(self) -> float:
        return math.degrees(self.yaw_rad) % 360.0


class Plant(Protocol):
    """An aircraft model stepped by the simulation."""

    @property
    def truth(self) -> Truth:
        """The state after the last step (or at set-up)."""
        ...

    def step(self, dt_s: float, surfaces: Surfaces, wind_ned_mps: Vec3) -> Truth:
        """Advance ``dt_s`` seconds with these surfaces in this wind; return the new truth."""
        ...

    def trim(self, airspeed_mps: float) -> tuple[float, float]:
        """(pitch_rad, throttle) for level flight at this true airspeed and the current altitude; set-up only."""
        ...

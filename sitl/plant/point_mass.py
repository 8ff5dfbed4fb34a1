"""A point-mass fixed-wing plant with coordinated-turn lateral dynamics, driven by surfaces.

Wind-axis point-mass equations (Beard & McLain 2012, ch. 9; seed 2, eqs. 3-10 and 3-11):
    m V'  = T cos(alpha) - D - m g sin(gamma)
    m V gamma' = (L + T sin(alpha)) cos(phi) - m g cos(gamma)
    m V cos(gamma) chi' = (L + T sin(alpha)) sin(phi)
with alpha = theta - gamma, L = q S (CL0 + CLa alpha), D = q S (CD0 + k CL^2), k = 1 / (pi e AR). A point mass has no
moments, so the surfaces act on the attitude directly: the aileron sets the roll rate (full aileron =
``roll_rate_full_dps``), the elevator the pitch rate, as if the airframe's rate response were instantaneous. The
flight controller's attitude loop (sitl/fc/attitude.py) closes round this; the 6-DOF plant of a later issue takes
the same surfaces as moments. The rudder adds a flat, skidding yaw rate and a sideslip, so that a rudder demand shows
in the track and the heading.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

from companion.params import load_section, param
from sitl.atmosphere import G0_MPS2, density
from sitl.plant.base import Surfaces, Truth, Vec3

AIRCRAFT_DIR = Path(__file__).resolve().parents[1] / "aircraft"


@dataclass(frozen=True, slots=True)
class Airframe:
    mass_kg: float = param(0.70, lo=0.05, hi=10000.0, unit="kg")
    wing_area_m2: float = param(0.29, lo=0.01, hi=500.0, unit="m^2")
    span_m: float = param(1.32, lo=0.1, hi=80.0, unit="m")
    cl0: float = param(0.169, lo=-0.5, hi=1.5)
    cl_alpha_per_rad: float = param(2.17, lo=0.5, hi=8.0, unit="1/rad")
    cl_max: float = param(0.9, lo=0.3, hi=2.5)
    cd0: float = param(0.03, lo=0.001, hi=0.5)
    oswald: float = param(0.8, lo=0.3, hi=1.0)
    thrust_static_n: float = param(4.0, lo=0.0, hi=1e6, unit="N")
    prop_speed_max_mps: float = param(25.0, lo=1.0, hi=400.0, unit="m/s", doc="speed at which thrust vanishes")
    rudder_turn_rate_radps: float = param(0.35, lo=0.0, hi=2.0, unit="rad/s")
    rudder_sideslip_deg: float = param(10.0, lo=0.0, hi=30.0, unit="deg")
    roll_rate_full_dps: float = param(62.0, lo=1.0, hi=720.0, unit="deg/s",
                                      doc="roll rate at full aileron (point mass: surfaces set rates)")
    pitch_rate_full_dps: float = param(60.0, lo=1.0, hi=720.0, unit="deg/s", doc="pitch rate at full elevator")

    @property
    def aspect_ratio(self) -> float:
        return self.span_m**2 / self.wing_area_m2


def load_airframe(model: str) -> Airframe:
    path = AIRCRAFT_DIR / f"{model}.toml"
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError as exc:
        known = ", ".join(sorted(p.stem for p in AIRCRAFT_DIR.glob("*.toml")))
        from companion.errors import ConfigError

        raise ConfigError(f"aircraft.model = {model!r}: no such airframe; known: {known}") from exc
    if not isinstance(data.get("airframe"), dict):
        from companion.errors import ConfigError

        raise ConfigError(f"{path}: not a point-mass airframe (no [airframe] table); see sitl.plant.factory")
    return load_section(Airframe, data["airframe"], path, "airframe")


@dataclass(slots=True)
class _State:
    """The integrator's own state. Position NED about the start point; V, gamma, chi are air-relative."""

    time_s: float = 0.0
    north_m: float = 0.0
    east_m: float = 0.0
    down_m: float = 0.0
    airspeed_mps: float = 12.0  # true airspeed
    gamma_rad: float = 0.0
    chi_rad: float = 0.0  # air-relative course
    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    sideslip_rad: float = 0.0
    vel_ned_mps: Vec3 = (0.0, 0.0, 0.0)  # ground velocity
    accel_ned_mps2: Vec3 = (0.0, 0.0, 0.0)
    euler_rates: Vec3 = (0.0, 0.0, 0.0)  # roll, pitch, yaw rates
    start_alt_m: float = 0.0
    wind_ned_mps: Vec3 = (0.0, 0.0, 0.0)


def _clip1(x: float) -> float:
    return max(-1.0, min(1.0, x))


class PointMassPlant:
    """The first :class:`sitl.plant.Plant`."""

    def __init__(self, airframe: Airframe, state: _State) -> None:
        self.af = airframe
        self._s = state
        self._k = 1.0 / (math.pi * airframe.oswald * airframe.aspect_ratio)
        self._roll_rate_full = math.radians(airframe.roll_rate_full_dps)
        self._pitch_rate_full = math.radians(airframe.pitch_rate_full_dps)
        self._truth = self._make_truth()

    @classmethod
    def airborne(cls, airframe: Airframe, alt_m: float, airspeed_mps: float, heading_rad: float,
                 wind_ned_mps: Vec3) -> PointMassPlant:
        """Level and trimmed at this altitude (AMSL), true airspeed and heading, a millisecond into the flight."""
        plant = cls(airframe, _State(airspeed_mps=airspeed_mps, chi_rad=heading_rad, start_alt_m=alt_m))
        pitch, throttle = plant.trim(airspeed_mps)
        plant._s.pitch_rad = pitch
        plant.step(1e-3, Surfaces(0.0, 0.0, 0.0, throttle), wind_ned_mps)
        plant._s.accel_ned_mps2 = (0.0, 0.0, 0.0)
        plant._truth = plant._make_truth()
        return plant

    @property
    def truth(self) -> Truth:
        return self._truth

    def trim(self, airspeed_mps: float) -> tuple[float, float]:
        """(pitch, throttle) for level flight at this airspeed and the current altitude."""
        af = self.af
        qs = 0.5 * density(self._s.start_alt_m - self._s.down_m) * airspeed_mps**2 * af.wing_area_m2
        cl = af.mass_kg * G0_MPS2 / qs
        alpha = (cl - af.cl0) / af.cl_alpha_per_rad
        drag = qs * (af.cd0 + self._k * cl * cl)
        thrust_full = af.thrust_static_n * max(0.0, 1.0 - airspeed_mps / af.prop_speed_max_mps)
        return alpha, min(1.0, drag / max(thrust_full, 1e-6))

    def step(self, dt_s: float, surfaces: Surfaces, wind_ned_mps: Vec3) -> Truth:
        s, af, dt = self._s, self.af, dt_s
        prev_vel = s.vel_ned_mps
        roll_rate = _clip1(surfaces.aileron) * self._roll_rate_full
        pitch_rate = _clip1(surfaces.elevator) * self._pitch_rate_full
        s.roll_rad += roll_rate * dt
        s.pitch_rad += pitch_rate * dt
        rudder = _clip1(surfaces.rudder)
        s.sideslip_rad = -rudder * math.radians(af.rudder_sideslip_deg)

        v = max(s.airspeed_mps, 1.0)
        qs = 0.5 * density(s.start_alt_m - s.down_m) * v * v * af.wing_area_m2
        alpha = s.pitch_rad - s.gamma_rad
        cl = min(af.cl0 + af.cl_alpha_per_rad * alpha, af.cl_max)
        lift = qs * cl
        drag = qs * (af.cd0 + self._k * cl * cl + 0.5 * s.sideslip_rad**2)
        thrust = max(0.0, min(1.0, surfaces.throttle)) * af.thrust_static_n * max(0.0, 1.0 - v / af.prop_speed_max_mps)
        m, g = af.mass_kg, G0_MPS2
        normal = lift + thrust * math.sin(alpha)
        v_dot = (thrust * math.cos(alpha) - drag) / m - g * math.sin(s.gamma_rad)
        gamma_dot = (normal * math.cos(s.roll_rad) - m * g * math.cos(s.gamma_rad)) / (m * v)
        chi_dot = normal * math.sin(s.roll_rad) / (m * v * math.cos(s.gamma_rad)) + rudder * af.rudder_turn_rate_radps

        s.airspeed_mps = v + v_dot * dt
        s.gamma_rad += gamma_dot * dt
        s.chi_rad = math.atan2(math.sin(s.chi_rad + chi_dot * dt), math.cos(s.chi_rad + chi_dot * dt))
        cg = math.cos(s.gamma_rad)
        vel = (
            s.airspeed_mps * cg * math.cos(s.chi_rad) + wind_ned_mps[0],
            s.airspeed_mps * cg * math.sin(s.chi_rad) + wind_ned_mps[1],
            -s.airspeed_mps * math.sin(s.gamma_rad) + wind_ned_mps[2],
        )
        s.north_m += vel[0] * dt
        s.east_m += vel[1] * dt
        s.down_m += vel[2] * dt
        s.vel_ned_mps = vel
        s.accel_ned_mps2 = ((vel[0] - prev_vel[0]) / dt, (vel[1] - prev_vel[1]) / dt, (vel[2] - prev_vel[2]) / dt)
        s.euler_rates = (roll_rate, pitch_rate, chi_dot)
        s.wind_ned_mps = wind_ned_mps
        s.time_s += dt
        self._truth = self._make_truth()
        return self._truth

    def _make_truth(self) -> Truth:
        s = self._s
        yaw = math.atan2(math.sin(s.chi_rad - s.sideslip_rad), math.cos(s.chi_rad - s.sideslip_rad))
        return Truth(
            time_s=s.time_s, pos_ned_m=(s.north_m, s.east_m, s.down_m), alt_msl_m=s.start_alt_m - s.down_m,
            vel_ned_mps=s.vel_ned_mps, accel_ned_mps2=s.accel_ned_mps2, roll_rad=s.roll_rad, pitch_rad=s.pitch_rad,
            yaw_rad=yaw, euler_rates_radps=s.euler_rates, airspeed_tas_mps=s.airspeed_mps,
            alpha_rad=s.pitch_rad - s.gamma_rad, beta_rad=s.sideslip_rad, gamma_rad=s.gamma_rad,
            course_air_rad=s.chi_rad, wind_ned_mps=s.wind_ned_mps,
        )

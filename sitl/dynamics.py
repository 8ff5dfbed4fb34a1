"""A point-mass fixed-wing plant with coordinated-turn lateral dynamics and first-order attitude response.

Wind-axis point-mass equations (Beard & McLain 2012, ch. 9; seed 2, eqs. 3-10 and 3-11):
    m V'  = T cos(alpha) - D - m g sin(gamma)
    m V gamma' = (L + T sin(alpha)) cos(phi) - m g cos(gamma)
    m V cos(gamma) chi' = (L + T sin(alpha)) sin(phi)
with alpha = theta - gamma, L = q S (CL0 + CLa alpha), D = q S (CD0 + k CL^2), k = 1 / (pi e AR). Roll and pitch
follow their commands as first-order lags with rate limits: the flight controller's inner loops and the airframe
lumped together (the 6-DOF plant replaces this in its own issue). The rudder adds a flat, skidding yaw rate and a
sideslip, so that a rudder demand shows in the track and the heading.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, replace
from pathlib import Path

from companion.params import load_section, param
from sitl.atmosphere import G0_MPS2, density

AIRCRAFT_DIR = Path(__file__).parent / "aircraft"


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

    @property
    def aspect_ratio(self) -> float:
        return self.span_m**2 / self.wing_area_m2


@dataclass(frozen=True, slots=True)
class AttitudeResponse:
    """How fast the inner loops plus airframe follow roll and pitch demands (emulator profile data).

    Matched to ArduPlane 4.7 SITL's answers to SET_ATTITUDE_TARGET (scripts/compare_arduplane.py): 63 % rise
    0.43 s for a 30 deg roll step, 0.63 s for 60 deg (rate-limited), 0.39 s for a 7 deg pitch step.
    """

    roll_tau_s: float = 0.40
    roll_rate_max_radps: float = math.radians(62.0)
    pitch_tau_s: float = 0.37
    pitch_rate_max_radps: float = math.radians(60.0)


def load_airframe(model: str) -> Airframe:
    path = AIRCRAFT_DIR / f"{model}.toml"
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError as exc:
        known = ", ".join(sorted(p.stem for p in AIRCRAFT_DIR.glob("*.toml")))
        from companion.errors import ConfigError

        raise ConfigError(f"aircraft.model = {model!r}: no such airframe; known: {known}") from exc
    return load_section(Airframe, data.get("airframe", {}), path, "airframe")


@dataclass(slots=True)
class PlaneState:
    """Truth. Position NED about the start point; V, gamma, chi are air-relative."""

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
    vel_ned_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)  # ground velocity
    accel_ned_mps2: tuple[float, float, float] = (0.0, 0.0, 0.0)
    euler_rates: tuple[float, float, float] = (0.0, 0.0, 0.0)  # roll, pitch, yaw rates
    start_alt_m: float = 0.0

    @property
    def yaw_rad(self) -> float:
        return math.atan2(math.sin(self.chi_rad - self.sideslip_rad), math.cos(self.chi_rad - self.sideslip_rad))

    @property
    def alt_m(self) -> float:
        return self.start_alt_m - self.down_m


@dataclass(frozen=True, slots=True)
class Controls:
    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    throttle: float = 0.5  # 0..1
    rudder: float = 0.0  # -1..1


def _follow(value: float, target: float, tau_s: float, rate_max: float, dt: float) -> tuple[float, float]:
    rate = (target - value) / tau_s
    rate = max(-rate_max, min(rate_max, rate))
    return value + rate * dt, rate


class PointMassPlane:
    def __init__(self, airframe: Airframe, response: AttitudeResponse, state: PlaneState) -> None:
        self.af = airframe
        self.resp = response
        self.s = state
        self._k = 1.0 / (math.pi * airframe.oswald * airframe.aspect_ratio)

    def trim(self, airspeed_mps: float) -> tuple[float, float]:
        """(pitch, throttle) for level flight at this airspeed and the current altitude."""
        af = self.af
        qs = 0.5 * density(self.s.alt_m) * airspeed_mps**2 * af.wing_area_m2
        cl = af.mass_kg * G0_MPS2 / qs
        alpha = (cl - af.cl0) / af.cl_alpha_per_rad
        drag = qs * (af.cd0 + self._k * cl * cl)
        thrust_full = af.thrust_static_n * max(0.0, 1.0 - airspeed_mps / af.prop_speed_max_mps)
        return alpha, min(1.0, drag / max(thrust_full, 1e-6))

    def step(self, dt: float, u: Controls, wind_ned_mps: tuple[float, float, float]) -> None:
        s, af = self.s, self.af
        prev_vel = s.vel_ned_mps
        s.roll_rad, roll_rate = _follow(s.roll_rad, u.roll_rad, self.resp.roll_tau_s,
                                        self.resp.roll_rate_max_radps, dt)
        s.pitch_rad, pitch_rate = _follow(s.pitch_rad, u.pitch_rad, self.resp.pitch_tau_s,
                                          self.resp.pitch_rate_max_radps, dt)
        rudder = max(-1.0, min(1.0, u.rudder))
        s.sideslip_rad = -rudder * math.radians(af.rudder_sideslip_deg)

        v = max(s.airspeed_mps, 1.0)
        qs = 0.5 * density(s.alt_m) * v * v * af.wing_area_m2
        alpha = s.pitch_rad - s.gamma_rad
        cl = min(af.cl0 + af.cl_alpha_per_rad * alpha, af.cl_max)
        lift = qs * cl
        drag = qs * (af.cd0 + self._k * cl * cl + 0.5 * s.sideslip_rad**2)
        thrust = max(0.0, min(1.0, u.throttle)) * af.thrust_static_n * max(0.0, 1.0 - v / af.prop_speed_max_mps)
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
        s.time_s += dt


def initial_state(airframe: Airframe, response: AttitudeResponse, alt_m: float, airspeed_mps: float,
                  heading_rad: float, wind: tuple[float, float, float]) -> PointMassPlane:
    state = PlaneState(airspeed_mps=airspeed_mps, chi_rad=heading_rad, start_alt_m=alt_m)
    plane = PointMassPlane(airframe, response, state)
    pitch, _ = plane.trim(airspeed_mps)
    plane.s = replace(state, pitch_rad=pitch)
    plane.step(1e-3, Controls(0.0, pitch, plane.trim(airspeed_mps)[1], 0.0), wind)
    plane.s.accel_ned_mps2 = (0.0, 0.0, 0.0)
    return plane

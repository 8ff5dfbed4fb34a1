"""A point-mass fixed-wing for the guidance tests (not the SITL): a few lines of physics the numbers can be checked on.

- Roll and pitch follow their commands with first-order lags (the flight controller's attitude loops).
- Lift ``n = (alpha / alpha_trim) (V / V_trim)^2`` g (alpha = pitch - flight-path angle), flight-path angle rate
  ``g / V (n cos(phi) - cos(gamma))``; heading rate of a coordinated turn ``g tan(phi) / V``... from the lift's
  horizontal part ``n g sin(phi) / (V cos(gamma))``.
- Drag per unit mass ``d_trim (0.5 (V / V_trim)^2 + 0.5 n^2 (V_trim / V)^2)`` (half parasitic, half induced at
  trim; ``d_trim = g / (L/D)``), thrust per unit mass ``throttle * t_max``, with ``t_max`` set so full throttle climbs
  at ``climb_max`` at trim speed. Airspeed rate ``thrust - drag - g sin(gamma)``.
- Ground velocity = air velocity + a steady wind.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from companion.geo import LocalFrame
from companion.types import HeightDatum, NavOrigin, NavState

G = 9.80665
ORIGIN = NavOrigin(-35.36, 149.16, 0.0, HeightDatum.AMSL)
M_PER_DEG_LAT = 111_320.0  # the NavState's lat/lon only (guidance flies pos_ned_m)
FRAME = LocalFrame(ORIGIN.lat_deg, ORIGIN.lon_deg, 0.0)


@dataclass
class Plane:
    v_trim: float = 10.4
    lift_to_drag: float = 10.0
    climb_max: float = 5.0
    alpha_trim: float = math.radians(4.0)
    tau_roll_s: float = 0.3
    tau_pitch_s: float = 0.3
    wind_ne: tuple[float, float] = (0.0, 0.0)
    n: float = 0.0
    e: float = 0.0
    h: float = 100.0
    psi: float = 0.0
    v: float = 0.0
    gamma: float = 0.0
    phi: float = 0.0
    theta: float = 0.0
    time_s: float = 0.0

    def __post_init__(self) -> None:
        if self.v == 0.0:
            self.v = self.v_trim
        self.theta = self.gamma + self.alpha_trim
        self.d_trim = G / self.lift_to_drag
        self.t_max = self.d_trim + G * self.climb_max / self.v_trim

    @property
    def throttle_trim(self) -> float:
        return self.d_trim / self.t_max

    def step(self, dt: float, roll_cmd: float, pitch_cmd: float, throttle: float) -> None:
        self.phi += (roll_cmd - self.phi) * dt / self.tau_roll_s
        self.theta += (pitch_cmd - self.theta) * dt / self.tau_pitch_s
        alpha = self.theta - self.gamma
        load = (alpha / self.alpha_trim) * (self.v / self.v_trim) ** 2
        drag = self.d_trim * (0.5 * (self.v / self.v_trim) ** 2 + 0.5 * load * load * (self.v_trim / self.v) ** 2)
        v_dot = min(max(throttle, 0.0), 1.0) * self.t_max - drag - G * math.sin(self.gamma)
        gamma_dot = G / self.v * (load * math.cos(self.phi) - math.cos(self.gamma))
        psi_dot = load * G * math.sin(self.phi) / (self.v * math.cos(self.gamma))
        vh = self.v * math.cos(self.gamma)
        self.n += (vh * math.cos(self.psi) + self.wind_ne[0]) * dt
        self.e += (vh * math.sin(self.psi) + self.wind_ne[1]) * dt
        self.h += self.v * math.sin(self.gamma) * dt
        self.v = max(self.v + v_dot * dt, 1.0)
        self.gamma += gamma_dot * dt
        self.psi = math.atan2(math.sin(self.psi + psi_dot * dt), math.cos(self.psi + psi_dot * dt))
        self.time_s += dt

    def nav(self, *, airspeed: bool = True, wind_known: bool = True) -> NavState:
        vh = self.v * math.cos(self.gamma)
        vel = (vh * math.cos(self.psi) + self.wind_ne[0], vh * math.sin(self.psi) + self.wind_ne[1],
               -self.v * math.sin(self.gamma))
        lat = ORIGIN.lat_deg + self.n / M_PER_DEG_LAT
        lon = ORIGIN.lon_deg + self.e / (M_PER_DEG_LAT * math.cos(math.radians(ORIGIN.lat_deg)))
        return NavState(round(self.time_s * 1e6), lat, lon, self.h, (self.n, self.e, -self.h), vel, self.phi,
                        self.theta, self.psi, self.v if airspeed else None, self.v if airspeed else None, "model",
                        True, ORIGIN, self.wind_ne if wind_known else None)


def latlon(n_m: float, e_m: float) -> tuple[float, float]:
    """The geodetic position of a point of the local frame about ORIGIN."""
    lat, lon, _ = FRAME.to_geodetic(n_m, e_m, 0.0)
    return lat, lon

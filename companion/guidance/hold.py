"""Heading-and-altitude hold: a first guidance law, to be replaced by path following and TECS.

Lateral: the heading error closes with time constant tau, as a turn rate; the bank of a coordinated turn at that
rate is ``atan(V psi_dot / g)`` (Beard & McLain 2012, eq. 9.16), limited to the maximum bank.
Longitudinal: the height error becomes a climb-rate demand (time constant, limited), flown with pitch
(flight-path angle ``asin(h_dot / V)`` plus a proportional-integral term on the climb-rate error); airspeed with
thrust (trim + proportional-integral on airspeed error + a climb feed-forward).
The speed in these formulas is the true airspeed, else the calibrated one, else the ground speed (at least 3 m/s).
Parameters and target: one :class:`~companion.config.HoldConfig`, in SI units.
"""

from __future__ import annotations

import math

from companion.config import HoldConfig
from companion.geo import wrap_pi
from companion.types import AttitudeSetpoint, GuidanceOutput, HoldTarget, NavState, Sample

G_MPS2 = 9.80665
MIN_SPEED_MPS = 3.0
MAX_STEP_S = 0.5  # longer gaps do not wind the integrators


class HeadingAltitudeHold:
    def __init__(self, config: HoldConfig) -> None:
        self.config = config
        self.target = HoldTarget(config.heading_rad, config.alt_msl_m, config.airspeed_mps)
        self.reset()

    def reset(self) -> None:
        self._last_us: int | None = None
        self._pitch_i = 0.0
        self._thrust_i = 0.0

    def observe(self, sample: Sample) -> None:
        pass  # a hold needs nothing but the estimate

    def not_ready(self) -> str | None:
        return None

    def mission_seq(self) -> int | None:
        return None

    def update(self, nav: NavState) -> GuidanceOutput:
        g, target = self.config, self.target
        dt = 0.0 if self._last_us is None else min(max((nav.time_us - self._last_us) * 1e-6, 0.0), MAX_STEP_S)
        self._last_us = nav.time_us
        ground_speed = math.hypot(nav.vel_ned_mps[0], nav.vel_ned_mps[1])
        airspeed = nav.airspeed_tas_mps if nav.airspeed_tas_mps is not None else nav.airspeed_cas_mps
        speed = max(airspeed if airspeed is not None else ground_speed, MIN_SPEED_MPS)

        heading_err = wrap_pi(target.heading_rad - nav.yaw_rad)
        turn_rate = heading_err / g.heading_tau_s
        roll = _clip(math.atan(speed * turn_rate / G_MPS2), g.max_bank_rad)

        climb_cmd = _clip((target.alt_msl_m - nav.alt_msl_m) / g.alt_tau_s, g.max_climb_mps)
        climb_err = climb_cmd - (-nav.vel_ned_mps[2])
        gamma_cmd = math.asin(max(-1.0, min(1.0, climb_cmd / speed)))
        pitch_unsat = gamma_cmd + g.pitch_per_climb_rad_per_mps * climb_err + self._pitch_i
        if g.pitch_min_rad < pitch_unsat < g.pitch_max_rad:  # integrate only when not saturated (anti-windup)
            self._pitch_i += g.pitch_integral_rad_per_m * climb_err * dt
        pitch = min(max(pitch_unsat, g.pitch_min_rad), g.pitch_max_rad)

        speed_err = target.airspeed_mps - speed
        thrust_unsat = g.thrust_trim + g.thrust_per_mps * speed_err + g.thrust_per_climb * climb_cmd + self._thrust_i
        if 0.0 < thrust_unsat < 1.0:
            self._thrust_i += g.thrust_integral_per_ms * speed_err * dt
        thrust = min(max(thrust_unsat, 0.0), 1.0)
        return GuidanceOutput(AttitudeSetpoint(nav.time_us, roll, pitch, target.heading_rad, thrust))


def _clip(value: float, limit: float) -> float:
    return min(max(value, -limit), limit)

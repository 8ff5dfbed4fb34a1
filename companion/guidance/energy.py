"""Total energy control (TECS; Lambregts 1983, ArduPilot ``AP_TECS``, PX4 ``src/lib/tecs``): height and airspeed
with pitch and throttle.

Energies are per unit weight, in metres: potential ``h``, kinetic ``V^2 / (2 g)``; their rates are in m/s, so a climb
of 1 m/s and an acceleration of ``g / V`` m/s^2 are the same energy rate. That makes the law scale-free: one
configuration flies a 10 m/s and a 22 m/s aircraft.

- Demands: climb rate ``(h_t - h) / time_const + height_rate_ff * h_t_dot`` (the target's own rate fed forward:
  a mission leg's altitude ramp is then flown without a lag) limited to [-sink_max, min(climb_rate, climb_max)],
  rate-limited by ``vert_accel_max`` (no overshoot from a step); airspeed rate ``(V_t - V) / speed_time_const``,
  limited.
- Total energy rate ``h_dot + V V_dot / g`` -> throttle: ``trim + (dem + damping * err + integral) / range`` with the
  throttle's energy-rate range ``climb_max + sink_min`` (full throttle climbs at climb_max, idle sinks at sink_min,
  ArduPilot's STEdot_max / STEdot_min), plus the bank's induced drag ``(1/cos^2 phi - 1) * induced_drag_ratio * V``
  (ArduPilot's TECS_RLL2THR, here in energy-rate units).
- Energy balance rate ``spe_w h_dot - ske_w V V_dot / g`` (weights from speed_weight w: spe_w = min(2 - w, 1),
  ske_w = min(w, 1)) -> pitch: ``(dem + damping * err + integral) / V`` (a flight-path angle), limited.
- Integrators are frozen while their output is saturated in the direction they would push (anti-windup); the pitch
  integrator starts from the attitude at engagement (its angle of attack) so engagement is bumpless. The throttle
  integrator is the trim the law has learned (``throttle_trim`` + it): the airspeed-rate filter's thrust model counts
  the throttle's departure from that, so a ``throttle_trim`` that is not the aircraft's own is no phantom thrust.
- Underspeed (airspeed below ``underspeed_ratio * V_t``): full throttle and speed weight 2 (pitch flies airspeed:
  nose down first), until the airspeed is back above ``(underspeed_ratio + 0.05) * V_t``.
- No airspeed measurement: the synthetic airspeed ``|v_ground - wind|`` (the horizontal speed through the air
  mass) when a wind estimate exists; with no wind estimate either, height priority (speed weight 0) and the target
  airspeed stands in for V in the scaling, the throttle flying the climb-rate demand from trim. Diagnostics say which
  (``airspeed_source`` 0 measured, 1 synthetic, 2 none).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from companion.config import TecsConfig

G_MPS2 = 9.80665
MIN_SPEED_MPS = 3.0
MAX_STEP_S = 0.5  # longer gaps do not wind the integrators

AIRSPEED_MEASURED, AIRSPEED_SYNTHETIC, AIRSPEED_NONE = 0, 1, 2


@dataclass(frozen=True, slots=True)
class EnergyCommand:
    pitch_rad: float
    throttle: float
    climb_dem_mps: float
    speed_rate_dem_mps2: float
    ste_rate_dem_mps: float
    ste_rate_mps: float
    seb_rate_dem_mps: float
    seb_rate_mps: float
    throttle_integ: float
    pitch_integ_mps: float
    speed_weight: float
    underspeed: bool
    airspeed_mps: float
    airspeed_source: int

    def diagnostics(self) -> dict[str, float]:
        return {
            "tecs.climb_dem_mps": self.climb_dem_mps, "tecs.speed_rate_dem_mps2": self.speed_rate_dem_mps2,
            "tecs.ste_rate_dem_mps": self.ste_rate_dem_mps, "tecs.ste_rate_mps": self.ste_rate_mps,
            "tecs.seb_rate_dem_mps": self.seb_rate_dem_mps, "tecs.seb_rate_mps": self.seb_rate_mps,
            "tecs.throttle_integ": self.throttle_integ, "tecs.pitch_integ_mps": self.pitch_integ_mps,
            "tecs.speed_weight": self.speed_weight, "tecs.underspeed": float(self.underspeed),
            "tecs.airspeed_mps": self.airspeed_mps, "tecs.airspeed_source": float(self.airspeed_source),
        }


class Tecs:
    def __init__(self, config: TecsConfig) -> None:
        self.config = config
        self.reset()

    def reset(self) -> None:
        self._last_us: int | None = None
        self._thr_i = 0.0
        self._pitch_i: float | None = None  # set from the attitude on the first update
        self._climb_dem: float | None = None
        self._speed: float | None = None
        self._speed_rate = 0.0
        self._underspeed = False
        self._throttle: float | None = None

    def update(self, time_us: int, height_m: float, climb_mps: float, airspeed_mps: float | None,
               height_target_m: float, airspeed_target_mps: float, pitch_rad: float, roll_rad: float,
               synthetic: bool = False, height_target_rate_mps: float = 0.0) -> EnergyCommand:
        """One step. ``airspeed_mps`` None: no airspeed at all (height priority, see the module's notes); give a
        synthetic one to fly on it. ``height_target_rate_mps``: how fast the height target itself moves (a ramp
        along a leg), ``height_rate_ff`` of it fed forward into the climb demand, within the same limits."""
        c = self.config
        dt = 0.0 if self._last_us is None else min(max((time_us - self._last_us) * 1e-6, 0.0), MAX_STEP_S)
        self._last_us = time_us
        have_speed = airspeed_mps is not None
        v = max(airspeed_mps if airspeed_mps is not None else airspeed_target_mps, MIN_SPEED_MPS)
        v_t = max(airspeed_target_mps, MIN_SPEED_MPS)

        # airspeed and its rate: a complementary filter. The fast parts of the airspeed rate are the exchange with
        # height, -g h_dot / V (from the climb rate), and the last throttle's departure from its trim (the throttle
        # range spans climb_max + sink_min of energy rate at the target airspeed, a thrust of that times g / V_t;
        # less the turn's induced drag); the slow rest (drag with speed, a trim that is not quite right) is tracked
        # from the airspeed measurement, critically damped with bandwidth 1 / speed_filter_s. A difference of raw
        # airspeeds (0.3 m/s of noise at 10 Hz) would be all noise, and a plain low-pass lags the exchange by its time
        # constant.
        span = c.climb_max_mps + c.sink_min_mps
        cos2 = max(math.cos(roll_rad) ** 2, 0.1)
        turn = (1.0 / cos2 - 1.0) * c.induced_drag_ratio * v
        # the throttle's departure from the trim it has learned (throttle_trim + the integrator): a throttle_trim that
        # is not the aircraft's own would otherwise be a steady phantom thrust the slow part must first cancel, and
        # every change of the integrator a new one
        last_thr = c.throttle_trim + self._thr_i if self._throttle is None else self._throttle
        model = -G_MPS2 * climb_mps / v + ((last_thr - c.throttle_trim - self._thr_i) * span - turn) * G_MPS2 / v_t
        if not have_speed or self._speed is None:
            self._speed, self._speed_rate = (v if have_speed else None), 0.0
        elif dt > 0.0:
            omega = 1.0 / c.speed_filter_s
            predicted = self._speed + (self._speed_rate + model) * dt
            innovation = v - predicted
            self._speed = predicted + 2.0 * omega * dt * innovation
            self._speed_rate += omega * omega * dt * innovation
        if self._speed is not None:
            v = max(self._speed, MIN_SPEED_MPS)
        v_dot = self._speed_rate + model if have_speed else 0.0

        # underspeed, with 5 % hysteresis
        if have_speed:
            if v < c.underspeed_ratio * v_t:
                self._underspeed = True
            elif v > (c.underspeed_ratio + 0.05) * v_t:
                self._underspeed = False
        else:
            self._underspeed = False
        w = 2.0 if self._underspeed else (c.speed_weight if have_speed else 0.0)
        spe_w, ske_w = min(2.0 - w, 1.0), min(w, 1.0)

        # demands
        climb_limit = min(c.climb_rate_mps, c.climb_max_mps)
        climb = min(max((height_target_m - height_m) / c.time_const_s + c.height_rate_ff * height_target_rate_mps,
                        -c.sink_max_mps), climb_limit)
        if self._climb_dem is None:
            self._climb_dem = min(max(climb_mps, -c.sink_max_mps), climb_limit)
        step = c.vert_accel_max_mps2 * dt
        self._climb_dem = min(max(climb, self._climb_dem - step), self._climb_dem + step)
        climb_dem = self._climb_dem
        speed_rate_dem = 0.0
        if have_speed:
            speed_rate_dem = min(max((v_t - v) / c.speed_time_const_s, -c.speed_accel_max_mps2),
                                 c.speed_accel_max_mps2)
        kin = v / G_MPS2
        ste_dem = climb_dem + kin * speed_rate_dem
        ste = climb_mps + kin * v_dot
        seb_dem = spe_w * climb_dem - ske_w * kin * speed_rate_dem
        seb = spe_w * climb_mps - ske_w * kin * v_dot

        # throttle
        ste_dem_lim = min(max(ste_dem, -c.sink_min_mps), c.climb_max_mps)
        ste_err = ste_dem_lim - ste
        thr_ff = c.throttle_trim + (ste_dem_lim + turn + c.throttle_damping * ste_err) / span
        thr_unsat = thr_ff + self._thr_i
        if self._underspeed:
            throttle = c.throttle_max
        else:
            throttle = min(max(thr_unsat, c.throttle_min), c.throttle_max)
            if (thr_unsat < c.throttle_max or ste_err < 0.0) and (thr_unsat > c.throttle_min or ste_err > 0.0):
                self._thr_i += c.throttle_integral_per_s * ste_err * dt / span
            lim = c.throttle_max - c.throttle_min
            self._thr_i = min(max(self._thr_i, -lim), lim)
        self._throttle = throttle

        # pitch: an energy-balance rate over V is a flight-path angle
        if self._pitch_i is None:  # bumpless: the integrator holds the angle of attack the aircraft flies at
            gamma = math.asin(min(max(climb_mps / v, -1.0), 1.0))
            self._pitch_i = (pitch_rad - gamma) * v
        seb_err = seb_dem - seb
        pitch_unsat = (seb_dem + c.pitch_damping * seb_err + self._pitch_i) / v
        pitch = min(max(pitch_unsat, c.pitch_min_rad), c.pitch_max_rad)
        if (pitch_unsat < c.pitch_max_rad or seb_err < 0.0) and (pitch_unsat > c.pitch_min_rad or seb_err > 0.0):
            self._pitch_i += c.pitch_integral_per_s * seb_err * dt
        return EnergyCommand(pitch, throttle, climb_dem, speed_rate_dem, ste_dem, ste, seb_dem, seb, self._thr_i,
                             self._pitch_i, w, self._underspeed, v,
                             _source(have_speed, synthetic))


def _source(have_speed: bool, synthetic: bool) -> int:
    if not have_speed:
        return AIRSPEED_NONE
    return AIRSPEED_SYNTHETIC if synthetic else AIRSPEED_MEASURED

"""The flight controller's inner loop: roll and pitch demands to aileron and elevator; throttle slew.

Two attitude loops, one shape (:class:`AttitudeLoop`), picked at set-up by the plant they fly:

- :class:`AttitudeController`, for the point mass (whose surfaces *are* rates): each axis asks for the rate that
  closes its error in ``tau`` (a first-order lag), as a fraction of the rate a full deflection gives, saturating at
  full deflection. Run at the plant's integration step, it makes the point mass follow its demands as the old lumped
  first-order response did.
- :class:`ArduPlaneAttitude`, for a plant with real moments (the 6-DOF): ArduPlane's AP_RollController and
  AP_PitchController (ArduPilot ``libraries/APM_Control``, the AC_PID rate loop of 4.1 and later). The angle error
  over TCONST is a demanded rate (limited to RMAX), the rate loop is AC_PID with the target filtered at FLTT and the
  derivative at FLTD, run on the rate scaled by the speed scaler squared (``SCALING_SPEED / airspeed``), plus a feed
  forward ``FF * rate * scaler / EAS2TAS``; the sum is in notional degrees of deflection, 45 = full travel. The
  integrator stops growing while the output is saturated (and below AIRSPEED_MIN). Pitch adds ArduPlane's turn
  coordination rate ``cos(pitch) |g / V tan(roll) sin(roll)| PTCH2SRV_RLL``. Rudder: a commanded rudder (GUIDED's
  yaw in q) goes straight out, as ArduPlane's ``forced_rpy_cd.z`` does; otherwise KFF_RDDRMIX of the aileron
  (YAW2SRV_DAMP is 0 in plane.parm, so the yaw damper contributes nothing). It runs once per 50 Hz loop, as
  ArduPlane's attitude loop does (SCHED_LOOP_RATE 50), on the flight controller's own estimate and gyro.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

from sitl.atmosphere import G0_MPS2
from sitl.fc.profile import AttitudeTuning
from sitl.plant import Surfaces

Vec3 = tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class SurfaceAuthority:
    """What a full deflection does, as the flight controller was tuned for (set-up data, from the airframe)."""

    roll_rate_full_radps: float = math.radians(62.0)
    pitch_rate_full_radps: float = math.radians(60.0)


@dataclass(frozen=True, slots=True)
class AttitudeInput:
    """What the attitude loop reads: the flight controller's attitude estimate, its (bias-corrected) gyro and its
    airspeed, never the plant."""

    roll_rad: float
    pitch_rad: float
    rates_frd_radps: Vec3
    airspeed_eas_mps: float | None  # None: no airspeed estimate
    eas2tas: float = 1.0


class AttitudeLoop(Protocol):
    rate_hz: float | None  # None: run at every plant step

    def surfaces(self, roll_cmd_rad: float, pitch_cmd_rad: float, rudder: float | None, throttle: float,
                 att: AttitudeInput, dt_s: float) -> Surfaces:
        """Surfaces for these demands; ``rudder`` None when nobody commands it (the loop mixes its own)."""
        ...


def _clip1(x: float) -> float:
    return max(-1.0, min(1.0, x))


class AttitudeController:
    """The point mass's first-order attitude loop."""

    rate_hz: float | None = None

    def __init__(self, tuning: AttitudeTuning, authority: SurfaceAuthority) -> None:
        self.tuning = tuning
        self.authority = authority

    def surfaces(self, roll_cmd_rad: float, pitch_cmd_rad: float, rudder: float | None, throttle: float,
                 att: AttitudeInput, dt_s: float = 0.0) -> Surfaces:
        t, a = self.tuning, self.authority
        aileron = _clip1((roll_cmd_rad - att.roll_rad) / t.roll_tau_s / a.roll_rate_full_radps)
        elevator = _clip1((pitch_cmd_rad - att.pitch_rad) / t.pitch_tau_s / a.pitch_rate_full_radps)
        return Surfaces(aileron, elevator, rudder or 0.0, throttle)


@dataclass(frozen=True, slots=True)
class RatePid:
    """One AC_PID rate loop as ArduPlane names its parameters (RLL_RATE_*, PTCH_RATE_*); IMAX in fractions of full
    travel (AC_PID runs in radians, 1 rad of output = 57.3 notional degrees, 45 = full)."""

    ff: float
    p: float
    i: float
    d: float
    imax: float = 0.666
    fltt_hz: float = 3.0
    flte_hz: float = 0.0  # 0: no error filter
    fltd_hz: float = 12.0


@dataclass(frozen=True, slots=True)
class ArduPlaneGains:
    """ArduPlane's attitude parameters, as Tools/autotest/models/plane.parm sets them for its SITL ``plane`` model
    (the rest at the AP_RollController / AP_PitchController / AC_PID / ArduPlane defaults)."""

    roll_tconst_s: float = 0.25  # RLL2SRV_TCONST
    roll_rmax_dps: float = 90.0  # RLL2SRV_RMAX
    roll: RatePid = field(default_factory=lambda: RatePid(ff=0.237212, p=0.3, i=0.25, d=0.017430))
    pitch_tconst_s: float = 0.25  # PTCH2SRV_TCONST
    pitch_rmax_up_dps: float = 90.0  # PTCH2SRV_RMAX_UP
    pitch_rmax_dn_dps: float = 90.0  # PTCH2SRV_RMAX_DN
    pitch: RatePid = field(default_factory=lambda: RatePid(ff=0.595723, p=0.15, i=0.11, d=0.007265))
    pitch_roll_ff: float = 1.0  # PTCH2SRV_RLL
    rudder_mix: float = 0.5  # KFF_RDDRMIX
    scaling_speed_mps: float = 15.0  # SCALING_SPEED
    airspeed_min_mps: float = 10.0  # AIRSPEED_MIN
    airspeed_max_mps: float = 30.0  # AIRSPEED_MAX
    rate_hz: float = 50.0  # SCHED_LOOP_RATE


def _alpha(dt: float, hz: float) -> float:
    """AC_PID's first-order filter coefficient (1 when the filter is off)."""
    return 1.0 if hz <= 0.0 else dt / (dt + 1.0 / (2.0 * math.pi * hz))


class AcPid:
    """ArduPilot's AC_PID, as the fixed-wing rate loops use it (no slew limiter, no notch)."""

    def __init__(self, g: RatePid) -> None:
        self.g = g
        self.reset()

    def reset(self) -> None:
        self.target = 0.0
        self.error = 0.0
        self.derivative = 0.0
        self.integrator = 0.0
        self._fresh = True

    def update(self, target: float, measurement: float, dt: float, limit: bool) -> tuple[float, float, float]:
        """(P, I, D) in output units (radians of notional deflection); the feed forward is ``ff()``."""
        g = self.g
        if self._fresh:
            self.target, self.error, self.derivative, self._fresh = target, target - measurement, 0.0, False
        else:
            last = self.error
            self.target += _alpha(dt, g.fltt_hz) * (target - self.target)
            self.error += _alpha(dt, g.flte_hz) * ((self.target - measurement) - self.error)
            if dt > 0.0:
                self.derivative += _alpha(dt, g.fltd_hz) * ((self.error - last) / dt - self.derivative)
        if g.i > 0.0 and dt > 0.0:
            delta = self.error * g.i * dt
            if not limit or delta * self.integrator < 0.0:  # while limited, only shrink
                self.integrator = max(-g.imax, min(g.imax, self.integrator + delta))
        else:
            self.integrator = 0.0
        return self.error * g.p, self.integrator, self.derivative * g.d

    def ff(self) -> float:
        return self.target * self.g.ff


class ArduPlaneAttitude:
    """ArduPlane's roll and pitch controllers (see the module's docstring) driving real surfaces."""

    def __init__(self, gains: ArduPlaneGains | None = None) -> None:
        self.gains = gains or ArduPlaneGains()
        self.rate_hz: float | None = self.gains.rate_hz
        self.roll_pid = AcPid(self.gains.roll)
        self.pitch_pid = AcPid(self.gains.pitch)
        self._last_roll_out = 0.0
        self._last_pitch_out = 0.0
        self.last_rates_dps = (0.0, 0.0)  # demanded roll and pitch rate, deg/s

    def speed_scaler(self, airspeed_eas_mps: float | None) -> float:
        """ArduPlane's get_speed_scaler(): SCALING_SPEED / airspeed, within its limits; 1 without airspeed."""
        g = self.gains
        if airspeed_eas_mps is None:
            return 1.0
        lo = min(0.5, g.scaling_speed_mps / (2.0 * g.airspeed_max_mps))
        hi = max(2.0, g.scaling_speed_mps / (0.7 * g.airspeed_min_mps))
        return max(lo, min(hi, g.scaling_speed_mps / max(airspeed_eas_mps, 1e-4)))

    def _rate_out(self, pid: AcPid, desired_dps: float, rate_radps: float, scaler: float, att: AttitudeInput,
                  last_out: float, dt: float) -> float:
        underspeed = att.airspeed_eas_mps is None or att.airspeed_eas_mps <= self.gains.airspeed_min_mps
        limit = abs(last_out) >= 45.0 or underspeed
        old_i = pid.integrator
        s2 = scaler * scaler
        p, i, d = pid.update(math.radians(desired_dps) * s2, rate_radps * s2, dt, limit)
        if underspeed:
            pid.integrator = i = old_i
        ff = math.degrees(pid.ff() / (scaler * att.eas2tas))
        return ff + math.degrees(p + i + d)

    def surfaces(self, roll_cmd_rad: float, pitch_cmd_rad: float, rudder: float | None, throttle: float,
                 att: AttitudeInput, dt_s: float) -> Surfaces:
        g = self.gains
        scaler = self.speed_scaler(att.airspeed_eas_mps)
        # roll: AP_RollController::get_servo_out
        roll_rate = math.degrees(roll_cmd_rad - att.roll_rad) / g.roll_tconst_s
        roll_rate = max(-g.roll_rmax_dps, min(g.roll_rmax_dps, roll_rate))
        roll_out = self._rate_out(self.roll_pid, roll_rate, att.rates_frd_radps[0], scaler, att,
                                  self._last_roll_out, dt_s)
        self._last_roll_out = roll_out
        # pitch: AP_PitchController::get_servo_out, with the turn coordination offset
        pitch_rate = math.degrees(pitch_cmd_rad - att.pitch_rad) / g.pitch_tconst_s
        pitch_rate = max(-g.pitch_rmax_dn_dps, min(g.pitch_rmax_up_dps, pitch_rate))
        bank = max(-math.radians(80.0), min(math.radians(80.0), att.roll_rad))
        speed = max((att.airspeed_eas_mps or g.airspeed_min_mps) * att.eas2tas, g.airspeed_min_mps)
        turn = abs(math.degrees(G0_MPS2 / speed * math.tan(bank) * math.sin(bank)))
        pitch_rate += math.cos(att.pitch_rad) * turn * g.pitch_roll_ff
        pitch_out = self._rate_out(self.pitch_pid, pitch_rate, att.rates_frd_radps[1], scaler, att,
                                   self._last_pitch_out, dt_s)
        self._last_pitch_out = pitch_out
        self.last_rates_dps = (roll_rate, pitch_rate)
        aileron = _clip1(roll_out / 45.0)
        elevator = _clip1(pitch_out / 45.0)
        rud = rudder if rudder is not None else _clip1(g.rudder_mix * aileron)
        return Surfaces(aileron, elevator, rud, throttle)


def slew(value: float, target: float, rate_per_s: float, dt_s: float) -> float:
    step = rate_per_s * dt_s
    return value + max(-step, min(step, target - value))

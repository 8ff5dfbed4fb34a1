"""Seed 1's pitch loops for the XB-MIA, as options of the emulated flight controller's pitch axis.

``[autopilot] pitch_controller = "seed1_compensator"``: the seed's C(s) = (2661 s^2 + 7982 s + 5321) / (s^2 + 30 s)
on the pitch error, elevator in radians (positive nose up), scaled by ``COMPENSATOR_SCALE_XB_MIA`` so that its
phase margin on our XB-MIA is the seed's required 50 deg (crossover 28.7 rad/s). As printed it crosses at
231 rad/s with 8 deg of margin, beyond a 50 Hz loop; scaled to cross where it does on the seed's own transfer
function (47.6 rad/s, 34 deg) it limit-cycles against the servo's 6 rad/s slew (studies/seed1.py, docs/seed1.md).
Written as C = k (2661 + 5321/30 / s - r / (s + 30)) with r = 30 2661 - 7982 - 5321/30, its integrator and lag
are integrated exactly over each step with the error held; the integrator is frozen while the surface saturates.

``"seed1_lqr"``: the LQR designed by studies/seed1.py on our 6-DOF's linearisation at the seed's trim
(10.36 m/s), elevator only, with integral action on the pitch error and Bryson weights; state feedback on the
deviations of body u, w (from the true airspeed and angle of attack) from trim, the pitch rate q, the pitch error,
and its integral. A flight controller has no angle of attack: then u comes from the airspeed alone and w is left
out (the closed-loop poles move from -8.11 +- 6.93i, -1.89 +- 1.48i, -0.69 to -8.58 +- 7.70i, -1.67 +- 1.56i,
-0.65: studies/seed1.py). ``LQR_GAIN_XB_MIA`` is pinned here; tests/studies/test_seed1.py recomputes it from the model.

Both are set up with the trim (elevator, airspeed, alpha) and the elevator's travel, never the plant, and run at
the attitude loop's rate on the flight controller's estimate (:class:`Seed1Attitude` wraps the profile's loop:
roll and rudder stay its own; the simulation's set-up calls :func:`seed1_attitude`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

from companion.errors import ConfigError
from sitl.fc.attitude import AttitudeInput, AttitudeLoop
from sitl.plant import Surfaces

PITCH_CONTROLLERS = ("default", "seed1_compensator", "seed1_lqr")

COMPENSATOR_NUM = (2661.0, 7982.0, 5321.0)  # s^2, s, 1
COMPENSATOR_DEN = (1.0, 30.0, 0.0)
COMPENSATOR_SCALE_XB_MIA = 0.021435  # studies.seed1: phase_margin_scale(ours, 50 deg)
# u, w, q, theta - theta_cmd, integral of the pitch error -> elevator (rad), u_e = -K x
LQR_GAIN_XB_MIA = (-0.030306, -0.065331, 0.48116, 3.3106, 3.4900)


class PitchState(Protocol):
    """What the pitch loops read of the aircraft (sitl.plant.Truth has it all)."""

    @property
    def pitch_rad(self) -> float: ...
    @property
    def alpha_rad(self) -> float | None: ...
    @property
    def airspeed_tas_mps(self) -> float: ...
    @property
    def body_rates_frd_radps(self) -> tuple[float, float, float]: ...


@dataclass(frozen=True, slots=True)
class PitchTrim:
    elevator: float  # normalised, -1..1
    airspeed_mps: float
    alpha_rad: float
    elevator_travel_rad: float


class CompensatorPitch:
    """The seed's C(s) on the pitch error; ``elevator()`` returns the normalised elevator, saturated at +-1."""

    def __init__(self, trim: PitchTrim, scale: float = COMPENSATOR_SCALE_XB_MIA) -> None:
        b2, b1, b0 = COMPENSATOR_NUM
        pole = COMPENSATOR_DEN[1]
        self.d = b2
        self.ki = b0 / pole  # residue at s = 0
        self.r = pole * b2 - b1 - b0 / pole  # C = d + ki / s - r / (s + pole)
        self.pole = pole
        self.scale = scale
        self.trim = trim
        self.integral = 0.0  # of the pitch error, rad s
        self.lag = 0.0  # state of 1 / (s + pole) driven by the error

    def reset(self) -> None:
        self.integral = 0.0
        self.lag = 0.0

    def elevator(self, pitch_cmd_rad: float, truth: PitchState, dt_s: float) -> float:
        e = pitch_cmd_rad - truth.pitch_rad
        a = math.exp(-self.pole * dt_s)
        lag = a * self.lag + (1.0 - a) / self.pole * e
        integral = self.integral + e * dt_s
        out_rad = self.scale * (self.d * e + self.ki * integral - self.r * lag)
        cmd = self.trim.elevator + out_rad / self.trim.elevator_travel_rad
        self.lag = lag
        if abs(cmd) < 1.0 or (cmd > 0) != (e > 0):  # no wind-up while saturated in the error's direction
            self.integral = integral
        return max(-1.0, min(1.0, cmd))


class LqrPitch:
    """State feedback u = -K [du, dw, q, theta - theta_cmd, integral]; normalised elevator, saturated at +-1."""

    def __init__(self, trim: PitchTrim, gain: tuple[float, ...] = LQR_GAIN_XB_MIA) -> None:
        self.k = gain
        self.trim = trim
        self.u0 = trim.airspeed_mps * math.cos(trim.alpha_rad)
        self.w0 = trim.airspeed_mps * math.sin(trim.alpha_rad)
        self.integral = 0.0

    def reset(self) -> None:
        self.integral = 0.0

    def elevator(self, pitch_cmd_rad: float, truth: PitchState, dt_s: float) -> float:
        v = truth.airspeed_tas_mps
        alpha = truth.alpha_rad
        if alpha is None:  # no alpha vane (a flight controller's estimate): u from the airspeed, w left out
            du, dw = v * math.cos(self.trim.alpha_rad) - self.u0, 0.0
        else:
            du, dw = v * math.cos(alpha) - self.u0, v * math.sin(alpha) - self.w0
        err = truth.pitch_rad - pitch_cmd_rad
        integral = self.integral + err * dt_s
        x = (du, dw, truth.body_rates_frd_radps[1], err, integral)
        out_rad = -sum(k * xi for k, xi in zip(self.k, x, strict=True))
        cmd = self.trim.elevator + out_rad / self.trim.elevator_travel_rad
        if abs(cmd) < 1.0 or (cmd > 0) == (err > 0):
            self.integral = integral
        return max(-1.0, min(1.0, cmd))


def make_pitch_controller(name: str, trim: PitchTrim) -> CompensatorPitch | LqrPitch | None:
    """The named seed-1 pitch loop, or None for the flight controller's default."""
    if name == "default":
        return None
    if name == "seed1_compensator":
        return CompensatorPitch(trim)
    if name == "seed1_lqr":
        return LqrPitch(trim)
    raise ConfigError(f"pitch_controller = {name!r}: one of {', '.join(PITCH_CONTROLLERS)}")


# --- the hook: an attitude loop whose pitch axis is one of these -------------------------------------------------
@dataclass(frozen=True, slots=True)
class _FromEstimate:
    """The flight controller's estimate as the pitch loops read it: no angle of attack."""

    pitch_rad: float
    alpha_rad: float | None
    airspeed_tas_mps: float
    body_rates_frd_radps: tuple[float, float, float]


class Seed1Attitude:
    """The profile's attitude loop for roll and rudder, a seed-1 loop for the elevator, at the same rate."""

    def __init__(self, inner: AttitudeLoop, pitch: CompensatorPitch | LqrPitch) -> None:
        self.inner = inner
        self.pitch = pitch
        self.rate_hz = inner.rate_hz

    def surfaces(self, roll_cmd_rad: float, pitch_cmd_rad: float, rudder: float | None, throttle: float,
                 att: AttitudeInput, dt_s: float) -> Surfaces:
        s = self.inner.surfaces(roll_cmd_rad, pitch_cmd_rad, rudder, throttle, att, dt_s)
        eas = att.airspeed_eas_mps if att.airspeed_eas_mps is not None else self.pitch.trim.airspeed_mps
        view = _FromEstimate(att.pitch_rad, None, eas * att.eas2tas, att.rates_frd_radps)
        return Surfaces(s.aileron, self.pitch.elevator(pitch_cmd_rad, view, dt_s), s.rudder, s.throttle)


def seed1_attitude(name: str, inner: AttitudeLoop | None, plant: object) -> AttitudeLoop | None:
    """Set-up: wrap the 6-DOF's attitude loop with the named pitch loop (``inner`` unchanged for "default")."""
    from sitl.plant.six_dof import SixDofPlant

    if name == "default":
        return inner
    if inner is None or not isinstance(plant, SixDofPlant) or plant.trim_result is None:
        raise ConfigError(f"pitch_controller = {name!r} flies a trimmed 6-DOF airframe (xb-mia-6dof)")
    tr = plant.trim_result
    pitch = make_pitch_controller(name, PitchTrim(tr.elevator, tr.airspeed_mps, tr.alpha_rad,
                                                  plant.model.travel_rad[1]))
    assert pitch is not None
    return Seed1Attitude(inner, pitch)

"""The flight controller's inner loop: roll and pitch demands to aileron and elevator; throttle slew.

Each axis asks for the rate that closes its error in ``tau`` (a first-order lag), as a fraction of the rate a full
deflection gives, saturating at full deflection. Run at the plant's integration step, it makes the point-mass plant
follow its demands exactly as the old lumped first-order response did.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sitl.fc.profile import AttitudeTuning
from sitl.plant import Surfaces, Truth


@dataclass(frozen=True, slots=True)
class SurfaceAuthority:
    """What a full deflection does, as the flight controller was tuned for (set-up data, from the airframe)."""

    roll_rate_full_radps: float = math.radians(62.0)
    pitch_rate_full_radps: float = math.radians(60.0)


def _clip1(x: float) -> float:
    return max(-1.0, min(1.0, x))


class AttitudeController:
    def __init__(self, tuning: AttitudeTuning, authority: SurfaceAuthority) -> None:
        self.tuning = tuning
        self.authority = authority

    def surfaces(self, roll_cmd_rad: float, pitch_cmd_rad: float, rudder: float, throttle: float,
                 truth: Truth) -> Surfaces:
        t, a = self.tuning, self.authority
        aileron = _clip1((roll_cmd_rad - truth.roll_rad) / t.roll_tau_s / a.roll_rate_full_radps)
        elevator = _clip1((pitch_cmd_rad - truth.pitch_rad) / t.pitch_tau_s / a.pitch_rate_full_radps)
        return Surfaces(aileron, elevator, rudder, throttle)


def slew(value: float, target: float, rate_per_s: float, dt_s: float) -> float:
    step = rate_per_s * dt_s
    return value + max(-step, min(step, target - value))

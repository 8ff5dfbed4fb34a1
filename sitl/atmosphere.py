"""ISA troposphere and a steady wind (turbulence and gusts come with the 6-DOF issue)."""

from __future__ import annotations

import math
from dataclasses import dataclass

G0_MPS2 = 9.80665
R_AIR = 287.053  # J/(kg K)
T0_K = 288.15
P0_PA = 101325.0
RHO0_KGPM3 = 1.225
LAPSE_KPM = -0.0065


def isa(alt_m: float) -> tuple[float, float, float]:
    """(temperature K, pressure Pa, density kg/m^3) at a geopotential altitude in the troposphere."""
    t = T0_K + LAPSE_KPM * alt_m
    p = P0_PA * (t / T0_K) ** (-G0_MPS2 / (R_AIR * LAPSE_KPM))
    return t, p, p / (R_AIR * t)


def density(alt_m: float) -> float:
    return isa(alt_m)[2]


@dataclass(frozen=True, slots=True)
class SteadyWind:
    north_mps: float = 0.0
    east_mps: float = 0.0
    down_mps: float = 0.0

    def at(self, _time_s: float, _alt_m: float) -> tuple[float, float, float]:
        return (self.north_mps, self.east_mps, self.down_mps)


def calibrated_airspeed(tas_mps: float, alt_m: float) -> float:
    """Equivalent airspeed (= calibrated at these speeds): TAS sqrt(rho / rho0)."""
    return tas_mps * math.sqrt(density(alt_m) / RHO0_KGPM3)

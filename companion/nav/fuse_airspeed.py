"""True-airspeed aiding: TAS = |v - [wind_n, wind_e, 0]| (EKF3/EKF2), which makes the wind observable.

ArduPlane reports the calibrated (equivalent) airspeed; TAS = CAS x sqrt(rho0 / rho) with the density of the ISA
atmosphere at the static pressure's own altitude (the baro chip's temperature is not the outside air's, so the ISA
temperature lapse stands in: an error of about 0.2 % per 1 K of ISA deviation). A sample reporting its TAS is used
as is.
"""

from __future__ import annotations

import math

import numpy as np

from companion.config import NavConfig
from companion.nav.ins_kernels import F64
from companion.types import AirData

RHO0_KGPM3 = 1.225  # ISA sea level
P0_PA, T0_K, LAPSE_KPM, R_AIR = 101325.0, 288.15, 0.0065, 287.05287
G0 = 9.80665


def isa_density(pressure_pa: float) -> float:
    """Air density of the ISA troposphere at a static pressure (temperature from the pressure altitude)."""
    t = T0_K * (pressure_pa / P0_PA) ** (LAPSE_KPM * R_AIR / G0)
    return float(pressure_pa / (R_AIR * t))


def tas_of(air: AirData, pressure_pa: float | None) -> float:
    """The sample's true airspeed: its own if it says, else from the CAS and the ISA density."""
    if air.tas_mps is not None:
        return air.tas_mps
    if pressure_pa is None or pressure_pa <= 0.0:
        return air.cas_mps
    return air.cas_mps * math.sqrt(RHO0_KGPM3 / isa_density(pressure_pa))


def tas_noise(cfg: NavConfig) -> F64:
    """(TAS noise variance (m/s)^2, gate) for :func:`companion.nav.ins_kernels` ``air_fuse``."""
    return np.array([cfg.tas_noise_mps ** 2, cfg.tas_gate])

"""Baro height: the pressure altitude's change since the origin, h_baro = -p_down + offset.

The offset state (the 18th error state) absorbs what the pressure altitude gets wrong slowly (weather, the ISA
model, static-port error with airspeed), estimated against the GPS height: without it a 3 m baro noise floor and a
drifting baro would pull the GPS-aided height. The baro's reference is its own pressure altitude at the first sample
after the origin is set.
"""

from __future__ import annotations

import numpy as np

from companion.config import NavConfig
from companion.nav.ins_kernels import F64


def baro_noise(cfg: NavConfig) -> F64:
    """(baro noise variance m^2, gate) for :func:`companion.nav.ins_kernels` ``baro_fuse``."""
    return np.array([cfg.baro_noise_m ** 2, cfg.baro_gate])

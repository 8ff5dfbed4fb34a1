"""Synthetic sideslip: a fixed wing flies with the air on its nose, so beta = v_air_y / v_air_x = 0 is observed with
R = 0.03 rad^2 (EKF3), fused with each airspeed sample while flying. It ties the yaw to the air-relative velocity
and helps the wind estimate; it is what keeps dead reckoning on airspeed honest in yaw.
"""

from __future__ import annotations

import numpy as np

from companion.config import NavConfig
from companion.nav.ins_kernels import F64, NE, Kernels


def sideslip_arrays(k: Kernels, x: F64, cfg: NavConfig) -> tuple[F64, F64, F64, F64, F64] | None:
    """innovation, H, R, gate, group; None when the body-x air velocity is too small to define beta."""
    innov, H = np.empty(1), np.empty((1, NE))
    if k.sideslip_model(x, innov, H) < max(cfg.min_airspeed_mps, 1.0):
        return None
    return innov, H, np.array([cfg.sideslip_noise_rad ** 2]), np.array([cfg.sideslip_gate]), np.zeros(1)

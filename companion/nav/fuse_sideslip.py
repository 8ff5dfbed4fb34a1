"""Synthetic sideslip: a fixed wing flies with the air on its nose, so beta = v_air_y / v_air_x = 0 is observed with
R = 0.03 rad^2 (EKF3), fused with each airspeed sample while flying. It ties the yaw to the air-relative velocity
and helps the wind estimate; it is what keeps dead reckoning on airspeed honest in yaw.
"""

from __future__ import annotations

import numpy as np

from companion.config import NavConfig
from companion.nav.ins_kernels import F64


def sideslip_noise(cfg: NavConfig) -> F64:
    """(sideslip noise variance rad^2, gate), fused after each TAS by ``air_fuse`` (companion.nav.ins_kernels)."""
    return np.array([cfg.sideslip_noise_rad ** 2, cfg.sideslip_gate])


def sideslip_min_speed_mps(cfg: NavConfig) -> float:
    """Below this body-x air velocity beta is not defined and not fused."""
    return max(cfg.min_airspeed_mps, 1.0)

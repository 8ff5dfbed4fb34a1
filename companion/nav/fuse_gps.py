"""GPS aiding: NED velocity (north, east) and position (north, east, down) at the antenna.

Noise: the receiver's reported accuracies with floors (EKF3: max(sAcc, 0.5 m/s), max(hAcc, 0.5 m)); HDOP x 1 m
stands in for hAcc when only HDOP is reported. GPS_RAW_INT has no vertical velocity, so it is not fused (height
and baro carry the vertical channel). Gating groups as EKF3: horizontal velocity, horizontal position and height
are accepted or rejected each as a whole. The measurement is valid ``gps_delay_s`` before its arrival stamp and is
fused at the delayed horizon (see :mod:`companion.nav.ins_ekf`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from companion.config import NavConfig
from companion.nav.ins_kernels import F64, NE, Kernels
from companion.nav.origin import Origin
from companion.types import GpsFix

GROUP_VEL, GROUP_POS, GROUP_HGT = 0.0, 1.0, 2.0
GROUPS = np.array([GROUP_VEL, GROUP_VEL, GROUP_POS, GROUP_POS, GROUP_HGT])


@dataclass(frozen=True, slots=True)
class GpsMeasurement:
    time_valid_us: int
    meas: F64  # (5,): vn, ve, pn, pe, pd about the origin
    var: F64  # (5,) noise variances of the fused rows
    speed_mps: float
    course_rad: float
    has_velocity: bool  # False for a fix without ground speed and course (NMEA GGA without RMC): position only


def gps_measurement(fix: GpsFix, origin: Origin, cfg: NavConfig) -> GpsMeasurement:
    """The fix in the local frame with its noise; valid ``gps_delay_s`` before it arrived."""
    n, e, d = origin.frame.to_ned(fix.lat_deg, fix.lon_deg, fix.alt_msl_m + origin.geoid_sep_m)
    has_velocity = fix.ground_speed_mps is not None and fix.course_rad is not None
    speed = fix.ground_speed_mps or 0.0
    course = fix.course_rad or 0.0
    h_acc = fix.h_acc_m if fix.h_acc_m is not None else (fix.hdop if fix.hdop is not None else cfg.gps_pos_noise_m)
    v_acc = fix.v_acc_m if fix.v_acc_m is not None else 1.5 * h_acc
    s_acc = fix.vel_acc_mps if fix.vel_acc_mps is not None else cfg.gps_vel_noise_mps
    pos_var = max(h_acc, cfg.gps_pos_noise_m) ** 2
    hgt_var = max(v_acc, cfg.gps_hgt_noise_m) ** 2
    vel_var = max(s_acc, cfg.gps_vel_noise_mps) ** 2
    meas = np.array([speed * math.cos(course), speed * math.sin(course), n, e, d])
    var = np.array([vel_var, vel_var, pos_var, pos_var, hgt_var])
    return GpsMeasurement(fix.time_us - round(cfg.gps_delay_s * 1e6), meas, var, speed, course, has_velocity)


def gps_gates(cfg: NavConfig) -> F64:
    return np.array([cfg.gps_vel_gate, cfg.gps_vel_gate, cfg.gps_pos_gate, cfg.gps_pos_gate, cfg.gps_hgt_gate])


def gps_arrays(k: Kernels, x: F64, gyro: F64, lever: F64, m: GpsMeasurement, dt_ahead: float,
               gates: F64) -> tuple[F64, F64, F64, F64, F64]:
    """innovations, H, R, gates, groups of the fused rows (``gates`` from :func:`gps_gates`): all five, or the
    three position rows of a fix without velocity."""
    innov, H = np.empty(5), np.empty((5, NE))
    k.gps_model(x, gyro, lever, m.meas, dt_ahead, innov, H)
    if not m.has_velocity:
        return innov[2:], H[2:], m.var[2:], gates[2:], GROUPS[2:]
    return innov, H, m.var, gates, GROUPS

"""GPS aiding: NED velocity (north, east) and position (north, east, down) at the antenna.

Noise: the receiver's reported accuracies with floors (EKF3: max(sAcc, 0.5 m/s), max(hAcc, 0.5 m)); HDOP x 1 m
stands in for hAcc when only HDOP is reported. GPS_RAW_INT has no vertical velocity, so it is not fused (height
and baro carry the vertical channel). Gating groups as EKF3: horizontal velocity, horizontal position and height
are accepted or rejected each as a whole (``GPS_GROUPS``, fused by ``gps_fuse`` in :mod:`companion.nav.ins_kernels`).
The measurement is valid ``gps_delay_s`` before its arrival stamp and is fused at the delayed horizon (see
:mod:`companion.nav.ins_ekf`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from companion.config import NavConfig
from companion.nav.ins_kernels import F64
from companion.nav.origin import Origin
from companion.types import GpsFix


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

"""A known trajectory and the sensors on it, for the INS filter's tests (numpy, seeded).

Level coordinated flight at constant airspeed in a constant wind: heading rate r(t) given (smooth ramps), bank
phi = atan(V r / g), pitch 0 (no angle of attack), so the specific force has no lateral component. The truth is made
on a 1 kHz grid (trapezoid integration of the ground velocity), the sensors sampled from it:
IMU (FRD specific force and body rates + bias + white noise), GPS (delayed, white noise), TAS, baro.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from companion.geo import LocalFrame
from companion.types import AirData, BaroSample, GpsFix, ImuSample, Sample

G = 9.80665
LAT0, LON0, ALT0 = 47.0, 8.0, 500.0


@dataclass
class Truth:
    t_s: np.ndarray
    pos_ned_m: np.ndarray
    vel_ned_mps: np.ndarray
    roll: np.ndarray
    pitch: np.ndarray
    yaw: np.ndarray


@dataclass
class Scenario:
    duration_s: float = 120.0
    airspeed_mps: float = 20.0
    wind_ne_mps: tuple[float, float] = (0.0, 0.0)
    yaw0_rad: float = math.radians(30.0)
    turns: tuple[tuple[float, float, float], ...] = ((40.0, 30.0, 0.15),)  # (start s, length s, rate rad/s)
    imu_hz: float = 50.0
    gps_hz: float = 5.0
    gps_delay_s: float = 0.2
    gps_pos_sigma_m: float = 0.5
    gps_hgt_sigma_m: float = 0.8
    gps_vel_sigma_mps: float = 0.2
    gyro_sigma_radps: float = 0.003
    accel_sigma_mps2: float = 0.05
    gyro_bias_radps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gyro_bias_step: tuple[float, tuple[float, float, float]] | None = None  # (time s, new bias)
    tas_sigma_mps: float = 0.3
    baro_sigma_m: float = 0.3
    gps_outage: tuple[float, float] | None = None  # (start s, end s) arrival times without GPS
    gps_jump: tuple[float, float, float] | None = None  # (start s, end s, north offset m)
    seed: int = 1
    extra: dict[str, float] = field(default_factory=dict)


def heading_rate(sc: Scenario) -> Callable[[np.ndarray], np.ndarray]:
    def rate(t: np.ndarray) -> np.ndarray:
        r = np.zeros_like(t)
        for start, length, value in sc.turns:
            ramp = 3.0
            up = 0.5 * (1 + np.tanh((t - start - ramp) / (ramp / 3)))
            down = 0.5 * (1 + np.tanh((t - start - length + ramp) / (ramp / 3)))
            r += value * (up - down)
        return r
    return rate


def truth(sc: Scenario) -> Truth:
    dt = 1e-3
    t = np.arange(0.0, sc.duration_s + 1.0, dt)
    r = heading_rate(sc)(t)
    yaw = sc.yaw0_rad + np.concatenate([[0.0], np.cumsum(0.5 * (r[1:] + r[:-1]) * dt)])
    v = sc.airspeed_mps
    vel = np.stack([v * np.cos(yaw) + sc.wind_ne_mps[0], v * np.sin(yaw) + sc.wind_ne_mps[1], np.zeros_like(t)], 1)
    pos = np.concatenate([np.zeros((1, 3)), np.cumsum(0.5 * (vel[1:] + vel[:-1]) * dt, axis=0)])
    roll = np.arctan(v * r / G)
    return Truth(t, pos, vel, roll, np.zeros_like(t), yaw)


def _dcm(roll: float, pitch: float, yaw: float) -> np.ndarray:
    cr, sr, cp, sp, cy, sy = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch), math.cos(yaw), \
        math.sin(yaw)
    return np.array([[cp * cy, sr * sp * cy - cr * sy, cr * sp * cy + sr * sy],
                     [cp * sy, sr * sp * sy + cr * cy, cr * sp * sy - sr * cy],
                     [-sp, sr * cp, cr * cp]])


def samples(sc: Scenario) -> tuple[list[Sample], Truth]:
    """Every sensor sample in arrival order, and the truth (1 kHz)."""
    tr = truth(sc)
    rng = np.random.default_rng(sc.seed)
    dt = tr.t_s[1] - tr.t_s[0]
    rate = heading_rate(sc)(tr.t_s)
    roll_dot = np.gradient(tr.roll, dt)
    acc_ned = np.gradient(tr.vel_ned_mps, dt, axis=0)
    out: list[tuple[int, int, Sample]] = []
    frame = LocalFrame(LAT0, LON0, ALT0)
    step = round(1.0 / sc.imu_hz / dt)
    for i in range(0, len(tr.t_s) - 1, step):
        ts = tr.t_s[i]
        if ts > sc.duration_s:
            break
        phi, psi = tr.roll[i], tr.yaw[i]
        R = _dcm(phi, 0.0, psi)
        f = R.T @ (acc_ned[i] - np.array([0.0, 0.0, G]))
        w = np.array([roll_dot[i], rate[i] * math.sin(phi), rate[i] * math.cos(phi)])
        bias = np.array(sc.gyro_bias_radps)
        if sc.gyro_bias_step is not None and ts >= sc.gyro_bias_step[0]:
            bias = np.array(sc.gyro_bias_step[1])
        gyro = w + bias + rng.normal(0.0, sc.gyro_sigma_radps, 3)
        acc = f + rng.normal(0.0, sc.accel_sigma_mps2, 3)
        us = round(ts * 1e6)
        out.append((us, 0, ImuSample(us, tuple(acc), tuple(gyro))))
    gstep = round(1.0 / sc.gps_hz / dt)
    for i in range(0, len(tr.t_s), gstep):
        ts = tr.t_s[i]
        arrive = ts + sc.gps_delay_s
        if arrive > sc.duration_s:
            break
        if sc.gps_outage is not None and sc.gps_outage[0] <= arrive < sc.gps_outage[1]:
            continue
        p = tr.pos_ned_m[i] + rng.normal(0.0, 1.0, 3) * [sc.gps_pos_sigma_m, sc.gps_pos_sigma_m, sc.gps_hgt_sigma_m]
        if sc.gps_jump is not None and sc.gps_jump[0] <= arrive < sc.gps_jump[1]:
            p[0] += sc.gps_jump[2]
        v = tr.vel_ned_mps[i, :2] + rng.normal(0.0, sc.gps_vel_sigma_mps, 2)
        lat, lon, h = frame.to_geodetic(*p)
        us = round(arrive * 1e6)
        out.append((us, 1, GpsFix(us, 3, lat, lon, h, float(math.hypot(*v)), float(math.atan2(v[1], v[0])),
                                  12, 0.8, 1.2, h_acc_m=sc.gps_pos_sigma_m, v_acc_m=sc.gps_hgt_sigma_m,
                                  vel_acc_mps=sc.gps_vel_sigma_mps)))
    astep = round(0.1 / dt)
    for i in range(0, len(tr.t_s), astep):
        ts = tr.t_s[i]
        if ts > sc.duration_s:
            break
        us = round(ts * 1e6)
        tas = sc.airspeed_mps + rng.normal(0.0, sc.tas_sigma_mps)
        out.append((us, 2, AirData(us, tas, True, False, "test", tas_mps=tas)))
        alt = ALT0 - tr.pos_ned_m[i, 2] + rng.normal(0.0, sc.baro_sigma_m)
        press = 101325.0 * (1 - 2.25577e-5 * alt) ** 5.25588
        out.append((us, 3, BaroSample(us, press, None, alt)))
    out.sort(key=lambda e: (e[0], e[1]))
    return [s for _, _, s in out], tr


def truth_at(tr: Truth, time_us: int) -> tuple[np.ndarray, np.ndarray, float, float, float]:
    i = min(round(time_us * 1e-6 / (tr.t_s[1] - tr.t_s[0])), len(tr.t_s) - 1)
    return tr.pos_ned_m[i], tr.vel_ned_mps[i], tr.roll[i], tr.pitch[i], tr.yaw[i]

#!/usr/bin/env python3
"""The INS filter's cost, side by side in one run: plain numpy kernels, numba-compiled kernels, and the same filter
expressed on filterpy's ExtendedKalmanFilter (the reference: ``predict_x`` overridden to step the nominal state,
``F`` set to the error-state Jacobian before each predict, ``update`` with the GPS H and h(x); 18 error states).

Medians in microseconds over many steps, each on a filter initialised by 10 s of level flight:
- IMU predict: one error-state prediction (nominal step + F P F^T + Q + constraints);
- IMU sample: everything ``InsEkf.update(ImuSample)`` does (buffer, output predictor, delayed predict);
- GPS update: one fix fused (5 scalars: NE velocity, NED position; H built, gated, injected);
- airspeed update: TAS + synthetic sideslip.
The share of one core at 250 Hz IMU counts 250 IMU samples, 5 GPS fixes, 10 airspeed and 10 baro updates per
second (the output re-propagation after fusions included in the IMU sample cost it causes).

    .venv/bin/python scripts/bench_ins.py [--steps 3000]
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import json
import math
import statistics
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter

from companion.config import NavConfig
from companion.geo import LocalFrame
from companion.nav.fuse_gps import GpsMeasurement
from companion.nav.ins_ekf import G_MPS2, InsEkf
from companion.nav.ins_kernels import DBA, DBG, DP, DV, NE, PLAIN, TH, numba_available
from companion.types import AirData, BaroSample, GpsFix, ImuSample

LAT0, LON0, ALT0 = 47.0, 8.0, 500.0
SPEED = 20.0


def level_flight(cfg: NavConfig, seconds: float = 10.0, imu_hz: float = 250.0) -> InsEkf:
    """A filter after ``seconds`` of level flight north at 20 m/s (noisy IMU, 5 Hz GPS, 10 Hz air data)."""
    rng = np.random.default_rng(1)
    frame = LocalFrame(LAT0, LON0, ALT0)
    ekf = InsEkf(cfg)
    dt_us = round(1e6 / imu_hz)
    for k in range(int(seconds * imu_hz)):
        t = k * dt_us
        ekf.update(ImuSample(t, (*rng.normal(0, 0.05, 2), -G_MPS2 + rng.normal(0, 0.05)),
                             tuple(rng.normal(0, 0.002, 3))))
        if k % round(imu_hz / 5) == 0:
            lat, lon, h = frame.to_geodetic(SPEED * t * 1e-6 - SPEED * 0.22 + rng.normal(0, 0.5),
                                            rng.normal(0, 0.5), rng.normal(0, 0.8))
            ekf.update(GpsFix(t, 3, lat, lon, h, SPEED, 0.0, 12, 0.8, 1.2, h_acc_m=0.5, v_acc_m=0.8,
                              vel_acc_mps=0.3))
        if k % round(imu_hz / 10) == 0:
            ekf.update(AirData(t, SPEED + rng.normal(0, 0.3), True, False, "bench", tas_mps=SPEED))
            ekf.update(BaroSample(t, 95000.0, None, ALT0 + rng.normal(0, 0.3)))
    assert ekf.initialised and ekf.yaw_aligned
    return ekf


def median_us(fn: Callable[[], object], steps: int) -> float:
    times = []
    for _ in range(steps):
        t0 = time.perf_counter_ns()
        fn()
        times.append(time.perf_counter_ns() - t0)
    return statistics.median(times) * 1e-3


def our_costs(cfg: NavConfig, steps: int) -> dict[str, float]:
    ekf = level_flight(cfg)
    k = ekf.kernels
    _, x0, P0 = ekf.delayed()
    gyro, acc = np.array([0.001, -0.002, 0.003]), np.array([0.1, -0.05, -G_MPS2])
    x, P = x0.copy(), P0.copy()

    def predict() -> None:
        k.predict(x, P, gyro, acc, 0.004, G_MPS2, ekf._noise, ekf._var_min, ekf._var_max, ekf._frozen)

    out = {"IMU predict": median_us(predict, steps)}
    t = [int(ekf._t_imu)]

    def imu_sample() -> None:
        t[0] += 4000
        ekf.update(ImuSample(t[0], (0.1, -0.05, -G_MPS2), (0.001, -0.002, 0.003)))

    out["IMU sample"] = median_us(imu_sample, steps)
    m = ekf._gps
    assert m is not None
    base = copy.deepcopy(ekf)

    def gps() -> None:
        ekf._fuse_gps(m, 0.001)

    out["GPS update"] = median_us(gps, steps)
    ekf = copy.deepcopy(base)

    def air() -> None:
        ekf._fuse_tas(SPEED, ekf._t_d)

    out["airspeed update"] = median_us(air, steps)
    return out


def jacobian(x: np.ndarray, gyro: np.ndarray, acc: np.ndarray, dt: float) -> np.ndarray:
    """The error-state transition matrix, written out in numpy for filterpy (Sola eq. 269)."""
    q = x[0:4]
    w, a = gyro - x[10:13], acc - x[13:16]
    qw, qx, qy, qz = q
    r = np.array([[1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy)],
                  [2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qw * qx)],
                  [2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy)]])

    def skew(v: np.ndarray) -> np.ndarray:
        return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])

    F = np.eye(NE)
    F[TH:TH + 3, TH:TH + 3] -= skew(w) * dt
    F[TH:TH + 3, DBG:DBG + 3] = -np.eye(3) * dt
    F[DV:DV + 3, TH:TH + 3] = -r @ skew(a) * dt
    F[DV:DV + 3, DBA:DBA + 3] = -r * dt
    F[DP:DP + 3, DV:DV + 3] = np.eye(3) * dt
    return F


class ErrorStateEkf(ExtendedKalmanFilter):  # type: ignore[misc]
    """Our filter on filterpy: x is the 18-element error state (zero after each injection), the nominal apart."""

    def __init__(self, nominal: np.ndarray, P: np.ndarray, q_diag: np.ndarray) -> None:
        super().__init__(dim_x=NE, dim_z=5)
        self.nominal = nominal.copy()
        self.P = P.copy()
        self.Q = np.diag(q_diag)
        self.imu = (np.zeros(3), np.zeros(3), 0.004)

    def predict_x(self, u: object = 0) -> None:
        gyro, acc, dt = self.imu
        self.F = jacobian(self.nominal, gyro, acc, dt)
        PLAIN.nominal_step(self.nominal, gyro, acc, dt, G_MPS2)
        self.x = np.zeros((NE, 1))


def filterpy_costs(cfg: NavConfig, steps: int) -> dict[str, float]:
    ekf = level_flight(dataclasses.replace(cfg, compiled=False))
    _, x0, P0 = ekf.delayed()
    dt = 0.004
    n = ekf._noise
    q = np.zeros(NE)
    q[0:3], q[3:6], q[9:12], q[12:15] = (n[0] * dt) ** 2, (n[1] * dt) ** 2, n[2] ** 2 * dt, n[3] ** 2 * dt
    q[15:17], q[17] = n[4] ** 2 * dt, n[5] ** 2 * dt
    f = ErrorStateEkf(x0, P0, q)
    f.imu = (np.array([0.001, -0.002, 0.003]), np.array([0.1, -0.05, -G_MPS2]), dt)
    out = {"IMU predict": median_us(f.predict, steps)}
    m: GpsMeasurement | None = ekf._gps
    assert m is not None

    def h_jac(_x: np.ndarray) -> np.ndarray:
        innov, H = np.empty(5), np.empty((5, NE))
        PLAIN.gps_model(f.nominal, np.zeros(3), np.zeros(3), m.meas, 0.0, innov, H)
        return H

    def hx(_x: np.ndarray) -> np.ndarray:
        innov, H = np.empty(5), np.empty((5, NE))
        PLAIN.gps_model(f.nominal, np.zeros(3), np.zeros(3), m.meas, 0.0, innov, H)
        return (m.meas - innov).reshape(5, 1)

    R = np.diag(m.var)
    z = m.meas.reshape(5, 1)

    def gps() -> None:
        f.update(z, h_jac, hx, R=R)
        dx = f.x.ravel()
        # inject like ours (attitude multiplicatively) and reset the error state
        ang = dx[0:3]
        th = float(np.linalg.norm(ang))
        dq = (np.array([1.0, *(0.5 * ang)]) if th < 1e-9
              else np.array([math.cos(th / 2), *(math.sin(th / 2) * ang / th)]))
        a, b = f.nominal[0:4], dq
        f.nominal[0:4] = [a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
                          a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
                          a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
                          a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]]
        f.nominal[4:] += dx[3:]
        f.x = np.zeros((NE, 1))

    out["GPS update"] = median_us(gps, steps)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--json", help="also write the figures here (for scripts/bench.py)")
    args = ap.parse_args()
    cfg = NavConfig(estimator="ins_ekf", gps_delay_s=0.22, compiled=True)  # the numba column; plain below
    cols: dict[str, dict[str, float]] = {"filterpy": filterpy_costs(cfg, args.steps)}
    cols["plain numpy"] = our_costs(dataclasses.replace(cfg, compiled=False), args.steps)
    if numba_available():
        t0 = time.perf_counter()
        level_flight(cfg, seconds=3.0)  # compiles the kernels
        print(f"numba compile (once per process): {time.perf_counter() - t0:.1f} s")
        cols["numba"] = our_costs(cfg, args.steps)
    names = ["IMU predict", "IMU sample", "GPS update", "airspeed update"]
    print(f"medians over {args.steps} steps, microseconds, 18 error states")
    print("| step | " + " | ".join(cols) + " | filterpy / plain | filterpy / numba |")
    print("| --- |" + " --- |" * (len(cols) + 2))
    for name in names:
        vals = [cols[c].get(name) for c in cols]
        fp = cols["filterpy"].get(name)
        ratios = [f"{fp / cols[c][name]:.1f}x" if fp is not None and c in cols else "-" for c in
                  ("plain numpy", "numba")]
        print(f"| {name} | " + " | ".join("-" if v is None else f"{v:.1f}" for v in vals) + " | "
              + " | ".join(ratios) + " |")
    shares: dict[str, float] = {}
    for c, v in cols.items():
        if c == "filterpy":
            continue
        share = shares[c] = (250 * v["IMU sample"] + 5 * v["GPS update"] + 10 * v["airspeed update"]
                             + 10 * 0.5 * v["GPS update"]) * 1e-6
        print(f"{c}: share of one core at 250 Hz IMU (+ 5 Hz GPS, 10 Hz airspeed, 10 Hz baro): {100 * share:.1f} %")
    if args.json:
        Path(args.json).write_text(json.dumps({**cols, "core_share_250hz": shares}, indent=2) + "\n",
                                   encoding="utf-8")


if __name__ == "__main__":
    main()

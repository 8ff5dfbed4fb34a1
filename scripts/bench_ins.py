#!/usr/bin/env python3
"""The INS filter's cost, side by side in one run: plain numpy kernels, numba-compiled kernels, and the same filter
expressed on filterpy's ExtendedKalmanFilter (the reference: ``predict_x`` overridden to step the nominal state,
``F`` set to the error-state Jacobian before each predict, ``update`` with the GPS H and h(x); 18 error states).

Medians in microseconds over many steps, each on a filter initialised by 10 s of level flight:
- IMU predict: one error-state prediction (nominal step + F P F^T + Q + constraints);
- IMU sample: everything ``InsEkf.update(ImuSample)`` does (buffer, output predictor, delayed predict);
- GPS update: one fix fused (5 scalars: NE velocity, NED position; H built, gated, injected);
- airspeed update: TAS + synthetic sideslip (filterpy: two 1-D updates, each injected, like ours);
- baro update: one baro height fused (ours only: filterpy's would be the 1-D update of the airspeed's).
The columns of each step are timed interleaved (alternating blocks of calls after a warm-up), so a change of load
on this shared machine falls on ours and the reference alike.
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
        ax, ay = rng.normal(0, 0.05, 2)
        az = -G_MPS2 + float(rng.normal(0, 0.05))
        gx, gy, gz = rng.normal(0, 0.002, 3)
        ekf.update(ImuSample(t, (float(ax), float(ay), az), (float(gx), float(gy), float(gz))))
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


def interleaved_medians(cases: dict[str, Callable[[], object]], steps: int, block: int = 20,
                        warmup: int = 100) -> dict[str, float]:
    """Median microseconds per call of each case, the cases timed in alternating blocks of ``block`` calls (the
    order reversed every round) so that a change of load on this shared machine falls on all of them alike; each
    case warmed up with ``warmup`` calls first."""
    for fn in cases.values():
        for _ in range(warmup):
            fn()
    times: dict[str, list[int]] = {name: [] for name in cases}
    order = list(cases)
    clock = time.perf_counter_ns
    for r in range(max(1, math.ceil(steps / block))):
        for name in order if r % 2 == 0 else order[::-1]:
            fn, out = cases[name], times[name]
            for _ in range(block):
                t0 = clock()
                fn()
                out.append(clock() - t0)
    return {name: statistics.median(t) * 1e-3 for name, t in times.items()}


def our_cases(cfg: NavConfig) -> dict[str, Callable[[], object]]:
    """Our filter's steps, each on its own copy of a filter after 10 s of level flight."""
    base = level_flight(cfg)
    ekf_p, ekf_i, ekf_g, ekf_a, ekf_b = (copy.deepcopy(base) for _ in range(5))
    k = base.kernels
    _, x0, P0 = ekf_p.delayed()
    gyro, acc = np.array([0.001, -0.002, 0.003]), np.array([0.1, -0.05, -G_MPS2])
    x, P = x0.copy(), P0.copy()

    def predict() -> None:
        k.predict(x, P, gyro, acc, 0.004, G_MPS2, ekf_p._noise, ekf_p._var_min, ekf_p._var_max, ekf_p._frozen)

    t = [int(ekf_i._t_imu)]

    def imu_sample() -> None:
        t[0] += 4000
        ekf_i.update(ImuSample(t[0], (0.1, -0.05, -G_MPS2), (0.001, -0.002, 0.003)))

    m = ekf_g._gps
    assert m is not None

    def gps() -> None:
        ekf_g._fuse_gps(m, 0.001)

    def air() -> None:
        ekf_a._fuse_tas(SPEED, ekf_a._t_d)

    probe = copy.deepcopy(base)
    probe._fuse_baro(ALT0)
    height = ALT0 - float(probe._baro_out[0]) + 0.1  # the filter's predicted baro height, 0.1 m off: fused
    probe._fuse_baro(height)
    assert probe._baro_out[2] > 0.5  # accepted: the full update (gated, injected) is what is timed

    def baro() -> None:
        ekf_b._fuse_baro(height)

    return {"IMU predict": predict, "IMU sample": imu_sample, "GPS update": gps, "airspeed update": air,
            "baro update": baro}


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


def inject(f: ErrorStateEkf) -> None:
    """Move filterpy's error state into the nominal like ours (the attitude multiplicatively) and zero it."""
    dx = f.x.ravel()
    ang = dx[0:3]
    th = float(np.linalg.norm(ang))
    dq = (np.array([1.0, *(0.5 * ang)]) if th < 1e-9
          else np.array([math.cos(th / 2), *(math.sin(th / 2) * ang / th)]))
    a, b = f.nominal[0:4], dq
    f.nominal[0:4] = [a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
                      a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
                      a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
                      a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]]
    f.nominal[0:4] /= np.linalg.norm(f.nominal[0:4])
    f.nominal[4:] += dx[3:]
    f.x = np.zeros((NE, 1))


def filterpy_cases(cfg: NavConfig) -> dict[str, Callable[[], object]]:
    """The same filter on filterpy's ExtendedKalmanFilter: the same states, nominal step, Jacobians and
    measurement models (ours, plain), filterpy's predict and update (batch, 5 x 5 inverse, Joseph form). The
    measurement model is evaluated once per update (HJacobian computes it, Hx reuses it)."""
    ekf = level_flight(dataclasses.replace(cfg, compiled=False))
    _, x0, P0 = ekf.delayed()
    dt = 0.004
    n = ekf._noise
    q = np.zeros(NE)
    q[0:3], q[3:6], q[9:12], q[12:15] = (n[0] * dt) ** 2, (n[1] * dt) ** 2, n[2] ** 2 * dt, n[3] ** 2 * dt
    q[15:17], q[17] = n[4] ** 2 * dt, n[5] ** 2 * dt
    f_p, f_g, f_a = (ErrorStateEkf(x0, P0, q) for _ in range(3))
    f_p.imu = (np.array([0.001, -0.002, 0.003]), np.array([0.1, -0.05, -G_MPS2]), dt)
    m: GpsMeasurement | None = ekf._gps
    assert m is not None
    lever, gyro = ekf._lever, ekf._gyro_d
    model = [np.empty(5), np.empty((5, NE))]

    def gps_h(_x: np.ndarray) -> np.ndarray:
        PLAIN.gps_model(f_g.nominal, gyro, lever, m.meas, 0.001, model[0], model[1])
        return model[1]

    def gps_hx(_x: np.ndarray) -> np.ndarray:
        return (m.meas - model[0]).reshape(5, 1)

    R_gps = np.diag(m.var)
    z_gps = m.meas.reshape(5, 1)

    def gps() -> None:
        f_g.update(z_gps, gps_h, gps_hx, R=R_gps)
        inject(f_g)

    innov_a, H_a, pred_tas = np.empty(1), np.empty((1, NE)), [0.0]
    z_tas, z_beta = np.array([[SPEED]]), np.zeros((1, 1))
    R_tas, R_beta = np.array([[cfg.tas_noise_mps ** 2]]), np.array([[cfg.sideslip_noise_rad ** 2]])

    def tas_h(_x: np.ndarray) -> np.ndarray:
        pred_tas[0] = PLAIN.tas_model(f_a.nominal, SPEED, innov_a, H_a)
        return H_a

    def beta_h(_x: np.ndarray) -> np.ndarray:
        PLAIN.sideslip_model(f_a.nominal, innov_a, H_a)
        return H_a

    def pred_hx(_x: np.ndarray) -> np.ndarray:
        return np.array([[pred_tas[0]]])

    def beta_hx(_x: np.ndarray) -> np.ndarray:
        return -innov_a.reshape(1, 1)  # innovation = 0 - beta

    def air() -> None:
        f_a.update(z_tas, tas_h, pred_hx, R=R_tas)
        inject(f_a)
        f_a.update(z_beta, beta_h, beta_hx, R=R_beta)
        inject(f_a)

    return {"IMU predict": f_p.predict, "GPS update": gps, "airspeed update": air}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--json", help="also write the figures here (for scripts/bench.py)")
    args = ap.parse_args()
    cfg = NavConfig(estimator="ins_ekf", gps_delay_s=0.22, compiled=True)  # the numba column; plain below
    builders: dict[str, Callable[[], dict[str, Callable[[], object]]]] = {
        "filterpy": lambda: filterpy_cases(cfg),
        "plain numpy": lambda: our_cases(dataclasses.replace(cfg, compiled=False)),
    }
    if numba_available():
        t0 = time.perf_counter()
        level_flight(cfg, seconds=3.0)  # compiles the kernels
        print(f"numba compile (once per process): {time.perf_counter() - t0:.1f} s")
        builders["numba"] = lambda: our_cases(cfg)
    cases = {col: build() for col, build in builders.items()}
    cols: dict[str, dict[str, float]] = {col: {} for col in cases}
    names = ["IMU predict", "IMU sample", "GPS update", "airspeed update", "baro update"]
    for step in names:
        # the columns of one step interleaved, so a change of load on this shared machine falls on all alike
        timed = interleaved_medians({col: c[step] for col, c in cases.items() if step in c}, args.steps)
        for col, us in timed.items():
            cols[col][step] = us
    print(f"medians over {args.steps} steps after 100 of warm-up, the columns interleaved in blocks of 20, "
          "microseconds, 18 error states")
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
                             + 10 * v["baro update"]) * 1e-6
        print(f"{c}: share of one core at 250 Hz IMU (+ 5 Hz GPS, 10 Hz airspeed, 10 Hz baro): {100 * share:.1f} %")
    if args.json:
        Path(args.json).write_text(json.dumps({**cols, "core_share_250hz": shares}, indent=2) + "\n",
                                   encoding="utf-8")


if __name__ == "__main__":
    main()

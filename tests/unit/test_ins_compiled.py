"""The compiled (numba) kernels give the plain numpy path's results to 1e-9, relative, on a whole flight."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from companion.nav import ins_kernels
from companion.nav.ins_ekf import InsEkf
from companion.types import ImuSample
from tests.unit import ins_sim
from tests.unit.test_ins_ekf import BASE

numba = pytest.importorskip("numba", reason="numba is in the dev and fast extras")  # installed with [dev]


def test_compiled_and_plain_paths_agree_to_1e_9() -> None:
    smp, _ = ins_sim.samples(ins_sim.Scenario(duration_s=45.0, wind_ne_mps=(3.0, -1.0), turns=((15.0, 20.0, 0.2),),
                                              gps_jump=(30.0, 32.0, 40.0)))
    runs = []
    for compiled in (False, True):
        ekf = InsEkf(dataclasses.replace(BASE, compiled=compiled))
        assert ekf.kernels.compiled is compiled
        states = []
        for s in smp:
            ekf.update(s)
            if isinstance(s, ImuSample) and ekf.initialised:
                states.append(np.concatenate([ekf.state(), ekf.covariance().ravel()]))
        runs.append(np.array(states))
    plain, fast = runs
    assert plain.shape == fast.shape and plain.shape[0] > 2000
    scale = np.maximum(np.abs(plain), np.abs(fast))
    rel = np.abs(plain - fast) / np.where(scale > 1e-12, scale, 1.0)
    assert float(rel.max()) <= 1e-9
    assert ins_kernels.compiled() is ins_kernels.compiled()  # compiled once per process


def _spd(rng: np.random.Generator, n: int = ins_kernels.NE) -> np.ndarray:
    a = rng.normal(size=(n, n))
    return a @ a.T / n + np.diag(rng.uniform(0.01, 2.0, n))


def test_the_two_spellings_of_the_gps_fusion_are_bit_identical_with_caps_and_frozen_states() -> None:
    """The element-wise primitives are written as loops (compiled) and as numpy expressions (plain): every branch
    (a variance floored, a variance capped with its row and column scaled, frozen states, a rejected group, a fix
    without velocity) gives the same bits in both."""
    rng = np.random.default_rng(7)
    plain, fast = ins_kernels.PLAIN, ins_kernels.compiled()
    assert fast.compiled and not plain.compiled and fast.gps_fuse is not plain.gps_fuse  # two codes compared
    lo, hi = np.full(ins_kernels.NE, 0.05), np.full(ins_kernels.NE, 1.5)
    for trial in range(40):
        x = np.zeros(ins_kernels.NX)
        x[0:4] = rng.normal(size=4)
        x[0:4] /= np.linalg.norm(x[0:4])
        x[4:19] = rng.normal(size=15)
        P = _spd(rng)
        frozen = (rng.uniform(size=ins_kernels.NE) < 0.15).astype(float)
        meas = x[[4, 5, 7, 8, 9]] + rng.normal(0.0, 3.0 if trial % 4 == 0 else 0.5, 5)  # some groups rejected
        var = rng.uniform(0.1, 1.0, 5)
        gates = np.full(5, 3.0)
        gyro, lever = rng.normal(0, 0.2, 3), rng.normal(0, 0.5, 3)
        first = 2 if trial % 5 == 0 else 0
        res = []
        for k in (plain, fast):
            xk, Pk, out = x.copy(), P.copy(), np.zeros((3, 5))
            n = k.gps_fuse(xk, Pk, gyro, lever, meas, var, gates, 0.002, first, lo, hi, frozen, out)
            res.append((n, xk, Pk, out))
        (n0, x0, P0, o0), (n1, x1, P1, o1) = res
        assert n0 == n1
        assert np.array_equal(x0, x1) and np.array_equal(P0, P1) and np.array_equal(o0, o1)
        if n0:  # the limits held
            assert np.all(np.diag(P0) >= lo) and np.all(np.diag(P0) <= hi * (1 + 1e-12))


def test_sequential_scalar_gps_fusion_equals_one_joint_update() -> None:
    """Five scalar updates, each on the state and covariance the previous ones left (EKF3/EKF2), equal the joint
    5-D Kalman update K = P H^T (H P H^T + R)^-1 for uncorrelated noise: the covariance and the correction."""
    rng = np.random.default_rng(3)
    ne = ins_kernels.NE
    wide_lo, wide_hi, no_frozen = np.zeros(ne), np.full(ne, 1e9), np.zeros(ne)
    for _ in range(10):
        x = np.zeros(ins_kernels.NX)
        x[0:4] = rng.normal(size=4)
        x[0:4] /= np.linalg.norm(x[0:4])
        x[4:19] = rng.normal(size=15)
        P = _spd(rng)
        meas, var = x[[4, 5, 7, 8, 9]] + rng.normal(0.0, 0.3, 5), rng.uniform(0.2, 1.0, 5)
        gyro, lever = rng.normal(0, 0.2, 3), rng.normal(0, 0.5, 3)
        innov, H = np.empty(5), np.empty((5, ne))
        ins_kernels.PLAIN.gps_model(x, gyro, lever, meas, 0.002, innov, H)
        K = P @ H.T @ np.linalg.inv(H @ P @ H.T + np.diag(var))
        P_joint, dx = (np.eye(ne) - K @ H) @ P, K @ innov
        xk, Pk, out = x.copy(), P.copy(), np.zeros((3, 5))
        n = ins_kernels.PLAIN.gps_fuse(xk, Pk, gyro, lever, meas, var, np.full(5, 1e6), 0.002, 0, wide_lo,
                                       wide_hi, no_frozen, out)
        assert n == 5
        assert np.allclose(Pk, 0.5 * (P_joint + P_joint.T), rtol=1e-9, atol=1e-12)
        assert np.allclose(xk[4:19], x[4:19] + dx[3:18], rtol=1e-9, atol=1e-12)  # additive states


def test_every_kernel_the_filter_calls_is_compiled_before_its_first_use() -> None:
    """numba compiles a kernel on its first call; in the daemon's loop that stalled the first IMU sample and the
    first fusions for the whole compile (the link lost, SIGTERM unanswered). ``compiled()`` compiles them all at
    once, so a flight through the filter (IMU, GPS, airspeed, baro) adds no compiled signature to any kernel."""
    kernels = ins_kernels.compiled()
    names = [f.name for f in dataclasses.fields(kernels) if f.name != "compiled"]

    def signatures() -> dict[str, int]:
        return {name: len(getattr(kernels, name).signatures) for name in names}

    before = signatures()
    for name in ("nominal_step", "predict", "propagate_many", "gps_fuse", "air_fuse", "baro_fuse"):
        assert before[name] >= 1, name
    smp, _ = ins_sim.samples(ins_sim.Scenario(duration_s=30.0, wind_ne_mps=(3.0, -1.0)))
    ekf = InsEkf(dataclasses.replace(BASE, compiled=True))
    for s in smp:
        ekf.update(s)
    d = ekf.diagnostics()
    assert ekf.yaw_aligned and d["aiding"] == 2.0 and d["innov_tas"] != 0.0 and d["innov_baro"] != 0.0
    assert signatures() == before

"""The INS error-state EKF on a known trajectory (tests/unit/ins_sim.py: coordinated flight, seeded sensors).

Each test states the physics it checks and asserts numbers: levelling, convergence and consistency (NEES), gyro
bias learning, wind from airspeed in a turn, a 30 s GPS outage, a 50 m glitch, a 10 sigma outlier.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping

import numpy as np
import pytest

from companion.config import CompanionConfig, NavConfig, parse_config
from companion.factory import build_core
from companion.geo import LocalFrame, quat_to_euler
from companion.nav.ins_ekf import InsEkf
from companion.nav.passthrough import PassThroughEstimator
from companion.types import GpsFix, ImuSample, Sample
from tests.unit import ins_sim
from tests.unit.ins_sim import Scenario

FRAME = LocalFrame(ins_sim.LAT0, ins_sim.LON0, ins_sim.ALT0)
BASE = NavConfig(estimator="ins_ekf", compiled=False, gps_delay_s=0.2)


@dataclasses.dataclass
class Run:
    t_s: np.ndarray
    pos_err: np.ndarray  # (n, 3) output position minus truth, m
    vel_err: np.ndarray
    att_err_deg: np.ndarray  # roll, pitch, yaw
    nees: np.ndarray  # delayed position + velocity NEES (6 dof)
    var_pn: np.ndarray
    diag: list[dict[str, float]]
    pos_out: np.ndarray
    ekf: InsEkf


def fly(sc: Scenario, cfg: NavConfig = BASE, every_us: int = 200_000,
        inject: Mapping[int, Sample] | None = None) -> Run:
    smp, tr = ins_sim.samples(sc)
    ekf = InsEkf(cfg)
    rows: list[tuple[float, ...]] = []
    nees, var_pn, diag, pos_out = [], [], [], []
    for sample in smp:
        s = inject[sample.time_us] if inject and isinstance(sample, GpsFix) and sample.time_us in inject else sample
        ekf.update(s)
        if not isinstance(s, ImuSample) or s.time_us % every_us or not ekf.initialised:
            continue
        n = ekf.estimate(s.time_us)
        assert n is not None
        p = np.array(FRAME.to_ned(n.lat_deg, n.lon_deg, n.alt_msl_m))
        tp, tv, r, pi, y = ins_sim.truth_at(tr, s.time_us)
        rows.append((s.time_us * 1e-6, *(p - tp), *(np.array(n.vel_ned_mps) - tv), math.degrees(n.roll_rad - r),
                     math.degrees(n.pitch_rad - pi), math.degrees(math.remainder(n.yaw_rad - y, 2 * math.pi))))
        pos_out.append(p)
        t_d, x, P = ekf.delayed()
        origin = ekf.origin
        assert origin is not None
        dp0 = np.array(FRAME.to_ned(origin.origin.lat_deg, origin.origin.lon_deg, origin.origin.height_m))
        dtp, dtv, *_ = ins_sim.truth_at(tr, t_d)
        e = np.concatenate([x[4:7] - dtv, x[7:10] + dp0 - dtp])
        nees.append(float(e @ np.linalg.solve(P[3:9, 3:9], e)))
        var_pn.append(P[6, 6])
        diag.append(dict(ekf.diagnostics()))
    a = np.array(rows)
    return Run(a[:, 0], a[:, 1:4], a[:, 4:7], a[:, 7:10], np.array(nees), np.array(var_pn), diag,
               np.array(pos_out), ekf)


def rms(a: np.ndarray) -> float:
    return float(np.sqrt(np.mean(a ** 2)))


def after(run: Run, t0: float, t1: float = 1e9) -> np.ndarray:
    return (run.t_s >= t0) & (run.t_s < t1)


def test_a_stationary_tilted_imu_levels_to_the_accelerometer() -> None:
    roll, pitch = math.radians(4.0), math.radians(-2.5)
    rng = np.random.default_rng(3)
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    f = -ins_sim.G * np.array([-sp, sr * cp, cr * cp])  # specific force at rest, body FRD
    ekf = InsEkf(BASE)
    lat, lon, alt = FRAME.to_geodetic(0.0, 0.0, 0.0)
    for k in range(50 * 20):
        t = k * 20_000
        ekf.update(ImuSample(t, tuple(f + rng.normal(0, 0.05, 3)), tuple(rng.normal(0, 0.002, 3))))
        if k % 10 == 0:
            ekf.update(GpsFix(t, 3, lat, lon, alt, 0.0, 0.0, 12, 0.8, 1.2, h_acc_m=0.5, v_acc_m=0.8,
                              vel_acc_mps=0.2))
    x = ekf.state()
    r, p, _ = quat_to_euler((x[0], x[1], x[2], x[3]))
    assert abs(math.degrees(r) - 4.0) < 0.1
    assert abs(math.degrees(p) + 2.5) < 0.1
    n = ekf.estimate(t)
    assert n is not None and not n.healthy  # standing still: the yaw cannot be aligned without a magnetometer
    assert ekf.health().unhealthy_because == "yaw not aligned"
    assert np.linalg.norm(n.vel_ned_mps) < 0.1


def test_straight_flight_with_gps_converges_and_stays_consistent() -> None:
    run = fly(Scenario(duration_s=90.0, turns=()))
    sel = after(run, 20.0)
    horiz = np.hypot(run.pos_err[sel, 0], run.pos_err[sel, 1])
    assert rms(horiz) < 0.4  # GPS 0.5 m per axis, white
    assert rms(np.linalg.norm(run.vel_err[sel], axis=1)) < 0.15
    assert rms(run.att_err_deg[sel, 0]) < 0.3 and rms(run.att_err_deg[sel, 1]) < 0.3
    # NEES of velocity + position (6 dof) at the delayed horizon: neither overconfident nor wildly pessimistic
    mean_nees = float(np.mean(run.nees[sel]))
    assert 0.5 < mean_nees < 9.0, mean_nees
    assert float(np.mean(run.nees[sel] > 22.46)) < 0.02  # chi2(6) 99.9 % point
    assert all(d["healthy"] == 1.0 for d in np.array(run.diag)[sel])


def test_a_gyro_bias_step_is_learnt() -> None:
    step = (0.0, 0.004, -0.006)
    run = fly(Scenario(duration_s=150.0, turns=((40.0, 30.0, 0.15), (100.0, 30.0, -0.15)),
                       gyro_bias_step=(30.0, step)))
    x = run.ekf.state()
    assert np.max(np.abs(x[10:13] - np.array(step))) < 0.0015, x[10:13]
    sel = after(run, 120.0)
    assert rms(run.att_err_deg[sel, 2]) < 1.0


def test_wind_is_observable_with_airspeed_in_a_turn() -> None:
    wind = (4.0, -3.0)
    run = fly(Scenario(duration_s=90.0, wind_ne_mps=wind, turns=((30.0, 40.0, 0.15),)))
    before_turn = run.diag[int(np.searchsorted(run.t_s, 29.0))]
    final = run.diag[-1]
    err_after = math.hypot(final["wind_n_mps"] - wind[0], final["wind_e_mps"] - wind[1])
    err_before = math.hypot(before_turn["wind_n_mps"] - wind[0], before_turn["wind_e_mps"] - wind[1])
    assert err_after < 0.4, (final["wind_n_mps"], final["wind_e_mps"])
    assert err_after < err_before  # the turn is what makes it observable (heading changes the wind triangle)
    assert final["var_wind_n"] < 0.25
    sel = after(run, 75.0)
    assert rms(run.att_err_deg[sel, 2]) < 1.5  # the crab left in the course alignment is gone


def test_a_30_s_gps_outage_dead_reckons_with_growing_covariance_and_reconverges() -> None:
    sc = Scenario(duration_s=150.0, wind_ne_mps=(3.0, 2.0), turns=((30.0, 40.0, 0.15), (85.0, 20.0, -0.1)),
                  gps_outage=(80.0, 110.0))
    run = fly(sc)
    i_start = int(np.searchsorted(run.t_s, 80.0))
    i_end = int(np.searchsorted(run.t_s, 110.0))
    drift = float(np.hypot(*run.pos_err[i_end - 1, :2]))
    assert drift < 20.0
    assert run.var_pn[i_end - 1] > 20.0 * run.var_pn[i_start]  # honest: the covariance grows while unaided
    dr = run.diag[i_end - 1]
    assert dr["aiding"] == 1.0 and dr["dead_reckoning_s"] > 25.0  # on airspeed + wind
    sigma = math.sqrt(run.var_pn[i_end - 1])
    assert drift < 4.0 * sigma  # the error is inside its own covariance
    back = after(run, 120.0)
    assert float(np.max(np.hypot(run.pos_err[back, 0], run.pos_err[back, 1]))) < 1.5  # re-converged in 10 s
    steps = np.linalg.norm(np.diff(run.pos_out[i_end - 5:], axis=0), axis=1)
    assert float(np.max(steps)) < max(drift, 1.0) + 20.0 * 0.2  # no jump beyond the drift (20 m/s x 0.2 s)


def test_a_50_m_gps_glitch_is_rejected() -> None:
    run = fly(Scenario(duration_s=80.0, gps_jump=(50.0, 55.0, 50.0)))
    sel = after(run, 49.0, 80.0)
    assert float(np.max(np.hypot(run.pos_err[sel, 0], run.pos_err[sel, 1]))) < 2.0
    final = run.diag[-1]
    assert final["gps_rejected"] >= 20 and final["gps_resets"] == 0


def test_a_lasting_50_m_jump_is_reset_to_cleanly() -> None:
    cfg = dataclasses.replace(BASE, gps_retry_s=5.0)
    run = fly(Scenario(duration_s=90.0, gps_jump=(50.0, 200.0, 50.0)), cfg)
    final = run.diag[-1]
    assert final["gps_resets"] >= 1
    sel = after(run, 70.0)
    assert float(np.max(np.abs(run.pos_err[sel, 0] - 50.0))) < 2.0  # follows the (shifted) GPS after the reset
    assert rms(run.att_err_deg[sel, 2]) < 1.0  # and nothing else diverged
    assert final["healthy"] == 1.0


def test_innovation_gating_rejects_a_10_sigma_outlier() -> None:
    sc = Scenario(duration_s=60.0, turns=())
    smp, _ = ins_sim.samples(sc)
    t_bad = next(s.time_us for s in smp if isinstance(s, GpsFix) and s.time_us > 40_000_000)
    bad = next(s for s in smp if isinstance(s, GpsFix) and s.time_us == t_bad)
    lat, lon, _ = FRAME.to_geodetic(*np.add(FRAME.to_ned(bad.lat_deg, bad.lon_deg, bad.alt_msl_m), [5.0, 0, 0]))
    outlier = {t_bad: dataclasses.replace(bad, lat_deg=lat, lon_deg=lon)}  # 5 m north: 10 sigma of 0.5 m
    clean = fly(sc, every_us=20_000)
    dirty = fly(sc, every_us=20_000, inject=outlier)
    ungated = fly(sc, dataclasses.replace(BASE, gps_pos_gate=100.0), every_us=20_000, inject=outlier)
    assert dirty.diag[-1]["gps_rejected"] == clean.diag[-1]["gps_rejected"] + 1
    assert ungated.diag[-1]["gps_rejected"] == clean.diag[-1]["gps_rejected"]
    i = int(np.searchsorted(dirty.t_s, (t_bad + 220_000) * 1e-6))
    assert max(d["tr_gps_pos"] for d in dirty.diag[i - 5:i + 5]) > 1.0  # the ratio said so
    # rejected, the estimate differs from the clean run only by that one fix's missing (good) position: ~0.2 m;
    # accepted, the outlier pulls it by most of a metre
    moved = float(np.max(np.abs(dirty.pos_err[:, 0] - clean.pos_err[:, 0])))
    pulled = float(np.max(np.abs(ungated.pos_err[:, 0] - clean.pos_err[:, 0])))
    assert moved < 0.3, moved
    assert pulled > 0.8, pulled


def test_imu_at_25_and_250_hz() -> None:
    for hz in (25.0, 250.0):
        run = fly(Scenario(duration_s=70.0, imu_hz=hz, turns=((30.0, 30.0, 0.2),)))
        sel = after(run, 20.0)
        assert rms(np.hypot(run.pos_err[sel, 0], run.pos_err[sel, 1])) < 0.5, hz
        assert rms(run.att_err_deg[sel, 0]) < 0.5, hz  # rolling into and out of a 22 deg bank


def test_bias_corrected_input_starts_the_biases_as_small_residuals() -> None:
    a = InsEkf(BASE)
    b = InsEkf(dataclasses.replace(BASE, imu_bias_corrected=True))
    smp, _ = ins_sim.samples(Scenario(duration_s=4.0, turns=()))
    for s in smp:
        a.update(s)
        b.update(s)
        if a.initialised:
            break
    assert b.initialised
    pa, pb = a.covariance(), b.covariance()
    assert pb[9, 9] == pytest.approx(0.01 * pa[9, 9], rel=0.05)
    assert pb[12, 12] == pytest.approx(0.01 * pa[12, 12], rel=0.05)


def test_build_core_picks_the_filter_only_when_configured() -> None:
    assert isinstance(build_core(CompanionConfig()).nav, PassThroughEstimator)  # the default stays
    core = build_core(parse_config({"nav": {"estimator": "ins_ekf", "compiled": False}}))
    assert isinstance(core.nav, InsEkf)
    assert core.nav.clock_sample is ImuSample
    smp, _ = ins_sim.samples(Scenario(duration_s=10.0, turns=()))
    results = [core.step(s) for s in smp]
    navs = [r.nav for r in results if r.nav is not None]
    assert navs and navs[-1].source == "ins_ekf" and navs[-1].healthy
    assert results[-1].time_us == smp[-1].time_us
    # the setpoint schedule runs on the IMU clock: an estimate on IMU samples only, at the 25 Hz setpoint rate
    imu_times = {s.time_us for s in smp if isinstance(s, ImuSample)}
    nav_times = [r.time_us for r in results if r.nav is not None]
    assert set(nav_times) <= imu_times
    rate = (len(nav_times) - 1) / ((nav_times[-1] - nav_times[0]) * 1e-6)
    assert rate == pytest.approx(25.0, rel=0.02)
    with_diag = [r for r in results if r.nav is not None][-1]
    assert with_diag.diagnostics["nav.aiding"] == 2.0 and "nav.tr_gps_pos" in with_diag.diagnostics


def test_the_setpoint_comes_before_the_fusions_and_settling_changes_no_result() -> None:
    # the daemon steps, sends, then settles; a replay only steps: the same results, and a step that produced a
    # setpoint has only moved the output state (the delayed horizon, with its fusions, waits for settle)
    cfg = parse_config({"nav": {"estimator": "ins_ekf", "compiled": False, "gps_delay_s": 0.2}})
    settled, lazy = build_core(cfg), build_core(cfg)
    smp, _ = ins_sim.samples(Scenario(duration_s=20.0))
    moved_after_send = 0
    for s in smp:
        a = settled.step(s)
        assert isinstance(settled.nav, InsEkf)
        t_before = settled.nav._t_d
        settled.settle()
        moved_after_send += a.nav is not None and settled.nav._t_d > t_before
        b = lazy.step(s)
        assert (a.nav, a.setpoint, dict(a.diagnostics)) == (b.nav, b.setpoint, dict(b.diagnostics))
    assert moved_after_send > 400  # 25 Hz setpoints for ~18 s after levelling, each one's horizon moved after it
    assert np.array_equal(settled.nav.state(), lazy.nav.state())  # type: ignore[attr-defined]


def test_a_fix_without_velocity_fuses_its_position_only() -> None:
    smp, _ = ins_sim.samples(Scenario(duration_s=30.0, turns=()))
    ekf = InsEkf(BASE)
    for s in smp:
        ekf.update(s)
    before = ekf.diagnostics()["gps_rejected"]
    t = smp[-1].time_us
    lat, lon, alt = FRAME.to_geodetic(*ins_sim.truth(Scenario(duration_s=30.0, turns=())).pos_ned_m[30_000 - 200])
    # an NMEA GGA without RMC: no ground speed, no course; a zero velocity here would be a 20 m/s lie
    ekf.update(GpsFix(t + 1, 3, lat, lon, alt, None, None, 12, 0.8, None))
    for k in range(1, 30):
        ekf.update(ImuSample(t + k * 20_000, (0.0, 0.0, -ins_sim.G), (0.0, 0.0, 0.0)))
    x = ekf.state()
    assert math.hypot(x[4], x[5]) == pytest.approx(20.0, abs=0.3)
    d = ekf.diagnostics()
    assert d["gps_rejected"] == before  # the position was fused
    assert d["tr_gps_vel"] == 0.0  # and no velocity was tested (a zero velocity would score ~1600 here)

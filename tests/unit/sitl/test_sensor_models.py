"""The sensor error models' statistics, seeded: sample std within 10 % of the parameter, the bias walk's growth as
sqrt(t), the Gauss-Markov GPS error's correlation time, the pitot's pressure noise, the baro's drift."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from companion.geo import LocalFrame
from sitl.atmosphere import RHO0_KGPM3
from sitl.plant import Truth
from sitl.run import Simulation
from sitl.scenario import parse_scenario
from sitl.sensors import AirspeedParams, BaroParams, GpsParams, ImuParams, SensorSuite

QUIET_IMU = {"gyro_sigma_radps": 0.0, "accel_sigma_mps2": 0.0, "gyro_bias_on_sigma_radps": 0.0,
             "accel_bias_on_sigma_mps2": 0.0, "gyro_bias_walk_radps_rts": 0.0, "accel_bias_walk_mps2_rts": 0.0,
             "gyro_scale_sigma": 0.0, "accel_scale_sigma": 0.0, "misalignment_sigma_rad": 0.0}


def truth() -> Truth:
    sc = parse_scenario({"scenario": {"name": "t"}}, Path("t.toml"), frozenset())
    return Simulation(sc).truth


def suite(seed: int = 7, *, gps: dict[str, Any] | None = None, imu: dict[str, Any] | None = None,
          airspeed: dict[str, Any] | None = None, baro: dict[str, Any] | None = None) -> SensorSuite:
    return SensorSuite(GpsParams(**(gps or {})), ImuParams(**(imu or {})), AirspeedParams(**(airspeed or {})),
                       BaroParams(**(baro or {})), LocalFrame(-35.0, 149.0, 600.0), np.random.default_rng(seed))


def run(s: SensorSuite, seconds: float, dt: float, want: str) -> list[Any]:
    """Sample a steady truth every dt; the readings of the sensor ``want`` each time it produced."""
    base = truth()
    out = []
    for k in range(round(seconds / dt)):
        fresh = s.update(base.stamped(k * dt))
        if want in fresh:
            out.append(s.readings())
    return out


def test_imu_white_noise_std_matches_the_parameters() -> None:
    s = suite(imu={"gyro_sigma_radps": 0.003, "accel_sigma_mps2": 0.08})
    r = run(s, 100.0, 0.02, "imu")
    gyro = np.array([x.imu.gyro_frd_radps for x in r])
    accel = np.array([x.imu.accel_frd_mps2 for x in r])
    # successive differences: the slow terms (biases, their walk) cancel, the white noise's variance doubles
    g_std = np.std(np.diff(gyro, axis=0), axis=0) / math.sqrt(2)
    a_std = np.std(np.diff(accel, axis=0), axis=0) / math.sqrt(2)
    print(f"IMU white noise over 5000 samples: gyro std {g_std} (0.003), accel std {a_std} (0.08)")
    assert g_std == pytest.approx([0.003] * 3, rel=0.10)
    assert a_std == pytest.approx([0.08] * 3, rel=0.10)


def test_switch_on_bias_scale_and_misalignment_are_drawn_with_their_sigmas() -> None:
    draws = [suite(seed) for seed in range(400)]
    gb = np.array([d.gyro_bias_on for d in draws])
    ab = np.array([d.accel_bias_on for d in draws])
    scale = np.array([np.diag(d.gyro_m) - 1.0 for d in draws])
    mis = np.array([d.accel_m[0, 1] for d in draws])
    p = ImuParams()
    print(f"over 400 switch-ons: gyro bias std {np.std(gb):.5f} ({p.gyro_bias_on_sigma_radps}), accel {np.std(ab):.4f}"
          f" ({p.accel_bias_on_sigma_mps2}), scale {np.std(scale):.5f}, misalignment {np.std(mis):.5f}")
    assert float(np.std(gb)) == pytest.approx(p.gyro_bias_on_sigma_radps, rel=0.10)
    assert float(np.std(ab)) == pytest.approx(p.accel_bias_on_sigma_mps2, rel=0.10)
    assert float(np.std(scale)) == pytest.approx(p.gyro_scale_sigma, rel=0.10)
    assert float(np.std(mis)) == pytest.approx(p.misalignment_sigma_rad, rel=0.10)


def test_scale_and_misalignment_act_as_a_matrix_and_the_ranges_clip() -> None:
    s = suite(imu={**QUIET_IMU, "gyro_scale_sigma": 0.01, "misalignment_sigma_rad": 0.01, "gyro_range_radps": 1.0})
    base = truth()
    fast = dataclasses.replace(base, known_rates_frd_radps=(0.3, -0.2, 0.1))
    s.update(fast)
    assert s.imu is not None
    assert s.imu.gyro_frd_radps == pytest.approx(tuple(s.gyro_m @ np.array([0.3, -0.2, 0.1])), abs=1e-12)
    s2 = suite(imu={**QUIET_IMU, "gyro_range_radps": 1.0, "accel_range_mps2": 20.0})
    s2.update(dataclasses.replace(base, known_rates_frd_radps=(3.0, -2.0, 0.5),
                                  known_specific_force_frd_mps2=(50.0, 0.0, -9.8)))
    assert s2.imu is not None
    assert s2.imu.gyro_frd_radps == pytest.approx((1.0, -1.0, 0.5))
    assert s2.imu.accel_frd_mps2 == pytest.approx((20.0, 0.0, -9.8))


def test_bias_random_walk_grows_as_sqrt_t() -> None:
    walk = 1e-4
    s = suite(imu={**QUIET_IMU, "rate_hz": 10.0, "gyro_bias_walk_radps_rts": walk}, gps={"rate_hz": 0.5})
    r = run(s, 1800.0, 0.1, "imu")
    b = np.array([x.imu.gyro_frd_radps for x in r]) - np.array(truth().body_rates_frd_radps)
    figures = []
    for lag_s in (5.0, 50.0):
        lag = round(lag_s * 10)
        inc = b[lag::lag] - b[:-lag:lag]  # independent increments
        figures.append(float(np.std(inc)) / (walk * math.sqrt(lag_s)))
    print(f"bias walk increments' std / (walk sqrt(lag)) at 5 s and 50 s: {figures}")
    assert figures[0] == pytest.approx(1.0, rel=0.10)  # 3 x 360 increments
    assert figures[1] == pytest.approx(1.0, rel=0.25)  # only 3 x 36: a looser bound


def test_gps_gauss_markov_error_std_correlation_time_and_reported_accuracy() -> None:
    tau = 5.0
    s = suite(gps={"rate_hz": 5.0, "tau_s": tau, "h_sigma_m": 2.0, "v_sigma_m": 3.0, "vel_sigma_mps": 0.2})
    r = run(s, 2000.0, 0.2, "gps")
    frame = s.frame
    base = truth()
    err = np.array([np.array(frame.to_ned(x.gps.lat_deg, x.gps.lon_deg, x.gps.alt_m)) - np.array(base.pos_ned_m)
                    for x in r])
    vel = np.array([x.gps.vel_ned_mps for x in r]) - np.array(base.vel_ned_mps)
    std = np.std(err, axis=0)
    north = err[:, 0] - err[:, 0].mean()
    lag = round(tau * 5)
    rho = float(np.dot(north[lag:], north[:-lag]) / np.dot(north, north))
    print(f"GPS over 2000 s: error std N/E/D {std} (2, 2, 3 m), autocorrelation at tau {rho:.3f} (e^-1 = 0.368), "
          f"velocity std {np.std(vel, axis=0)} (0.2), h_acc {r[0].gps.h_acc_m:.3f}")
    assert std == pytest.approx([2.0, 2.0, 3.0], rel=0.10)
    assert rho == pytest.approx(math.exp(-1.0), rel=0.15)
    assert np.std(vel, axis=0) == pytest.approx([0.2] * 3, rel=0.10)
    assert r[0].gps.h_acc_m == pytest.approx(float(np.mean(std[:2])), rel=0.10)  # reported = measured
    assert r[0].gps.v_acc_m == pytest.approx(float(std[2]), rel=0.10)
    assert len(r) == 10000  # 5 Hz


def test_pitot_reads_the_differential_pressure_with_its_noise_and_position_error() -> None:
    s = suite(airspeed={"sigma_mps": 0.0, "sigma_pa": 2.0, "position_error": 0.1})
    r = run(s, 300.0, 0.1, "airspeed")
    cas = truth().airspeed_cas_mps
    ias = np.array([x.airspeed_cas_mps for x in r])
    q = 0.5 * RHO0_KGPM3 * ias**2
    print(f"pitot at {cas:.2f} m/s: mean IAS {ias.mean():.3f}, dynamic pressure std {np.std(q):.3f} Pa (2)")
    assert len(r) == 3000  # 10 Hz
    assert float(np.std(q)) == pytest.approx(2.0, rel=0.10)
    assert float(np.mean(q)) == pytest.approx(0.5 * RHO0_KGPM3 * cas**2 * 1.1, rel=0.005)


def test_baro_noise_drift_and_temperature() -> None:
    s = suite(baro={"sigma_m": 0.5, "drift_m_rts": 0.05, "temp_offset_k": 4.0, "temp_sigma_k": 0.2})
    r = run(s, 1000.0, 0.1, "baro")
    p = np.array([x.baro_pa for x in r])
    temp = np.array([x.baro_temp_k for x in r])
    t0 = 288.15 - 0.0065 * truth().alt_msl_m
    h = -287.053 * t0 / 9.80665 * np.log(p / p.mean())  # pressure altitude about its mean
    white = float(np.std(np.diff(h)) / math.sqrt(2))
    lag = 500  # 50 s at 10 Hz
    drift = float(np.std(h[lag::lag] - h[:-lag:lag]))
    expected_drift = math.sqrt(0.05**2 * 50.0 + 2 * 0.5**2)
    print(f"baro: white {white:.3f} m (0.5), 50 s increments {drift:.3f} m ({expected_drift:.3f}), "
          f"temperature {temp.mean() - t0:.2f} K over the air (4) std {np.std(temp):.3f} (0.2)")
    assert white == pytest.approx(0.5, rel=0.10)
    assert drift == pytest.approx(expected_drift, rel=0.30)  # 20 increments
    assert float(temp.mean() - t0) == pytest.approx(4.0, abs=0.05)
    assert float(np.std(temp)) == pytest.approx(0.2, rel=0.10)


def test_new_error_terms_leave_the_white_noise_draws_of_a_seed_unchanged() -> None:
    a = run(suite(3), 2.0, 0.02, "airspeed")
    b = run(suite(3, imu=QUIET_IMU), 2.0, 0.02, "airspeed")
    assert [x.gps for x in a] == [x.gps for x in b]  # GPS draws from the same stream as before

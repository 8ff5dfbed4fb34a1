"""Sensor models: IMU, GPS, pitot and baro, each with its rate, noise, bias and (GPS) latency.

GPS position error is a first-order Gauss-Markov process (correlation time ``gps_tau_s``) plus a little white noise,
as real receivers wander slowly rather than jump every fix (Rankin 1994; Groves 2013, section 9.4).

The IMU (defaults: a MEMS part of the ICM-20602/BMI088 class after the flight controller's boot calibration):
measured = clip(M (1 + k) (truth) + b_fixed + b_on + b_walk(t) + white), per sensor, where M is a small
misalignment (cross-axis coupling, 1-sigma ``misalignment_sigma_rad`` per off-diagonal term), k a scale-factor error
per axis, b_on a switch-on bias drawn once, b_walk a random walk (``*_bias_walk_*`` per root second: a bias that
wanders as sqrt(t)) and clip the range. The pitot measures the differential pressure q = rho0 CAS^2 / 2 (times
1 + ``position_error``) with white noise in Pa, and reports IAS = sqrt(2 q / rho0). The baro reads the ISA pressure at
the true altitude plus white noise plus a slow random-walk drift (both in metres), and the air temperature plus
its own offset and noise.

All randomness comes from the one seeded generator passed in: the white noise from it, as before; the error terms
added since (switch-on biases, scale, misalignment, walks, drifts) from a child generator spawned from it, so adding
them left the white-noise draws of every seed unchanged.
"""

from __future__ import annotations

import collections
import math
from dataclasses import dataclass

import numpy as np

from companion.geo import LocalFrame
from companion.params import param
from sitl.atmosphere import RHO0_KGPM3, isa
from sitl.plant import Truth


@dataclass(frozen=True, slots=True)
class GpsParams:
    rate_hz: float = param(5.0, lo=0.5, hi=50.0, unit="Hz")
    h_sigma_m: float = param(0.5, lo=0.0, hi=100.0, unit="m", doc="horizontal error, each axis (1 sigma)")
    v_sigma_m: float = param(0.8, lo=0.0, hi=100.0, unit="m", doc="vertical error (1 sigma)")
    vel_sigma_mps: float = param(0.1, lo=0.0, hi=10.0, unit="m/s")
    latency_s: float = param(0.0, lo=0.0, hi=1.0, unit="s", doc="age of the fix when it is reported")
    tau_s: float = param(60.0, lo=1.0, hi=3600.0, unit="s", doc="correlation time of the position error")
    satellites: int = param(12, lo=0, hi=40)
    hdop: float = param(0.8, lo=0.3, hi=50.0)
    white_h_sigma_m: float | None = param(None, lo=0.0, hi=100.0, unit="m",
                                          doc="white noise on each horizontal axis, on top of the correlated "
                                          "error (1 sigma); default: 5 % of h_sigma_m")
    white_v_sigma_m: float | None = param(None, lo=0.0, hi=100.0, unit="m",
                                          doc="white noise on the height; default: 5 % of v_sigma_m")


@dataclass(frozen=True, slots=True)
class ImuParams:
    rate_hz: float = param(50.0, lo=10.0, hi=250.0, unit="Hz",
                           doc="up to the loop's 50 Hz: sampled at the loop's times; above it (a multiple of 50 Hz, "
                           "250 Hz for PX4's HIGHRES_IMU): at its own times within the loop, from the plant's state "
                           "at each (the loop is stepped in sub-steps of one IMU period, so the flight is not the "
                           "same as with a 50 Hz IMU: the 6-DOF and JSBSim integrate in steps of one IMU period, the "
                           "point mass's attitude loop runs at the IMU's rate, the flight controller's estimator "
                           "takes every sample)")
    gyro_sigma_radps: float = param(0.002, lo=0.0, hi=1.0, unit="rad/s")
    accel_sigma_mps2: float = param(0.05, lo=0.0, hi=10.0, unit="m/s^2")
    gyro_bias_radps: float = param(0.0, lo=-0.5, hi=0.5, unit="rad/s", doc="on each axis")
    accel_bias_mps2: float = param(0.0, lo=-2.0, hi=2.0, unit="m/s^2", doc="on each axis")
    gyro_bias_on_sigma_radps: float = param(0.0017, lo=0.0, hi=0.5, unit="rad/s",
                                            doc="switch-on bias, each axis, 1 sigma (0.1 deg/s after calibration)")
    accel_bias_on_sigma_mps2: float = param(0.03, lo=0.0, hi=2.0, unit="m/s^2", doc="switch-on bias (3 mg)")
    gyro_bias_walk_radps_rts: float = param(2e-5, lo=0.0, hi=0.01, unit="rad/s/sqrt(s)",
                                            doc="bias random walk: the bias's std grows as this x sqrt(t)")
    accel_bias_walk_mps2_rts: float = param(3e-4, lo=0.0, hi=0.1, unit="m/s^2/sqrt(s)")
    gyro_scale_sigma: float = param(0.003, lo=0.0, hi=0.1, doc="scale-factor error, each axis, 1 sigma")
    accel_scale_sigma: float = param(0.003, lo=0.0, hi=0.1)
    misalignment_sigma_rad: float = param(0.001, lo=0.0, hi=0.05, unit="rad",
                                          doc="each off-diagonal term of the axes' misalignment, 1 sigma")
    gyro_range_radps: float = param(34.9, lo=1.0, hi=100.0, unit="rad/s", doc="clipping (2000 deg/s)")
    accel_range_mps2: float = param(156.9, lo=10.0, hi=1000.0, unit="m/s^2", doc="clipping (16 g)")


@dataclass(frozen=True, slots=True)
class AirspeedParams:
    rate_hz: float = param(10.0, lo=1.0, hi=50.0, unit="Hz", doc="10 Hz: seed 1's pitot")
    sigma_mps: float = param(0.3, lo=0.0, hi=10.0, unit="m/s", doc="white noise on the reported airspeed")
    sigma_pa: float = param(1.0, lo=0.0, hi=100.0, unit="Pa",
                            doc="white noise on the differential pressure (an MS4525DO's ~1 Pa)")
    position_error: float = param(0.0, lo=-0.5, hi=0.5,
                                  doc="the pitot-static position error, as a fraction of the dynamic pressure")


@dataclass(frozen=True, slots=True)
class BaroParams:
    rate_hz: float = param(10.0, lo=1.0, hi=50.0, unit="Hz")
    sigma_m: float = param(0.3, lo=0.0, hi=20.0, unit="m")
    drift_m_rts: float = param(0.05, lo=0.0, hi=5.0, unit="m/sqrt(s)",
                               doc="random-walk drift of the baro altitude (about 1 m in 7 minutes)")
    temp_offset_k: float = param(5.0, lo=-50.0, hi=50.0, unit="K", doc="the sensor's self-heating over the air")
    temp_sigma_k: float = param(0.1, lo=0.0, hi=10.0, unit="K")


@dataclass(frozen=True, slots=True)
class GpsReading:
    time_s: float
    lat_deg: float
    lon_deg: float
    alt_m: float
    vel_ned_mps: tuple[float, float, float]
    err_h_m: float  # horizontal distance from the truth at the fix's time of validity
    # what the receiver reports about itself
    satellites: int = 12
    hdop: float = 0.8
    h_acc_m: float = 0.5
    v_acc_m: float = 0.8
    vel_acc_mps: float = 0.1


@dataclass(frozen=True, slots=True)
class ImuReading:
    time_s: float
    accel_frd_mps2: tuple[float, float, float]
    gyro_frd_radps: tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class SensorReadings:
    """The latest reading of every sensor (``None`` before its first), as the flight controller sees them."""

    gps: GpsReading | None = None
    imu: ImuReading | None = None
    airspeed_cas_mps: float | None = None
    baro_pa: float | None = None
    baro_temp_k: float | None = None


class SensorSuite:
    def __init__(self, gps: GpsParams, imu: ImuParams, airspeed: AirspeedParams, baro: BaroParams,
                 frame: LocalFrame, rng: np.random.Generator) -> None:
        self.gps_p, self.imu_p, self.as_p, self.baro_p = gps, imu, airspeed, baro
        self.frame = frame
        self.rng = rng
        err = rng.spawn(1)[0]  # the error terms' own stream: the white draws of a seed are what they were
        self.err_rng = err
        self.gyro_bias_on = err.normal(0.0, imu.gyro_bias_on_sigma_radps, 3)
        self.accel_bias_on = err.normal(0.0, imu.accel_bias_on_sigma_mps2, 3)
        self._gyro_walk = [0.0, 0.0, 0.0]  # plain floats: numpy on 3-vectors costs more than the arithmetic
        self._accel_walk = [0.0, 0.0, 0.0]
        self.gyro_m = (np.eye(3) + _offdiag(err, imu.misalignment_sigma_rad)) * (1.0 + err.normal(
            0.0, imu.gyro_scale_sigma, 3))[:, None]
        self.accel_m = (np.eye(3) + _offdiag(err, imu.misalignment_sigma_rad)) * (1.0 + err.normal(
            0.0, imu.accel_scale_sigma, 3))[:, None]
        # the constant terms as plain floats, once (the IMU's per-sample cost)
        self._am, self._gm = self.accel_m.tolist(), self.gyro_m.tolist()
        self._a_on, self._g_on = self.accel_bias_on.tolist(), self.gyro_bias_on.tolist()
        # one draw of 6 gives the 3 + 3 of two draws of 3 (normal(0, s) is s x the standard normal, in order)
        self._white_sigmas = np.array([imu.accel_sigma_mps2] * 3 + [imu.gyro_sigma_radps] * 3)
        self.baro_drift_m = 0.0
        self._last = {"imu": 0.0, "baro": 0.0}
        self._gps_err = np.zeros(3)
        self._history: collections.deque[tuple[float, float, float, float, tuple[float, float, float]]] = (
            collections.deque(maxlen=256)
        )
        self._next_us = {"gps": 0, "imu": 0, "airspeed": 0, "baro": 0}  # whole us: summed float periods drift
        self.gps: GpsReading | None = None
        self.imu: ImuReading | None = None
        self.airspeed_cas_mps: float | None = None
        self.baro_pa: float | None = None
        self.baro_temp_k: float | None = None

    def _due(self, name: str, t: float, rate_hz: float) -> bool:
        """Whether the sensor samples at t; its schedule in whole microseconds (4 ms or 50 ms summed in floats
        drifts past the loop's times within an hour, and the sensor then samples every other period)."""
        t_us, nxt_us = round(t * 1e6), self._next_us[name]
        if t_us < nxt_us:
            return False
        self._next_us[name] = max(round(nxt_us + 1e6 / rate_hz), t_us)
        return True

    def readings(self) -> SensorReadings:
        return SensorReadings(self.gps, self.imu, self.airspeed_cas_mps, self.baro_pa, self.baro_temp_k)

    def update_imu(self, s: Truth) -> bool:
        """Sample the IMU alone if it is due at the truth's time (a sub-step of the loop); True if it produced."""
        if self._due("imu", s.time_s, self.imu_p.rate_hz):
            self.imu = self._imu(s)
            return True
        return False

    def update(self, s: Truth) -> set[str]:
        """Sample the sensors that are due at the truth's time; returns the names of those that produced."""
        t = s.time_s
        self._history.append((t, s.north_m, s.east_m, s.down_m, s.vel_ned_mps))
        fresh = set()
        if self.update_imu(s):
            fresh.add("imu")
        if self._due("gps", t, self.gps_p.rate_hz):
            self.gps = self._gps(t)
            fresh.add("gps")
        if self._due("airspeed", t, self.as_p.rate_hz):
            self.airspeed_cas_mps = self._pitot(s.airspeed_cas_mps)
            fresh.add("airspeed")
        if self._due("baro", t, self.baro_p.rate_hz):
            b = self.baro_p
            dt = t - self._last["baro"]
            self._last["baro"] = t
            self.baro_drift_m += b.drift_m_rts * math.sqrt(max(dt, 0.0)) * float(self.err_rng.standard_normal())
            _temp, p, _rho = isa(s.alt_msl_m + self.rng.normal(0.0, b.sigma_m) + self.baro_drift_m)
            self.baro_pa = p
            self.baro_temp_k = isa(s.alt_msl_m)[0] + b.temp_offset_k + b.temp_sigma_k * float(
                self.err_rng.standard_normal())
            fresh.add("baro")
        return fresh

    @property
    def imu_bias(self) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """(accel, gyro) biases now, FRD: fixed + switch-on + walk (what a converged estimator has learnt)."""
        p = self.imu_p
        a_on, g_on, aw, gw = self._a_on, self._g_on, self._accel_walk, self._gyro_walk
        ab, gb = p.accel_bias_mps2, p.gyro_bias_radps
        return ((ab + a_on[0] + aw[0], ab + a_on[1] + aw[1], ab + a_on[2] + aw[2]),
                (gb + g_on[0] + gw[0], gb + g_on[1] + gw[1], gb + g_on[2] + gw[2]))

    @property
    def gyro_walk(self) -> np.ndarray:
        """The gyro bias's random walk now (rad/s, FRD)."""
        return np.array(self._gyro_walk)

    @property
    def accel_walk(self) -> np.ndarray:
        """The accelerometer bias's random walk now (m/s^2, FRD)."""
        return np.array(self._accel_walk)

    def _pitot(self, cas_mps: float) -> float:
        p = self.as_p
        q = 0.5 * RHO0_KGPM3 * cas_mps * cas_mps * (1.0 + p.position_error)
        q += p.sigma_pa * float(self.err_rng.standard_normal())
        ias = math.copysign(math.sqrt(2.0 * abs(q) / RHO0_KGPM3), q)
        return max(0.0, ias + self.rng.normal(0.0, p.sigma_mps))

    def _imu(self, s: Truth) -> ImuReading:
        p = self.imu_p
        dt = s.time_s - self._last["imu"]
        self._last["imu"] = s.time_s
        root = math.sqrt(max(dt, 0.0))
        # in numpy's order of operations on plain floats (the same numbers, a third of the cost)
        zg0, zg1, zg2, za0, za1, za2 = self.err_rng.standard_normal(6).tolist()  # gyro walk, then accel walk
        kg, ka = p.gyro_bias_walk_radps_rts * root, p.accel_bias_walk_mps2_rts * root
        gw, aw = self._gyro_walk, self._accel_walk
        gw[0] += kg * zg0
        gw[1] += kg * zg1
        gw[2] += kg * zg2
        aw[0] += ka * za0
        aw[1] += ka * za1
        aw[2] += ka * za2
        na0, na1, na2, ng0, ng1, ng2 = (self._white_sigmas * self.rng.standard_normal(6)).tolist()
        am, gm, a_on, g_on = self._am, self._gm, self._a_on, self._g_on
        f, w = s.specific_force_frd_mps2, s.body_rates_frd_radps
        ab, gb, ar, gr = p.accel_bias_mps2, p.gyro_bias_radps, p.accel_range_mps2, p.gyro_range_radps
        a0, a1, a2 = am
        g0, g1, g2 = gm
        accel = (max(-ar, min(ar, (a0[0] * f[0] + a0[1] * f[1] + a0[2] * f[2]) + ab + a_on[0] + aw[0] + na0)),
                 max(-ar, min(ar, (a1[0] * f[0] + a1[1] * f[1] + a1[2] * f[2]) + ab + a_on[1] + aw[1] + na1)),
                 max(-ar, min(ar, (a2[0] * f[0] + a2[1] * f[1] + a2[2] * f[2]) + ab + a_on[2] + aw[2] + na2)))
        gyro = (max(-gr, min(gr, (g0[0] * w[0] + g0[1] * w[1] + g0[2] * w[2]) + gb + g_on[0] + gw[0] + ng0)),
                max(-gr, min(gr, (g1[0] * w[0] + g1[1] * w[1] + g1[2] * w[2]) + gb + g_on[1] + gw[1] + ng1)),
                max(-gr, min(gr, (g2[0] * w[0] + g2[1] * w[1] + g2[2] * w[2]) + gb + g_on[2] + gw[2] + ng2)))
        return ImuReading(s.time_s, accel, gyro)

    def _gps(self, t: float) -> GpsReading:
        p = self.gps_p
        valid_t = t - p.latency_s
        past = next((h for h in reversed(self._history) if h[0] <= valid_t + 1e-9), self._history[0])
        _, n, e, d, vel = past
        # Gauss-Markov: x_k+1 = a x_k + sqrt(1 - a^2) sigma w, stationary with the given sigma.
        a = math.exp(-1.0 / (p.rate_hz * p.tau_s))
        sig = np.array([p.h_sigma_m, p.h_sigma_m, p.v_sigma_m])
        self._gps_err = a * self._gps_err + math.sqrt(1.0 - a * a) * sig * self.rng.standard_normal(3)
        white_h = p.white_h_sigma_m if p.white_h_sigma_m is not None else 0.05 * p.h_sigma_m
        white_v = p.white_v_sigma_m if p.white_v_sigma_m is not None else 0.05 * p.v_sigma_m
        white = np.array([white_h, white_h, white_v]) * self.rng.standard_normal(3)
        err = self._gps_err + white
        lat, lon, alt = self.frame.to_geodetic(n + err[0], e + err[1], d + err[2])
        v = np.array(vel) + self.rng.normal(0.0, p.vel_sigma_mps, 3)
        # the error against the truth *now*, as a user of the fix sees it (latency included)
        now_n, now_e = self._history[-1][1], self._history[-1][2]
        err_h = math.hypot(n + err[0] - now_n, e + err[1] - now_e)
        # what it says of itself: the 1-sigma of its error model (Gauss-Markov and white) per axis
        h_acc, v_acc = math.hypot(p.h_sigma_m, white_h), math.hypot(p.v_sigma_m, white_v)
        return GpsReading(t, lat, lon, alt, (float(v[0]), float(v[1]), float(v[2])), err_h, p.satellites, p.hdop,
                          h_acc, v_acc, p.vel_sigma_mps)


def _offdiag(rng: np.random.Generator, sigma: float) -> np.ndarray:
    m = rng.normal(0.0, sigma, (3, 3))
    np.fill_diagonal(m, 0.0)
    return m

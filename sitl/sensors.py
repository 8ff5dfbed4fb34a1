"""Sensor models: IMU, GPS, pitot and baro, each with its rate, noise, bias and (GPS) latency.

GPS position error is a first-order Gauss-Markov process (correlation time ``gps_tau_s``) plus a little white noise,
as real receivers wander slowly rather than jump every fix (Rankin 1994; Groves 2013, section 9.4).
All randomness comes from the one seeded generator passed in.
"""

from __future__ import annotations

import collections
import math
from dataclasses import dataclass

import numpy as np

from companion.geo import LocalFrame
from companion.params import param
from sitl.atmosphere import isa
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


@dataclass(frozen=True, slots=True)
class ImuParams:
    rate_hz: float = param(50.0, lo=10.0, hi=50.0, unit="Hz", doc="sampled once per loop at most")
    gyro_sigma_radps: float = param(0.002, lo=0.0, hi=1.0, unit="rad/s")
    accel_sigma_mps2: float = param(0.05, lo=0.0, hi=10.0, unit="m/s^2")
    gyro_bias_radps: float = param(0.0, lo=-0.5, hi=0.5, unit="rad/s", doc="on each axis")
    accel_bias_mps2: float = param(0.0, lo=-2.0, hi=2.0, unit="m/s^2", doc="on each axis")


@dataclass(frozen=True, slots=True)
class AirspeedParams:
    rate_hz: float = param(10.0, lo=1.0, hi=50.0, unit="Hz")
    sigma_mps: float = param(0.3, lo=0.0, hi=10.0, unit="m/s")


@dataclass(frozen=True, slots=True)
class BaroParams:
    rate_hz: float = param(10.0, lo=1.0, hi=50.0, unit="Hz")
    sigma_m: float = param(0.3, lo=0.0, hi=20.0, unit="m")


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
        self._gps_err = np.zeros(3)
        self._history: collections.deque[tuple[float, float, float, float, tuple[float, float, float]]] = (
            collections.deque(maxlen=256)
        )
        self._next = {"gps": 0.0, "imu": 0.0, "airspeed": 0.0, "baro": 0.0}
        self.gps: GpsReading | None = None
        self.imu: ImuReading | None = None
        self.airspeed_cas_mps: float | None = None
        self.baro_pa: float | None = None
        self.baro_temp_k: float | None = None

    def _due(self, name: str, t: float, rate_hz: float) -> bool:
        if t + 1e-9 < self._next[name]:
            return False
        self._next[name] = max(self._next[name] + 1.0 / rate_hz, t)
        return True

    def readings(self) -> SensorReadings:
        return SensorReadings(self.gps, self.imu, self.airspeed_cas_mps, self.baro_pa, self.baro_temp_k)

    def update(self, s: Truth) -> set[str]:
        """Sample the sensors that are due at the truth's time; returns the names of those that produced."""
        t = s.time_s
        self._history.append((t, s.north_m, s.east_m, s.down_m, s.vel_ned_mps))
        fresh = set()
        if self._due("imu", t, self.imu_p.rate_hz):
            self.imu = self._imu(s)
            fresh.add("imu")
        if self._due("gps", t, self.gps_p.rate_hz):
            self.gps = self._gps(t)
            fresh.add("gps")
        if self._due("airspeed", t, self.as_p.rate_hz):
            self.airspeed_cas_mps = max(0.0, s.airspeed_cas_mps + self.rng.normal(0.0, self.as_p.sigma_mps))
            fresh.add("airspeed")
        if self._due("baro", t, self.baro_p.rate_hz):
            temp, p, _rho = isa(s.alt_msl_m + self.rng.normal(0.0, self.baro_p.sigma_m))
            self.baro_pa, self.baro_temp_k = p, temp
            fresh.add("baro")
        return fresh

    def _imu(self, s: Truth) -> ImuReading:
        p = self.imu_p
        specific = np.array(s.specific_force_frd_mps2)
        rates = s.body_rates_frd_radps
        accel = specific + p.accel_bias_mps2 + self.rng.normal(0.0, p.accel_sigma_mps2, 3)
        gyro = np.array(rates) + p.gyro_bias_radps + self.rng.normal(0.0, p.gyro_sigma_radps, 3)
        return ImuReading(s.time_s, (float(accel[0]), float(accel[1]), float(accel[2])),
                          (float(gyro[0]), float(gyro[1]), float(gyro[2])))

    def _gps(self, t: float) -> GpsReading:
        p = self.gps_p
        valid_t = t - p.latency_s
        past = next((h for h in reversed(self._history) if h[0] <= valid_t + 1e-9), self._history[0])
        _, n, e, d, vel = past
        # Gauss-Markov: x_k+1 = a x_k + sqrt(1 - a^2) sigma w, stationary with the given sigma.
        a = math.exp(-1.0 / (p.rate_hz * p.tau_s))
        sig = np.array([p.h_sigma_m, p.h_sigma_m, p.v_sigma_m])
        self._gps_err = a * self._gps_err + math.sqrt(1.0 - a * a) * sig * self.rng.standard_normal(3)
        white = 0.05 * sig * self.rng.standard_normal(3)
        err = self._gps_err + white
        lat, lon, alt = self.frame.to_geodetic(n + err[0], e + err[1], d + err[2])
        v = np.array(vel) + self.rng.normal(0.0, p.vel_sigma_mps, 3)
        # the error against the truth *now*, as a user of the fix sees it (latency included)
        now_n, now_e = self._history[-1][1], self._history[-1][2]
        err_h = math.hypot(n + err[0] - now_n, e + err[1] - now_e)
        return GpsReading(t, lat, lon, alt, (float(v[0]), float(v[1]), float(v[2])), err_h, p.satellites, p.hdop,
                          p.h_sigma_m, p.v_sigma_m, p.vel_sigma_mps)

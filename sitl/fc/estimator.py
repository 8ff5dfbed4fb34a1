"""The flight controller's own estimate: a DCM-like complementary filter on the simulated sensors.

Attitude (Mahony, Hamel and Pflimlin 2008, the passive complementary filter; the structure of ArduPilot's
AP_AHRS_DCM): the quaternion is integrated from the gyro less its estimated bias; the accelerometer's specific force
is compared with the one the estimate predicts, ``w x v_b - R^T g`` (the centripetal term from the GPS velocity in
body axes, as DCM's GPS-velocity correction; the along-track acceleration is left out, so a speed change tilts the
estimate a little, as it does DCM's), and the cross product of the two directions is fed back through a
proportional gain to the rates and an integral one to the gyro bias. Yaw (no compass here) is pulled towards the
GPS course above a minimum ground speed, so wind and sideslip show as a yaw error, as in a compass-less DCM.
Position and velocity: the newest GPS fix dead-reckoned with its own velocity to the present, its latency *not*
compensated (the reported position lags the truth by the receiver's latency). Airspeed: the pitot's. Everything
comes from :class:`sitl.sensors.SensorReadings`; the filter is deterministic (the sensors hold the only randomness).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from companion.geo import LocalFrame, wrap_pi
from sitl.atmosphere import G0_MPS2, RHO0_KGPM3, density
from sitl.plant.six_dof import dcm_from_quat, euler_from_quat, quat_from_euler
from sitl.sensors import SensorReadings

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]


@dataclass(frozen=True, slots=True)
class EstimatorTuning:
    kp_rp_radps: float = 0.2  # rate correction per unit of direction error (roll and pitch)
    ki_rp_radps2: float = 0.02  # gyro bias learning per unit of direction error
    kp_yaw_radps: float = 0.3  # rate correction per radian of course error
    yaw_min_ground_speed_mps: float = 5.0


@dataclass(frozen=True, slots=True)
class FcEstimate:
    """What the flight controller believes: the source of its ATTITUDE, GLOBAL_POSITION_INT and VFR_HUD."""

    time_s: float
    quat_body_to_ned: Quat
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    rates_frd_radps: Vec3  # gyro less the estimated bias
    gyro_bias_frd_radps: Vec3
    pos_ned_m: Vec3  # about the local frame's origin
    alt_msl_m: float
    vel_ned_mps: Vec3
    airspeed_cas_mps: float | None
    eas2tas: float

    @property
    def north_m(self) -> float:
        return self.pos_ned_m[0]

    @property
    def east_m(self) -> float:
        return self.pos_ned_m[1]

    @property
    def down_m(self) -> float:
        return self.pos_ned_m[2]


def _cross(a: Vec3, b: Vec3) -> Vec3:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _unit(a: Vec3) -> Vec3 | None:
    n = math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
    return None if n < 1e-6 else (a[0] / n, a[1] / n, a[2] / n)


class FcEstimator:
    """Fed every loop's sensor readings; starts aligned (the flight controller had converged before the start)."""

    def __init__(self, frame: LocalFrame, roll_rad: float, pitch_rad: float, yaw_rad: float, pos_ned_m: Vec3,
                 vel_ned_mps: Vec3, tuning: EstimatorTuning | None = None) -> None:
        self.frame = frame
        self.tuning = tuning or EstimatorTuning()
        self.q: Quat = quat_from_euler(roll_rad, pitch_rad, yaw_rad)
        self.bias: Vec3 = (0.0, 0.0, 0.0)
        self._imu_t: float | None = None
        self._gps_t: float | None = None
        self._gps_ned: Vec3 = pos_ned_m
        self._gps_alt = frame.alt_m - pos_ned_m[2]
        self._gps_vel: Vec3 = vel_ned_mps
        self._rates: Vec3 = (0.0, 0.0, 0.0)
        self._airspeed: float | None = None
        self.time_s = 0.0
        self.estimate = self._make(0.0)

    def update(self, r: SensorReadings, t: float) -> FcEstimate:
        """Take the readings of this loop (only fresh samples change anything); the estimate at time t."""
        if r.gps is not None and r.gps.time_s != self._gps_t:
            g = r.gps
            self._gps_ned = self.frame.to_ned(g.lat_deg, g.lon_deg, g.alt_m)
            self._gps_alt = g.alt_m
            self._gps_vel = g.vel_ned_mps
            self._gps_t = g.time_s
        if r.airspeed_cas_mps is not None:
            self._airspeed = r.airspeed_cas_mps
        imu = r.imu
        if imu is not None and imu.time_s != self._imu_t:
            dt = 0.0 if self._imu_t is None else imu.time_s - self._imu_t
            self._imu_t = imu.time_s
            if dt > 0.0:
                self._attitude(imu.gyro_frd_radps, imu.accel_frd_mps2, min(dt, 0.1))
        self.time_s = t
        self.estimate = self._make(t)
        return self.estimate

    def _attitude(self, gyro: Vec3, accel: Vec3, dt: float) -> None:
        k = self.tuning
        rot = dcm_from_quat(self.q)
        w = (gyro[0] - self.bias[0], gyro[1] - self.bias[1], gyro[2] - self.bias[2])
        self._rates = w
        vn = self._velocity_now(rot, w)
        v_b = tuple(rot[0][i] * vn[0] + rot[1][i] * vn[1] + rot[2][i] * vn[2] for i in range(3))
        cent = _cross(w, (v_b[0], v_b[1], v_b[2]))
        predicted = (cent[0] - G0_MPS2 * rot[2][0], cent[1] - G0_MPS2 * rot[2][1], cent[2] - G0_MPS2 * rot[2][2])
        um, up = _unit(accel), _unit(predicted)
        corr: Vec3 = (0.0, 0.0, 0.0)
        if um is not None and up is not None:
            e = _cross(um, up)
            corr = (k.kp_rp_radps * e[0], k.kp_rp_radps * e[1], k.kp_rp_radps * e[2])
            self.bias = (self.bias[0] - k.ki_rp_radps2 * e[0] * dt, self.bias[1] - k.ki_rp_radps2 * e[1] * dt,
                         self.bias[2] - k.ki_rp_radps2 * e[2] * dt)
        ground = math.hypot(vn[0], vn[1])
        if ground >= k.yaw_min_ground_speed_mps:
            _, _, yaw = euler_from_quat(self.q)
            dyaw = k.kp_yaw_radps * wrap_pi(math.atan2(vn[1], vn[0]) - yaw)
            corr = (corr[0] + rot[2][0] * dyaw, corr[1] + rot[2][1] * dyaw, corr[2] + rot[2][2] * dyaw)
        p, q, r = w[0] + corr[0], w[1] + corr[1], w[2] + corr[2]
        q0, q1, q2, q3 = self.q
        h = 0.5 * dt
        q0, q1, q2, q3 = (q0 + h * (-q1 * p - q2 * q - q3 * r), q1 + h * (q0 * p + q2 * r - q3 * q),
                          q2 + h * (q0 * q - q1 * r + q3 * p), q3 + h * (q0 * r + q1 * q - q2 * p))
        n = 1.0 / math.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
        self.q = (q0 * n, q1 * n, q2 * n, q3 * n)

    def _velocity_now(self, rot: tuple[Vec3, Vec3, Vec3], w: Vec3) -> Vec3:
        """The last GPS velocity turned by the estimated turn rate since the fix (a fix is held for 1 / rate)."""
        v = self._gps_vel
        if self._gps_t is None or self._imu_t is None:
            return v
        age = max(0.0, self._imu_t - self._gps_t)
        psi_dot = rot[2][0] * w[0] + rot[2][1] * w[1] + rot[2][2] * w[2]  # the earth-frame yaw rate
        a = psi_dot * age
        c, s = math.cos(a), math.sin(a)
        return (c * v[0] - s * v[1], s * v[0] + c * v[1], v[2])

    def _make(self, t: float) -> FcEstimate:
        roll, pitch, yaw = euler_from_quat(self.q)
        age = 0.0 if self._gps_t is None else max(0.0, t - self._gps_t)
        v = self._gps_vel
        pos = (self._gps_ned[0] + v[0] * age, self._gps_ned[1] + v[1] * age, self._gps_ned[2] + v[2] * age)
        alt = self._gps_alt - v[2] * age
        eas2tas = math.sqrt(RHO0_KGPM3 / density(alt))
        return FcEstimate(t, self.q, roll, pitch, yaw, self._rates, self.bias, pos, alt, v, self._airspeed, eas2tas)

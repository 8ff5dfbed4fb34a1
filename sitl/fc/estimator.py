"""The flight controller's own estimate: a DCM-like complementary filter on the simulated sensors.

Attitude (the structure of ArduPilot's AP_AHRS_DCM; Premerlani and Bizard, "Direction Cosine Matrix IMU: Theory",
2009; Mahony, Hamel and Pflimlin 2008): the quaternion is integrated at the IMU rate from the gyro less its estimated
bias plus a held correction rate. At each GPS fix the accelerometer's specific force, rotated to NED by the estimate
and integrated over the interval between the last two fixes, is compared with what the GPS says it must have been,
``dv - g dt`` (the change of the GPS velocity less gravity): the GPS velocity change carries every acceleration
(centripetal, along-track, vertical), and the integration window is shifted back by the receiver's latency (the
flight controller is configured with it, as ArduPilot's GPS_DELAY_MS), so the two are compared over the same time.
Their cross product (NED, normalised directions) is the tilt error: through a proportional gain it becomes the
correction rate (held until the next fix), through an integral gain the gyro bias. Yaw (no compass here) is pulled
towards the GPS course, compared with the yaw the estimate had at the fix's time of validity, above a minimum
ground speed; sideslip and wind show as a yaw error, as in a compass-less DCM.
Position and velocity: the newest GPS fix dead-reckoned with its own velocity to the present, its latency *not*
compensated (the reported position lags the truth by the receiver's latency). Airspeed: the pitot's. Everything
comes from :class:`sitl.sensors.SensorReadings`; the filter is deterministic (the sensors hold the only randomness).
"""

from __future__ import annotations

import collections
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
    kp_rp_radps: float = 0.2  # correction rate per unit of tilt error (AHRS_RP_P is 0.2 on a 10 Hz GPS)
    ki_rp_radps2: float = 0.02  # gyro bias learning per unit of tilt error
    kp_yaw_radps: float = 0.2  # correction rate per radian of course error (AHRS_YAW_P)
    yaw_min_ground_speed_mps: float = 5.0
    gps_delay_s: float = 0.0  # the receiver's latency the flight controller is configured with (GPS_DELAY_MS)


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
        self._corr: Vec3 = (0.0, 0.0, 0.0)  # the held correction rate, body axes
        self._imu_t: float | None = None
        self._gps_t: float | None = None
        self._gps_ned: Vec3 = pos_ned_m
        self._gps_alt = frame.alt_m - pos_ned_m[2]
        self._gps_vel: Vec3 = vel_ned_mps
        # (time, specific force in NED x dt, yaw) of every IMU sample of the last second or so
        self._hist: collections.deque[tuple[float, Vec3, float]] = collections.deque(maxlen=200)
        self._rates: Vec3 = (0.0, 0.0, 0.0)
        self._have_rates = False
        self._f_prev: Vec3 | None = None
        self._airspeed: float | None = None
        self.time_s = 0.0
        self.estimate = self._make(0.0)

    def update(self, r: SensorReadings, t: float) -> FcEstimate:
        """Take the readings of this loop (only fresh samples change anything); the estimate at time t."""
        if r.airspeed_cas_mps is not None:
            self._airspeed = r.airspeed_cas_mps
        imu = r.imu
        if imu is not None and imu.time_s != self._imu_t:
            dt = 0.0 if self._imu_t is None else imu.time_s - self._imu_t
            self._imu_t = imu.time_s
            if dt > 0.0:
                self._propagate(imu.gyro_frd_radps, imu.accel_frd_mps2, min(dt, 0.1), imu.time_s)
        if r.gps is not None and r.gps.time_s != self._gps_t:
            g = r.gps
            if self._gps_t is not None and g.time_s > self._gps_t:
                self._correct(g.vel_ned_mps, self._gps_t, g.time_s)
            self._gps_ned = self.frame.to_ned(g.lat_deg, g.lon_deg, g.alt_m)
            self._gps_alt = g.alt_m
            self._gps_vel = g.vel_ned_mps
            self._gps_t = g.time_s
        self.time_s = t
        self.estimate = self._make(t)
        return self.estimate

    def _propagate(self, gyro: Vec3, accel: Vec3, dt: float, t: float) -> None:
        w = (gyro[0] - self.bias[0], gyro[1] - self.bias[1], gyro[2] - self.bias[2])
        wp = self._rates if self._have_rates else w
        self._rates, self._have_rates = w, True
        c = self._corr
        # trapezoidal: the samples are instantaneous (not delta angles), so the rate over the step is their mean
        p, q, r = 0.5 * (w[0] + wp[0]) + c[0], 0.5 * (w[1] + wp[1]) + c[1], 0.5 * (w[2] + wp[2]) + c[2]
        q0, q1, q2, q3 = self.q
        h = 0.5 * dt
        q0, q1, q2, q3 = (q0 + h * (-q1 * p - q2 * q - q3 * r), q1 + h * (q0 * p + q2 * r - q3 * q),
                          q2 + h * (q0 * q - q1 * r + q3 * p), q3 + h * (q0 * r + q1 * q - q2 * p))
        n = 1.0 / math.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
        self.q = (q0 * n, q1 * n, q2 * n, q3 * n)
        rot = dcm_from_quat(self.q)
        f = [row[0] * accel[0] + row[1] * accel[1] + row[2] * accel[2] for row in rot]
        fp = self._f_prev or (f[0], f[1], f[2])
        self._f_prev = (f[0], f[1], f[2])
        f_dt = (0.5 * (f[0] + fp[0]) * dt, 0.5 * (f[1] + fp[1]) * dt, 0.5 * (f[2] + fp[2]) * dt)
        self._hist.append((t, f_dt, euler_from_quat(self.q)[2]))

    def _correct(self, vel: Vec3, t_prev: float, t_now: float) -> None:
        """A new GPS velocity: the tilt and yaw errors over the interval of validity, the new correction rate."""
        k = self.tuning
        lo, hi = t_prev - k.gps_delay_s, t_now - k.gps_delay_s
        window = [(t, f, y) for t, f, y in self._hist if lo < t <= hi + 1e-9]
        if not window:
            return
        ra = (sum(f[0] for _, f, _ in window), sum(f[1] for _, f, _ in window), sum(f[2] for _, f, _ in window))
        v0 = self._gps_vel
        expected = (vel[0] - v0[0], vel[1] - v0[1], vel[2] - v0[2] - G0_MPS2 * (t_now - t_prev))
        rot = dcm_from_quat(self.q)
        corr_ned: Vec3 = (0.0, 0.0, 0.0)
        um, ue = _unit(ra), _unit(expected)
        if um is not None and ue is not None:
            e = _cross(um, ue)  # earth frame: turns the measured direction towards the expected one
            corr_ned = (k.kp_rp_radps * e[0], k.kp_rp_radps * e[1], k.kp_rp_radps * e[2])
            e_b = tuple(rot[0][i] * e[0] + rot[1][i] * e[1] + rot[2][i] * e[2] for i in range(3))
            dt = t_now - t_prev
            self.bias = (self.bias[0] - k.ki_rp_radps2 * e_b[0] * dt, self.bias[1] - k.ki_rp_radps2 * e_b[1] * dt,
                         self.bias[2] - k.ki_rp_radps2 * e_b[2] * dt)
        if math.hypot(vel[0], vel[1]) >= k.yaw_min_ground_speed_mps:
            yaw_then = window[-1][2]
            dyaw = k.kp_yaw_radps * wrap_pi(math.atan2(vel[1], vel[0]) - yaw_then)
            corr_ned = (corr_ned[0], corr_ned[1], corr_ned[2] + dyaw)
        cb = [rot[0][i] * corr_ned[0] + rot[1][i] * corr_ned[1] + rot[2][i] * corr_ned[2] for i in range(3)]
        self._corr = (cb[0], cb[1], cb[2])

    def _make(self, t: float) -> FcEstimate:
        roll, pitch, yaw = euler_from_quat(self.q)
        age = 0.0 if self._gps_t is None else max(0.0, t - self._gps_t)
        v = self._gps_vel
        pos = (self._gps_ned[0] + v[0] * age, self._gps_ned[1] + v[1] * age, self._gps_ned[2] + v[2] * age)
        alt = self._gps_alt - v[2] * age
        eas2tas = math.sqrt(RHO0_KGPM3 / density(alt))
        return FcEstimate(t, self.q, roll, pitch, yaw, self._rates, self.bias, pos, alt, v, self._airspeed, eas2tas)

"""The INS error-state EKF with wind (Sola 2017; the design of PX4 EKF2 and ArduPilot EKF3): docs/navigation.md.

Samples in, NavState out, time only from the samples' ``time_us``.

- **States**: nominal quaternion, NED velocity, NED position about the origin, gyro bias, accel bias, horizontal
  wind and a baro height offset; an 18-state error vector (the 17 of the issue + the baro offset, see
  :mod:`companion.nav.fuse_baro`). Layout and arithmetic in :mod:`companion.nav.ins_kernels`.
- **Prediction** from every IMU sample: the samples are instantaneous rates, so each interval is integrated with
  the mean of its two end samples (trapezoid; at 25 Hz the rectangle rule would lag the attitude by half a sample
  in a roll), quaternion by the exact exponential. Intervals longer than 0.25 s are a gap and are skipped.
- **Delayed fusion horizon** (EKF3/EKF2): the filter proper runs ``horizon`` = the largest sensor delay behind the
  newest IMU sample, fed from a ring buffer of IMU intervals; each measurement is fused when the horizon reaches
  its time of validity (arrival stamp minus its delay), its predicted value moved to that time by the velocity for
  the residual part of an IMU interval. The output at the newest IMU time is the delayed nominal state propagated
  through the buffered intervals: re-propagated exactly after each fusion (nominal only, a few microseconds
  compiled) and stepped once per IMU sample in between. This is EKF3's output predictor without its
  complementary-filter lag; the covariance reported is the delayed one.
- **The setpoint first**: an IMU sample only steps the output state (a few microseconds); moving the horizon up to
  it, and fusing what falls due, is left to :meth:`InsEkf.settle`, which the daemon calls once the setpoint built on
  that output is on the wire (plain numpy: 0.3-1.5 ms when a GPS fix falls due). Whoever does not call it gets the
  same arithmetic in the same order at the next sample or accessor, so replays stay bit for bit; the estimate
  sees a fusion one IMU sample later than the horizon reached it.
- **Robustness**: test-ratio gates per group, GPS rejected longer than ``gps_retry_s`` resets position and
  velocity to it with variance (GLITCH_RAD / 2)^2 (EKF3), P symmetrised and held within floors and ceilings after
  every step, dead reckoning on airspeed + synthetic sideslip + wind when GPS goes away.
- **Initialisation**: origin from the quality-gated average (:mod:`companion.nav.origin`), roll and pitch from the
  averaged specific force (levelling), yaw from the GPS course once the ground speed exceeds
  ``yaw_align_speed_mps``; until then the yaw and the horizontal accel biases are held out of the estimate
  (frozen: no fusion moves them, their variance is kept).
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from companion.config import NavConfig
from companion.geo import euler_to_quat, quat_to_euler
from companion.nav.fuse_airspeed import tas_noise, tas_of
from companion.nav.fuse_baro import baro_noise
from companion.nav.fuse_gps import GpsMeasurement, gps_gates, gps_measurement
from companion.nav.fuse_sideslip import sideslip_min_speed_mps, sideslip_noise
from companion.nav.ins_kernels import DBA, DBB, DBG, DP, DV, DW, F64, NE, NX, PLAIN, TH, Kernels, compiled
from companion.nav.origin import Origin, OriginAverager
from companion.types import AirData, BaroSample, GpsFix, ImuSample, NavState, Sample

SOURCE = "ins_ekf"
G_MPS2 = 9.80665
MAX_IMU_GAP_S = 0.25
REPEAT_WINDOW_US = 250_000  # a fix identical to the last one within this is a repeat of the stream, not a fix
OBS_GPS, OBS_TAS, OBS_BARO = 0, 1, 2
FROZEN_BEFORE_YAW = (TH + 2, DBA, DBA + 1)
UNALIGNED_YAW_VAR = 1.0  # rad^2, held while the yaw is frozen
NO_VELOCITY_VAR = 30.0 ** 2  # (m/s)^2, initial velocity variance from a fix that reports no velocity
AIDING_NONE, AIDING_AIRSPEED, AIDING_GPS = 0.0, 1.0, 2.0
AIDING_NAMES = {AIDING_NONE: "none", AIDING_AIRSPEED: "airspeed", AIDING_GPS: "gps"}
# unhealthy_code in diagnostics: index into this tuple
UNHEALTHY = ("", "no origin yet", "levelling", "yaw not aligned", "dead reckoning too long", "position uncertain")


@dataclass(frozen=True, slots=True)
class InsHealth:
    """The filter's own account of itself (also flattened into :meth:`InsEkf.diagnostics`)."""

    healthy: bool
    aiding: str  # "gps", "airspeed" (dead reckoning on air data), "none"
    dead_reckoning_since_us: int | None
    unhealthy_because: str  # "" when healthy
    test_ratios: Mapping[str, float]


def variance_limits(cfg: NavConfig) -> tuple[F64, F64]:
    """Floors and ceilings of the error-state variances (EKF3's ConstrainVariances, in rad/s and m/s^2 units)."""
    lo, hi = np.empty(NE), np.empty(NE)
    lo[TH:TH + 3], hi[TH:TH + 3] = 1e-9, 10.0
    lo[DV:DV + 3], hi[DV:DV + 3] = 1e-4, 1e3
    lo[DP:DP + 3], hi[DP:DP + 3] = 1e-4, 1e6
    hi[DP:DP + 2] = 1e4  # EKF3 stops horizontal position variance growth at 1e4 m^2
    lo[DBG:DBG + 3], hi[DBG:DBG + 3] = 1e-12, 0.175 ** 2
    lo[DBA:DBA + 3], hi[DBA:DBA + 3] = 1e-10, 1.0
    lo[DW:DW + 2], hi[DW:DW + 2] = 1e-4, 400.0
    lo[DBB], hi[DBB] = 1e-4, 1e4
    return lo, hi


class InsEkf:
    """The INS error-state EKF as an :class:`companion.nav.Estimator` (clock: ImuSample)."""

    clock_sample = ImuSample

    def __init__(self, config: NavConfig, max_airspeed_age_s: float = 2.0) -> None:
        self.cfg = config
        self.kernels: Kernels = compiled() if config.compiled else PLAIN
        c = config
        self._noise = np.array([c.gyro_noise_radps, c.accel_noise_mps2, c.gyro_bias_noise_radps2,
                                c.accel_bias_noise_mps3, c.wind_noise_mps2, c.baro_offset_noise_mps])
        self._var_min, self._var_max = variance_limits(c)
        self._lever = np.array([float(v) for v in c.lever_arm_frd_m])
        self._gps_gates = gps_gates(c)
        self._air_noise = np.concatenate([tas_noise(c), sideslip_noise(c)])
        self._beta_min_vx = sideslip_min_speed_mps(c)
        self._baro_noise = baro_noise(c)
        self._horizon_us = round(max(c.gps_delay_s, c.tas_delay_s, c.baro_delay_s) * 1e6)
        self._cap = max(64, int(max(c.gps_delay_s, c.tas_delay_s, c.baro_delay_s) * 1000) + 64)
        self._max_air_age_us = round(max_airspeed_age_s * 1e6)
        self._origin_avg = OriginAverager(c.origin_fixes, c.origin_max_hdop, c.origin_min_satellites)
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        self._origin_avg.reset()
        self._origin: Origin | None = None
        self._x: F64 | None = None
        self._P = np.zeros((NE, NE))
        self._xo = np.zeros(NX)
        self._frozen = np.zeros(NE)
        self._aligned = False
        self._t_d = 0  # time of the delayed state
        self._t_imu = 0
        self._unsettled = False  # an IMU sample's horizon move waits for settle()
        self._gyro_d = np.zeros(3)
        self._buf = np.zeros((2 * self._cap, 7))  # dt, gyro, accel of each interval
        self._buf_t = np.zeros(2 * self._cap, dtype=np.int64)  # its end time
        self._head = self._tail = 0
        self._prev: tuple[int, F64, F64] | None = None
        self._level_acc = np.zeros(3)
        self._level_s = 0.0
        self._obs: list[tuple[int, int, int, object]] = []  # (t_valid, seq, kind, payload) sorted
        self._seq = 0
        self._gps_last_us = 0
        self._gps_last_key: tuple[float, float, float, float | None, float | None] | None = None
        self._gps: GpsMeasurement | None = None
        self._air: AirData | None = None
        self._pressure_pa: float | None = None
        self._baro_ref_m: float | None = None
        self._baro_alt_m: float | None = None
        self._last_gps_fused_us: int | None = None
        self._last_pos_ok_us: int | None = None
        self._last_hgt_ok_us: int | None = None
        self._last_tas_fused_us: int | None = None
        # the latest fusion of each source, written by its kernel: rows innovation, test ratio, accepted (0/1)
        self._gps_out = np.zeros((3, 5))  # vn, ve, pn, pe, pd
        self._air_out = np.zeros((3, 2))  # tas, sideslip
        self._baro_out = np.zeros(3)
        self._counts = {"gps_resets": 0.0, "gps_rejected": 0.0, "tas_rejected": 0.0, "baro_rejected": 0.0}

    @property
    def initialised(self) -> bool:
        return self._x is not None

    @property
    def yaw_aligned(self) -> bool:
        return self._aligned

    @property
    def origin(self) -> Origin | None:
        return self._origin

    def state(self) -> F64:
        """A copy of the output nominal state (19, layout in :mod:`companion.nav.ins_kernels`)."""
        self.settle()
        return self._xo.copy()

    def covariance(self) -> F64:
        """A copy of the (delayed) error-state covariance (18 x 18)."""
        self.settle()
        return self._P.copy()

    def delayed(self) -> tuple[int, F64, F64]:
        """The filter proper at its delayed horizon: (time_us, nominal state, covariance), copies."""
        self.settle()
        x = self._xo if self._x is None else self._x
        return self._t_d, x.copy(), self._P.copy()

    # ------------------------------------------------------------------ input
    def update(self, sample: Sample) -> None:
        self.settle()
        if isinstance(sample, ImuSample):
            if sample.instance == 0:
                self._on_imu(sample)
        elif isinstance(sample, GpsFix):
            self._on_gps(sample)
        elif isinstance(sample, AirData):
            self._on_air(sample)
        elif isinstance(sample, BaroSample) and sample.instance == 0:
            self._on_baro(sample)

    def _on_imu(self, s: ImuSample) -> None:
        gyro, acc = np.array(s.gyro_frd_radps, dtype=float), np.array(s.accel_frd_mps2, dtype=float)
        prev, self._prev = self._prev, (s.time_us, gyro, acc)
        if prev is None:
            return
        dt = (s.time_us - prev[0]) * 1e-6
        if dt <= 0.0 or dt > MAX_IMU_GAP_S:
            return
        gm, am = 0.5 * (gyro + prev[1]), 0.5 * (acc + prev[2])
        self._t_imu = s.time_us
        if self._x is None:
            self._level(am, dt)
            self._try_init()
            return
        if self._tail == self._buf.shape[0]:
            n = self._tail - self._head
            self._buf[:n] = self._buf[self._head:self._tail]
            self._buf_t[:n] = self._buf_t[self._head:self._tail]
            self._head, self._tail = 0, n
        row = self._buf[self._tail]
        row[0], row[1:4], row[4:7] = dt, gm, am
        self._buf_t[self._tail] = s.time_us
        self._tail += 1
        self.kernels.nominal_step(self._xo, gm, am, dt, G_MPS2)
        self._unsettled = True

    def settle(self) -> None:
        """Do the work the newest IMU sample left: move the delayed horizon up to it, fusing what falls due."""
        if self._unsettled:
            self._unsettled = False
            self._advance()

    def _level(self, acc: F64, dt: float) -> None:
        """Exponential average of the specific force over ``level_time_s`` (levelling)."""
        a = min(1.0, dt / self.cfg.level_time_s) if self._level_s > 0.0 else 1.0
        self._level_acc += a * (acc - self._level_acc)
        self._level_s += dt

    def _on_gps(self, fix: GpsFix) -> None:
        if not fix.has_3d_fix or fix.instance != 0 or fix.time_us <= self._gps_last_us:
            return
        # a stream faster than the receiver repeats its last fix (PX4's GPS_RAW_INT at 8 Hz over a 5 Hz receiver,
        # stamped on arrival): the same position and velocity again soon after is not a new measurement (a
        # receiver at rest that repeats itself for longer is still heard at least every REPEAT_WINDOW_US)
        key = (fix.lat_deg, fix.lon_deg, fix.alt_msl_m, fix.ground_speed_mps, fix.course_rad)
        if key == self._gps_last_key and fix.time_us - self._gps_last_us < REPEAT_WINDOW_US:
            return
        self._gps_last_key = key
        self._gps_last_us = fix.time_us
        if self._origin is None:
            self._origin = self._origin_avg.add(fix)
            if self._origin is None:
                return
        m = self._gps = gps_measurement(fix, self._origin, self.cfg)
        if self._x is None:
            self._try_init()
            return
        self._push(m.time_valid_us, OBS_GPS, m)

    def _on_air(self, air: AirData) -> None:
        if not air.healthy or air.synthetic:
            return
        self._air = air
        tas = tas_of(air, self._pressure_pa)
        if self._x is not None and tas >= self.cfg.min_airspeed_mps:
            self._push(air.time_us - round(self.cfg.tas_delay_s * 1e6), OBS_TAS, tas)

    def _on_baro(self, baro: BaroSample) -> None:
        self._pressure_pa = baro.pressure_pa
        self._baro_alt_m = baro.pressure_alt_m
        if self._x is None:
            return
        if self._baro_ref_m is None:
            self._baro_ref_m = baro.pressure_alt_m - (-self._x[9])
        self._push(baro.time_us - round(self.cfg.baro_delay_s * 1e6), OBS_BARO,
                   baro.pressure_alt_m - self._baro_ref_m)

    def _push(self, t_valid_us: int, kind: int, payload: object) -> None:
        self._seq += 1
        bisect.insort(self._obs, (t_valid_us, self._seq, kind, payload))

    # ------------------------------------------------------------------ filter
    def _try_init(self) -> None:
        m, origin = self._gps, self._origin
        if m is None or origin is None or self._level_s < self.cfg.level_time_s:
            return
        c = self.cfg
        f = self._level_acc
        roll = math.atan2(-f[1], -f[2])
        pitch = math.atan2(f[0], math.hypot(f[1], f[2]))
        self._aligned = m.speed_mps >= c.yaw_align_speed_mps
        yaw = m.course_rad if self._aligned else 0.0
        x = np.zeros(NX)
        x[0:4] = euler_to_quat(roll, pitch, yaw)
        x[4:6] = m.meas[0:2]
        x[7:10] = m.meas[2:5]
        P = np.zeros((NE, NE))
        diag = np.empty(NE)
        bias_scale = 0.1 if c.imu_bias_corrected else 1.0
        diag[TH:TH + 3] = c.init_att_sigma_rad ** 2
        diag[TH + 2] = c.yaw_align_sigma_rad ** 2 if self._aligned else UNALIGNED_YAW_VAR
        diag[DV:DV + 2] = m.var[0] if m.has_velocity else NO_VELOCITY_VAR
        diag[DV + 2] = 4.0 * m.var[0]
        diag[DP:DP + 2] = m.var[2]
        diag[DP + 2] = m.var[4]
        diag[DBG:DBG + 3] = (bias_scale * c.init_gyro_bias_sigma_radps) ** 2
        diag[DBA:DBA + 3] = (bias_scale * c.init_accel_bias_sigma_mps2) ** 2
        diag[DW:DW + 2] = c.init_wind_sigma_mps ** 2
        diag[DBB] = 4.0
        np.fill_diagonal(P, diag)
        self._x, self._P = x, P
        self._frozen[:] = 0.0
        if not self._aligned:
            for i in FROZEN_BEFORE_YAW:
                self._frozen[i] = 1.0
        self._xo = x.copy()
        self._t_d = self._t_imu
        self._head = self._tail = 0
        self._obs.clear()
        if self._baro_alt_m is not None:
            self._baro_ref_m = self._baro_alt_m - (-x[9])
        self._last_gps_fused_us = self._last_pos_ok_us = self._last_hgt_ok_us = m.time_valid_us

    def _advance(self) -> None:
        """Move the delayed horizon up to ``newest IMU time - horizon``, fusing what falls due on the way."""
        assert self._x is not None
        k, x, P = self.kernels, self._x, self._P
        limit = self._t_imu - self._horizon_us
        changed = False
        while self._head < self._tail and self._buf_t[self._head] <= limit:
            row = self._buf[self._head]
            changed |= self._fuse_due(self._t_d + round(row[0] * 0.5e6))
            k.predict(x, P, row[1:4], row[4:7], row[0], G_MPS2, self._noise, self._var_min, self._var_max,
                      self._frozen)
            self._t_d = int(self._buf_t[self._head])
            self._gyro_d = row[1:4]
            self._head += 1
        changed |= self._fuse_due(self._t_d)
        if changed:
            self._xo = x.copy()
            k.propagate_many(self._xo, self._buf, self._head, self._tail, G_MPS2)

    def _fuse_due(self, until_us: int) -> bool:
        done = False
        while self._obs and self._obs[0][0] <= until_us:
            t_valid, _, kind, payload = self._obs.pop(0)
            dt_ahead = (t_valid - self._t_d) * 1e-6
            if kind == OBS_GPS:
                assert isinstance(payload, GpsMeasurement)
                self._fuse_gps(payload, dt_ahead)
            elif kind == OBS_TAS:
                assert isinstance(payload, float)
                self._fuse_tas(payload, t_valid)
            else:
                assert isinstance(payload, float)
                self._fuse_baro(payload)
            done = True
        return done

    def _fuse_gps(self, m: GpsMeasurement, dt_ahead: float) -> None:
        assert self._x is not None
        c = self.cfg
        if not self._aligned and m.has_velocity and m.speed_mps >= c.yaw_align_speed_mps:
            self._align_yaw(m.course_rad)
        out = self._gps_out
        n = self.kernels.gps_fuse(self._x, self._P, self._gyro_d, self._lever, m.meas, m.var, self._gps_gates,
                                  dt_ahead, 0 if m.has_velocity else 2, self._var_min, self._var_max, self._frozen,
                                  out)
        t = m.time_valid_us
        if n > 0:
            self._last_gps_fused_us = t
        if out[2, 2] > 0.5:
            self._last_pos_ok_us = t
        else:
            self._counts["gps_rejected"] += 1
            if self._last_pos_ok_us is None or t - self._last_pos_ok_us > c.gps_retry_s * 1e6:
                self._reset_to_gps(m, horizontal=True)
        if out[2, 4] > 0.5:
            self._last_hgt_ok_us = t
        elif self._last_hgt_ok_us is None or t - self._last_hgt_ok_us > c.gps_retry_s * 1e6:
            self._reset_to_gps(m, horizontal=False)

    def _reset_to_gps(self, m: GpsMeasurement, horizontal: bool) -> None:
        """EKF3's reset after a long rejection: the state to the GPS, its variance (GLITCH_RAD / 2)^2."""
        assert self._x is not None
        x, P = self._x, self._P
        idx = ([DP, DP + 1] + ([DV, DV + 1] if m.has_velocity else [])) if horizontal else [DP + 2]
        var = {DP: (0.5 * self.cfg.gps_glitch_radius_m) ** 2, DV: m.var[0]}
        for i in idx:
            P[i, :] = 0.0
            P[:, i] = 0.0
            if i in (DP, DP + 1):
                x[7 + i - DP] = m.meas[2 + i - DP]
                P[i, i] = var[DP]
            elif i == DP + 2:
                x[9] = m.meas[4]
                P[i, i] = max(m.var[4], 1.0)
            else:
                x[4 + i - DV] = m.meas[i - DV]
                P[i, i] = var[DV]
        self._counts["gps_resets"] += 1
        t = m.time_valid_us
        if horizontal:
            self._last_pos_ok_us = self._last_gps_fused_us = t
        else:
            self._last_hgt_ok_us = t

    def _align_yaw(self, course_rad: float) -> None:
        """In-flight yaw alignment from the GPS course (no magnetometer): keep roll and pitch, yaw = course."""
        assert self._x is not None
        roll, pitch, _ = quat_to_euler((self._x[0], self._x[1], self._x[2], self._x[3]))
        self._x[0:4] = euler_to_quat(roll, pitch, course_rad)
        i = TH + 2
        self._P[i, :] = 0.0
        self._P[:, i] = 0.0
        self._P[i, i] = self.cfg.yaw_align_sigma_rad ** 2
        self._frozen[:] = 0.0
        self._aligned = True

    def _fuse_tas(self, tas: float, t_valid: int) -> None:
        assert self._x is not None
        if not self._aligned:
            return
        code = self.kernels.air_fuse(self._x, self._P, tas, self._air_noise, self._beta_min_vx, self._var_min,
                                     self._var_max, self._frozen, self._air_out)
        if code & 1:
            self._last_tas_fused_us = t_valid
        else:
            self._counts["tas_rejected"] += 1

    def _fuse_baro(self, height_m: float) -> None:
        assert self._x is not None
        self.kernels.baro_fuse(self._x, self._P, height_m, self._baro_noise, self._var_min, self._var_max,
                               self._frozen, self._baro_out)
        if self._baro_out[2] < 0.5:
            self._counts["baro_rejected"] += 1

    def _test_ratios(self) -> dict[str, float]:
        g, a, b = self._gps_out[1].tolist(), self._air_out[1].tolist(), self._baro_out.tolist()
        return {"gps_vel": max(g[0], g[1]), "gps_pos": max(g[2], g[3]), "gps_hgt": g[4], "tas": a[0],
                "beta": a[1], "baro": b[1]}

    def _innovations(self) -> dict[str, float]:
        g, a, b = self._gps_out[0].tolist(), self._air_out[0].tolist(), self._baro_out.tolist()
        return {"gps_vn": g[0], "gps_ve": g[1], "gps_pn": g[2], "gps_pe": g[3], "gps_pd": g[4], "tas": a[0],
                "beta": a[1], "baro": b[0]}

    # ------------------------------------------------------------------ output
    def health(self) -> InsHealth:
        self.settle()
        aiding, since = self._aiding()
        reason = UNHEALTHY[self._unhealthy_code(aiding, since)]
        return InsHealth(reason == "", AIDING_NAMES[aiding], since, reason, MappingProxyType(self._test_ratios()))

    def _aiding(self) -> tuple[float, int | None]:
        timeout = self.cfg.gps_timeout_s * 1e6
        if self._last_gps_fused_us is not None and self._t_d - self._last_gps_fused_us <= timeout:
            return AIDING_GPS, None
        air = self._last_tas_fused_us is not None and self._t_d - self._last_tas_fused_us <= timeout
        return (AIDING_AIRSPEED if air else AIDING_NONE), self._last_gps_fused_us

    def _unhealthy_code(self, aiding: float, since: int | None) -> int:
        if self._origin is None:
            return 1
        if self._x is None:
            return 2
        if not self._aligned:
            return 3
        if since is not None and self._t_d - since > self.cfg.max_dead_reckoning_s * 1e6:
            return 4
        if math.sqrt(max(self._P[DP, DP], self._P[DP + 1, DP + 1])) > self.cfg.max_pos_sigma_m:
            return 5
        return 0

    def estimate(self, time_us: int) -> NavState | None:
        origin, x = self._origin, self._xo
        if origin is None or self._x is None:
            return None
        roll, pitch, yaw = quat_to_euler((x[0], x[1], x[2], x[3]))
        lat, lon, h = origin.frame.to_geodetic(float(x[7]), float(x[8]), float(x[9]))
        air = self._air
        fresh = air is not None and time_us - air.time_us <= self._max_air_age_us
        aiding, since = self._aiding()
        return NavState(
            time_us=time_us,
            lat_deg=lat,
            lon_deg=lon,
            alt_msl_m=h - origin.geoid_sep_m,
            pos_ned_m=(float(x[7]), float(x[8]), float(x[9])),
            vel_ned_mps=(float(x[4]), float(x[5]), float(x[6])),
            roll_rad=roll,
            pitch_rad=pitch,
            yaw_rad=yaw,
            airspeed_cas_mps=air.cas_mps if fresh and air is not None else None,
            airspeed_tas_mps=tas_of(air, self._pressure_pa) if fresh and air is not None else None,
            source=SOURCE,
            healthy=self._unhealthy_code(aiding, since) == 0,
            origin=origin.origin,
            wind_ne_mps=(float(x[16]), float(x[17])),
        )

    def diagnostics(self) -> Mapping[str, float]:
        # as of the last settle(): the core reads them between its step and the settle, so they do not settle
        d: dict[str, float] = {f"tr_{k}": v for k, v in self._test_ratios().items()}
        d.update({f"innov_{k}": v for k, v in self._innovations().items()})
        d.update(self._counts)
        aiding, since = self._aiding()
        d["aiding"] = aiding
        d["dead_reckoning_s"] = 0.0 if since is None else (self._t_d - since) * 1e-6
        code = self._unhealthy_code(aiding, since)
        d["healthy"], d["unhealthy_code"] = float(code == 0), float(code)
        d["yaw_aligned"] = float(self._aligned)
        if self._x is not None:
            x, P = self._xo, self._P
            names = ("att_x", "att_y", "att_z", "vn", "ve", "vd", "pn", "pe", "pd", "gbx", "gby", "gbz", "abx",
                     "aby", "abz", "wind_n", "wind_e", "baro_ofs")
            d.update({f"var_{n}": float(P[i, i]) for i, n in enumerate(names)})
            d["wind_n_mps"], d["wind_e_mps"], d["baro_offset_m"] = float(x[16]), float(x[17]), float(x[18])
            for i, axis in enumerate("xyz"):
                d[f"gyro_bias_{axis}_radps"] = float(x[10 + i])
                d[f"accel_bias_{axis}_mps2"] = float(x[13 + i])
        return MappingProxyType(d)

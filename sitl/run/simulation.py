"""Plant + sensors + faults + flight controller, stepped in fixed loops; no sockets, no clock (see lockstep.py).

Each loop: the flight controller computes its demands from its last estimate; the plant is integrated in ``SUBSTEPS``
steps, the flight controller's attitude loop setting the surfaces before each (the point mass), or once for the
loop when the attitude loop runs at the loop rate, as ArduPlane's does (the 6-DOF, which cuts the loop into RK4
steps of at most 5 ms itself); the truth (stamped with the loop's
time, which the simulation owns) goes through the fault seam to the sensors, their readings through the seam to the
flight controller; the flight controller's MAVLink server returns the messages due.

An IMU faster than the loop (``[sensors.imu] rate_hz`` 100-250 Hz, a multiple of the loop's 50 Hz: PX4's
HIGHRES_IMU at 250 Hz) cuts the loop into sub-steps of one IMU period (4 ms at 250 Hz; the 6-DOF integrates each in
one RK4 step), the surfaces and the wind held for the loop as before: the IMU is sampled from the plant's state at
the end of each sub-step, stamped with its own time, through the fault seam (at that time), and handed to the flight
controller's estimator; at the end of the loop the IMU streams send one message per sample, in order, each with its
sample's time (a lockstep per loop still: the daemon's setpoint schedule runs on the samples' clock and answers the
loop's TIMESYNC after the last of them). At or below the loop's rate nothing changes: one sample per loop at most.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from companion.errors import ConfigError
from sitl.atmosphere import SteadyWind
from sitl.earth import LocalLevelFrame
from sitl.faults import FaultSeam
from sitl.fc import PROFILES, FcTrim, FlightController, MavlinkServer
from sitl.fc.attitude import AttitudeLoop, SurfaceAuthority
from sitl.fc.estimator import EstimatorTuning, FcEstimator
from sitl.fc.setup import configured_profile
from sitl.plant import Plant, Truth
from sitl.plant.factory import attitude_loop, build_plant, read_airframe
from sitl.plant.six_dof import SixDofPlant
from sitl.scenario import Scenario, mission_items
from sitl.sensors import ImuReading, SensorSuite
from sitl.turbulence import Dryden, one_minus_cosine, shear_factor

TURBULENCE_STREAM = 0x7B  # the turbulence's generator: seeded with (scenario seed, this)

LOOP_HZ = 50.0
SUBSTEPS = 2


class Simulation:
    def __init__(self, sc: Scenario, faults: FaultSeam | None = None) -> None:
        self.sc = sc
        st = sc.start
        self.frame = LocalLevelFrame(st.lat_deg, st.lon_deg, st.alt_m)  # the one earth (sitl/earth.py)
        self.wind = SteadyWind(sc.wind.north_mps, sc.wind.east_mps, sc.wind.down_mps)
        w = sc.wind
        self.ground_alt_m = w.ground_alt_m if w.ground_alt_m is not None else st.alt_m - 100.0
        self.airframe = read_airframe(sc.aircraft.model)
        span = self.airframe.six_dof.geometry.span_m if self.airframe.six_dof is not None else None
        self.turbulence = (Dryden(w.turbulence, np.random.default_rng([sc.scenario.seed, TURBULENCE_STREAM]), span)
                           if w.turbulence != "none" else None)
        self.plant: Plant = build_plant(self.airframe, st.alt_m, st.airspeed_mps, math.radians(st.heading_deg),
                                        self.wind.at(0.0, st.alt_m), st.lat_deg, st.lon_deg)
        rng = np.random.default_rng(sc.scenario.seed)
        s = sc.sensors
        self.sensors = SensorSuite(s.gps, s.imu, s.airspeed, s.baro, self.frame, rng)
        self.faults = faults if faults is not None else FaultSeam(sc.faults, sc.scenario.seed)
        profile = configured_profile(dataclasses.replace(PROFILES[sc.autopilot.profile],
                                                         cruise_airspeed_mps=st.airspeed_mps), sc.autopilot)
        trim = FcTrim(*self.plant.trim(st.airspeed_mps))  # set-up only: the tuned autopilot's trim
        pm = self.airframe.point_mass
        authority = (SurfaceAuthority(math.radians(pm.roll_rate_full_dps), math.radians(pm.pitch_rate_full_dps))
                     if pm is not None else SurfaceAuthority())
        attitude: AttitudeLoop | None = attitude_loop(self.airframe)
        if sc.autopilot.pitch_controller != "default":  # seed 1's pitch loops (docs/seed1.md)
            from sitl.fc.pitch_seed1 import seed1_attitude

            attitude = seed1_attitude(sc.autopilot.pitch_controller, attitude, self.plant)
        self.truth: Truth = self.plant.truth
        t0 = self.truth
        estimator = FcEstimator(self.frame, t0.roll_rad, t0.pitch_rad, t0.yaw_rad, t0.pos_ned_m, t0.vel_ned_mps,
                                EstimatorTuning(gps_delay_s=s.gps.latency_s))  # configured with its GPS lag
        self.fc = FlightController(profile, self.truth, trim, authority, mode=st.mode, armed=st.armed,
                                   attitude=attitude, estimator=estimator)
        self.fc.imu_bias_est = self.sensors.imu_bias  # a converged estimator's, at switch-on (PX4 removes them)
        self.server = MavlinkServer(self.fc, self.frame, system_id=sc.autopilot.system_id)
        self.server.navigator.loop = sc.mission.loop
        if sc.mission.acceptance_radius_m is not None:  # the FC's own switching radius, as a GCS would set it
            for name in ("WP_RADIUS", "NAV_ACC_RAD"):
                if name in self.server.params:
                    self.server.params.set(name, sc.mission.acceptance_radius_m)
        items = mission_items(sc.mission, sc.path)
        if items:
            self.server.mission.load(items)  # as a ground station would have uploaded it
        self.imu_substeps = imu_substeps(s.imu.rate_hz)
        self.imu_samples: list[ImuReading] = []  # this loop's, oldest first, when the IMU is faster than the loop
        self.loop = 0
        self.faults.tick(0.0, self)
        self.fresh = self._sense()  # the sensors that produced at the current loop

    def air(self, dt: float) -> tuple[float, float, float]:
        """The wind this loop (NED, m/s): steady (or a fault's) times the shear, plus turbulence and the gust."""
        s, w, t = self.truth, self.sc.wind, self.time_s
        n, e, d = self.faults.wind(t, self.wind.at(t, s.alt_msl_m))
        if w.shear_exponent:
            k = shear_factor(s.alt_msl_m - self.ground_alt_m, self.sc.start.alt_m - self.ground_alt_m,
                             w.shear_exponent)
            n, e = n * k, e * k
        if self.turbulence is not None:
            gust = self.turbulence.step(dt, s.airspeed_tas_mps, s.alt_msl_m - self.ground_alt_m)
            gn, ge, gd = _body_to_ned(s.roll_rad, s.pitch_rad, s.yaw_rad, gust)
            if isinstance(self.plant, SixDofPlant):  # the angular gust: the 6-DOF's optional input
                self.plant.model.gust_rates_frd_radps = self.turbulence.rates_frd_radps
            n, e, d = n + gn, e + ge, d + gd
        if w.gust_at_s is not None:
            d += one_minus_cosine(t, w.gust_at_s, w.gust_length_m, w.gust_down_mps, s.airspeed_tas_mps)
        return (n, e, d)

    def reboot_fc(self, t: float, boot_mode: str | None) -> None:
        """The flight controller up again after a restart (the fault seam's fc_reboot)."""
        self.server.reboot(t, boot_mode or self.sc.start.mode)

    @property
    def time_s(self) -> float:
        return self.loop / LOOP_HZ

    def _sense(self) -> set[str]:
        fresh = self.sensors.update(self.faults.on_truth(self.truth))
        self.fc.observe(self.truth, self.faults.on_readings(self.sensors.readings()))
        return fresh

    def _sense_imu(self, truth: Truth) -> None:
        """A sub-step of the loop at an IMU time: the IMU alone is sampled there (through the fault seam)."""
        self.faults.at(truth.time_s)
        if self.sensors.update_imu(self.faults.on_truth(truth)):
            readings = self.faults.on_readings(self.sensors.readings())
            self.fc.observe(truth, readings)
            if readings.imu is not None:
                self.imu_samples.append(readings.imu)
        else:
            self.fc.observe(truth)

    def step(self) -> list[Any]:
        """Advance one loop; return the messages due at the new time."""
        dt = 1.0 / LOOP_HZ
        fc = self.fc
        fc.control(self.time_s, dt)
        wind = self.air(dt)
        truth = self.truth
        k = self.imu_substeps
        if k > 1:  # the IMU faster than the loop: k sub-steps, the IMU sampled at the end of each
            self.imu_samples = []
            h = dt / k
            once = fc.surfaces() if fc.attitude.rate_hz is not None else None  # the loop's rate: one set
            base = self.loop * k
            for i in range(1, k):
                truth = self.plant.step(h, once if once is not None else fc.surfaces(), wind)
                self._sense_imu(truth.stamped((base + i) / (LOOP_HZ * k)))
            truth = self.plant.step(h, once if once is not None else fc.surfaces(), wind)
            self.loop += 1
            self.truth = truth.stamped(self.time_s)
            self.faults.tick(self.time_s, self)
            self.fresh = self._sense()
            if "imu" in self.fresh and self.fc.readings.imu is not None:
                self.imu_samples.append(self.fc.readings.imu)
            return self.server.due_messages(self.time_s, self.imu_samples)
        if fc.attitude.rate_hz is not None:  # the loop's rate: one set of surfaces for the whole loop
            truth = self.plant.step(dt, fc.surfaces(), wind)
            fc.observe(truth)
        else:
            for _ in range(SUBSTEPS):
                truth = self.plant.step(dt / SUBSTEPS, fc.surfaces(), wind)
                fc.observe(truth)
        self.loop += 1
        self.truth = truth.stamped(self.time_s)  # no drift from summing floats
        self.faults.tick(self.time_s, self)
        self.fresh = self._sense()
        return self.server.due_messages(self.time_s)


def imu_substeps(rate_hz: float) -> int:
    """Sub-steps of a loop for an IMU at this rate: 1 up to the loop's rate, else the rate over the loop's."""
    if rate_hz <= LOOP_HZ + 1e-9:
        return 1
    k = round(rate_hz / LOOP_HZ)
    if abs(k * LOOP_HZ - rate_hz) > 1e-6:
        raise ConfigError(f"sensors.imu.rate_hz = {rate_hz:g}: above the loop's {LOOP_HZ:g} Hz the IMU runs at a "
                          f"multiple of it (100, 150, 200, 250 Hz)")
    return k


def _body_to_ned(roll: float, pitch: float, yaw: float, v: tuple[float, float, float]) -> tuple[float, float, float]:
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    x, y, z = v
    return (cp * cy * x + (sr * sp * cy - cr * sy) * y + (cr * sp * cy + sr * sy) * z,
            cp * sy * x + (sr * sp * sy + cr * cy) * y + (cr * sp * sy - sr * cy) * z,
            -sp * x + sr * cp * y + cr * cp * z)

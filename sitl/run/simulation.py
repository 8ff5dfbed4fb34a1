"""Plant + sensors + faults + flight controller, stepped in fixed loops; no sockets, no clock (see lockstep.py).

Each loop: the flight controller computes its demands from its last estimate; the plant is integrated in ``SUBSTEPS``
steps, the flight controller's attitude loop setting the surfaces before each (the point mass), or once for the
loop when the attitude loop runs at the loop rate, as ArduPlane's does (the 6-DOF, which cuts the loop into RK4
steps of at most 5 ms itself); the truth (stamped with the loop's
time, which the simulation owns) goes through the fault seam to the sensors, their readings through the seam to the
flight controller; the flight controller's MAVLink server returns the messages due.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from sitl.atmosphere import SteadyWind
from sitl.earth import LocalLevelFrame
from sitl.faults import FaultSeam
from sitl.fc import PROFILES, FcTrim, FlightController, MavlinkServer
from sitl.fc.attitude import AttitudeLoop, SurfaceAuthority
from sitl.fc.estimator import EstimatorTuning, FcEstimator
from sitl.plant import Plant, Truth
from sitl.plant.factory import attitude_loop, build_plant, read_airframe
from sitl.scenario import Scenario
from sitl.sensors import SensorSuite

LOOP_HZ = 50.0
SUBSTEPS = 2


class Simulation:
    def __init__(self, sc: Scenario, faults: FaultSeam | None = None) -> None:
        self.sc = sc
        st = sc.start
        self.frame = LocalLevelFrame(st.lat_deg, st.lon_deg, st.alt_m)  # the one earth (sitl/earth.py)
        self.wind = SteadyWind(sc.wind.north_mps, sc.wind.east_mps, sc.wind.down_mps)
        self.airframe = read_airframe(sc.aircraft.model)
        self.plant: Plant = build_plant(self.airframe, st.alt_m, st.airspeed_mps, math.radians(st.heading_deg),
                                        self.wind.at(0.0, st.alt_m), st.lat_deg, st.lon_deg)
        rng = np.random.default_rng(sc.scenario.seed)
        s = sc.sensors
        self.sensors = SensorSuite(s.gps, s.imu, s.airspeed, s.baro, self.frame, rng)
        self.faults = faults or FaultSeam()
        profile = dataclasses.replace(PROFILES[sc.autopilot.profile], cruise_airspeed_mps=st.airspeed_mps)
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
        ab, gb = s.imu.accel_bias_mps2, s.imu.gyro_bias_radps
        self.fc.imu_bias_est = ((ab, ab, ab), (gb, gb, gb))  # a converged estimator's (PX4 removes them)
        self.server = MavlinkServer(self.fc, self.frame, system_id=sc.autopilot.system_id)
        self.loop = 0
        self.fresh = self._sense()  # the sensors that produced at the current loop

    @property
    def time_s(self) -> float:
        return self.loop / LOOP_HZ

    def _sense(self) -> set[str]:
        fresh = self.sensors.update(self.faults.on_truth(self.truth))
        self.fc.observe(self.truth, self.faults.on_readings(self.sensors.readings()))
        return fresh

    def step(self) -> list[Any]:
        """Advance one loop; return the messages due at the new time."""
        dt = 1.0 / LOOP_HZ
        fc = self.fc
        fc.control(self.time_s, dt)
        wind = self.wind.at(self.time_s, self.truth.alt_msl_m)
        truth = self.truth
        if fc.attitude.rate_hz is not None:  # the loop's rate: one set of surfaces for the whole loop
            truth = self.plant.step(dt, fc.surfaces(), wind)
            fc.observe(truth)
        else:
            for _ in range(SUBSTEPS):
                truth = self.plant.step(dt / SUBSTEPS, fc.surfaces(), wind)
                fc.observe(truth)
        self.loop += 1
        self.truth = truth.stamped(self.time_s)  # no drift from summing floats
        self.fresh = self._sense()
        return self.server.due_messages(self.time_s)

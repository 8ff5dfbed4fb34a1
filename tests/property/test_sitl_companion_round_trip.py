"""A sample the simulator encodes (its own unit code) comes back equal from the companion's decoder."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from companion.geo import LocalFrame
from companion.mavlink.decode import Decoder
from companion.types import FcAttitude, GpsFix, ImuSample
from sitl.fc import ARDUPLANE, FcTrim, FlightController, MavlinkServer
from sitl.fc.attitude import SurfaceAuthority
from sitl.plant.point_mass import PointMassPlant, load_airframe
from sitl.sensors import GpsReading, ImuReading, SensorReadings


def _emulator() -> MavlinkServer:
    frame = LocalFrame(-35.0, 149.0, 600.0)
    plant = PointMassPlant.airborne(load_airframe("xb-mia"), 600.0, 12.0, 0.0, (0.0, 0.0, 0.0))
    fc = FlightController(ARDUPLANE, plant.truth, FcTrim(*plant.trim(12.0)), SurfaceAuthority())
    return MavlinkServer(fc, frame)


def _through_the_wire(emu: MavlinkServer, msg: object, decoder: Decoder) -> list[object]:
    parsed = mavlink.MAVLink(None).parse_buffer(emu.pack(msg))
    return [s for m in parsed for s in decoder.decode(m)]


EMU = _emulator()


@settings(max_examples=150, deadline=None)
@given(st.lists(st.floats(-150.0, 150.0), min_size=3, max_size=3), st.lists(st.floats(-30.0, 30.0), min_size=3,
       max_size=3), st.integers(0, 10**9))
def test_imu_round_trip(accel: list[float], gyro: list[float], t_us: int) -> None:
    imu = ImuReading(t_us / 1e6, (accel[0], accel[1], accel[2]), (gyro[0], gyro[1], gyro[2]))
    EMU.fc.observe(EMU.fc.truth, SensorReadings(imu=imu))
    d = Decoder()
    (s,) = _through_the_wire(EMU, EMU.message("RAW_IMU", t_us / 1e6), d)
    assert isinstance(s, ImuSample)
    # RAW_IMU quantises to 1 mG and 1 mrad/s
    assert np.allclose(s.accel_frd_mps2, accel, atol=0.5e-3 * 9.80665 + 1e-9)
    assert np.allclose(s.gyro_frd_radps, gyro, atol=0.5e-3 + 1e-9)


@settings(max_examples=150, deadline=None)
@given(st.floats(-89.0, 89.0), st.floats(-179.0, 179.0), st.floats(-400.0, 9000.0), st.floats(0.0, 300.0),
       st.floats(-math.pi, math.pi))
def test_gps_round_trip(lat: float, lon: float, alt: float, speed: float, course: float) -> None:
    vel = (speed * math.cos(course), speed * math.sin(course), 0.0)
    EMU.fc.observe(EMU.fc.truth, SensorReadings(gps=GpsReading(12.5, lat, lon, alt, vel, 0.0)))
    (s,) = _through_the_wire(EMU, EMU.message("GPS_RAW_INT", 12.5), Decoder())
    assert isinstance(s, GpsFix)
    assert abs(s.lat_deg - lat) <= 0.6e-7 and abs(s.lon_deg - lon) <= 0.6e-7  # degE7
    assert abs(s.alt_msl_m - alt) <= 0.6e-3
    assert s.ground_speed_mps is not None and abs(s.ground_speed_mps - speed) <= 0.006
    if speed > 1.0:
        assert s.course_rad is not None
        assert abs(math.remainder(s.course_rad - course, 2 * math.pi)) < 1e-3


@settings(max_examples=150, deadline=None)
@given(st.floats(-3.1, 3.1), st.floats(-1.5, 1.5), st.floats(-3.1, 3.1), st.integers(0, 10**6))
def test_attitude_round_trip(roll: float, pitch: float, yaw: float, t_ms: int) -> None:
    emu = _emulator()
    emu.fc.observe(dataclasses.replace(emu.fc.truth, roll_rad=roll, pitch_rad=pitch, yaw_rad=yaw))
    (s,) = _through_the_wire(emu, emu.message("ATTITUDE", t_ms / 1000), Decoder())
    assert isinstance(s, FcAttitude)
    assert s.time_us == t_ms * 1000
    assert abs(s.roll_rad - roll) < 1e-6 and abs(s.pitch_rad - pitch) < 1e-6
    assert abs(math.remainder(s.yaw_rad - yaw, 2 * math.pi)) < 1e-6



"""One encoder per MAVLink message the emulated flight controller streams, in a table: name -> function.

Units are converted here independently of the companion's decoder, so the round-trip tests mean something. Each
encoder reads one :class:`Telemetry` snapshot (truth, sensor readings, the controller's state) and the time.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from companion.geo import LocalFrame
from sitl.atmosphere import G0_MPS2, P0_PA
from sitl.fc.controller import Demands
from sitl.fc.estimator import FcEstimate
from sitl.plant import Surfaces, Truth
from sitl.sensors import SensorReadings

SERVO_TRIM_US = 1500
GRAVITY_MG = 1000.0 / G0_MPS2


@dataclass(frozen=True, slots=True)
class Telemetry:
    truth: Truth
    readings: SensorReadings
    frame: LocalFrame
    autopilot_type: int
    vehicle_type: int
    mode_number: int
    armed: bool
    throttle: float
    demands: Demands
    imu_bias: tuple[tuple[float, float, float], tuple[float, float, float]] = ((0.0,) * 3, (0.0,) * 3)  # FC's estimate
    estimate: FcEstimate | None = None  # the flight controller's own; None: report the truth
    surfaces: Surfaces | None = None  # what the attitude loop sent to the servos; None: the old picture below


Encoder = Callable[[Telemetry, float], Any]


def heartbeat(x: Telemetry, _t: float) -> Any:
    base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mavlink.MAV_MODE_FLAG_SAFETY_ARMED if x.armed else 0)
    return mavlink.MAVLink_heartbeat_message(x.vehicle_type, x.autopilot_type, base, x.mode_number,
                                             mavlink.MAV_STATE_ACTIVE, 3)


def sys_status(_x: Telemetry, _t: float) -> Any:
    bits = (mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
            | mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
            | mavlink.MAV_SYS_STATUS_SENSOR_DIFFERENTIAL_PRESSURE | mavlink.MAV_SYS_STATUS_SENSOR_GPS
            | mavlink.MAV_SYS_STATUS_AHRS)
    return mavlink.MAVLink_sys_status_message(bits, bits, bits, 300, 12600, 500, 80, 0, 0, 0, 0, 0, 0)


def _imu(x: Telemetry) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    imu = x.readings.imu
    acc = imu.accel_frd_mps2 if imu else (0.0, 0.0, -G0_MPS2)
    gyr = imu.gyro_frd_radps if imu else (0.0, 0.0, 0.0)
    return acc, gyr


def highres_imu(x: Telemetry, t: float) -> Any:
    acc, gyr = _imu(x)
    return mavlink.MAVLink_highres_imu_message(round(t * 1e6), *acc, *gyr, 0.2, 0.0, 0.4, 1013.25, 0.0, 0.0, 25.0,
                                               0x3F)


def raw_imu(x: Telemetry, t: float) -> Any:
    acc, gyr = _imu(x)
    milli_g = [round(a * GRAVITY_MG) for a in acc]
    mrad = [round(g * 1000.0) for g in gyr]
    return mavlink.MAVLink_raw_imu_message(round(t * 1e6), *milli_g, *mrad, 200, 0, 400)


def scaled_imu2(x: Telemetry, t: float) -> Any:
    acc, gyr = _imu(x)
    milli_g = [round(a * GRAVITY_MG) for a in acc]
    mrad = [round(g * 1000.0) for g in gyr]
    return mavlink.MAVLink_scaled_imu2_message(round(t * 1000), *milli_g, *mrad, 200, 0, 400)


def gps_raw_int(x: Telemetry, t: float) -> Any:
    g = x.readings.gps
    if g is None:
        return mavlink.MAVLink_gps_raw_int_message(round(t * 1e6), 1, 0, 0, 0, 0xFFFF, 0xFFFF, 0xFFFF, 0xFFFF, 0)
    speed = math.hypot(g.vel_ned_mps[0], g.vel_ned_mps[1])
    cog = math.degrees(math.atan2(g.vel_ned_mps[1], g.vel_ned_mps[0])) % 360.0
    return mavlink.MAVLink_gps_raw_int_message(
        round(g.time_s * 1e6), 3, round(g.lat_deg * 1e7), round(g.lon_deg * 1e7),
        round(g.alt_m * 1000), int(g.hdop * 100), int(g.hdop * 150), round(speed * 100),
        round(cog * 100) % 36000, g.satellites, round(g.alt_m * 1000),
        int(g.h_acc_m * 1000) or 1, int(g.v_acc_m * 1000) or 1, int(g.vel_acc_mps * 1000) or 1,
    )


def airspeed(x: Telemetry, _t: float) -> Any:
    cas = x.readings.airspeed_cas_mps or 0.0
    return mavlink.MAVLink_airspeed_message(0, cas, 2500, 0.0, mavlink.AIRSPEED_SENSOR_USING)


def scaled_pressure(x: Telemetry, t: float) -> Any:
    r = x.readings
    p = r.baro_pa or P0_PA
    cas = r.airspeed_cas_mps or 0.0
    return mavlink.MAVLink_scaled_pressure_message(round(t * 1000), p / 100.0, 0.5 * 1.225 * cas * cas / 100.0,
                                                   int(((r.baro_temp_k or 288.15) - 273.15) * 100))


def vfr_hud(x: Telemetry, _t: float) -> Any:
    s = x.estimate or x.truth
    ground = math.hypot(s.vel_ned_mps[0], s.vel_ned_mps[1])
    heading = round(math.degrees(s.yaw_rad)) % 360
    return mavlink.MAVLink_vfr_hud_message(x.readings.airspeed_cas_mps or 0.0, ground, heading,
                                           round(x.throttle * 100), s.alt_msl_m, -s.vel_ned_mps[2])


def global_position_int(x: Telemetry, t: float) -> Any:
    s = x.estimate or x.truth
    lat, lon, alt = x.frame.to_geodetic(s.north_m, s.east_m, s.down_m)
    if x.estimate is not None:
        alt = x.estimate.alt_msl_m  # the GPS height, dead-reckoned
    vn, ve, vd = s.vel_ned_mps
    hdg = round(math.degrees(s.yaw_rad) * 100) % 36000
    return mavlink.MAVLink_global_position_int_message(
        round(t * 1000), round(lat * 1e7), round(lon * 1e7), round(alt * 1000),
        round((alt - x.frame.alt_m) * 1000), round(vn * 100), round(ve * 100), round(vd * 100), hdg)


def servo_output_raw(x: Telemetry, t: float) -> Any:
    throttle = 1000 + round(x.throttle * 1000)
    if x.surfaces is not None:  # the attitude loop's outputs, +-400 us = full travel (SERVOn_MIN/MAX 1100/1900)
        sf = x.surfaces
        aileron, elevator = SERVO_TRIM_US + round(400 * sf.aileron), SERVO_TRIM_US + round(400 * sf.elevator)
        rudder = SERVO_TRIM_US + round(400 * sf.rudder)
        return mavlink.MAVLink_servo_output_raw_message(round(t * 1e6) & 0xFFFFFFFF, 0, aileron, elevator, throttle,
                                                        rudder, 0, 0, 0, 0)
    # the servo picture ArduPlane's recording shows: attitude error scaled to travel, throttle, rudder
    s, c = x.truth, x.demands
    aileron = SERVO_TRIM_US + int(400 * max(-1.0, min(1.0, (c.roll_rad - s.roll_rad) / 0.5)))
    elevator = SERVO_TRIM_US + int(400 * max(-1.0, min(1.0, (c.pitch_rad - s.pitch_rad) / 0.3)))
    rudder = SERVO_TRIM_US + round(400 * c.rudder)
    return mavlink.MAVLink_servo_output_raw_message(round(t * 1e6) & 0xFFFFFFFF, 0, aileron, elevator, throttle,
                                                    rudder, 0, 0, 0, 0)


def attitude(x: Telemetry, t: float) -> Any:
    s = x.estimate or x.truth
    if x.estimate is not None:
        rates = x.estimate.rates_frd_radps
    else:
        rates = x.readings.imu.gyro_frd_radps if x.readings.imu else (0.0, 0.0, 0.0)
    return mavlink.MAVLink_attitude_message(round(t * 1000), s.roll_rad, s.pitch_rad, s.yaw_rad, *rates)


def attitude_quaternion(x: Telemetry, t: float) -> Any:
    s = x.truth
    w, qx, qy, qz = s.quat
    rates = x.readings.imu.gyro_frd_radps if x.readings.imu else (0.0, 0.0, 0.0)
    return mavlink.MAVLink_attitude_quaternion_message(round(t * 1000), w, qx, qy, qz, *rates)


def altitude(x: Telemetry, t: float) -> Any:
    alt = x.truth.alt_msl_m
    rel = alt - x.frame.alt_m
    return mavlink.MAVLink_altitude_message(round(t * 1e6), alt, alt, rel, rel, math.nan, math.nan)


def extended_sys_state(_x: Telemetry, _t: float) -> Any:
    return mavlink.MAVLink_extended_sys_state_message(mavlink.MAV_VTOL_STATE_UNDEFINED, mavlink.MAV_LANDED_STATE_IN_AIR)


UTC_AT_BOOT_US = 1_797_210_585_000_000  # the emulated flight controller's UTC at its boot (2026-12-13, as recorded)


def system_time(_x: Telemetry, t: float) -> Any:
    return mavlink.MAVLink_system_time_message(UTC_AT_BOOT_US + round(t * 1e6), round(t * 1000))


ENCODERS: dict[str, Encoder] = {
    "HEARTBEAT": heartbeat,
    "SYS_STATUS": sys_status,
    "RAW_IMU": raw_imu,
    "SCALED_IMU2": scaled_imu2,
    "HIGHRES_IMU": highres_imu,
    "GPS_RAW_INT": gps_raw_int,
    "AIRSPEED": airspeed,
    "SCALED_PRESSURE": scaled_pressure,
    "VFR_HUD": vfr_hud,
    "GLOBAL_POSITION_INT": global_position_int,
    "SERVO_OUTPUT_RAW": servo_output_raw,
    "ATTITUDE": attitude,
    "ATTITUDE_QUATERNION": attitude_quaternion,
    "ALTITUDE": altitude,
    "EXTENDED_SYS_STATE": extended_sys_state,
    "SYSTEM_TIME": system_time,
}

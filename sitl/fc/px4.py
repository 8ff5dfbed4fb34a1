"""PX4 (main of 2026-03, fixed wing), as recorded in ../shared/data/px4-sih-offboard.tlog (its SITL with the SIH
airplane, the onboard MAVLink link with its default streams).

- HEARTBEAT MAV_AUTOPILOT_PX4 / fixed wing; custom modes packed as ``main << 16 | sub << 24`` (px4_custom_mode.h):
  OFFBOARD = 6 << 16, AUTO.LOITER = 4 << 16 | 3 << 24 ...; MAV_CMD_DO_SET_MODE carries the main mode in param2 and
  the sub mode in param3 (as the recording's companion sent them);
- default onboard streams at the recording's rates (:data:`PX4_STREAMS_HZ`), capped by the emulator's 50 Hz loop
  (ATTITUDE is streamed at 100 Hz by PX4 and at 50 Hz here); HIGHRES_IMU up to the IMU's own rate (250 Hz: one
  message per sample, each with its sample's time, sitl/run/simulation.py). A lighter set than PX4's: no ODOMETRY,
  LOCAL_POSITION_NED, ATTITUDE_TARGET, WIND_COV, ESTIMATOR_STATUS, nor the other 1 Hz messages; what the daemon and
  the issue need is there: HIGHRES_IMU (the flight controller's estimated biases removed, as PX4 does), ATTITUDE,
  ATTITUDE_QUATERNION, GLOBAL_POSITION_INT, GPS_RAW_INT (``time_usec`` = 0: the receiver's UTC time, unknown in SIH),
  VFR_HUD, ALTITUDE, SCALED_PRESSURE, EXTENDED_SYS_STATE, SYS_STATUS, SYSTEM_TIME, SERVO_OUTPUT_RAW;
- RAW_IMU and AIRSPEED do not exist: SET_MESSAGE_INTERVAL for them is refused with result 4 (MAV_RESULT_FAILED, the
  number PX4 answered the skeleton daemon with); any rate is accepted (a rate above the loop's is capped by it, an
  IMU stream's by the IMU's);
- OFFBOARD is refused (COMMAND_ACK DENIED and STATUSTEXT "Switching to Offboard is currently not available") unless
  setpoints have arrived at more than 2 Hz, without a gap, for at least 1 s; once in OFFBOARD, after COM_OF_LOSS_T
  (1 s) without a setpoint, it leaves for its failsafe, Hold (AUTO.LOITER round where it is);
- SET_ATTITUDE_TARGET, in OFFBOARD only, read as MAVLink says: mask 7 = attitude + thrust; roll and pitch from q
  (limited by FW_R_LIM 50 deg, FW_P_LIM_MAX/MIN 30 deg), the yaw of q is not a fixed wing's to track (PX4's own
  turn coordination keeps the rudder), thrust = throttle unless bit 64; bit 128 (ignore attitude) leaves the
  attitude to PX4 (body rates are not emulated).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl.fc.encoders import Telemetry
from sitl.fc.profile import FcProfile

MAIN_SHIFT, SUB_SHIFT = 16, 24


def px4_mode(main: int, sub: int = 0) -> int:
    return main << MAIN_SHIFT | sub << SUB_SHIFT


PX4_MODES = {
    "MANUAL": px4_mode(1), "ALTCTL": px4_mode(2), "POSCTL": px4_mode(3), "AUTO.TAKEOFF": px4_mode(4, 2),
    "AUTO.LOITER": px4_mode(4, 3), "AUTO.MISSION": px4_mode(4, 4), "AUTO.RTL": px4_mode(4, 5),
    "OFFBOARD": px4_mode(6), "STABILIZED": px4_mode(7),
}

PX4_STREAMS_HZ = {  # the recording's default onboard rates (Hz)
    "HEARTBEAT": 1.0, "SYS_STATUS": 5.0, "EXTENDED_SYS_STATE": 5.0, "SYSTEM_TIME": 1.0, "HIGHRES_IMU": 50.0,
    "GPS_RAW_INT": 8.0, "SCALED_PRESSURE": 1.0, "ALTITUDE": 10.0, "VFR_HUD": 10.0, "GLOBAL_POSITION_INT": 50.0,
    "SERVO_OUTPUT_RAW": 10.0, "ATTITUDE_QUATERNION": 50.0, "ATTITUDE": 100.0,
}
OFFBOARD_REFUSED = "Switching to Offboard is currently not available"


def highres_imu_px4(x: Telemetry, t: float) -> Any:
    """HIGHRES_IMU with the flight controller's estimated biases removed."""
    imu = x.readings.imu
    acc = imu.accel_frd_mps2 if imu else (0.0, 0.0, -9.80665)
    gyr = imu.gyro_frd_radps if imu else (0.0, 0.0, 0.0)
    (bax, bay, baz), (bgx, bgy, bgz) = x.imu_bias
    return mavlink.MAVLink_highres_imu_message(
        round(t * 1e6), acc[0] - bax, acc[1] - bay, acc[2] - baz, gyr[0] - bgx, gyr[1] - bgy, gyr[2] - bgz,
        0.2, 0.0, 0.4, 1013.25, 0.0, 0.0, 25.0, 0x1FFF)


def gps_raw_int_px4(x: Telemetry, _t: float) -> Any:
    """GPS_RAW_INT with time_usec = 0: the receiver's UTC time, which SIH never knows."""
    g = x.readings.gps
    if g is None:
        return mavlink.MAVLink_gps_raw_int_message(0, 1, 0, 0, 0, 0xFFFF, 0xFFFF, 0xFFFF, 0xFFFF, 0)
    speed = math.hypot(g.vel_ned_mps[0], g.vel_ned_mps[1])
    cog = math.degrees(math.atan2(g.vel_ned_mps[1], g.vel_ned_mps[0])) % 360.0
    return mavlink.MAVLink_gps_raw_int_message(
        0, 3, round(g.lat_deg * 1e7), round(g.lon_deg * 1e7), round(g.alt_m * 1000), int(g.hdop * 100),
        int(g.hdop * 150), round(speed * 100), round(cog * 100) % 36000, g.satellites, round(g.alt_m * 1000),
        int(g.h_acc_m * 1000) or 1, int(g.v_acc_m * 1000) or 1, int(g.vel_acc_mps * 1000) or 1,
    )


@dataclass(frozen=True, slots=True)
class Px4Profile(FcProfile):
    def max_stream_hz(self) -> float:
        return 1e6  # PX4 accepts any interval; the loop caps what it sends

    def mode_from_command(self, param2: float, param3: float) -> int:
        return px4_mode(int(param2), int(param3))

    def attitude_target_axes(self, msg: Any, roll: float, pitch: float, yaw: float) -> dict[str, float]:
        axes = {}
        if not msg.type_mask & 128:
            axes["roll"] = max(-self.roll_limit_rad, min(self.roll_limit_rad, roll))
            axes["pitch"] = max(self.pitch_min_rad, min(self.pitch_max_rad, pitch))
        if not msg.type_mask & 64:
            axes["throttle"] = max(0.0, min(1.0, msg.thrust))
        return axes


PX4 = Px4Profile(
    name="px4",
    autopilot_type=mavlink.MAV_AUTOPILOT_PX4,
    vehicle_type=mavlink.MAV_TYPE_FIXED_WING,
    modes=PX4_MODES,
    guided_mode="OFFBOARD",
    orbit_modes=frozenset({"AUTO.LOITER", "AUTO.RTL"}),
    orbit_entry_modes=frozenset({"AUTO.LOITER"}),
    default_intervals_hz=PX4_STREAMS_HZ,
    available=tuple(PX4_STREAMS_HZ),
    guided_timeout_s=1.0,  # COM_OF_LOSS_T
    roll_limit_rad=math.radians(50.0),  # FW_R_LIM
    pitch_max_rad=math.radians(30.0),  # FW_P_LIM_MAX
    pitch_min_rad=math.radians(-30.0),  # FW_P_LIM_MIN
    setpoint_loss_mode="AUTO.LOITER",  # COM_OBL_RC_ACT: Hold
    proof_of_life_hz=2.0,
    proof_of_life_s=1.0,
    guided_refusal_text=OFFBOARD_REFUSED,
    encoders={"HIGHRES_IMU": highres_imu_px4, "GPS_RAW_INT": gps_raw_int_px4},
    refused_result=mavlink.MAV_RESULT_FAILED,
)

"""The flight-controller emulator: an ArduPlane-like MAVLink peer that flies the plant.

What it imitates (recorded from real ArduPlane 4.7 in ../shared/data/arduplane-sitl-guided-attitude.tlog):
- a 50 Hz loop; SET_MESSAGE_INTERVAL faster than half the loop rate is DENIED, others ACCEPTED;
- heartbeat at 1 Hz with mode and armed flag; arming (MAV_CMD_COMPONENT_ARM_DISARM) and MAV_CMD_DO_SET_MODE;
- SET_ATTITUDE_TARGET honoured only in GUIDED, the mask read the ArduPlane way (inverted, 0b10000111 kept): with
  bit 128 clear roll, pitch *and yaw* come from q and the yaw (cdeg) goes straight to the rudder (4500 = full);
  with bit 128 set each cleared rate bit selects that axis from q; bit 64 clear takes the thrust as throttle;
- throttle = thrust x 100 %, slewing at THR_SLEWRATE (100 %/s); roll and pitch clamped to the limits;
- each commanded axis is held 3 s after its last message, then the autopilot's own GUIDED navigation (a loiter
  round the point where GUIDED was entered) takes that axis back, with no mode change and no message.
This module owns MAVLink encoding of its own: units are converted here independently of the companion's decoder,
so the round-trip tests mean something.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from companion.geo import LocalFrame, quat_to_euler, wrap_pi
from sitl.atmosphere import G0_MPS2, P0_PA
from sitl.dynamics import Controls, PointMassPlane
from sitl.sensors import SensorSuite

log = logging.getLogger(__name__)

MODES = {"MANUAL": 0, "CIRCLE": 1, "FBWA": 5, "CRUISE": 7, "AUTO": 10, "RTL": 11, "LOITER": 12, "GUIDED": 15}
MODE_NAMES = {v: k for k, v in MODES.items()}
GUIDED = 15
SERVO_TRIM_US = 1500
GRAVITY_MG = 1000.0 / G0_MPS2


@dataclass(frozen=True, slots=True)
class ArduPlaneProfile:
    loop_rate_hz: float = 50.0
    guided_timeout_s: float = 3.0
    roll_limit_rad: float = math.radians(45.0)
    pitch_max_rad: float = math.radians(25.0)
    pitch_min_rad: float = math.radians(-20.0)
    throttle_slew_per_s: float = 1.0  # THR_SLEWRATE 100 %/s
    cruise_airspeed_mps: float = 12.0
    loiter_radius_m: float = 60.0
    nav_bank_max_rad: float = math.radians(30.0)


DEFAULT_INTERVALS_HZ = {  # what ArduPlane streams before anyone asks (SRx defaults, about 1 Hz)
    "HEARTBEAT": 1.0, "SYS_STATUS": 1.0, "ATTITUDE": 1.0, "GPS_RAW_INT": 1.0, "VFR_HUD": 1.0,
    "GLOBAL_POSITION_INT": 1.0, "RAW_IMU": 1.0, "SCALED_PRESSURE": 1.0,
}
AVAILABLE = [  # the order in which due messages go out in a tick: sensors first, the attitude last
    "HEARTBEAT", "SYS_STATUS", "RAW_IMU", "SCALED_IMU2", "HIGHRES_IMU", "GPS_RAW_INT", "AIRSPEED",
    "SCALED_PRESSURE", "VFR_HUD", "GLOBAL_POSITION_INT", "SERVO_OUTPUT_RAW", "ATTITUDE",
]


@dataclass(slots=True)
class AxisCommand:
    value: float
    time_s: float


@dataclass(slots=True)
class EmulatorStats:
    set_attitude_targets: int = 0
    set_attitude_targets_ignored: int = 0  # outside GUIDED
    interval_requests: int = 0
    intervals_denied: int = 0
    mode_changes: list[tuple[float, str]] = dataclasses.field(default_factory=list)
    guided_lapses: int = 0  # times the 3 s timeout handed an axis back to the autopilot


class ArduPlaneEmulator:
    def __init__(self, plane: PointMassPlane, sensors: SensorSuite, frame: LocalFrame,
                 profile: ArduPlaneProfile | None = None, *, mode: str = "CRUISE", armed: bool = True,
                 system_id: int = 1, component_id: int = 1) -> None:
        self.plane = plane
        self.sensors = sensors
        self.frame = frame
        self.p = profile or ArduPlaneProfile()
        self.mav = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        self.mav.robust_parsing = True
        self.mode = MODES[mode]
        self.armed = armed
        self.stats = EmulatorStats()
        self.intervals_hz = dict(DEFAULT_INTERVALS_HZ)
        self._next_send: dict[str, float] = {}
        self.axes: dict[str, AxisCommand] = {}
        self._was_commanded = False
        self.throttle = plane.trim(self.p.cruise_airspeed_mps)[1]
        self.controls = Controls(0.0, plane.s.pitch_rad, self.throttle, 0.0)
        self.own_target = self._here_target()
        self.loiter_center: tuple[float, float] | None = None
        if self.mode in (GUIDED, MODES["LOITER"]):
            self.loiter_center = (plane.s.north_m, plane.s.east_m)
        self.outbox: list[Any] = []

    # -- commands from the companion ----------------------------------------------------------------------------
    def handle(self, msg: Any, t: float) -> None:
        kind = msg.get_type()
        if kind == "SET_ATTITUDE_TARGET":
            self._set_attitude_target(msg, t)
        elif kind == "COMMAND_LONG":
            self._command(msg, t)
        elif kind == "SET_MODE":
            self._set_mode(int(msg.custom_mode), t)

    def _ack(self, command: int, result: int) -> None:
        self.outbox.append(mavlink.MAVLink_command_ack_message(command, result))

    def _command(self, msg: Any, t: float) -> None:
        cmd = msg.command
        if cmd == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            self.stats.interval_requests += 1
            name = mavlink.mavlink_map[int(msg.param1)].msgname if int(msg.param1) in mavlink.mavlink_map else ""
            if name not in AVAILABLE:
                self._ack(cmd, mavlink.MAV_RESULT_UNSUPPORTED)
                return
            interval_us = msg.param2
            if interval_us == -1:
                self.intervals_hz.pop(name, None)
            elif interval_us == 0:
                self.intervals_hz[name] = DEFAULT_INTERVALS_HZ.get(name, 0.0)
            elif 1e6 / interval_us > self.p.loop_rate_hz / 2 + 1e-6:
                self.stats.intervals_denied += 1
                self._ack(cmd, mavlink.MAV_RESULT_DENIED)
                return
            else:
                hz = 1e6 / interval_us
                if abs(self.intervals_hz.get(name, 0.0) - hz) > 1e-9:
                    self._next_send.pop(name, None)  # a new rate starts now; the same rate asked again keeps its phase
                self.intervals_hz[name] = hz
            self._ack(cmd, mavlink.MAV_RESULT_ACCEPTED)
        elif cmd == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            self.armed = msg.param1 >= 0.5
            self._ack(cmd, mavlink.MAV_RESULT_ACCEPTED)
        elif cmd == mavlink.MAV_CMD_DO_SET_MODE:
            ok = self._set_mode(int(msg.param2), t)
            self._ack(cmd, mavlink.MAV_RESULT_ACCEPTED if ok else mavlink.MAV_RESULT_DENIED)
        else:
            self._ack(cmd, mavlink.MAV_RESULT_UNSUPPORTED)

    def set_mode(self, name: str, t: float) -> None:
        self._set_mode(MODES[name], t)

    def _set_mode(self, mode: int, t: float) -> bool:
        if mode not in MODE_NAMES:
            return False
        if mode != self.mode:
            self.stats.mode_changes.append((t, MODE_NAMES[mode]))
            log.info("t=%.2f mode %s -> %s", t, MODE_NAMES[self.mode], MODE_NAMES[mode])
        self.mode = mode
        self.axes.clear()
        s = self.plane.s
        self.own_target = self._here_target()
        if mode in (GUIDED, MODES["LOITER"]):
            self.loiter_center = (s.north_m, s.east_m)
        return True

    def _here_target(self) -> tuple[float, float, float]:
        s = self.plane.s
        return (s.yaw_rad, s.alt_m, self.p.cruise_airspeed_mps)

    def _set_attitude_target(self, msg: Any, t: float) -> None:
        if self.mode != GUIDED:
            self.stats.set_attitude_targets_ignored += 1
            return  # ArduPlane drops setpoints outside GUIDED
        self.stats.set_attitude_targets += 1
        roll, pitch, yaw = quat_to_euler((msg.q[0], msg.q[1], msg.q[2], msg.q[3]))
        use = (~msg.type_mask) & 0b10000111  # ArduPlane's reading of the mask
        attitude_all = bool(use & 128)
        if attitude_all or use & 1:
            self.axes["roll"] = AxisCommand(max(-self.p.roll_limit_rad, min(self.p.roll_limit_rad, roll)), t)
        if attitude_all or use & 2:
            self.axes["pitch"] = AxisCommand(max(self.p.pitch_min_rad, min(self.p.pitch_max_rad, pitch)), t)
        if attitude_all or use & 4:
            # the yaw of q, in centidegrees, is the rudder demand: 4500 = full deflection
            self.axes["rudder"] = AxisCommand(max(-1.0, min(1.0, math.degrees(yaw) * 100.0 / 4500.0)), t)
        if not msg.type_mask & 64:
            self.axes["throttle"] = AxisCommand(max(0.0, min(1.0, msg.thrust)), t)

    # -- the autopilot's own navigation -------------------------------------------------------------------------
    def _own_demands(self) -> tuple[float, float, float]:
        """(roll, pitch, throttle) from the autopilot's own controllers in the current mode."""
        s, p = self.plane.s, self.p
        heading_t, alt_t, speed_t = self.own_target
        if self.mode in (GUIDED, MODES["LOITER"], MODES["RTL"]) and self.loiter_center is not None:
            # Orbit following (Beard & McLain 2012, eq. 10.11): course to a circle, clockwise.
            dn, de = s.north_m - self.loiter_center[0], s.east_m - self.loiter_center[1]
            dist = math.hypot(dn, de)
            bearing = math.atan2(de, dn)
            course_t = bearing + math.pi / 2 + math.atan(2.0 * (dist - p.loiter_radius_m) / p.loiter_radius_m)
            ff = math.atan(s.airspeed_mps**2 / (G0_MPS2 * p.loiter_radius_m))
            roll = ff * min(1.0, p.loiter_radius_m / max(dist, 1.0)) + 1.5 * wrap_pi(course_t - s.chi_rad)
        else:
            roll = 1.2 * wrap_pi(heading_t - s.yaw_rad)
        roll = max(-p.nav_bank_max_rad, min(p.nav_bank_max_rad, roll))
        trim_pitch, trim_thr = self.plane.trim(speed_t)
        climb = -s.vel_ned_mps[2]
        pitch = trim_pitch + 0.03 * (alt_t - s.alt_m) - 0.08 * climb
        pitch = max(p.pitch_min_rad, min(p.pitch_max_rad, pitch))
        throttle = trim_thr + 0.15 * (speed_t - s.airspeed_mps) + 0.05 * (alt_t - s.alt_m)
        return roll, pitch, max(0.0, min(1.0, throttle))

    def control(self, t: float, dt: float) -> Controls:
        """The demands for the plant this loop: commanded axes while fresh, the autopilot's own otherwise."""
        live = {k: a for k, a in self.axes.items() if t - a.time_s <= self.p.guided_timeout_s}
        if self._was_commanded and not live and self.axes:
            self.stats.guided_lapses += 1
            log.info("t=%.2f no setpoint for %.1f s: GUIDED falls back to its own loiter", t,
                     self.p.guided_timeout_s)
            s = self.plane.s
            self.own_target = (s.yaw_rad, s.alt_m, self.p.cruise_airspeed_mps)
            self.axes.clear()
        self._was_commanded = bool(live)
        roll, pitch, thr_own = self._own_demands()
        roll = live["roll"].value if "roll" in live else roll
        pitch = live["pitch"].value if "pitch" in live else pitch
        thr_target = live["throttle"].value if "throttle" in live else thr_own
        rudder = live["rudder"].value if "rudder" in live else 0.0
        step = self.p.throttle_slew_per_s * dt
        self.throttle += max(-step, min(step, thr_target - self.throttle))
        if not self.armed:
            self.throttle = 0.0
        self.controls = Controls(roll, pitch, self.throttle, rudder)
        return self.controls

    # -- telemetry ----------------------------------------------------------------------------------------------
    def due_messages(self, t: float) -> list[Any]:
        """The messages whose interval has come round at time t, in sending order, then any command answers."""
        out = []
        for name in AVAILABLE:
            hz = self.intervals_hz.get(name, 0.0)
            if hz <= 0.0:
                continue
            nxt = self._next_send.get(name, t)
            if t + 1e-9 >= nxt:
                self._next_send[name] = max(nxt + 1.0 / hz, t + 0.5 / hz)
                out.append(self.message(name, t))
        out.extend(self.outbox)
        self.outbox.clear()
        return out

    def message(self, name: str, t: float) -> Any:
        s, sens = self.plane.s, self.sensors
        ms = round(t * 1000)
        us = round(t * 1e6)
        if name == "HEARTBEAT":
            base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mavlink.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0)
            return mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_FIXED_WING, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                                     base, self.mode, mavlink.MAV_STATE_ACTIVE, 3)
        if name == "SYS_STATUS":
            bits = (mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
                    | mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
                    | mavlink.MAV_SYS_STATUS_SENSOR_DIFFERENTIAL_PRESSURE | mavlink.MAV_SYS_STATUS_SENSOR_GPS
                    | mavlink.MAV_SYS_STATUS_AHRS)
            return mavlink.MAVLink_sys_status_message(bits, bits, bits, 300, 12600, 500, 80, 0, 0, 0, 0, 0, 0)
        if name in ("RAW_IMU", "SCALED_IMU2", "HIGHRES_IMU"):
            imu = sens.imu
            acc = imu.accel_frd_mps2 if imu else (0.0, 0.0, -G0_MPS2)
            gyr = imu.gyro_frd_radps if imu else (0.0, 0.0, 0.0)
            if name == "HIGHRES_IMU":
                return mavlink.MAVLink_highres_imu_message(us, *acc, *gyr, 0.2, 0.0, 0.4, 1013.25, 0.0, 0.0, 25.0,
                                                           0x3F)
            milli_g = [round(a * GRAVITY_MG) for a in acc]
            mrad = [round(g * 1000.0) for g in gyr]
            if name == "RAW_IMU":
                return mavlink.MAVLink_raw_imu_message(us, *milli_g, *mrad, 200, 0, 400)
            return mavlink.MAVLink_scaled_imu2_message(ms, *milli_g, *mrad, 200, 0, 400)
        if name == "GPS_RAW_INT":
            g = sens.gps
            if g is None:
                return mavlink.MAVLink_gps_raw_int_message(us, 1, 0, 0, 0, 0xFFFF, 0xFFFF, 0xFFFF, 0xFFFF, 0)
            speed = math.hypot(g.vel_ned_mps[0], g.vel_ned_mps[1])
            cog = math.degrees(math.atan2(g.vel_ned_mps[1], g.vel_ned_mps[0])) % 360.0
            gp = sens.gps_p
            return mavlink.MAVLink_gps_raw_int_message(
                round(g.time_s * 1e6), 3, round(g.lat_deg * 1e7), round(g.lon_deg * 1e7),
                round(g.alt_m * 1000), int(gp.hdop * 100), int(gp.hdop * 150), round(speed * 100),
                round(cog * 100) % 36000, gp.satellites, round(g.alt_m * 1000),
                int(gp.h_sigma_m * 1000) or 1, int(gp.v_sigma_m * 1000) or 1, int(gp.vel_sigma_mps * 1000) or 1,
            )
        if name == "AIRSPEED":
            cas = sens.airspeed_cas_mps or 0.0
            return mavlink.MAVLink_airspeed_message(0, cas, 2500, 0.0, mavlink.AIRSPEED_SENSOR_USING)
        if name == "SCALED_PRESSURE":
            p = sens.baro_pa or P0_PA
            cas = sens.airspeed_cas_mps or 0.0
            return mavlink.MAVLink_scaled_pressure_message(ms, p / 100.0, 0.5 * 1.225 * cas * cas / 100.0,
                                                           int(((sens.baro_temp_k or 288.15) - 273.15) * 100))
        if name == "VFR_HUD":
            ground = math.hypot(s.vel_ned_mps[0], s.vel_ned_mps[1])
            heading = round(math.degrees(s.yaw_rad)) % 360
            return mavlink.MAVLink_vfr_hud_message(sens.airspeed_cas_mps or 0.0, ground, heading,
                                                   round(self.throttle * 100), s.alt_m, -s.vel_ned_mps[2])
        if name == "GLOBAL_POSITION_INT":
            lat, lon, alt = self.frame.to_geodetic(s.north_m, s.east_m, s.down_m)
            vn, ve, vd = s.vel_ned_mps
            hdg = round(math.degrees(s.yaw_rad) * 100) % 36000
            return mavlink.MAVLink_global_position_int_message(
                ms, round(lat * 1e7), round(lon * 1e7), round(alt * 1000),
                round((alt - self.frame.alt_m) * 1000), round(vn * 100), round(ve * 100),
                round(vd * 100), hdg)
        if name == "SERVO_OUTPUT_RAW":
            c = self.controls
            aileron = SERVO_TRIM_US + int(400 * max(-1.0, min(1.0, (c.roll_rad - s.roll_rad) / 0.5)))
            elevator = SERVO_TRIM_US + int(400 * max(-1.0, min(1.0, (c.pitch_rad - s.pitch_rad) / 0.3)))
            throttle = 1000 + round(self.throttle * 1000)
            rudder = SERVO_TRIM_US + round(400 * c.rudder)
            return mavlink.MAVLink_servo_output_raw_message(us & 0xFFFFFFFF, 0, aileron, elevator, throttle, rudder,
                                                            0, 0, 0, 0)
        if name == "ATTITUDE":
            rates = self.sensors.imu.gyro_frd_radps if self.sensors.imu else (0.0, 0.0, 0.0)
            return mavlink.MAVLink_attitude_message(ms, s.roll_rad, s.pitch_rad, s.yaw_rad, *rates)
        raise KeyError(name)

    def timesync_request(self, ts1: int) -> Any:
        return mavlink.MAVLink_timesync_message(0, ts1)

    def pack(self, msg: Any) -> bytes:
        return bytes(msg.pack(self.mav))

    def parse(self, data: bytes) -> list[Any]:
        try:
            return [m for m in (self.mav.parse_buffer(data) or []) if m.get_type() != "BAD_DATA"]
        except Exception:  # pymavlink's generated parser raises plain Exceptions; a bad datagram is dropped
            return []

"""The flight controller's MAVLink side: parsing, command handling and acks, stream scheduling, encoding.

Commands are handled by a table (message type -> handler, MAV_CMD -> handler); the messages it streams come from
``encoders.ENCODERS``. What the commands mean for the aircraft is the :class:`FlightController`'s business; how a
firmware reads them (the mask of SET_ATTITUDE_TARGET, which rates it denies) is the profile's.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from companion.geo import LocalFrame, quat_to_euler
from sitl.fc.controller import FlightController
from sitl.fc.encoders import ENCODERS, Telemetry
from sitl.fc.mission import MissionItem, MissionProtocol
from sitl.fc.navigation import L1Tuning, MissionNavigator
from sitl.fc.params import APPLY, PARAMS, ParamProtocol
from sitl.sensors import ImuReading

MISSION_MESSAGES = ("MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_REQUEST_LIST", "MISSION_REQUEST_INT",
                    "MISSION_REQUEST", "MISSION_CLEAR_ALL", "MISSION_SET_CURRENT", "MISSION_ACK",
                    "MISSION_WRITE_PARTIAL_LIST", "MISSION_REQUEST_PARTIAL_LIST")
PARAM_MESSAGES = ("PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET")
MISSION_CURRENT_HZ = 1.0
IMU_STREAMS = frozenset({"HIGHRES_IMU", "RAW_IMU", "SCALED_IMU2"})  # one message per IMU sample at most
L1_PARAMS = {"NAVL1_PERIOD": "period_s", "NAVL1_DAMPING": "damping", "WP_RADIUS": "wp_radius_m",
             "NPFG_PERIOD": "period_s", "NPFG_DAMPING": "damping", "NAV_ACC_RAD": "wp_radius_m"}
CAPABILITIES = (mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
                | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | mavlink.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2)
# flight_sw_version: major << 24 | minor << 16 | patch << 8 | type (255 = official release, 64 = beta)
SW_VERSION = {mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA: (4 << 24 | 7 << 16 | 0 << 8 | 0),
              mavlink.MAV_AUTOPILOT_PX4: (1 << 24 | 16 << 16 | 0 << 8 | 0)}


def _first_mode(modes: dict[str, int], names: tuple[str, ...]) -> str | None:
    return next((n for n in names if n in modes), None)


class MavlinkServer:
    def __init__(self, fc: FlightController, frame: LocalFrame, *, system_id: int = 1, component_id: int = 1) -> None:
        self.fc = fc
        self.p = fc.p
        self.frame = frame
        self.mav = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        self.mav.robust_parsing = True
        self.intervals_hz = dict(self.p.default_intervals_hz)
        self._next_send: dict[str, float] = {}
        self._mode_names = self.p.mode_names
        self.outbox: list[Any] = []
        self.boot_s = 0.0  # simulated time of the flight controller's last boot: its clock counts from there
        self._handlers: dict[str, Callable[[Any, float], None]] = {
            "SET_ATTITUDE_TARGET": self._set_attitude_target,
            "COMMAND_LONG": self._command,
            "SET_MODE": self._set_mode_message,
            "COMMAND_INT": self._command,
            "TIMESYNC": self._timesync,
        }
        ardupilot = self.p.autopilot_type == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
        self.mission = MissionProtocol(home_in_list=ardupilot, request_int=not ardupilot,
                                       home=MissionItem(mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_FRAME_GLOBAL,
                                                        x=round(frame.lat_deg * 1e7), y=round(frame.lon_deg * 1e7),
                                                        z=frame.alt_m))
        self.params = ParamProtocol(PARAMS[self.p.name](self.p), bytewise=not ardupilot, on_set=self._param_set)
        tuning = L1Tuning(**{field: self.params.get(n) for n, field in L1_PARAMS.items() if n in self.params})
        self.navigator = MissionNavigator(self.p, self.mission, self._to_ne, tuning)
        fc.navigator = self.navigator
        if "TRIM_THROTTLE" in self.params:
            self.params.set("TRIM_THROTTLE", fc.trim.throttle * 100.0)  # what the trim at set-up found
        for name in MISSION_MESSAGES:
            self._handlers[name] = self._mission_message
        for name in PARAM_MESSAGES:
            self._handlers[name] = self._param_message
        self._next_mission_current = 0.0
        self._peer_link: dict[tuple[int, int], int] = {}
        self._answers: dict[int, list[Any]] = {}
        self.last_streams: list[Any] = []
        self._commands: dict[int, Callable[[Any, float], int]] = {
            mavlink.MAV_CMD_SET_MESSAGE_INTERVAL: self._set_message_interval,
            mavlink.MAV_CMD_COMPONENT_ARM_DISARM: self._arm_disarm,
            mavlink.MAV_CMD_DO_SET_MODE: self._do_set_mode,
            mavlink.MAV_CMD_DO_SET_HOME: self._do_set_home,
            mavlink.MAV_CMD_REQUEST_MESSAGE: self._request_message,
            mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: self._request_capabilities,
            mavlink.MAV_CMD_DO_SET_MISSION_CURRENT: self._do_set_mission_current,
            mavlink.MAV_CMD_MISSION_START: self._mission_start,
            mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH: self._return_to_launch,
        }

    # -- what comes in ------------------------------------------------------------------------------------------
    def handle(self, msg: Any, t: float, link: int = 0) -> None:
        """One message from ``link`` (0: the companion's port, 1: the ground station's); its answers go back
        there (:meth:`answers`); link 0's go out with :meth:`due_messages`."""
        self._peer_link[(msg.get_srcSystem(), msg.get_srcComponent())] = link
        handler = self._handlers.get(msg.get_type())
        if handler is None:
            return
        n = len(self.outbox)
        handler(msg, t)
        if link != 0:
            self._answers.setdefault(link, []).extend(self.outbox[n:])
            del self.outbox[n:]

    def answers(self, link: int) -> list[Any]:
        """What is waiting to go to ``link`` (not 0): its answers and its mission retries."""
        return self._answers.pop(link, [])

    def _command(self, msg: Any, t: float) -> None:
        cmd = msg.command
        handler = self._commands.get(cmd)
        result = handler(msg, t) if handler is not None else mavlink.MAV_RESULT_UNSUPPORTED
        self.outbox.append(mavlink.MAVLink_command_ack_message(cmd, result))

    def _timesync(self, msg: Any, t: float) -> None:
        """A TIMESYNC request (tc1 = 0) answered with the FC's boot time in ns (a ground station's; the lockstep
        runner handles the companion's link itself)."""
        if msg.tc1 == 0:
            self.outbox.append(mavlink.MAVLink_timesync_message(round(t * 1e9), msg.ts1))

    # -- missions, parameters, home, version ------------------------------------------------------------------
    def _mission_message(self, msg: Any, t: float) -> None:
        self.outbox.extend(self.mission.handle(msg, t))

    def _param_message(self, msg: Any, t: float) -> None:
        self.outbox.extend(self.params.handle(msg, t))

    def _to_ne(self, lat_deg: float, lon_deg: float) -> tuple[float, float]:
        n, e, _ = self.frame.to_ned(lat_deg, lon_deg, self.frame.alt_m)
        return n, e

    def _param_set(self, name: str, value: float) -> None:
        apply = APPLY.get(name)
        if name in L1_PARAMS:
            self.navigator.tuning = dataclasses.replace(self.navigator.tuning, **{L1_PARAMS[name]: value})
        if apply is not None:
            self.fc.p = apply(self.fc.p, value)
            self.p = self.fc.p
            self.navigator.p = self.p
            self.fc.own_target = dataclasses.replace(self.fc.own_target, airspeed_mps=self.p.cruise_airspeed_mps)

    def _do_set_home(self, msg: Any, _t: float) -> int:
        if msg.param1 >= 0.5:  # here
            s = self.fc.estimate or self.fc.truth
            lat, lon, alt = self.frame.to_geodetic(s.north_m, s.east_m, s.down_m)
        elif msg.get_type() == "COMMAND_INT":
            lat, lon, alt = msg.x / 1e7, msg.y / 1e7, float(msg.z)
        else:
            lat, lon, alt = float(msg.param5), float(msg.param6), float(msg.param7)
        if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0) or (lat == 0.0 and lon == 0.0):
            return int(mavlink.MAV_RESULT_DENIED)
        self.mission.set_home(MissionItem(mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_FRAME_GLOBAL,
                                          x=round(lat * 1e7), y=round(lon * 1e7), z=alt))
        self.outbox.append(self.home_position())
        return int(mavlink.MAV_RESULT_ACCEPTED)

    def home_position(self) -> Any:
        h = self.mission.home
        n, e, d = self.frame.to_ned(h.lat_deg, h.lon_deg, h.z)
        return mavlink.MAVLink_home_position_message(h.x, h.y, round(h.z * 1000), n, e, d, (1.0, 0.0, 0.0, 0.0),
                                                     0.0, 0.0, 0.0, 0)

    def autopilot_version(self) -> Any:
        caps = CAPABILITIES | (mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE if self.params.bytewise
                               else mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST)
        return mavlink.MAVLink_autopilot_version_message(
            caps, SW_VERSION.get(self.p.autopilot_type, 0), 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0,
            0x5117_0000 + self.mav.srcSystem)

    def _request_message(self, msg: Any, t: float) -> int:
        msg_id = int(msg.param1)
        if msg_id == mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            self.outbox.append(self.autopilot_version())
        elif msg_id == mavlink.MAVLINK_MSG_ID_HOME_POSITION:
            self.outbox.append(self.home_position())
        elif msg_id == mavlink.MAVLINK_MSG_ID_MISSION_CURRENT:
            self.outbox.append(self.mission.current_message())
        else:
            name = mavlink.mavlink_map[msg_id].msgname if msg_id in mavlink.mavlink_map else ""
            if name not in self.p.available:
                return self.p.refused_result
            self.outbox.append(self.message(name, t))
        return int(mavlink.MAV_RESULT_ACCEPTED)

    def _request_capabilities(self, _msg: Any, _t: float) -> int:
        self.outbox.append(self.autopilot_version())
        return int(mavlink.MAV_RESULT_ACCEPTED)

    def _do_set_mission_current(self, msg: Any, _t: float) -> int:
        if not self.mission.set_current(int(msg.param1)):
            return int(mavlink.MAV_RESULT_DENIED)
        return int(mavlink.MAV_RESULT_ACCEPTED)

    def _mission_start(self, msg: Any, t: float) -> int:
        auto = _first_mode(self.p.modes, ("AUTO", "AUTO.MISSION"))
        if not self.mission.mission_items or auto is None:
            return int(mavlink.MAV_RESULT_DENIED)
        if msg.param1 >= 1:
            self.mission.set_current(int(msg.param1))
        return int(mavlink.MAV_RESULT_ACCEPTED if self._set_mode(self.p.modes[auto], t) else mavlink.MAV_RESULT_DENIED)

    def _return_to_launch(self, _msg: Any, t: float) -> int:
        rtl = _first_mode(self.p.modes, ("RTL", "AUTO.RTL"))
        if rtl is None:
            return int(mavlink.MAV_RESULT_UNSUPPORTED)
        return int(mavlink.MAV_RESULT_ACCEPTED if self._set_mode(self.p.modes[rtl], t) else mavlink.MAV_RESULT_DENIED)

    def _set_message_interval(self, msg: Any, _t: float) -> int:
        stats = self.fc.stats
        stats.interval_requests += 1
        msg_id = int(msg.param1)
        name = mavlink.mavlink_map[msg_id].msgname if msg_id in mavlink.mavlink_map else ""
        if name not in self.p.available:
            return self.p.refused_result
        interval_us = msg.param2
        if interval_us == -1:
            self.intervals_hz.pop(name, None)
        elif interval_us == 0:
            self.intervals_hz[name] = self.p.default_intervals_hz.get(name, 0.0)
        elif 1e6 / interval_us > self.p.max_stream_hz() + 1e-6:
            stats.intervals_denied += 1
            return int(mavlink.MAV_RESULT_DENIED)
        else:
            hz = 1e6 / interval_us
            if abs(self.intervals_hz.get(name, 0.0) - hz) > 1e-9:
                self._next_send.pop(name, None)  # a new rate starts now; the same rate asked again keeps its phase
            self.intervals_hz[name] = hz
        return int(mavlink.MAV_RESULT_ACCEPTED)

    def _arm_disarm(self, msg: Any, _t: float) -> int:
        armed = msg.param1 >= 0.5
        if armed != self.fc.armed:
            self._statustext(mavlink.MAV_SEVERITY_INFO, self.p.armed_text if armed else self.p.disarmed_text)
        self.fc.set_armed(armed)
        return int(mavlink.MAV_RESULT_ACCEPTED)

    def _statustext(self, severity: int, text: str) -> None:
        if text:
            self.outbox.append(mavlink.MAVLink_statustext_message(severity, text.encode()[:50]))

    def _do_set_mode(self, msg: Any, t: float) -> int:
        number = self.p.mode_from_command(msg.param2, msg.param3)
        return int(mavlink.MAV_RESULT_ACCEPTED if self._set_mode(number, t) else mavlink.MAV_RESULT_DENIED)

    def _set_mode_message(self, msg: Any, t: float) -> None:
        self._set_mode(int(msg.custom_mode), t)

    def _set_mode(self, number: int, t: float) -> bool:
        name = self._mode_names.get(number)
        if name is None:
            return False
        if not self.fc.request_mode(name, t):
            self._statustext(mavlink.MAV_SEVERITY_CRITICAL, self.p.guided_refusal_text)
            return False
        return True

    def _set_attitude_target(self, msg: Any, t: float) -> None:
        roll, pitch, yaw = quat_to_euler((msg.q[0], msg.q[1], msg.q[2], msg.q[3]))
        self.fc.attitude_target(self.p.attitude_target_axes(msg, roll, pitch, yaw), t)

    # -- what goes out ------------------------------------------------------------------------------------------
    def telemetry(self) -> Telemetry:
        fc = self.fc
        return Telemetry(fc.truth, fc.readings, self.frame, self.p.autopilot_type, self.p.vehicle_type,
                         fc.mode_number, fc.armed, fc.throttle, fc.demands, fc.imu_bias_est, fc.estimate,
                         fc.last_surfaces)

    def due_messages(self, t: float, imu_samples: Sequence[ImuReading] = ()) -> list[Any]:
        """The messages whose interval has come round at time t, in sending order, then any command answers.

        ``imu_samples``: the IMU samples of the loop ending at t, oldest first, when the IMU runs faster than the
        loop: an IMU stream (HIGHRES_IMU, RAW_IMU, SCALED_IMU2) is then scheduled on the samples' own times, each
        message carrying its sample and that sample's time, all in order in this loop's messages."""
        out = []
        snapshot: Telemetry | None = None
        for name in self.p.available:
            hz = self.intervals_hz.get(name, 0.0)
            if hz <= 0.0:
                continue
            if imu_samples and name in IMU_STREAMS:
                snapshot = snapshot or self.telemetry()
                out.extend(self._imu_stream(name, hz, snapshot, imu_samples))
                continue
            t_us = round(t * 1e6)  # the schedule in whole microseconds: summed floats drift (see _imu_stream)
            nxt_us = round(self._next_send.get(name, t) * 1e6)
            if t_us >= nxt_us:
                self._next_send[name] = max(round(nxt_us + 1e6 / hz), round(t_us + 0.5e6 / hz)) / 1e6
                snapshot = snapshot or self.telemetry()
                out.append(self._encoder(name)(snapshot, t - self.boot_s))
        upload = self.mission.upload
        retry_link = self._peer_link.get(upload.peer, 0) if upload is not None else 0
        retries = self.mission.tick(t)
        if retry_link != 0:
            self._answers.setdefault(retry_link, []).extend(retries)
        else:
            out.extend(retries)
        if self.mission.current_changed or (self.mission.mission_items and t + 1e-9 >= self._next_mission_current):
            self._next_mission_current = t + 1.0 / MISSION_CURRENT_HZ  # a change restarts the 1 Hz
            out.append(self.mission.current_message())
        self.last_streams = list(out)  # what a second port (a ground station) is sent too
        out.extend(self.outbox)
        self.outbox.clear()
        return out

    def _imu_stream(self, name: str, hz: float, snapshot: Telemetry, samples: Sequence[ImuReading]) -> list[Any]:
        out = []
        encode = self._encoder(name)
        for imu in samples:
            ts = imu.time_s
            if ts < self.boot_s - 1e-9:  # taken while it was down (a reboot at this loop's tick): never sent
                continue
            # in whole microseconds (the samples' grid, time_usec's unit): 4 ms summed in floats drifts past a
            # sample's time after a few hundred seconds (514 s) and that sample would not be sent
            ts_us = round(ts * 1e6)
            nxt_us = round(self._next_send.get(name, ts) * 1e6)
            if ts_us >= nxt_us:
                self._next_send[name] = max(round(nxt_us + 1e6 / hz), round(ts_us + 0.5e6 / hz)) / 1e6
                x = dataclasses.replace(snapshot, readings=dataclasses.replace(snapshot.readings, imu=imu))
                out.append(encode(x, max(0.0, ts - self.boot_s)))
        return out

    def _encoder(self, name: str) -> Callable[[Telemetry, float], Any]:
        return self.p.encoders.get(name) or ENCODERS[name]

    def message(self, name: str, t: float) -> Any:
        return self._encoder(name)(self.telemetry(), t - self.boot_s)

    def reboot(self, t: float, mode: str) -> None:
        """Up again after a restart at t: the clock from 0, the default streams, nothing queued, ``mode``."""
        self.boot_s = t
        self.intervals_hz = dict(self.p.default_intervals_hz)
        self._next_send.clear()
        self.outbox.clear()
        self.mav = mavlink.MAVLink(None, srcSystem=self.mav.srcSystem, srcComponent=self.mav.srcComponent)
        self.mav.robust_parsing = True
        self.fc.set_mode(mode, t)
        self._statustext(mavlink.MAV_SEVERITY_INFO, self.p.boot_text)

    def timesync_request(self, ts1: int) -> Any:
        return mavlink.MAVLink_timesync_message(0, ts1)

    def pack(self, msg: Any) -> bytes:
        return bytes(msg.pack(self.mav))

    def parse(self, data: bytes) -> list[Any]:
        try:
            return [m for m in (self.mav.parse_buffer(data) or []) if m.get_type() != "BAD_DATA"]
        except Exception:  # pymavlink's generated parser raises plain Exceptions; a bad datagram is dropped
            return []

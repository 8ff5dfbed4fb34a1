"""The flight controller's MAVLink side: parsing, command handling and acks, stream scheduling, encoding.

Commands are handled by a table (message type -> handler, MAV_CMD -> handler); the messages it streams come from
``encoders.ENCODERS``. What the commands mean for the aircraft is the :class:`FlightController`'s business; how a
firmware reads them (the mask of SET_ATTITUDE_TARGET, which rates it denies) is the profile's.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from companion.geo import LocalFrame, quat_to_euler
from sitl.fc.controller import FlightController
from sitl.fc.encoders import ENCODERS, Telemetry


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
        self._handlers: dict[str, Callable[[Any, float], None]] = {
            "SET_ATTITUDE_TARGET": self._set_attitude_target,
            "COMMAND_LONG": self._command,
            "SET_MODE": self._set_mode_message,
        }
        self._commands: dict[int, Callable[[Any, float], int]] = {
            mavlink.MAV_CMD_SET_MESSAGE_INTERVAL: self._set_message_interval,
            mavlink.MAV_CMD_COMPONENT_ARM_DISARM: self._arm_disarm,
            mavlink.MAV_CMD_DO_SET_MODE: self._do_set_mode,
        }

    # -- what comes in ------------------------------------------------------------------------------------------
    def handle(self, msg: Any, t: float) -> None:
        handler = self._handlers.get(msg.get_type())
        if handler is not None:
            handler(msg, t)

    def _command(self, msg: Any, t: float) -> None:
        cmd = msg.command
        handler = self._commands.get(cmd)
        result = handler(msg, t) if handler is not None else mavlink.MAV_RESULT_UNSUPPORTED
        self.outbox.append(mavlink.MAVLink_command_ack_message(cmd, result))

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
        self.fc.set_armed(msg.param1 >= 0.5)
        return int(mavlink.MAV_RESULT_ACCEPTED)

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
            if self.p.guided_refusal_text:
                self.outbox.append(mavlink.MAVLink_statustext_message(mavlink.MAV_SEVERITY_CRITICAL,
                                                                      self.p.guided_refusal_text.encode()))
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

    def due_messages(self, t: float) -> list[Any]:
        """The messages whose interval has come round at time t, in sending order, then any command answers."""
        out = []
        snapshot: Telemetry | None = None
        for name in self.p.available:
            hz = self.intervals_hz.get(name, 0.0)
            if hz <= 0.0:
                continue
            nxt = self._next_send.get(name, t)
            if t + 1e-9 >= nxt:
                self._next_send[name] = max(nxt + 1.0 / hz, t + 0.5 / hz)
                snapshot = snapshot or self.telemetry()
                out.append(self._encoder(name)(snapshot, t))
        out.extend(self.outbox)
        self.outbox.clear()
        return out

    def _encoder(self, name: str) -> Callable[[Telemetry, float], Any]:
        return self.p.encoders.get(name) or ENCODERS[name]

    def message(self, name: str, t: float) -> Any:
        return self._encoder(name)(self.telemetry(), t)

    def timesync_request(self, ts1: int) -> Any:
        return mavlink.MAVLink_timesync_message(0, ts1)

    def pack(self, msg: Any) -> bytes:
        return bytes(msg.pack(self.mav))

    def parse(self, data: bytes) -> list[Any]:
        try:
            return [m for m in (self.mav.parse_buffer(data) or []) if m.get_type() != "BAD_DATA"]
        except Exception:  # pymavlink's generated parser raises plain Exceptions; a bad datagram is dropped
            return []

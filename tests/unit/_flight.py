"""A synthetic ArduPlane in front of the real daemon, in-process: MemoryTransport, injected clock, real codecs.

Shared by the hijack tests, the bounded-input test, the reconnect measurements and the fuzz test.
"""

from __future__ import annotations

import math
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from companion.config import CompanionConfig, ControlConfig, HoldConfig, LinkConfig, StreamConfig
from companion.mavlink.transport import MemoryTransport
from companion.service import CompanionService

LAT_E7, LON_E7 = -353600000, 1491600000
GUIDED, CRUISE = 15, 7
ARMED = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_SAFETY_ARMED


class SimClock:
    def __init__(self, t: float = 1000.0) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t


class Sender:
    """One MAVLink system: packs with its own codec and moves its sequence number on, as MAVLink.send does."""

    def __init__(self, system: int = 1, component: int = 1) -> None:
        self.codec = mavlink.MAVLink(None, srcSystem=system, srcComponent=component)

    def pack(self, msg: Any) -> bytes:
        data = bytes(msg.pack(self.codec))
        self.codec.seq = (self.codec.seq + 1) % 256
        return data

    def heartbeat(self, mode: int = GUIDED, autopilot: int = mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA) -> bytes:
        return self.pack(mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_FIXED_WING, autopilot, ARMED, mode, 4, 3))

    def attitude(self, ms: int, roll: float = 0.02) -> bytes:
        return self.pack(mavlink.MAVLink_attitude_message(ms, roll, 0.05, 0.3, 0.0, 0.0, 0.0))

    def gps(self, ms: int, north_m: float = 0.0) -> bytes:
        return self.pack(mavlink.MAVLink_gps_raw_int_message(ms * 1000, 3, LAT_E7 + round(north_m / 111_320 * 1e7),
                                                             LON_E7, 100_000, 80, 120, 1200, 0, 12))

    def vfr_hud(self) -> bytes:
        return self.pack(mavlink.MAVLink_vfr_hud_message(12.0, 12.0, 17, 45, 100.0, 0.0))

    def timesync(self, ts1: int) -> bytes:
        return self.pack(mavlink.MAVLink_timesync_message(0, ts1))

    def ack(self, result: int = mavlink.MAV_RESULT_ACCEPTED) -> bytes:
        return self.pack(mavlink.MAVLink_command_ack_message(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, result))


# the streams this flight controller sends, at the rates it sends them: all of them arrive, so the link streams
STREAMS = StreamConfig(sys_status=0.0, attitude=25.0, raw_imu=0.0, gps_raw_int=5.0, vfr_hud=5.0, airspeed=0.0,
                       scaled_pressure=0.0, global_position_int=0.0)


def config(request_guided: bool = True, **link: Any) -> CompanionConfig:
    return CompanionConfig(link=LinkConfig(**link), control=ControlConfig(request_guided=request_guided),
                           streams=STREAMS,
                           hold=HoldConfig(heading_rad=math.radians(90.0), alt_msl_m=110.0))


class Flight:
    """The flight controller's stream at 25 Hz (ATTITUDE; GPS, VFR_HUD at 5 Hz; HEARTBEAT at 1 Hz), one daemon step
    per 40 ms of the injected clock; what the daemon sends is parsed and kept."""

    STEP_S = 0.04

    def __init__(self, cfg: CompanionConfig | None = None, system: int = 1) -> None:
        self.clock = SimClock()
        self.tr = MemoryTransport()
        self.service = CompanionService(cfg or config(), self.tr, self.clock)
        self.fc = Sender(system, 1)
        self.fc_ms = 5000
        self.k = 0
        self.mode = GUIDED
        self.acks_due = 0  # stream requests heard, answered in the next batch
        self.sent: list[tuple[float, Any]] = []  # (injected clock, message) of everything the daemon sent
        self.keep_raw = False
        self.raw_sent: list[bytes] = []  # the bytes themselves, when keep_raw
        self._parser = mavlink.MAVLink(None)
        self.service.step(0.0)  # opens the transport

    def fc_batch(self) -> bytes:
        data = b""
        if self.k % 25 == 0:
            data += self.fc.heartbeat(self.mode)
        data += self.fc.attitude(self.fc_ms)
        for _ in range(self.acks_due):
            data += self.fc.ack()
        self.acks_due = 0
        if self.k % 5 == 0:
            data += self.fc.gps(self.fc_ms, 12.0 * self.fc_ms / 1000) + self.fc.vfr_hud()
        return data

    def step(self, extra: bytes = b"", fc: bool = True) -> None:
        if fc:
            self.tr.feed(self.fc_batch())
        if extra:
            self.tr.feed(extra)
        self.service.step(0.0)
        self.collect()
        self.clock.t += self.STEP_S
        self.fc_ms += round(self.STEP_S * 1000)
        self.k += 1

    def collect(self) -> None:
        for data in self.tr.sent:
            if self.keep_raw:
                self.raw_sent.append(data)
            for m in self._parser.parse_buffer(data) or []:
                self.sent.append((self.clock.t, m))
                if m.get_type() == "COMMAND_LONG" and m.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
                    self.acks_due += 1
        self.tr.sent.clear()

    def fly(self, seconds: float, extra: bytes = b"", fc: bool = True) -> None:
        for _ in range(round(seconds / self.STEP_S)):
            self.step(extra, fc)

    def of_type(self, kind: str) -> list[Any]:
        return [m for _, m in self.sent if m.get_type() == kind]

    def setpoints(self) -> list[Any]:
        return self.of_type("SET_ATTITUDE_TARGET")

    def stream_requests(self) -> list[Any]:
        return [m for m in self.of_type("COMMAND_LONG") if m.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL]

    def mode_requests(self) -> list[Any]:
        return self.of_type("SET_MODE") + [m for m in self.of_type("COMMAND_LONG")
                                           if m.command == mavlink.MAV_CMD_DO_SET_MODE]

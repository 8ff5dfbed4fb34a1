"""The one import of pymavlink's generated code: the ardupilotmega dialect, MAVLink 2 (a superset of common).

One message is completed here: pymavlink's MISSION_CURRENT (2.4.50 and earlier) stops at ``mission_mode``, while
MAVLink's common.xml has three more extension fields, ``mission_id``, ``fence_id`` and ``rally_points_id`` (uint32,
an id of the plan on the vehicle, e.g. PX4's CRC32 of it; ArduPilot 4.5+ and PX4 fill them; 0: not supported). Without
them a MISSION_CURRENT carrying an id (18 payload bytes, more than the 6 pymavlink knows) is no valid frame to our
framer, and a mission re-uploaded with the same item count goes unnoticed. :func:`_complete_mission_current` adds
them to the class (same CRC extra: extensions do not enter it) unless pymavlink already has them.
"""

from __future__ import annotations

import struct
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink


def _complete_mission_current() -> None:
    cls: Any = mavlink.MAVLink_mission_current_message
    if "mission_id" in cls.fieldnames:
        return
    names = ["seq", "total", "mission_state", "mission_mode", "mission_id", "fence_id", "rally_points_id"]
    cls.fieldnames = list(names)
    cls.ordered_fieldnames = list(names)  # extensions keep their XML order on the wire
    cls.fieldtypes = ["uint16_t", "uint16_t", "uint8_t", "uint8_t", "uint32_t", "uint32_t", "uint32_t"]
    cls.native_format = bytearray(b"<HHBBIII")
    cls.orders = list(range(7))
    cls.lengths = [1] * 7
    cls.array_lengths = [0] * 7
    cls.unpacker = struct.Struct("<HHBBIII")

    def __init__(self: Any, seq: int, total: int = 0, mission_state: int = 0, mission_mode: int = 0,  # noqa: N807
                 mission_id: int = 0, fence_id: int = 0, rally_points_id: int = 0) -> None:
        mavlink.MAVLink_message.__init__(self, cls.id, cls.msgname)
        self._fieldnames = cls.fieldnames
        self._instance_field = cls.instance_field
        self._instance_offset = cls.instance_offset
        self.seq, self.total, self.mission_state, self.mission_mode = seq, total, mission_state, mission_mode
        self.mission_id, self.fence_id, self.rally_points_id = mission_id, fence_id, rally_points_id

    def pack(self: Any, mav: Any, force_mavlink1: bool = False) -> bytes:
        payload = cls.unpacker.pack(self.seq, self.total, self.mission_state, self.mission_mode, self.mission_id,
                                    self.fence_id, self.rally_points_id)
        return bytes(self._pack(mav, cls.crc_extra, payload, force_mavlink1=force_mavlink1))

    cls.__init__ = __init__
    cls.pack = pack


_complete_mission_current()

MAVLink = mavlink.MAVLink
MAVLinkMessage = mavlink.MAVLink_message


def new_codec(system_id: int, component_id: int) -> mavlink.MAVLink:
    """A parser/packer that never raises on bad input: bad bytes come back as BAD_DATA messages."""
    codec = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
    codec.robust_parsing = True
    return codec


def stamp_header(msg: mavlink.MAVLink_message, seq: int, system_id: int, component_id: int) -> None:
    """Give a message the header ``pack`` would (sequence, sender), without packing it: for messages handed over
    whole between the simulator and the daemon in one process (no bytes)."""
    msg._header = mavlink.MAVLink_header(msg._header.msgId, 0, 0, 0, seq, system_id, component_id)  # (not msg.id:
    # a field of some messages, RAW_IMU's instance)


__all__ = ["MAVLink", "MAVLinkMessage", "mavlink", "new_codec", "stamp_header"]

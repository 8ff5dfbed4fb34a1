"""The one import of pymavlink's generated code: the ardupilotmega dialect, MAVLink 2 (a superset of common)."""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink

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

"""The flight controller's side of the MAVLink mission protocol (https://mavlink.io/en/services/mission.html).

- upload: MISSION_COUNT -> the FC asks for each item (MISSION_REQUEST on ArduPlane, MISSION_REQUEST_INT on PX4)
  -> MISSION_ITEM_INT or MISSION_ITEM -> ... -> MISSION_ACK. A request unanswered for ``ITEM_TIMEOUT_S`` is sent
  again, at most ``MAX_RETRIES`` times, then the upload is cancelled (MISSION_ACK MAV_MISSION_OPERATION_CANCELLED)
  and the stored mission is left as it was; an item out of sequence gets the expected item asked again; a
  MISSION_ACK from the ground station in the middle of an upload cancels it;
- download: MISSION_REQUEST_LIST -> MISSION_COUNT -> MISSION_REQUEST(_INT) n -> MISSION_ITEM(_INT) n (an index out
  of range: MISSION_ACK MAV_MISSION_INVALID_SEQUENCE); the FC answers, the ground station drives;
- MISSION_CLEAR_ALL, MISSION_SET_CURRENT (and MAV_CMD_DO_SET_MISSION_CURRENT through the server);
- partial lists (MISSION_WRITE_PARTIAL_LIST, MISSION_REQUEST_PARTIAL_LIST) and the fence and rally types are
  refused with MISSION_ACK MAV_MISSION_UNSUPPORTED;
- MISSION_CURRENT carries ``mission_id``, a CRC32 of the stored mission's items (0 when there is none), as PX4
  fills it (its own CRC32 of the plan) and ArduPilot 4.5+ does: a ground station's upload that keeps the item count
  still changes it. Only the mission: ``fence_id`` and ``rally_points_id`` stay 0 (no fence or rally points here);
- ArduPlane's item 0 is home: it is always there, a download returns the home position in it, and an uploaded item 0
  is replaced by home (as AP_Mission does); its current item starts at 1. PX4's list holds the mission only.

A :class:`MissionProtocol` is pure: it is handed each message and the time, and returns what to send.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

import companion.mavlink.dialect  # noqa: F401 - MISSION_CURRENT with its mission_id
from companion.mavlink.mission_items import WireItem, item_from_message

MissionItem = WireItem  # one stored item, as MISSION_ITEM_INT carries it (the companion's type: one definition)
__all__ = ["MissionItem", "MissionProtocol", "item_from_message", "waypoint", "with_position"]

ITEM_TIMEOUT_S = 1.5  # the protocol's default item timeout
MAX_RETRIES = 5
MISSION = mavlink.MAV_MISSION_TYPE_MISSION


def waypoint(lat_deg: float, lon_deg: float, alt_m: float,
             frame: int = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT) -> MissionItem:
    return MissionItem(mavlink.MAV_CMD_NAV_WAYPOINT, frame, (0.0, 0.0, 0.0, 0.0), round(lat_deg * 1e7),
                       round(lon_deg * 1e7), alt_m)


@dataclass(slots=True)
class _Upload:
    count: int
    peer: tuple[int, int]
    items: list[MissionItem]
    last_request_s: float
    retries: int = 0


class MissionProtocol:
    """The stored mission and the transfers. ``home_in_list``: ArduPilot's item 0 is home.
    ``request_int``: the FC asks for items with MISSION_REQUEST_INT (PX4) rather than MISSION_REQUEST (ArduPlane)."""

    def __init__(self, *, home_in_list: bool, request_int: bool, home: MissionItem | None = None,
                 on_change: Callable[[], None] | None = None) -> None:
        self.home_in_list = home_in_list
        self.request_int = request_int
        self.home = home or MissionItem(mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_FRAME_GLOBAL)
        self._items: list[MissionItem] = []  # the mission proper, home excluded
        self.current = 0  # an index in the MAVLink list (ArduPlane: 0 is home, the mission starts at 1)
        self.upload: _Upload | None = None
        self.on_change = on_change
        self.uploads_done = 0
        self.uploads_cancelled = 0
        self.current_changed = False  # a MISSION_CURRENT is due now (set current, new mission)

    # -- the list as MAVLink numbers it -------------------------------------------------------------------------
    @property
    def items(self) -> list[MissionItem]:
        """The list as a ground station sees it (ArduPlane: home first)."""
        return [self.home, *self._items] if self.home_in_list else list(self._items)

    @property
    def mission_items(self) -> list[MissionItem]:
        """The items to fly (home excluded)."""
        return list(self._items)

    @property
    def offset(self) -> int:
        """The MAVLink index of the first item to fly."""
        return 1 if self.home_in_list else 0

    def _reset_current(self) -> None:
        self.current = self.offset if self._items else 0
        self.current_changed = True

    def load(self, items: list[MissionItem]) -> None:
        """A mission put in as a finished upload (scenario start), home excluded."""
        self._items = list(items)
        self._reset_current()
        if self.on_change:
            self.on_change()

    def set_home(self, home: MissionItem) -> None:
        self.home = home

    def set_current(self, seq: int) -> bool:
        if not self.offset <= seq < len(self.items):
            return False
        self.current = seq
        self.current_changed = True
        return True

    def advance(self) -> bool:
        """The current item reached; False at the end of the list (the current item stays the last)."""
        if self.current + 1 < len(self.items):
            self.current += 1
            self.current_changed = True
            return True
        return False

    # -- messages -----------------------------------------------------------------------------------------------
    def handle(self, msg: Any, t: float) -> list[Any]:
        kind = msg.get_type()
        peer = (msg.get_srcSystem(), msg.get_srcComponent())
        mission_type = getattr(msg, "mission_type", MISSION)
        if kind in ("MISSION_WRITE_PARTIAL_LIST", "MISSION_REQUEST_PARTIAL_LIST"):
            return [self._ack(peer, mavlink.MAV_MISSION_UNSUPPORTED, mission_type)]
        if kind in ("MISSION_COUNT", "MISSION_REQUEST_LIST", "MISSION_CLEAR_ALL") and mission_type != MISSION:
            return [self._ack(peer, mavlink.MAV_MISSION_UNSUPPORTED, mission_type)]
        if kind == "MISSION_COUNT":
            return self._count(peer, int(msg.count), t)
        if kind in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            return self._item(peer, msg, t)
        if kind == "MISSION_REQUEST_LIST":
            return [mavlink.MAVLink_mission_count_message(peer[0], peer[1], len(self.items), MISSION)]
        if kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            return self._send_item(peer, int(msg.seq), as_int=kind == "MISSION_REQUEST_INT")
        if kind == "MISSION_CLEAR_ALL":
            self.upload = None
            self.load([])
            return [self._ack(peer, mavlink.MAV_MISSION_ACCEPTED)]
        if kind == "MISSION_SET_CURRENT":
            self.set_current(int(msg.seq))  # answered by the MISSION_CURRENT it makes due (ArduPilot: a text if not)
            self.current_changed = True
            return []
        if kind == "MISSION_ACK" and self.upload is not None and self.upload.peer == peer:
            self.upload = None  # the ground station gave up
            self.uploads_cancelled += 1
        return []

    def _ack(self, peer: tuple[int, int], result: int, mission_type: int = MISSION) -> Any:
        return mavlink.MAVLink_mission_ack_message(peer[0], peer[1], result, mission_type)

    def _request(self, peer: tuple[int, int], seq: int) -> Any:
        if self.request_int:
            return mavlink.MAVLink_mission_request_int_message(peer[0], peer[1], seq, MISSION)
        return mavlink.MAVLink_mission_request_message(peer[0], peer[1], seq, MISSION)

    def _count(self, peer: tuple[int, int], count: int, t: float) -> list[Any]:
        if count == 0:
            self.upload = None
            self.load([])
            return [self._ack(peer, mavlink.MAV_MISSION_ACCEPTED)]
        if count > 65535 - 1:
            return [self._ack(peer, mavlink.MAV_MISSION_NO_SPACE)]
        self.upload = _Upload(count, peer, [], t)  # a new count restarts any upload in progress
        return [self._request(peer, 0)]

    def _item(self, peer: tuple[int, int], msg: Any, t: float) -> list[Any]:
        up = self.upload
        if up is None or up.peer != peer:
            return []  # not uploading (a late duplicate): ignored, as ArduPilot and PX4 do
        seq = int(msg.seq)
        expected = len(up.items)
        if seq != expected:
            up.last_request_s = t
            return [self._request(peer, expected)]  # out of sequence: ask again for the one expected
        up.items.append(item_from_message(msg))
        up.retries = 0
        up.last_request_s = t
        if len(up.items) < up.count:
            return [self._request(peer, len(up.items))]
        items = up.items[1:] if self.home_in_list else up.items  # ArduPlane: item 0 is home, replaced
        self.upload = None
        self.uploads_done += 1
        self.load(items)
        return [self._ack(peer, mavlink.MAV_MISSION_ACCEPTED)]

    def _send_item(self, peer: tuple[int, int], seq: int, *, as_int: bool) -> list[Any]:
        items = self.items
        if not 0 <= seq < len(items):
            return [self._ack(peer, mavlink.MAV_MISSION_INVALID_SEQUENCE)]
        it = items[seq]
        current = int(seq == self.current)
        if as_int:
            return [mavlink.MAVLink_mission_item_int_message(peer[0], peer[1], seq, it.frame, it.command, current,
                                                             it.autocontinue, *it.params, it.x, it.y, it.z, MISSION)]
        return [mavlink.MAVLink_mission_item_message(peer[0], peer[1], seq, it.frame, it.command, current,
                                                     it.autocontinue, *it.params, it.x / 1e7, it.y / 1e7, it.z,
                                                     MISSION)]

    def tick(self, t: float) -> list[Any]:
        """Timeouts: the last request again, or the upload cancelled after ``MAX_RETRIES``."""
        up = self.upload
        if up is None or t - up.last_request_s < ITEM_TIMEOUT_S:
            return []
        if up.retries >= MAX_RETRIES:
            self.upload = None
            self.uploads_cancelled += 1
            return [self._ack(up.peer, mavlink.MAV_MISSION_OPERATION_CANCELLED)]
        up.retries += 1
        up.last_request_s = t
        return [self._request(up.peer, len(up.items))]

    def current_message(self) -> Any:
        self.current_changed = False
        total = len(self.items)
        state = (mavlink.MISSION_STATE_NO_MISSION if not self._items else mavlink.MISSION_STATE_ACTIVE)
        return mavlink.MAVLink_mission_current_message(self.current, total, state, 0, self.mission_id())

    def mission_id(self) -> int:
        """A CRC32 of the mission's items (home excluded; 0: no mission)."""
        if not self._items:
            return 0
        crc = 0
        for it in self._items:
            crc = zlib.crc32(struct.pack("<HB4fiifB", it.command, it.frame, *it.params, it.x, it.y, it.z,
                                         it.autocontinue), crc)
        return crc or 1


def with_position(item: MissionItem, lat_deg: float, lon_deg: float, alt_m: float) -> MissionItem:
    return replace(item, x=round(lat_deg * 1e7), y=round(lon_deg * 1e7), z=alt_m)

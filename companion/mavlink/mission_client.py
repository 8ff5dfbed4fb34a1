"""The mission client: a link service that downloads the flight controller's mission and follows its current item.

Download (https://mavlink.io/en/services/mission.html): MISSION_REQUEST_LIST -> MISSION_COUNT -> MISSION_REQUEST_INT
for each item -> MISSION_ITEM_INT (ArduPlane answers MISSION_REQUEST_INT too; a MISSION_ITEM is accepted) ->
MISSION_ACK. A request unanswered for ``timeout_s`` is sent again, at most ``retries`` times; then the download is
abandoned and tried again from the list after ``retry_after_s``. It starts on every (re)connection and reboot
(:meth:`MissionClient.restart`) and again when the flight controller reports a changed mission: MISSION_CURRENT's
``total`` or ``mission_id`` moves (the id, in MAVLink 2's extension fields, is how a re-upload with the same
item count is noticed: ArduPilot and PX4 send the MISSION_ACK to the uploader only; an id that moves restarts a
download under way; a flight controller that sends no id (0 throughout) leaves the count only), it acknowledges
an upload or a clear by someone else (MISSION_ACK accepted, to a ground station), or it pushes a MISSION_COUNT to us.

Samples: each finished download becomes a :class:`~companion.types.MissionUpdate` (the mission, or None when it is
empty or refused: the reasons are in :attr:`MissionClient.errors`), emitted only when it differs from the last one;
MISSION_CURRENT becomes a :class:`~companion.types.MissionCurrent` when its ``seq`` changes. The service takes them
(:meth:`MissionClient.take`) after each message and runs them through the core.

Replay: what the client *receives* alone decides its samples (a MISSION_COUNT addressed to us starts assembling,
the item expected next is appended, the last one finishes; timeouts only decide what is *sent*), so the recorded
frames give the same samples again in a replay whatever the replay does with what it sends.

Home: ArduPilot's item 0 is home (``home_in_list``); PX4 has none, so home comes from HOME_POSITION (asked for with
MAV_CMD_REQUEST_MESSAGE on restart); a home arriving after the download converts the list again.

Current item: :meth:`MissionClient.set_current` (the core's ``StepResult.mission_seq``) sends MISSION_SET_CURRENT
until MISSION_CURRENT reports that item (every ``timeout_s``, at most ``retries`` times), so the flight controller,
falling back to AUTO, continues from the item the companion is flying.
"""

from __future__ import annotations

import enum
import logging
from collections.abc import Callable
from typing import Any

from companion.guidance.mission import Home, Mission
from companion.mavlink.dialect import mavlink
from companion.mavlink.mission_items import WireItem, from_wire_list, item_from_message
from companion.types import MissionCurrent, MissionUpdate, Sample

log = logging.getLogger(__name__)

MISSION = mavlink.MAV_MISSION_TYPE_MISSION
SOURCE = "flight controller"


class Phase(enum.Enum):
    IDLE = "idle"  # nothing to do (a mission is held, or none could be had)
    WANT_LIST = "want_list"  # MISSION_REQUEST_LIST due
    LISTING = "listing"  # waiting for MISSION_COUNT
    ITEMS = "items"  # waiting for the next MISSION_ITEM_INT


# read on every loop iteration: an enum member read from its class costs ~0.2 us in Python 3.11 (EnumType has a
# __getattr__), a module global a tenth of that
_WANT_LIST = Phase.WANT_LIST
_TRANSFERRING = (Phase.LISTING, Phase.ITEMS)  # a tuple: Enum.__hash__ is Python code
# the messages on_message reads (every other one is passed over at once)
_READ = frozenset(("MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_CURRENT", "MISSION_ACK",
                   "HOME_POSITION"))


class MissionClient:
    def __init__(self, send: Callable[[Any], None], *, system_id: int, component_id: int, home_in_list: bool,
                 timeout_s: float = 1.5, retries: int = 5, retry_after_s: float = 10.0) -> None:
        self._send = send
        self._ours = (system_id, component_id)
        self.home_in_list = home_in_list
        self.timeout_s = timeout_s
        self.retries = retries
        self.retry_after_s = retry_after_s
        self.target: tuple[int, int] | None = None
        self.phase = Phase.IDLE
        self._pending: list[MissionUpdate | MissionCurrent] = []
        self._count: int | None = None  # the list being assembled (receive side)
        self._items: list[WireItem] = []
        self._wire: list[WireItem] | None = None  # the last list downloaded in full
        self.home: Home | None = None  # from HOME_POSITION (PX4)
        self.mission: Mission | None = None
        self.errors: tuple[str, ...] = ()
        self.ignored: tuple[str, ...] = ()
        self._emitted = False
        self.fc_current: int | None = None
        self._fc_total: int | None = None
        self._fc_mission_id: int | None = None
        self._last_send_s = 0.0
        self._tries = 0
        self._next_list_s = 0.0
        self._want_current: int | None = None
        self._current_tries = 0
        self._current_sent_s = 0.0
        self.downloads = 0
        self.download_s: float | None = None  # how long the last download took (list request to last item)
        self._started_s: float | None = None
        self.timeouts = 0
        self.abandoned = 0
        self.set_current_sent = 0

    # -- the link-service protocol ------------------------------------------------------------------------------
    def restart(self, target: tuple[int, int], wall_s: float) -> None:
        self.target = target
        self._count, self._items = None, []
        self.fc_current = self._fc_total = self._fc_mission_id = None
        self._want_current = None
        self._want_list(wall_s)
        if not self.home_in_list:
            self._send(mavlink.MAVLink_command_long_message(
                target[0], target[1], mavlink.MAV_CMD_REQUEST_MESSAGE, 0,
                float(mavlink.MAVLINK_MSG_ID_HOME_POSITION), 0, 0, 0, 0, 0, 0))

    def on_message(self, msg: Any, wall_s: float) -> None:
        kind = msg.get_type()
        if kind not in _READ:
            return
        if self.target is None or (msg.get_srcSystem(), msg.get_srcComponent()) != self.target:
            return
        if kind == "MISSION_COUNT":
            if getattr(msg, "mission_type", MISSION) == MISSION and self._to_us(msg):
                self._begin(int(msg.count), wall_s)
        elif kind in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            if getattr(msg, "mission_type", MISSION) == MISSION and self._to_us(msg):
                self._item(msg, wall_s)
        elif kind == "MISSION_CURRENT":
            self._current(msg, wall_s)
        elif kind == "MISSION_ACK":
            if (getattr(msg, "mission_type", MISSION) == MISSION and msg.type == mavlink.MAV_MISSION_ACCEPTED
                    and not self._to_us(msg)):
                log.info("the flight controller accepted a mission from %d/%d: downloading it",
                         msg.target_system, msg.target_component)
                self._want_list(wall_s)
            elif self._to_us(msg) and msg.type != mavlink.MAV_MISSION_ACCEPTED:
                self._count, self._items = None, []  # the flight controller ended the transfer
                if self.phase in (Phase.LISTING, Phase.ITEMS):
                    log.warning("mission download refused by the flight controller (MISSION_ACK %d)", msg.type)
                    self._abandon(wall_s)
        elif kind == "HOME_POSITION":
            home = Home(msg.latitude / 1e7, msg.longitude / 1e7, msg.altitude / 1000.0)
            if home != self.home:
                self.home = home
                if not self.home_in_list and self._wire is not None:
                    self._convert()

    def tick(self, fc_time_us: int, wall_s: float) -> None:
        target = self.target
        if target is None:
            return
        phase = self.phase
        if phase is _WANT_LIST and wall_s >= self._next_list_s:
            self._request_list(wall_s)
        elif phase in _TRANSFERRING and wall_s - self._last_send_s >= self.timeout_s:
            self.timeouts += 1
            if self._tries >= self.retries:
                log.warning("mission download: no answer after %d tries; trying again in %.0f s",
                            self._tries, self.retry_after_s)
                self._abandon(wall_s)
            elif self.phase is Phase.LISTING:
                self._request_list(wall_s)
            else:
                self._request_item(wall_s)
        want = self._want_current
        if want is not None and want != self.fc_current and wall_s - self._current_sent_s >= self.timeout_s:
            if self._current_tries >= self.retries:
                log.warning("the flight controller did not move its current item to %d", want)
                self._want_current = None
                return
            self._current_tries += 1
            self._current_sent_s = wall_s
            self.set_current_sent += 1
            self._send(mavlink.MAVLink_mission_set_current_message(target[0], target[1], want))

    def summary(self) -> dict[str, Any]:
        return {
            "phase": self.phase.value,
            "downloads": self.downloads,
            "last_download_s": self.download_s,
            "items": None if self.mission is None else len(self.mission.items),
            "errors": list(self.errors),
            "ignored": list(self.ignored),
            "fc_current": self.fc_current,
            "timeouts": self.timeouts,
            "abandoned": self.abandoned,
            "set_current_sent": self.set_current_sent,
        }

    # -- for the service ----------------------------------------------------------------------------------------
    @property
    def pending(self) -> bool:
        """Samples wait for :meth:`take`."""
        return bool(self._pending)

    def take(self, fc_time_us: int) -> list[Sample]:
        """The samples due since the last call, stamped with the flight controller's newest time."""
        if not self._pending:
            return []
        out: list[Sample] = []
        for s in self._pending:
            if isinstance(s, MissionUpdate):
                out.append(MissionUpdate(fc_time_us, s.mission))
            else:
                out.append(MissionCurrent(fc_time_us, s.seq))
        self._pending.clear()
        return out

    def set_current(self, seq: int) -> None:
        """Guidance flies item ``seq``: have the flight controller make it current."""
        if seq != self._want_current:
            self._want_current = seq
            self._current_tries = 0
            self._current_sent_s = -1e9

    # -- receive side (decides the samples) ---------------------------------------------------------------------
    def _to_us(self, msg: Any) -> bool:
        ts = int(getattr(msg, "target_system", 0))
        tc = int(getattr(msg, "target_component", 0))
        return ts in (0, self._ours[0]) and tc in (0, self._ours[1])

    def _begin(self, count: int, wall_s: float) -> None:
        self._count, self._items = count, []
        if self._started_s is None:
            self._started_s = wall_s
        if count == 0:
            self._finish(wall_s)
            return
        self.phase = Phase.ITEMS
        self._tries = 0
        self._request_item(wall_s)

    def _item(self, msg: Any, wall_s: float) -> None:
        if self._count is None or int(msg.seq) != len(self._items):
            return  # not downloading, or not the one expected (a duplicate, out of order): asked for again
        self._items.append(item_from_message(msg))
        self._tries = 0
        if len(self._items) < self._count:
            if self.phase is Phase.ITEMS:
                self._request_item(wall_s)
            return
        self._finish(wall_s)

    def _finish(self, wall_s: float) -> None:
        self._wire = list(self._items)
        self._count, self._items = None, []
        self.downloads += 1
        if self._started_s is not None:
            self.download_s = wall_s - self._started_s
        self._started_s = None
        if self.phase in (Phase.LISTING, Phase.ITEMS) and self.target is not None:
            self._send(mavlink.MAVLink_mission_ack_message(self.target[0], self.target[1],
                                                           mavlink.MAV_MISSION_ACCEPTED, MISSION))
        self.phase = Phase.IDLE
        self._fc_total = len(self._wire)
        self._convert()

    def _convert(self) -> None:
        assert self._wire is not None
        conv = from_wire_list(self._wire, home_in_list=self.home_in_list, home=self.home, source=SOURCE)
        self.errors, self.ignored = conv.errors, conv.ignored
        if conv.errors and not (len(conv.errors) == 1 and conv.errors[0].startswith("empty mission")):
            log.warning("mission from the flight controller refused: %s", "; ".join(conv.errors))
        for text in conv.ignored:
            log.warning("mission from the flight controller: %s", text)
        if conv.mission != self.mission or not self._emitted:
            self._emitted = True
            self.mission = conv.mission
            n = 0 if conv.mission is None else len(conv.mission.items)
            log.info("mission from the flight controller: %d navigation items", n)
            self._pending.append(MissionUpdate(0, conv.mission))

    def _current(self, msg: Any, wall_s: float) -> None:
        seq = int(msg.seq)
        if seq != self.fc_current:
            self.fc_current = seq
            self._pending.append(MissionCurrent(0, seq))
        total = int(getattr(msg, "total", 0) or 0)
        mission_id = int(getattr(msg, "mission_id", 0) or 0)
        count_moved = self._fc_total is not None and total and total != self._fc_total
        id_moved = self._fc_mission_id is not None and mission_id != self._fc_mission_id
        self._fc_mission_id = mission_id
        if id_moved or (count_moved and self.phase is Phase.IDLE):
            # a new id: another plan, whatever its count and whatever we are doing (a download under way may be
            # fetching the list being replaced: it starts again)
            log.info("the flight controller reports a changed mission (%d items, id %d): downloading it",
                     total, mission_id)
            self._fc_total = total
            self._want_list(wall_s)

    # -- send side ----------------------------------------------------------------------------------------------
    def _want_list(self, wall_s: float) -> None:
        self.phase = Phase.WANT_LIST
        self._next_list_s = wall_s
        self._tries = 0

    def _request_list(self, wall_s: float) -> None:
        assert self.target is not None
        if self.phase is not Phase.LISTING:
            self._started_s = wall_s
        self.phase = Phase.LISTING
        self._tries += 1
        self._last_send_s = wall_s
        self._send(mavlink.MAVLink_mission_request_list_message(self.target[0], self.target[1], MISSION))

    def _request_item(self, wall_s: float) -> None:
        if self.target is None:
            return
        self._tries += 1
        self._last_send_s = wall_s
        self._send(mavlink.MAVLink_mission_request_int_message(self.target[0], self.target[1], len(self._items),
                                                               MISSION))

    def _abandon(self, wall_s: float) -> None:
        self.abandoned += 1  # what is being assembled stays: a late item is still taken (as in a replay)
        self._started_s = None
        self.phase = Phase.WANT_LIST
        self._next_list_s = wall_s + self.retry_after_s
        self._tries = 0

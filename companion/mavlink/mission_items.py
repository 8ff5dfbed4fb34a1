"""Mission items as MAVLink numbers them, and their conversion to a :class:`~companion.guidance.mission.Mission`.

A :class:`WireItem` is one MISSION_ITEM_INT as it travels (command and frame numbers, params 1-4, lat/lon in degE7
for global frames, z in metres). Its sources: the mission protocol (:mod:`companion.mavlink.mission_client`), a
QGroundControl ``.plan`` file (:func:`parse_plan`: JSON, SimpleItems only) and the ``QGC WPL 110`` text format
(:func:`parse_wpl`: MAVProxy, Mission Planner, QGC's export). Both files carry home as their first entry
(``plannedHomePosition`` / line 0), which is returned apart as the file's planned home. Pure: texts in, items out
(the CLI and the SITL read the files).

:func:`to_mission` keeps the navigation items (waypoint, the three loiters, return to launch), lists the
non-navigation ones (``DO_*``, ``CONDITION_*``) as ignored, and refuses what it cannot fly (other navigation commands,
terrain frames, a position at 0/0) with errors that name the item and the field.

``MAV_CMD_DO_CHANGE_SPEED`` (178) is the one non-navigation item flown: param1 the speed type, param2 the speed
(m/s). Type 0 (airspeed; ArduPlane's 0 too) sets the airspeed of every navigation item after it
(``MissionItem.airspeed_mps``) until the next change: it applies from the leg to the next navigation item on, as PX4
executes items in order; param2 -1 is no change, -2 back to the configured airspeed (MAVLink), other values <= 0 no
change (listed). Ground speed (1), climb (2) and descent (3) speeds are not flown (the follower flies airspeed with
TECS): listed as ignored, the airspeed stays; so are a throttle (param3 > 0: TECS sets the throttle) and a change
after the last navigation item (no leg flies it). Whether the airspeed is within the aircraft's limits is
:func:`companion.guidance.mission_check.problems`' question (it knows the configuration).
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

from companion.errors import ConfigError
from companion.guidance.mission import AltFrame, Home, Mission, MissionCommand, MissionItem
from companion.mavlink.dialect import mavlink

NAV_COMMANDS: dict[int, MissionCommand] = {
    mavlink.MAV_CMD_NAV_WAYPOINT: MissionCommand.WAYPOINT,
    mavlink.MAV_CMD_NAV_LOITER_UNLIM: MissionCommand.LOITER_UNLIMITED,
    mavlink.MAV_CMD_NAV_LOITER_TURNS: MissionCommand.LOITER_TURNS,
    mavlink.MAV_CMD_NAV_LOITER_TIME: MissionCommand.LOITER_TIME,
    mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH: MissionCommand.RETURN_TO_LAUNCH,
}
NAV_LAST = 95  # MAV_CMD_NAV_LAST: commands 16..95 are navigation commands
CHANGE_SPEED = mavlink.MAV_CMD_DO_CHANGE_SPEED  # 178
SPEED_NO_CHANGE, SPEED_DEFAULT = -1.0, -2.0  # param2's special values
FRAMES: dict[int, AltFrame] = {
    mavlink.MAV_FRAME_GLOBAL: AltFrame.AMSL,
    mavlink.MAV_FRAME_GLOBAL_INT: AltFrame.AMSL,
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT: AltFrame.RELATIVE_HOME,
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: AltFrame.RELATIVE_HOME,
}


@dataclass(frozen=True, slots=True)
class WireItem:
    """One mission item as MISSION_ITEM_INT carries it (lat/lon in degE7 for global frames)."""

    command: int
    frame: int = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT
    params: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    x: int = 0
    y: int = 0
    z: float = 0.0
    autocontinue: int = 1

    @property
    def lat_deg(self) -> float:
        return self.x / 1e7

    @property
    def lon_deg(self) -> float:
        return self.y / 1e7


@dataclass(frozen=True, slots=True)
class MissionFile:
    """What a mission file holds: its items (home excluded) and the home it was planned from, if it says."""

    items: tuple[WireItem, ...]
    planned_home: Home | None


@dataclass(frozen=True, slots=True)
class Conversion:
    """A mission made of wire items: the mission (None when an error forbids flying it), the ignored items (in
    words, one per item) and the errors (in words, naming the item and the field)."""

    mission: Mission | None
    ignored: tuple[str, ...]
    errors: tuple[str, ...]


def item_from_message(msg: Any) -> WireItem:
    """A MISSION_ITEM_INT or MISSION_ITEM as a wire item (MISSION_ITEM's float degrees made degE7)."""
    if msg.get_type() == "MISSION_ITEM":
        x, y = round(msg.x * 1e7), round(msg.y * 1e7)
    else:
        x, y = int(msg.x), int(msg.y)
    p = (float(msg.param1), float(msg.param2), float(msg.param3), float(msg.param4))
    return WireItem(int(msg.command), int(msg.frame), p, x, y, float(msg.z), int(msg.autocontinue))


def home_from_item(item: WireItem) -> Home:
    """ArduPilot's item 0 (and a file's home entry): its altitude is above mean sea level."""
    return Home(item.lat_deg, item.lon_deg, item.z)


# -- files ------------------------------------------------------------------------------------------------------
def _item(where: str, command: int, frame: int, params: list[float | None], autocontinue: bool) -> WireItem:
    if len(params) != 7:
        raise ConfigError(f"{where}: expected 7 params, got {len(params)}")
    p = [0.0 if v is None or (isinstance(v, float) and math.isnan(v)) else float(v) for v in params]
    return WireItem(int(command), int(frame), (p[0], p[1], p[2], p[3]), round(p[4] * 1e7), round(p[5] * 1e7),
                    p[6], int(autocontinue))


def parse_plan(text: str, where: str) -> MissionFile:
    """A QGroundControl ``.plan`` (JSON): its SimpleItems; a ComplexItem (survey, corridor scan ...) is refused."""
    try:
        data = json.loads(text)
        items = data["mission"]["items"]
        if not isinstance(items, list):
            raise TypeError("mission.items is not a list")
    except (json.JSONDecodeError, KeyError, TypeError) as exc:
        raise ConfigError(f"{where}: not a QGC .plan file ({exc})") from exc
    out = []
    for k, it in enumerate(items):
        if not isinstance(it, dict) or it.get("type") != "SimpleItem":
            kind = it.get("complexItemType", it.get("type")) if isinstance(it, dict) else type(it).__name__
            raise ConfigError(f"{where}: mission item {k} is a {kind!r} (a ComplexItem): only SimpleItems are "
                              "flown; convert it to waypoints in QGroundControl first")
        try:
            out.append(_item(f"{where}: item {k}", it["command"], it["frame"], it["params"],
                             it.get("autoContinue", True)))
        except (KeyError, TypeError, ValueError) as exc:
            raise ConfigError(f"{where}: mission item {k}: {exc}") from exc
    home = None
    planned = data["mission"].get("plannedHomePosition")
    if isinstance(planned, list) and len(planned) == 3 and all(isinstance(v, (int, float)) for v in planned):
        home = Home(float(planned[0]), float(planned[1]), float(planned[2]))
    return MissionFile(tuple(out), home)


def parse_wpl(text: str, where: str) -> MissionFile:
    """A ``QGC WPL 110`` text: line 0 is home, the rest the mission (``where:LINE`` in errors)."""
    lines = [ln for ln in text.splitlines() if ln.strip()]
    if not lines or not lines[0].startswith("QGC WPL 110"):
        raise ConfigError(f"{where}: not a QGC WPL 110 file (its first line must be 'QGC WPL 110')")
    out = []
    home = None
    for n, line in enumerate(lines[1:], start=2):
        f = line.split()
        if len(f) != 12:
            raise ConfigError(f"{where}:{n}: expected 12 fields, got {len(f)}")
        try:
            seq, frame, command = int(f[0]), int(f[2]), int(f[3])
            item = _item(f"{where}:{n}", command, frame, [float(v) for v in f[4:11]], bool(int(f[11])))
        except ValueError as exc:
            raise ConfigError(f"{where}:{n}: {exc}") from exc
        if seq != n - 2:
            raise ConfigError(f"{where}:{n}: sequence number {seq}, expected {n - 2}")
        if seq == 0:
            home = home_from_item(item) if (item.x or item.y) else None
        else:
            out.append(item)
    return MissionFile(tuple(out), home)


def parse_mission_text(text: str, where: str) -> MissionFile:
    """A ``QGC WPL`` text or a ``.plan``, told apart by the first line."""
    if text.lstrip().startswith("QGC WPL"):
        return parse_wpl(text, where)
    return parse_plan(text, where)


# -- conversion -------------------------------------------------------------------------------------------------
def _command_name(command: int) -> str:
    entry = mavlink.enums["MAV_CMD"].get(command)
    return entry.name if entry is not None else f"command {command}"


def _frame_name(frame: int) -> str:
    entry = mavlink.enums["MAV_FRAME"].get(frame)
    return entry.name if entry is not None else f"frame {frame}"


def to_mission(items: Iterable[tuple[int, WireItem]], home: Home | None, source: str) -> Conversion:
    """Wire items with their sequence numbers (home excluded) -> the mission to fly, the ignored items, errors."""
    out: list[MissionItem] = []
    ignored: list[str] = []
    errors: list[str] = []
    airspeed: float | None = None  # set by DO_CHANGE_SPEED; None: the configured airspeed
    airspeed_from: int | None = None
    unflown: str | None = None  # the last speed change, while no navigation item has followed it
    for seq, it in items:
        name = _command_name(it.command)
        what = f"item {seq} ({name})"
        command = NAV_COMMANDS.get(it.command)
        if it.command == CHANGE_SPEED:
            change, note = _speed_change(it)
            if note is not None:
                ignored.append(f"{what}: {note}")
            elif change is not None and not math.isfinite(change):
                errors.append(f"{what}: param2 (speed): {it.params[1]:g}, not finite")
            elif change == SPEED_DEFAULT:
                airspeed, airspeed_from, unflown = None, seq, what
            elif change is not None:
                airspeed, airspeed_from, unflown = change, seq, what
            if it.params[2] > 0:  # -1 (and 0 for ArduPlane): no change
                ignored.append(f"{what}: param3 (throttle) {it.params[2]:g} %: not flown (TECS sets the throttle)")
            continue
        unflown = None  # a navigation item: the speed change so far is flown
        if command is None:
            if 16 <= it.command <= NAV_LAST:
                errors.append(f"{what}: command: navigation command not supported (flown: "
                              f"{', '.join(_command_name(c) for c in NAV_COMMANDS)})")
            elif it.command in mavlink.enums["MAV_CMD"]:
                ignored.append(f"{what}: not a navigation command, ignored")
            else:
                errors.append(f"{what}: command: unknown command {it.command}")
            continue
        if not all(math.isfinite(v) for v in (*it.params, it.z)):
            errors.append(f"{what}: params: not finite ({', '.join(f'{v:g}' for v in (*it.params, it.z))})")
            continue
        if command is MissionCommand.RETURN_TO_LAUNCH:
            out.append(MissionItem(seq, command, 0.0, 0.0, 0.0, AltFrame.RELATIVE_HOME, airspeed_mps=airspeed,
                                   airspeed_from_seq=airspeed_from))
            continue
        frame = FRAMES.get(it.frame)
        if frame is None:
            errors.append(f"{what}: frame: {_frame_name(it.frame)} not supported (AMSL or relative to home only)")
            continue
        if it.x == 0 and it.y == 0:
            errors.append(f"{what}: lat/lon: 0/0 (no position)")
            continue
        if not (-90.0 <= it.lat_deg <= 90.0 and -180.0 <= it.lon_deg <= 180.0):
            errors.append(f"{what}: lat/lon: {it.lat_deg:.7f}/{it.lon_deg:.7f} out of range")
            continue
        p1, p2, p3, _ = it.params
        acceptance = p2 if command is MissionCommand.WAYPOINT and p2 > 0 else None
        radius = abs(p3) if command is not MissionCommand.WAYPOINT and p3 != 0 else None
        turns = p1 if command is MissionCommand.LOITER_TURNS else None
        time_s = p1 if command is MissionCommand.LOITER_TIME else None
        if turns is not None and turns <= 0:
            errors.append(f"{what}: param1 (turns): {turns:g}, expected > 0")
            continue
        if time_s is not None and time_s < 0:
            errors.append(f"{what}: param1 (time): {time_s:g} s, expected >= 0")
            continue
        out.append(MissionItem(seq, command, it.lat_deg, it.lon_deg, it.z, frame, acceptance_radius_m=acceptance,
                               loiter_radius_m=radius, clockwise=p3 >= 0, loiter_turns=turns, loiter_time_s=time_s,
                               airspeed_mps=airspeed, airspeed_from_seq=airspeed_from))
    if unflown is not None and out:
        ignored.append(f"{unflown}: after the last navigation item: no leg is flown at this speed")
    if not errors and not out:
        errors.append("empty mission: no navigation item")
    if not errors and home is None:
        relative = [str(i.seq) for i in out
                    if i.alt_frame is AltFrame.RELATIVE_HOME and i.command is not MissionCommand.RETURN_TO_LAUNCH]
        if relative:
            errors.append(f"items {', '.join(relative)}: altitude relative to home, and no home is known")
    mission = None if errors else Mission(tuple(out), home, source)
    return Conversion(mission, tuple(ignored), tuple(errors))


def _speed_change(it: WireItem) -> tuple[float | None, str | None]:
    """A DO_CHANGE_SPEED's new airspeed (m/s; ``SPEED_DEFAULT``: back to the configured one; None: no change), or
    why it is not flown."""
    kind, speed = it.params[0], it.params[1]
    if kind != mavlink.SPEED_TYPE_AIRSPEED:
        entry = mavlink.enums["SPEED_TYPE"].get(int(kind)) if float(kind).is_integer() else None
        what = entry.name if entry is not None else f"speed type {kind:g}"
        return None, f"param1 {what}: not flown (the companion flies airspeed), the airspeed stays"
    if speed == SPEED_DEFAULT or speed > 0 or not math.isfinite(speed):
        return speed, None
    if speed == SPEED_NO_CHANGE:
        return None, None
    return None, f"param2 (speed) {speed:g}: no change"


def from_wire_list(items: list[WireItem], *, home_in_list: bool, home: Home | None, source: str) -> Conversion:
    """A downloaded list: ArduPilot's item 0 is home (its position is home when set); PX4's list is the mission only,
    and ``home`` comes from HOME_POSITION if known."""
    if home_in_list and items:
        if items[0].x or items[0].y:
            home = home_from_item(items[0])
        return to_mission(enumerate(items[1:], start=1), home, source)
    return to_mission(enumerate(items), home, source)

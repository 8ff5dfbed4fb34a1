"""Missions as the guidance flies them: typed items in SI units, whatever their source.

A :class:`Mission` is what the mission client downloads from the flight controller, or what a QGroundControl
``.plan`` or ``QGC WPL 110`` file holds, once parsed and validated; guidance flies it item by item. Pure data.

Altitudes keep their frame (:class:`AltFrame`): AMSL, or relative to home (the mission's ``home``; ArduPilot's item 0).
Loiter direction: ``clockwise`` seen from above (MAVLink: a positive radius is clockwise).
Airspeed: a ``DO_CHANGE_SPEED`` item is not an item of its own here: each navigation item after it carries its
airspeed (``airspeed_mps``; None: the configured one) until another changes it.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass


class MissionCommand(enum.Enum):
    WAYPOINT = "waypoint"  # MAV_CMD_NAV_WAYPOINT (16)
    LOITER_UNLIMITED = "loiter_unlimited"  # MAV_CMD_NAV_LOITER_UNLIM (17)
    LOITER_TURNS = "loiter_turns"  # MAV_CMD_NAV_LOITER_TURNS (18)
    LOITER_TIME = "loiter_time"  # MAV_CMD_NAV_LOITER_TIME (19)
    RETURN_TO_LAUNCH = "return_to_launch"  # MAV_CMD_NAV_RETURN_TO_LAUNCH (20)


class AltFrame(enum.Enum):
    AMSL = "amsl"  # MAV_FRAME_GLOBAL(_INT)
    RELATIVE_HOME = "relative_home"  # MAV_FRAME_GLOBAL_RELATIVE_ALT(_INT)


@dataclass(frozen=True, slots=True)
class Home:
    lat_deg: float
    lon_deg: float
    alt_msl_m: float


@dataclass(frozen=True, slots=True)
class MissionItem:
    """One navigation item. ``seq`` is the flight controller's sequence number (what MISSION_CURRENT reports).

    Return to launch has no position of its own (lat/lon/alt 0): it flies to home and loiters there.
    """

    seq: int
    command: MissionCommand
    lat_deg: float
    lon_deg: float
    alt_m: float
    alt_frame: AltFrame
    acceptance_radius_m: float | None = None  # None: the guidance's default
    loiter_radius_m: float | None = None  # None: the guidance's default
    clockwise: bool = True
    loiter_turns: float | None = None  # LOITER_TURNS
    loiter_time_s: float | None = None  # LOITER_TIME
    airspeed_mps: float | None = None  # flying to this item, set by a DO_CHANGE_SPEED before it (None: the default)
    airspeed_from_seq: int | None = None  # the DO_CHANGE_SPEED item that set it

    def alt_msl_m(self, home: Home | None) -> float:
        """The item's altitude above mean sea level (relative altitudes need a home)."""
        if self.alt_frame is AltFrame.AMSL:
            return self.alt_m
        if home is None:
            raise ValueError(f"mission item {self.seq}: altitude relative to home, and no home is known")
        return home.alt_msl_m + self.alt_m


@dataclass(frozen=True, slots=True)
class Mission:
    """The navigation items in flight order, the home they are relative to, and where the source came from.

    ``items`` excludes ArduPilot's item 0 (home goes into ``home``); the ``seq`` of each item is kept as the flight
    controller numbers it. ``source`` is for messages ("flight controller", a file name).
    """

    items: tuple[MissionItem, ...]
    home: Home | None
    source: str

    def index_of(self, seq: int) -> int | None:
        """Position in ``items`` of the item the flight controller calls ``seq`` (None: not a navigation item)."""
        for i, item in enumerate(self.items):
            if item.seq == seq:
                return i
        return None

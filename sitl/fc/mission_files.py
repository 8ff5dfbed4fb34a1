"""Missions from files, as a ground station would upload them: QGroundControl's ``.plan`` (JSON; its SimpleItems)
and the ``QGC WPL 110`` text format (MAVProxy, Mission Planner, QGC's export). The parsers are the companion's
(:mod:`companion.mavlink.mission_items`); here only the file is read. Both carry home as their first entry
(``plannedHomePosition`` / line 0), which is not part of the mission: the flight controller's home is its own.
"""

from __future__ import annotations

from pathlib import Path

from companion.errors import ConfigError
from companion.mavlink.mission_items import parse_mission_text, parse_plan, parse_wpl
from sitl.fc.mission import MissionItem


def read_plan(text: str, where: str) -> list[MissionItem]:
    return list(parse_plan(text, where).items)


def read_wpl(text: str, where: str) -> list[MissionItem]:
    return list(parse_wpl(text, where).items)


def read_mission_file(path: Path) -> list[MissionItem]:
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read the mission: {exc.strerror}") from exc
    return list(parse_mission_text(text, str(path)).items)

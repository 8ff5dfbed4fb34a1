"""Missions from files, as a ground station would upload them: QGroundControl's ``.plan`` (JSON; its SimpleItems)
and the ``QGC WPL 110`` text format (MAVProxy, Mission Planner, QGC's export). Both carry home as their first entry
(``plannedHomePosition`` / line 0), which is not part of the mission: the flight controller's home is its own.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from companion.errors import ConfigError
from sitl.fc.mission import MissionItem


def _item(where: str, command: int, frame: int, params: list[float | None], autocontinue: bool) -> MissionItem:
    if len(params) != 7:
        raise ConfigError(f"{where}: expected 7 params, got {len(params)}")
    p = [0.0 if v is None or (isinstance(v, float) and math.isnan(v)) else float(v) for v in params]
    return MissionItem(int(command), int(frame), (p[0], p[1], p[2], p[3]), round(p[4] * 1e7), round(p[5] * 1e7),
                       p[6], int(autocontinue))


def read_plan(text: str, where: str) -> list[MissionItem]:
    try:
        data = json.loads(text)
        items = data["mission"]["items"]
    except (json.JSONDecodeError, KeyError, TypeError) as exc:
        raise ConfigError(f"{where}: not a QGC .plan file ({exc})") from exc
    out = []
    for k, it in enumerate(items):
        if it.get("type") != "SimpleItem":
            raise ConfigError(f"{where}: mission item {k} is a {it.get('type')!r}; only SimpleItems are flown")
        try:
            out.append(_item(f"{where}: item {k}", it["command"], it["frame"], it["params"],
                             it.get("autoContinue", True)))
        except (KeyError, TypeError, ValueError) as exc:
            raise ConfigError(f"{where}: mission item {k}: {exc}") from exc
    return out


def read_wpl(text: str, where: str) -> list[MissionItem]:
    lines = [ln for ln in text.splitlines() if ln.strip()]
    if not lines or not lines[0].startswith("QGC WPL 110"):
        raise ConfigError(f"{where}: not a QGC WPL 110 file (its first line must be 'QGC WPL 110')")
    out = []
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
        if seq > 0:  # line 0 is home
            out.append(item)
    return out


def read_mission_file(path: Path) -> list[MissionItem]:
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read the mission: {exc.strerror}") from exc
    if text.lstrip().startswith("QGC WPL"):
        return read_wpl(text, str(path))
    return read_plan(text, str(path))

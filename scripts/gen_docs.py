#!/usr/bin/env python3
"""Regenerate the key tables in docs/configuration.md and docs/scenarios.md from the parameter declarations."""

from __future__ import annotations

import sys
from pathlib import Path

from companion.config import SECTIONS as DAEMON_SECTIONS
from companion.params import document
from sitl.plant.point_mass import Airframe
from sitl.scenario import SECTIONS as SCENARIO_SECTIONS
from sitl.scenario import SensorsSection

DOCS = Path(__file__).resolve().parents[1] / "docs"
BEGIN, END = "<!-- generated: begin -->", "<!-- generated: end -->"


def daemon_tables() -> str:
    return "\n".join(document(cls, name) for name, cls in DAEMON_SECTIONS.items())


def scenario_tables() -> str:
    parts = [document(cls, name) for name, cls in SCENARIO_SECTIONS.items() if cls is not SensorsSection]
    parts += [document(type(getattr(SensorsSection(), s)), f"sensors.{s}") for s in ("gps", "imu", "airspeed", "baro")]
    parts.append(document(Airframe, "airframe] (in sitl/aircraft/MODEL.toml) [airframe"))
    return "\n".join(parts)


def splice(path: Path, tables: str) -> str:
    text = path.read_text(encoding="utf-8")
    head, _, rest = text.partition(BEGIN)
    _, _, tail = rest.partition(END)
    return f"{head}{BEGIN}\n{tables}{END}{tail}"


if __name__ == "__main__":
    check = "--check" in sys.argv
    stale = []
    for name, tables in (("configuration.md", daemon_tables()), ("scenarios.md", scenario_tables())):
        path = DOCS / name
        new = splice(path, tables)
        if new != path.read_text(encoding="utf-8"):
            stale.append(name)
            if not check:
                path.write_text(new, encoding="utf-8")
    if check and stale:
        sys.exit(f"stale docs: {', '.join(stale)}; run scripts/gen_docs.py")

"""``companion mission check FILE``: a mission file's legs and problems, before anyone flies it.

Reads a QGroundControl ``.plan`` or a ``QGC WPL 110`` file (the parsers are pure:
:mod:`companion.mavlink.mission_items`), converts it to the mission guidance would fly, prints each leg (from, to,
distance, course, altitude change, the mission's airspeed), the ignored items and every problem (airspeed changes
checked against ``[guidance] airspeed_min_mps`` / ``airspeed_max_mps``). Exit 0: flyable; 1: problems; 2: bad input
(a file that cannot be read or parsed, a bad option).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

from companion.errors import ConfigError


def add_mission_commands(sub: Any) -> None:
    mission = sub.add_parser("mission", help="work with mission files")
    mission_sub = mission.add_subparsers(dest="mission_command", required=True)
    check = mission_sub.add_parser("check", help="print a mission file's legs and problems (exit 0, 1 or 2)")
    check.add_argument("file", help="a QGroundControl .plan or a QGC WPL 110 file")
    check.add_argument("--config", help="the daemon's TOML configuration (floor, airspeed and bank from it)")
    check.add_argument("--airspeed", type=float, help="m/s, for the turn radius (default: [hold] airspeed_mps)")
    check.add_argument("--max-bank", type=float, help="deg, for the turn radius (default: [hold] max_bank_deg)")
    check.add_argument("--floor", type=float, help="m above home (default: [control] mission_floor_m)")
    check.set_defaults(func=_check)


def check_text(text: str, where: str, *, airspeed_mps: float, max_bank_rad: float, floor_m: float | None,
               airspeed_limits_mps: tuple[float, float] | None = None) -> tuple[list[str], int]:
    """The report's lines and the exit code (0 or 1) for one mission file's text; ConfigError if unreadable."""
    from companion.guidance.mission_check import legs, problems, turn_radius_m
    from companion.mavlink.mission_items import parse_mission_text, to_mission

    parsed = parse_mission_text(text, where)
    conv = to_mission(enumerate(parsed.items, start=1), parsed.planned_home, where)
    radius = turn_radius_m(airspeed_mps, max_bank_rad)
    lines = [f"mission {where}: {len(parsed.items)} items"]
    home = parsed.planned_home
    lines.append("home: none in the file" if home is None else
                 f"home: {home.lat_deg:.7f} {home.lon_deg:.7f} {home.alt_msl_m:.1f} m AMSL (planned)")
    floor = "no floor" if floor_m is None else f"floor {floor_m:.1f} m above home"
    lines.append(f"turn radius {radius:.1f} m (airspeed {airspeed_mps:g} m/s, bank {math.degrees(max_bank_rad):g} "
                 f"deg), {floor}")
    found = list(conv.errors)
    if conv.mission is not None:
        lines.append(f"{'leg':>4s} {'from':>5s} {'to':>5s} {'distance_m':>11s} {'course_deg':>11s} "
                     f"{'alt_change_m':>13s} {'airspeed_mps':>13s}")
        for k, leg in enumerate(legs(conv.mission), start=1):
            change = "?" if leg.alt_change_m is None else f"{leg.alt_change_m:+.1f}"
            origin = "home" if leg.from_seq is None else str(leg.from_seq)
            speed = "default" if leg.airspeed_mps is None else f"{leg.airspeed_mps:.1f}"
            lines.append(f"{k:4d} {origin:>5s} {leg.to_seq:5d} {leg.distance_m:11.1f} "
                         f"{math.degrees(leg.course_rad):11.1f} {change:>13s} {speed:>13s}")
        found += problems(conv.mission, turn_radius_m=radius, floor_m=floor_m,
                          airspeed_limits_mps=airspeed_limits_mps, airspeed_mps=airspeed_mps)
    for text_ in conv.ignored:
        lines.append(f"warning: {text_}")
    for text_ in found:
        lines.append(f"problem: {text_}")
    lines.append(f"{len(found)} problem{'s' if len(found) != 1 else ''}" if found else "OK")
    return lines, 1 if found else 0


def _check(args: argparse.Namespace) -> int:
    from companion.config import CompanionConfig

    config = CompanionConfig()
    if args.config:
        from companion.config_file import load_config

        config = load_config(args.config)
    airspeed = config.hold.airspeed_mps if args.airspeed is None else args.airspeed
    bank = config.hold.max_bank_rad if args.max_bank is None else math.radians(args.max_bank)
    floor = config.control.mission_floor_m if args.floor is None else args.floor
    if not (math.isfinite(airspeed) and airspeed > 0):
        raise ConfigError(f"--airspeed {airspeed:g}: expected a speed above 0 m/s")
    if not (math.isfinite(bank) and 0 < bank < math.radians(89)):
        raise ConfigError(f"--max-bank {math.degrees(bank):g}: expected 0 < bank < 89 deg")
    path = Path(args.file)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: cannot read the mission: {getattr(exc, 'strerror', None) or exc}") from exc
    limits = (config.guidance.airspeed_min_mps, config.guidance.airspeed_max_mps)
    lines, code = check_text(text, str(path), airspeed_mps=airspeed, max_bank_rad=bank, floor_m=floor,
                             airspeed_limits_mps=limits)
    print("\n".join(lines))
    return code

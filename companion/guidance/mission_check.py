"""What a mission asks of the aircraft: its legs, and the problems that forbid flying it. Pure.

A leg goes from one positioned item to the next (a return to launch goes to home). Problems, each naming the item
and the field:

- a leg shorter than twice the turn radius (``R = v^2 / (g tan(bank))`` from the airspeed and the bank limit): the
  aircraft cannot turn onto the next leg before it has flown past it;
- an altitude below the floor (metres above home; AMSL items are compared through home, and cannot be checked
  without one);
- a loiter radius below the turn radius (legs and loiters flown at a ``DO_CHANGE_SPEED``'s airspeed: at that airspeed);
- an airspeed (from a ``DO_CHANGE_SPEED`` item) below the minimum or above the maximum airspeed.

The errors of the conversion from MAVLink items (unknown or unsupported commands, terrain frames, relative altitudes
without home, an empty mission) come first, from :mod:`companion.mavlink.mission_items`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from companion.guidance.mission import AltFrame, Home, Mission, MissionCommand, MissionItem

G_MPS2 = 9.80665
EARTH_RADIUS_M = 6_371_008.8


@dataclass(frozen=True, slots=True)
class Leg:
    from_seq: int | None  # None: from home
    to_seq: int
    distance_m: float
    course_rad: float  # from north, clockwise, at the start of the leg
    alt_change_m: float | None  # None when an altitude is not comparable (relative altitudes without home)
    airspeed_mps: float | None = None  # the mission's airspeed on this leg (None: the configured one)


def turn_radius_m(airspeed_mps: float, max_bank_rad: float) -> float:
    """The radius of a level coordinated turn at this airspeed and bank (no wind)."""
    return airspeed_mps**2 / (G_MPS2 * math.tan(max_bank_rad))


def distance_course(lat1_deg: float, lon1_deg: float, lat2_deg: float, lon2_deg: float) -> tuple[float, float]:
    """Great-circle distance (m, spherical Earth) and initial course (rad, 0..2 pi) from point 1 to point 2."""
    p1, p2 = math.radians(lat1_deg), math.radians(lat2_deg)
    dl = math.radians(lon2_deg - lon1_deg)
    a = math.sin((p2 - p1) / 2) ** 2 + math.cos(p1) * math.cos(p2) * math.sin(dl / 2) ** 2
    d = 2 * EARTH_RADIUS_M * math.asin(min(1.0, math.sqrt(a)))
    y = math.sin(dl) * math.cos(p2)
    x = math.cos(p1) * math.sin(p2) - math.sin(p1) * math.cos(p2) * math.cos(dl)
    return d, math.atan2(y, x) % (2 * math.pi)


def _position(item: MissionItem, home: Home | None) -> tuple[float, float] | None:
    if item.command is MissionCommand.RETURN_TO_LAUNCH:
        return None if home is None else (home.lat_deg, home.lon_deg)
    return item.lat_deg, item.lon_deg


def _height_m(item: MissionItem, home: Home | None) -> float | None:
    """Height above home; None when it cannot be known."""
    if item.command is MissionCommand.RETURN_TO_LAUNCH:
        return None
    if item.alt_frame is AltFrame.RELATIVE_HOME:
        return item.alt_m
    return None if home is None else item.alt_m - home.alt_msl_m


def _alt_msl_m(item: MissionItem, home: Home | None) -> float | None:
    if item.command is MissionCommand.RETURN_TO_LAUNCH:
        return None
    if item.alt_frame is AltFrame.AMSL:
        return item.alt_m
    return None if home is None else home.alt_msl_m + item.alt_m


def legs(mission: Mission) -> list[Leg]:
    """The legs between consecutive positioned items (the first from home, when home is known)."""
    out: list[Leg] = []
    home = mission.home
    prev: MissionItem | None = None
    prev_pos = None if home is None else (home.lat_deg, home.lon_deg)
    prev_alt = None if home is None else home.alt_msl_m
    for item in mission.items:
        pos = _position(item, home)
        if pos is None:
            continue
        alt = _alt_msl_m(item, home)
        if item.command is MissionCommand.RETURN_TO_LAUNCH:
            alt = prev_alt  # ArduPilot and PX4 return at their RTL altitude: counted as no change here
        if prev_pos is not None:
            d, course = distance_course(*prev_pos, *pos)
            change = None if alt is None or prev_alt is None else alt - prev_alt
            if alt is None and prev is not None and prev.alt_frame is item.alt_frame:
                change = item.alt_m - prev.alt_m  # same frame: the difference is known without home
            out.append(Leg(None if prev is None else prev.seq, item.seq, d, course, change, item.airspeed_mps))
        prev, prev_pos, prev_alt = item, pos, alt
    return out


def problems(mission: Mission, *, turn_radius_m: float, floor_m: float | None,
             airspeed_limits_mps: tuple[float, float] | None = None, airspeed_mps: float | None = None) -> list[str]:
    """What forbids flying the mission as planned (empty: none). ``airspeed_limits_mps``: (min, max), to check the
    mission's airspeed changes against. ``airspeed_mps``: the airspeed ``turn_radius_m`` is for; with it, a leg or a
    loiter flown at a ``DO_CHANGE_SPEED``'s airspeed is checked against the turn radius at that airspeed (it grows
    with its square)."""

    def radius_at(v: float | None) -> float:
        if v is None or airspeed_mps is None or airspeed_mps <= 0:
            return turn_radius_m
        return turn_radius_m * (v / airspeed_mps) ** 2

    out: list[str] = []
    home = mission.home
    if airspeed_limits_mps is not None:
        lo, hi = airspeed_limits_mps
        said: set[int | None] = set()
        for item in mission.items:
            v = item.airspeed_mps
            if v is None or item.airspeed_from_seq in said or lo <= v <= hi:
                continue
            said.add(item.airspeed_from_seq)
            bound = f"below the minimum airspeed ({lo:g} m/s)" if v < lo else f"above the maximum airspeed ({hi:g} m/s)"
            out.append(f"item {item.airspeed_from_seq}: speed: {v:g} m/s, {bound}")
    for leg in legs(mission):
        r = radius_at(leg.airspeed_mps)
        if leg.from_seq is not None and leg.distance_m < 2 * r:
            at = "" if r == turn_radius_m else f" at {leg.airspeed_mps:g} m/s"
            out.append(f"item {leg.to_seq}: position: the leg from item {leg.from_seq} is {leg.distance_m:.1f} m, "
                       f"shorter than two turn radii ({2 * r:.1f} m{at})")
    for item in mission.items:
        r = radius_at(item.airspeed_mps)
        if item.loiter_radius_m is not None and item.loiter_radius_m < r:
            at = "" if r == turn_radius_m else f" at {item.airspeed_mps:g} m/s"
            out.append(f"item {item.seq}: loiter radius: {item.loiter_radius_m:.1f} m, below the turn radius "
                       f"({r:.1f} m{at})")
        if floor_m is None or item.command is MissionCommand.RETURN_TO_LAUNCH:
            continue
        h = _height_m(item, home)
        if h is None:
            out.append(f"item {item.seq}: altitude: {item.alt_m:.1f} m AMSL cannot be checked against the floor "
                       f"({floor_m:.1f} m above home): no home is known")
        elif h < floor_m:
            out.append(f"item {item.seq}: altitude: {h:.1f} m above home, below the floor of {floor_m:.1f} m")
    return out

"""Which plant flies an airframe: the scenario's ``aircraft.model`` names a file in ``sitl/aircraft/``, and the
file's own kind picks the plant.

- a point-mass file has exactly one table, ``[airframe]`` (``point_mass.Airframe``);
- a 6-DOF file has the tables of ``aero.SixDofAirframe`` (``[geometry]``, ``[mass]``, ``[longitudinal]``,
  ``[lateral]``, ``[surfaces]``, ``[propulsion]``).

A file may say its kind outright with a top-level ``kind = "point_mass"`` or ``kind = "six_dof"``; otherwise the
tables decide. Anything else (no known table, a mix of both kinds, a kind the tables contradict) is refused by name,
so a 6-DOF file can never load silently as a point mass with defaults.
"""

from __future__ import annotations

import enum
import tomllib
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from companion.errors import ConfigError
from sitl.plant.aero import AIRCRAFT_DIR, SixDofAirframe, airframe_from_toml
from sitl.plant.base import Plant, Vec3
from sitl.plant.point_mass import Airframe, PointMassPlant
from sitl.plant.six_dof import SixDofPlant

SIX_DOF_TABLES = frozenset(f.name for f in fields(SixDofAirframe))
POINT_MASS_TABLES = frozenset({"airframe"})


class PlantKind(enum.Enum):
    POINT_MASS = "point_mass"
    SIX_DOF = "six_dof"


@dataclass(frozen=True, slots=True)
class AirframeFile:
    """An airframe file, read and checked: its kind and its parsed airframe."""

    name: str
    path: Path
    kind: PlantKind
    point_mass: Airframe | None = None
    six_dof: SixDofAirframe | None = None


def known_airframes() -> list[str]:
    return sorted(p.stem for p in AIRCRAFT_DIR.glob("*.toml"))


def _kind(data: dict[str, Any], path: Path) -> PlantKind:
    tables = {k for k, v in data.items() if isinstance(v, dict)}
    declared = data.get("kind")
    if declared is not None:
        try:
            kind = PlantKind(declared)
        except ValueError:
            choices = ", ".join(k.value for k in PlantKind)
            raise ConfigError(f"{path}: kind = {declared!r}: not an airframe kind; known: {choices}") from None
    elif tables & SIX_DOF_TABLES and tables & POINT_MASS_TABLES:
        raise ConfigError(f"{path}: both a point-mass [airframe] and 6-DOF tables; say which with kind = ...")
    elif tables & SIX_DOF_TABLES:
        kind = PlantKind.SIX_DOF
    elif tables & POINT_MASS_TABLES:
        kind = PlantKind.POINT_MASS
    else:
        raise ConfigError(f"{path}: not an airframe: no [airframe] table (point mass) and none of "
                          f"{', '.join(f'[{t}]' for t in sorted(SIX_DOF_TABLES))} (6-DOF)")
    allowed = SIX_DOF_TABLES if kind is PlantKind.SIX_DOF else POINT_MASS_TABLES
    extra = sorted(set(data) - allowed - {"kind"})
    if extra:
        raise ConfigError(f"{path}: unknown table [{extra[0]}] in a {kind.value} airframe; "
                          f"known: {', '.join(sorted(allowed))}")
    return kind


def read_airframe(model: str) -> AirframeFile:
    """Read, classify and load ``sitl/aircraft/<model>.toml``; ConfigError for a missing or malformed file."""
    path = AIRCRAFT_DIR / f"{model}.toml"
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        later = " (JSBSim plants come with the JSBSim issue)" if model.startswith("jsbsim:") else ""
        raise ConfigError(f"aircraft.model = {model!r}: no such airframe{later}; "
                          f"known: {', '.join(known_airframes())}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from exc
    kind = _kind(data, path)
    body = {k: v for k, v in data.items() if k != "kind"}
    if kind is PlantKind.SIX_DOF:
        return AirframeFile(model, path, kind, six_dof=airframe_from_toml(body, path))
    from companion.params import load_section

    return AirframeFile(model, path, kind, point_mass=load_section(Airframe, body["airframe"], path, "airframe"))


def build_plant(af: AirframeFile, alt_m: float, airspeed_mps: float, heading_rad: float,
                wind_ned_mps: Vec3) -> Plant:
    """The plant for this airframe, airborne, level and trimmed at the start point (AMSL altitude, true airspeed)."""
    if af.six_dof is not None:
        plant = SixDofPlant(af.six_dof, alt_amsl_m=alt_m)
        plant.start_at_trim(airspeed_mps, heading_rad, wind_ned_mps)
        return plant
    assert af.point_mass is not None
    return PointMassPlant.airborne(af.point_mass, alt_m, airspeed_mps, heading_rad, wind_ned_mps)

"""Which plant flies an airframe: the scenario's ``aircraft.model`` names a file in ``sitl/aircraft/``, and the
file's own kind picks the plant.

- a point-mass file has exactly one table, ``[airframe]`` (``point_mass.Airframe``);
- a 6-DOF file has the tables of ``aero.SixDofAirframe`` (``[geometry]``, ``[mass]``, ``[longitudinal]``,
  ``[lateral]``, ``[surfaces]``, ``[propulsion]``).

A file may say its kind outright with a top-level ``kind = "point_mass"`` or ``kind = "six_dof"``; otherwise the
tables decide. Anything else (no known table, a mix of both kinds, a kind the tables contradict) is refused by name,
so a 6-DOF file can never load silently as a point mass with defaults.

``aircraft.model = "jsbsim:<name>"`` is not a file here but an aircraft the ``jsbsim`` wheel ships (``c172p``,
``pa28``, ...), flown by :class:`sitl.plant.jsbsim.JsbsimPlant` (the optional extra ``.[jsbsim]``). Its flight
controller's attitude gains (ArduPlane's, :class:`sitl.fc.attitude.ArduPlaneGains`) come from
``sitl/aircraft/jsbsim/<name>.toml`` (an ``[attitude]`` table with ``[attitude.roll]`` and ``[attitude.pitch]``),
ArduPlane's defaults where there is no such file.
"""

from __future__ import annotations

import dataclasses
import enum
import tomllib
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from companion.errors import ConfigError
from sitl.fc.attitude import ArduPlaneAttitude, ArduPlaneGains, AttitudeLoop, RatePid
from sitl.plant.aero import AIRCRAFT_DIR, SixDofAirframe, airframe_from_toml
from sitl.plant.base import Plant, Vec3
from sitl.plant.jsbsim import PREFIX as JSBSIM_PREFIX
from sitl.plant.jsbsim import JsbsimPlant, check_aircraft
from sitl.plant.point_mass import Airframe, PointMassPlant
from sitl.plant.six_dof import SixDofPlant

SIX_DOF_TABLES = frozenset(f.name for f in fields(SixDofAirframe))
POINT_MASS_TABLES = frozenset({"airframe"})


class PlantKind(enum.Enum):
    POINT_MASS = "point_mass"
    SIX_DOF = "six_dof"
    JSBSIM = "jsbsim"  # an aircraft of the jsbsim wheel, not a file here

JSBSIM_GAINS_DIR = AIRCRAFT_DIR / "jsbsim"


@dataclass(frozen=True, slots=True)
class AirframeFile:
    """An airframe file, read and checked: its kind and its parsed airframe."""

    name: str
    path: Path
    kind: PlantKind
    point_mass: Airframe | None = None
    six_dof: SixDofAirframe | None = None
    jsbsim: str | None = None  # the JSBSim aircraft's name
    attitude_gains: ArduPlaneGains | None = None  # the flight controller's, for a JSBSim aircraft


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


def _gains(data: dict[str, Any], path: Path) -> ArduPlaneGains:
    """ArduPlaneGains from an ``[attitude]`` table; unknown keys refused by name."""
    table = data.get("attitude", {})
    extra = sorted(set(data) - {"attitude"})
    if extra or not isinstance(table, dict):
        raise ConfigError(f"{path}: unknown table [{extra[0] if extra else 'attitude'}]; known: [attitude]")
    known = {f.name for f in fields(ArduPlaneGains)}
    pid_keys = {f.name for f in fields(RatePid)}
    args: dict[str, Any] = {}
    for key, value in table.items():
        if key not in known:
            raise ConfigError(f"{path}: attitude.{key}: unknown; known: {', '.join(sorted(known))}")
        if key in ("roll", "pitch"):
            bad = sorted(set(value) - pid_keys) if isinstance(value, dict) else ["(not a table)"]
            if bad:
                raise ConfigError(f"{path}: attitude.{key}.{bad[0]}: unknown; known: {', '.join(sorted(pid_keys))}")
            default = getattr(ArduPlaneGains(), key)  # a key left out keeps ArduPlane's value for that axis
            args[key] = dataclasses.replace(default, **{k: float(v) for k, v in value.items()})
        elif isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{path}: attitude.{key} = {value!r}: not a number")
        else:
            args[key] = float(value)
    return ArduPlaneGains(**args)


def _read_jsbsim(model: str) -> AirframeFile:
    name = model[len(JSBSIM_PREFIX):]
    check_aircraft(name)  # ConfigError: jsbsim missing, or no such aircraft in its wheel
    path = JSBSIM_GAINS_DIR / f"{name}.toml"
    gains = ArduPlaneGains()
    if path.is_file():
        try:
            gains = _gains(tomllib.loads(path.read_text(encoding="utf-8")), path)
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(f"{path}: not valid TOML: {exc}") from exc
    return AirframeFile(model, path, PlantKind.JSBSIM, jsbsim=name, attitude_gains=gains)


def read_airframe(model: str) -> AirframeFile:
    """Read, classify and load ``sitl/aircraft/<model>.toml`` (or find a ``jsbsim:<name>`` aircraft); ConfigError
    for a missing or malformed file."""
    if model.startswith(JSBSIM_PREFIX):
        return _read_jsbsim(model)
    path = AIRCRAFT_DIR / f"{model}.toml"
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"aircraft.model = {model!r}: no such airframe; "
                          f"known: {', '.join(known_airframes())}, or {JSBSIM_PREFIX}<an aircraft of the jsbsim "
                          f"package>") from None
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
                wind_ned_mps: Vec3, lat_deg: float = 0.0, lon_deg: float = 0.0) -> Plant:
    """The plant for this airframe, airborne, level and trimmed at the start point (AMSL altitude, true airspeed;
    the latitude and longitude matter to JSBSim's round earth only)."""
    if af.jsbsim is not None:
        jsb = JsbsimPlant(af.jsbsim, lat_deg=lat_deg, lon_deg=lon_deg, alt_amsl_m=alt_m, airspeed_mps=airspeed_mps,
                          heading_rad=heading_rad, wind_ned_mps=wind_ned_mps)
        jsb.start_at_trim(airspeed_mps, heading_rad)
        return jsb
    if af.six_dof is not None:
        plant = SixDofPlant(af.six_dof, alt_amsl_m=alt_m)
        plant.start_at_trim(airspeed_mps, heading_rad, wind_ned_mps)
        return plant
    assert af.point_mass is not None
    return PointMassPlant.airborne(af.point_mass, alt_m, airspeed_mps, heading_rad, wind_ned_mps)


def attitude_loop(af: AirframeFile) -> AttitudeLoop | None:
    """The flight controller's attitude loop for this airframe: ArduPlane's for real moments (the 6-DOF, JSBSim,
    the latter with its own gains), None (the point mass's first-order loop) otherwise."""
    if af.kind is PlantKind.SIX_DOF:
        return ArduPlaneAttitude()
    if af.kind is PlantKind.JSBSIM:
        return ArduPlaneAttitude(af.attitude_gains)
    return None

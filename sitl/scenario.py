"""Scenario files (TOML): what to fly, in what air, with which sensors, and what counts as a pass.

Implemented so far: [scenario], [aircraft], [autopilot], [start], steady [wind], [sensors.*], [hold], [pass].
[mission] and [[faults]] are part of the contract but not flown yet: a file that has them is refused by name, so
nobody believes a mission or a fault was flown when it was not. docs/scenarios.md lists every key.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from companion.errors import ConfigError
from companion.params import load_section, param
from sitl.sensors import AirspeedParams, BaroParams, GpsParams, ImuParams

NOT_YET = {
    "mission": "waypoint missions come with the mission-guidance issue; fly a [hold] for now",
    "faults": "sensor and link faults come with the fault-injection issue",
}


@dataclass(frozen=True, slots=True)
class ScenarioMeta:
    name: str = param("unnamed")
    duration_s: float = param(120.0, lo=1.0, hi=86400.0, unit="s", doc="simulated time")
    seed: int = param(0, lo=0, hi=2**63 - 1, doc="seeds every random draw")
    settle_s: float = param(30.0, lo=0.0, hi=3600.0, unit="s",
                            doc="metrics are taken from this long after the companion engages")


@dataclass(frozen=True, slots=True)
class AircraftSection:
    model: str = param("xb-mia", doc="an airframe in sitl/aircraft/; its file's kind (point mass or 6-DOF) picks "
                                     "the plant; jsbsim:<name> flies an aircraft of the jsbsim package "
                                     "(extra .[jsbsim])")


@dataclass(frozen=True, slots=True)
class AutopilotSection:
    profile: str = param("arduplane", choices=("arduplane", "px4"), doc="the emulated autopilot (sitl/fc/)")
    system_id: int = param(1, lo=1, hi=255)
    pitch_controller: str = param("default", choices=("default", "seed1_compensator", "seed1_lqr"),
                                  doc="the pitch loop: the profile's own, or seed 1's compensator or LQR "
                                  "(sitl/fc/pitch_seed1.py, docs/seed1.md)")


@dataclass(frozen=True, slots=True)
class StartSection:
    lat_deg: float = param(-35.363261, lo=-90.0, hi=90.0, unit="deg")
    lon_deg: float = param(149.165230, lo=-180.0, hi=180.0, unit="deg")
    alt_m: float = param(684.0, lo=-400.0, hi=10000.0, unit="m", doc="AMSL; the aircraft starts in the air")
    airspeed_mps: float = param(12.0, lo=5.0, hi=100.0, unit="m/s")
    heading_deg: float = param(0.0, lo=-360.0, hi=360.0, unit="deg")
    mode: str = param("CRUISE", choices=("CRUISE", "LOITER", "FBWA", "GUIDED", "POSCTL", "AUTO.LOITER", "STABILIZED"),
                      doc="the autopilot's mode at start: CRUISE, LOITER, FBWA, GUIDED (arduplane); POSCTL, "
                      "AUTO.LOITER, STABILIZED (px4)")
    armed: bool = param(True)


@dataclass(frozen=True, slots=True)
class WindSection:
    north_mps: float = param(0.0, lo=-50.0, hi=50.0, unit="m/s", doc="velocity of the air (towards north)")
    east_mps: float = param(0.0, lo=-50.0, hi=50.0, unit="m/s")
    down_mps: float = param(0.0, lo=-10.0, hi=10.0, unit="m/s")
    turbulence: str = param("none", choices=("none",), doc="light/moderate/severe come with the 6-DOF issue")


@dataclass(frozen=True, slots=True)
class SensorsSection:
    gps: GpsParams = field(default_factory=GpsParams)
    imu: ImuParams = field(default_factory=ImuParams)
    airspeed: AirspeedParams = field(default_factory=AirspeedParams)
    baro: BaroParams = field(default_factory=BaroParams)


@dataclass(frozen=True, slots=True)
class HoldSection:
    """What the companion is told to fly (until missions land): a heading, an altitude, an airspeed."""

    heading_deg: float = param(90.0, lo=-360.0, hi=360.0, unit="deg")
    alt_m: float | None = param(None, lo=-400.0, hi=10000.0, unit="m", doc="AMSL; default: the start altitude")
    airspeed_mps: float | None = param(None, lo=5.0, hi=100.0, unit="m/s", doc="default: the start airspeed")


@dataclass(frozen=True, slots=True)
class Scenario:
    path: Path
    scenario: ScenarioMeta
    aircraft: AircraftSection
    autopilot: AutopilotSection
    start: StartSection
    wind: WindSection
    sensors: SensorsSection
    hold: HoldSection
    thresholds: dict[str, float]

    @property
    def hold_alt_m(self) -> float:
        return self.hold.alt_m if self.hold.alt_m is not None else self.start.alt_m

    @property
    def hold_airspeed_mps(self) -> float:
        return self.hold.airspeed_mps if self.hold.airspeed_mps is not None else self.start.airspeed_mps


SECTIONS: dict[str, type[Any]] = {
    "scenario": ScenarioMeta, "aircraft": AircraftSection, "autopilot": AutopilotSection, "start": StartSection,
    "wind": WindSection, "sensors": SensorsSection, "hold": HoldSection,
}


def parse_scenario(data: dict[str, Any], path: Path, metric_keys: frozenset[str]) -> Scenario:
    for key, why in NOT_YET.items():
        if key in data:
            raise ConfigError(f"{path}: [{key}] is not implemented yet ({why})")
    known = set(SECTIONS) | {"pass"}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ConfigError(f"{path}: unknown section [{unknown[0]}]; known: {', '.join(sorted(known))}")
    if "scenario" not in data:
        raise ConfigError(f"{path}: the [scenario] section is required (name, duration_s, seed)")
    sections = {name: load_section(cls, data.get(name, {}), path, name) for name, cls in SECTIONS.items()}
    from sitl.fc import PROFILES
    from sitl.plant.factory import read_airframe

    profile, mode = sections["autopilot"].profile, sections["start"].mode
    if mode not in PROFILES[profile].modes:
        raise ConfigError(f"{path}: start.mode = {mode!r} is not a {profile} mode; known: "
                          f"{', '.join(PROFILES[profile].modes)}")
    try:
        read_airframe(sections["aircraft"].model)  # the file's kind picks the plant; a malformed file stops here
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from exc
    thresholds = {}
    for key, value in data.get("pass", {}).items():
        if key not in metric_keys:
            raise ConfigError(f"{path}: pass.{key}: not a metric; known: {', '.join(sorted(metric_keys))}")
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{path}: pass.{key} = {value!r}: not a number")
        if not math.isfinite(value):
            raise ConfigError(f"{path}: pass.{key} = {value!r}: not a finite number (a NaN or infinite limit "
                              "would pass anything)")
        thresholds[key] = float(value)
    meta = sections["scenario"]
    if meta.duration_s <= meta.settle_s:
        raise ConfigError(f"{path}: scenario.duration_s = {meta.duration_s:g} is not longer than scenario.settle_s = "
                          f"{meta.settle_s:g}: nothing would be measured")
    return Scenario(path=path, thresholds=thresholds, **sections)


def load_scenario(path: Path | str) -> Scenario:
    from sitl.run.metrics import METRIC_KEYS

    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read the scenario: {exc.strerror}") from exc
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from exc
    return parse_scenario(data, path, METRIC_KEYS)

"""Scenario files (TOML): what to fly, in what air, with which sensors, and what counts as a pass.

Implemented: [scenario], [aircraft], [autopilot], [start], [wind] (steady, turbulence, gusts, shear), [sensors.*],
[hold], [mission] (loaded into the emulated flight controller at start, flown by it in AUTO, or by the companion:
[companion]), [companion] (what the daemon is told to fly, its estimator, a kill mid-flight), [[faults]]
(sitl/faults.py: one table per fault, its ``kind`` one of ``sitl.faults.KINDS``), [pass]. docs/scenarios.md lists
every key.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

from companion.errors import ConfigError
from companion.params import load_section, param
from sitl.faults import KINDS, Fault
from sitl.sensors import AirspeedParams, BaroParams, GpsParams, ImuParams
from sitl.turbulence import LEVELS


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
    guided_timeout_s: float | None = param(None, lo=0.1, hi=60.0, unit="s",
                                           doc="setpoint lapse: ArduPlane GUID_TIMEOUT (then its own loiter), PX4 "
                                           "COM_OF_LOSS_T (then the offboard-loss action); default: the profile's "
                                           "(3 s, 1 s)")
    offboard_loss_action: str = param("hold", choices=("hold", "return"),
                                      doc="PX4 COM_OBL_RC_ACT: AUTO.LOITER where it is, or AUTO.RTL; ArduPlane has "
                                      "no mode change")
    loiter_radius_m: float | None = param(None, lo=-1000.0, hi=1000.0, unit="m",
                                          doc="WP_LOITER_RAD / NAV_LOITER_RAD (LOITER, RTL, hold); < 0 circles "
                                          "counter-clockwise; default: the profile's 60 m")
    stream_rate_hz: float | None = param(None, lo=0.1, hi=50.0, unit="Hz",
                                         doc="the rate of every stream sent unasked (as SRx_* on ArduPlane, the "
                                         "MAV_x_MODE table on PX4), HEARTBEAT staying 1 Hz; default: the profile's")


@dataclass(frozen=True, slots=True)
class StartSection:
    lat_deg: float = param(-35.363261, lo=-90.0, hi=90.0, unit="deg")
    lon_deg: float = param(149.165230, lo=-180.0, hi=180.0, unit="deg")
    alt_m: float = param(684.0, lo=-400.0, hi=10000.0, unit="m", doc="AMSL; the aircraft starts in the air")
    airspeed_mps: float = param(12.0, lo=5.0, hi=100.0, unit="m/s")
    heading_deg: float = param(0.0, lo=-360.0, hi=360.0, unit="deg")
    mode: str = param("CRUISE", choices=("CRUISE", "LOITER", "FBWA", "GUIDED", "AUTO", "RTL", "POSCTL", "AUTO.LOITER",
                                         "STABILIZED", "AUTO.MISSION", "AUTO.RTL"),
                      doc="the autopilot's mode at start: CRUISE, LOITER, FBWA, GUIDED, AUTO, RTL (arduplane); "
                      "POSCTL, AUTO.LOITER, STABILIZED, AUTO.MISSION, AUTO.RTL (px4)")
    armed: bool = param(True)


@dataclass(frozen=True, slots=True)
class WindSection:
    north_mps: float = param(0.0, lo=-50.0, hi=50.0, unit="m/s", doc="velocity of the air (towards north)")
    east_mps: float = param(0.0, lo=-50.0, hi=50.0, unit="m/s")
    down_mps: float = param(0.0, lo=-10.0, hi=10.0, unit="m/s")
    turbulence: str = param("none", choices=LEVELS,
                            doc="Dryden, MIL-F-8785C low altitude (sitl/turbulence.py): W20 15/30/45 kt")
    ground_alt_m: float | None = param(None, lo=-400.0, hi=10000.0, unit="m",
                                       doc="AMSL, for the turbulence's scales and the shear; default: 100 m below "
                                           "the start")
    shear_exponent: float = param(0.0, lo=0.0, hi=1.0, doc="power-law shear W(h) = W(start) (h / h_start)^this "
                                                          "(1/7 over open terrain; 0: none)")
    gust_at_s: float | None = param(None, lo=0.0, hi=86400.0, unit="s", doc="a 1-cosine gust starts then")
    gust_length_m: float = param(30.0, lo=1.0, hi=1000.0, unit="m", doc="half its length (d_m), flown at airspeed")
    gust_down_mps: float = param(-3.0, lo=-30.0, hi=30.0, unit="m/s", doc="its peak (down positive: -3 = updraft)")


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
class CompanionSection:
    """How the companion daemon is configured for the flight."""

    estimator: str = param("passthrough", choices=("passthrough", "ins_ekf"),
                           doc="its [nav] estimator (on the PX4 profile ins_ekf is told the IMU is bias-corrected)")
    # [companion.nav]: keys of the daemon's [nav] (docs/configuration.md), passed on as written
    engage: bool = param(True, doc="ask for GUIDED/OFFBOARD and fly; false: passive (the flight controller flies, "
                         "the companion only estimates; the metrics window starts settle_s after the start; "
                         "start.mode = AUTO: the autopilot's own navigation, the mission metrics' baseline)")
    guidance: str = param("hold", choices=("hold", "mission"),
                          doc="hold: fly [hold] (the daemon's [hold]); mission: fly the flight controller's mission "
                          "(the daemon's [guidance] law = \"mission\"; it downloads the mission the FC was loaded "
                          "with)")
    kill_at_s: float | None = param(None, lo=0.0, hi=86400.0, unit="s",
                                    doc="SIGKILL the daemon at this simulated time (in process: it stops answering); "
                                    "the flight goes on with the flight controller alone and guidance.fallback_s "
                                    "records how long it took to fall back")


@dataclass(frozen=True, slots=True)
class MissionSection:
    """A mission loaded into the emulated flight controller at start, as a ground station would upload it: the
    companion downloads it as in the field; the flight controller flies it in AUTO (start.mode = "AUTO" /
    "AUTO.MISSION", or a mode change)."""

    waypoints: tuple[tuple[float, float, float], ...] = param(
        (), doc="[[lat_deg, lon_deg, alt_m AMSL], ...], uploaded as NAV_WAYPOINTs (MAV_FRAME_GLOBAL)")
    file: str | None = param(None, doc="a QGC .plan or QGC WPL 110 file instead (relative to the scenario file); "
                                       "its home entry is not uploaded")
    loop: bool = param(False, doc="after the last item start again at the first (else ArduPlane RTLs and PX4 holds)")
    acceptance_radius_m: float | None = param(None, lo=1.0, hi=1000.0, unit="m",
                                              doc="set as the emulated FC's WP_RADIUS (ArduPlane) / NAV_ACC_RAD "
                                              "(PX4), where its own AUTO switches; default: the FC's (90 m, 10 m). "
                                              "The mission metrics use an item's param2 where it is not 0, else "
                                              "this radius (docs/scenarios.md, mission metrics)")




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
    faults: tuple[Fault, ...] = ()
    mission: MissionSection = field(default_factory=MissionSection)
    companion: CompanionSection = field(default_factory=CompanionSection)
    companion_nav: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}))  # [companion.nav]: as is

    @property
    def hold_alt_m(self) -> float:
        return self.hold.alt_m if self.hold.alt_m is not None else self.start.alt_m

    @property
    def hold_airspeed_mps(self) -> float:
        return self.hold.airspeed_mps if self.hold.airspeed_mps is not None else self.start.airspeed_mps


SECTIONS: dict[str, type[Any]] = {
    "scenario": ScenarioMeta, "aircraft": AircraftSection, "autopilot": AutopilotSection, "start": StartSection,
    "wind": WindSection, "sensors": SensorsSection, "hold": HoldSection, "mission": MissionSection,
    "companion": CompanionSection,
}


def parse_scenario(data: dict[str, Any], path: Path, metric_keys: frozenset[str]) -> Scenario:
    known = set(SECTIONS) | {"pass", "faults"}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ConfigError(f"{path}: unknown section [{unknown[0]}]; known: {', '.join(sorted(known))}")
    if "scenario" not in data:
        raise ConfigError(f"{path}: the [scenario] section is required (name, duration_s, seed)")
    if not isinstance(data.get("companion", {}), dict):
        raise ConfigError(f"{path}: companion = {data['companion']!r}: must be a table ([companion])")
    companion = dict(data.get("companion", {}))
    nav_table = companion.pop("nav", {})
    tables = {**data, "companion": companion} if "companion" in data else data
    sections = {name: load_section(cls, tables.get(name, {}), path, name) for name, cls in SECTIONS.items()}
    from companion.config import NavConfig

    load_section(NavConfig, nav_table, path, "companion.nav")  # every key and value checked as the daemon will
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
    _check_mission(sections["mission"], path)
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
    if sections["companion"].guidance == "mission" and not (sections["mission"].waypoints or sections["mission"].file):
        raise ConfigError(f"{path}: companion.guidance = \"mission\" needs a [mission] (waypoints or file) for the "
                          "flight controller to hold and the companion to download")
    faults = parse_faults(data.get("faults", []), path, sections["autopilot"].profile, PROFILES[profile].modes)
    # what starts after the flight's end never acts: a scenario that says it would pass without testing it
    late = [f"faults[{i}] at_s = {f.at_s:g}" for i, f in enumerate(faults) if f.at_s >= meta.duration_s]
    kill_at = sections["companion"].kill_at_s
    if kill_at is not None and kill_at >= meta.duration_s:
        late.append(f"companion.kill_at_s = {kill_at:g}")
    if late:
        raise ConfigError(f"{path}: {', '.join(late)}: not before the flight's end (scenario.duration_s = "
                          f"{meta.duration_s:g}), so it would never happen")
    return Scenario(path=path, thresholds=thresholds, faults=faults, companion_nav=MappingProxyType(dict(nav_table)),
                    **sections)


def parse_faults(entries: Any, path: Path, profile: str, modes: Any) -> tuple[Fault, ...]:
    """The ``[[faults]]`` array: each table's ``kind`` picks its class; its other keys are that kind's."""
    if not isinstance(entries, list):
        raise ConfigError(f"{path}: faults must be an array of tables ([[faults]]), not {entries!r}")
    out = []
    for n, entry in enumerate(entries):
        where = f"faults[{n}]"
        if not isinstance(entry, dict):
            raise ConfigError(f"{path}: {where} must be a table, not {entry!r}")
        kind = entry.get("kind")
        if kind not in KINDS:
            raise ConfigError(f"{path}: {where}.kind = {kind!r}: unknown fault kind; known: {', '.join(KINDS)}")
        if "at_s" not in entry:
            raise ConfigError(f"{path}: {where}: at_s (when it starts) is required")
        table = {k: v for k, v in entry.items() if k != "kind"}
        fault = load_section(KINDS[kind], table, path, f"{where} ({kind})")
        boot_mode = getattr(fault, "boot_mode", None)
        if boot_mode is not None and boot_mode not in modes:
            raise ConfigError(f"{path}: {where}.boot_mode = {boot_mode!r} is not a {profile} mode; known: "
                              f"{', '.join(modes)}")
        out.append(fault)
    return tuple(out)


def _check_mission(m: MissionSection, path: Path) -> None:
    if m.file is not None and m.waypoints:
        raise ConfigError(f"{path}: [mission] takes waypoints or file, not both")
    for k, wp in enumerate(m.waypoints):
        if (not isinstance(wp, (list, tuple)) or len(wp) != 3
                or any(isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) for v in wp)
                or not (-90.0 <= wp[0] <= 90.0 and -180.0 <= wp[1] <= 180.0 and -1000.0 <= wp[2] <= 100_000.0)):
            shown = list(wp) if isinstance(wp, (list, tuple)) else wp
            raise ConfigError(f"{path}: mission.waypoints[{k}] = {shown!r}: expected [lat_deg, lon_deg, alt_m] "
                              "(finite; latitude -90..90, longitude -180..180, altitude -1000..100000 m)")
    if m.file is not None:
        try:
            mission_items(m, path)  # a missing or malformed file stops here
        except ConfigError as exc:
            raise ConfigError(f"{path}: mission.file: {exc}") from exc
        except (UnicodeDecodeError, ValueError) as exc:
            raise ConfigError(f"{path}: mission.file = {m.file!r}: not a mission file we can read ({exc})") from exc


def mission_items(m: MissionSection, path: Path) -> list[Any]:
    """The scenario's mission as flight-controller items (sitl.fc.mission.MissionItem), home excluded."""
    from sitl.fc.mission import waypoint
    from sitl.fc.mission_files import read_mission_file

    if m.file is not None:
        return list(read_mission_file(path.parent / m.file))
    import pymavlink.dialects.v20.ardupilotmega as mavlink

    return [waypoint(float(lat), float(lon), float(alt), mavlink.MAV_FRAME_GLOBAL) for lat, lon, alt in m.waypoints]


def load_scenario(path: Path | str) -> Scenario:
    from sitl.run.metrics import METRIC_KEYS

    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read the scenario: {exc.strerror}") from exc
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: not a scenario (TOML is UTF-8 text): {exc}") from exc
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from exc
    return parse_scenario(data, path, METRIC_KEYS)

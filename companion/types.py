"""The shared vocabulary: small frozen samples and outputs passed between the rooms.

Every value is in SI units with its frame in the name (``vel_ned_mps``, ``gyro_frd_radps``). Every timestamp is
``time_us``: microseconds on the flight controller's clock (time since its boot). Nothing here imports anything
heavy; this module is the project's uORB.
"""

from __future__ import annotations

import dataclasses
import enum
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

from companion.guidance.mission import Mission  # pure data; companion.guidance imports nothing from here at run time

Vec3 = tuple[float, float, float]

EMPTY_DIAGNOSTICS: Mapping[str, float] = MappingProxyType({})


class Profile(enum.Enum):
    """How setpoints are encoded and which mode accepts them (see docs/mavlink.md)."""

    ARDUPLANE = "arduplane"
    PX4 = "px4"


class TrackerKind(enum.Enum):
    """Which trajectory tracker runs beside the navigation estimate (seed 2's filters), if any."""

    NONE = "none"
    LKF = "lkf"
    EKF = "ekf"
    UKF = "ukf"


class LogLevel(enum.Enum):
    DEBUG = "debug"
    INFO = "info"
    WARNING = "warning"
    ERROR = "error"


class HeightDatum(enum.Enum):
    """What a height is measured from: mean sea level (the geoid) or the WGS-84 ellipsoid."""

    AMSL = "amsl"
    ELLIPSOID = "ellipsoid"


class Autopilot(enum.Enum):
    """Which flight-controller firmware is on the other end of the link."""

    ARDUPILOT = "ardupilot"
    PX4 = "px4"
    OTHER = "other"


@dataclass(frozen=True, slots=True)
class ImuSample:
    """One instantaneous IMU reading in the body frame (forward, right, down)."""

    time_us: int
    accel_frd_mps2: Vec3
    gyro_frd_radps: Vec3
    instance: int = 0


@dataclass(frozen=True, slots=True)
class GpsFix:
    """One GNSS fix. Optional fields are ``None`` where the receiver reports them as unknown."""

    time_us: int
    fix_type: int  # 0-1 no fix, 2 2D, 3 3D, 4 DGPS, 5 RTK float, 6 RTK fixed
    lat_deg: float
    lon_deg: float
    alt_msl_m: float
    ground_speed_mps: float | None
    course_rad: float | None  # course over ground, from north, clockwise
    satellites: int | None
    hdop: float | None
    vdop: float | None
    h_acc_m: float | None = None
    v_acc_m: float | None = None
    vel_acc_mps: float | None = None
    alt_ellipsoid_m: float | None = None
    instance: int = 0

    @property
    def has_3d_fix(self) -> bool:
        return self.fix_type >= 3


@dataclass(frozen=True, slots=True)
class AirData:
    """Airspeed as the flight controller reports it, and whether it comes from a healthy sensor.

    ``synthetic`` is true when ArduPlane fills the airspeed field from its own estimate because the sensor is
    missing or unhealthy: such a value must not be used as a measurement.
    """

    time_us: int
    cas_mps: float  # calibrated (indicated) airspeed: what ArduPilot's AIRSPEED and VFR_HUD report
    healthy: bool
    synthetic: bool
    source: str  # the MAVLink message it came from
    tas_mps: float | None = None  # true airspeed; None when the source does not say it
    throttle_frac: float | None = None  # the throttle the flight controller applies (VFR_HUD), 0..1; None unknown


@dataclass(frozen=True, slots=True)
class BaroSample:
    """A static-pressure reading with the pressure altitude it implies (ISA, 1013.25 hPa)."""

    time_us: int
    pressure_pa: float
    temperature_k: float | None
    pressure_alt_m: float
    diff_pressure_pa: float | None = None
    instance: int = 0


@dataclass(frozen=True, slots=True)
class FcStatus:
    """The flight controller's heartbeat: who it is, its mode and whether it is armed.

    HEARTBEAT carries no timestamp: ``time_us`` is the newest flight-controller time seen before it.
    ``external_control`` is true in the mode that accepts a companion's setpoints (ArduPlane GUIDED,
    PX4 OFFBOARD).
    """

    time_us: int
    autopilot: Autopilot
    mode: str
    custom_mode: int
    armed: bool
    external_control: bool
    system_status: int


@dataclass(frozen=True, slots=True)
class FcHealth:
    """SYS_STATUS sensor health bits that matter to us."""

    time_us: int
    airspeed_present: bool
    airspeed_healthy: bool
    gps_healthy: bool
    ahrs_healthy: bool
    battery_remaining_frac: float | None


@dataclass(frozen=True, slots=True)
class FcAttitude:
    """The flight controller's own attitude estimate (ATTITUDE): Euler ZYX, body FRD relative to NED."""

    time_us: int
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    rates_frd_radps: Vec3


@dataclass(frozen=True, slots=True)
class FcPosition:
    """The flight controller's own position estimate (GLOBAL_POSITION_INT)."""

    time_us: int
    lat_deg: float
    lon_deg: float
    alt_msl_m: float
    rel_alt_m: float
    vel_ned_mps: Vec3
    heading_rad: float | None


@dataclass(frozen=True, slots=True)
class FcReboot:
    """The flight controller rebooted: its clock went back from ``previous_time_us`` to ``time_us``.

    An event as a sample: the decoder emits it, the core resets on it, the link re-requests its streams from it,
    and a replay of recorded samples reproduces it.
    """

    time_us: int
    previous_time_us: int


@dataclass(frozen=True, slots=True)
class NavOrigin:
    """The geodetic origin of the local NED frame, with the datum its height is measured from."""

    lat_deg: float
    lon_deg: float
    height_m: float
    datum: HeightDatum


@dataclass(frozen=True, slots=True)
class NavState:
    """The companion's navigation estimate.

    ``source`` names the estimator honestly: ``"passthrough"`` means the newest GPS fix and the flight controller's
    own attitude, not a fused estimate. ``origin`` is the origin of ``pos_ned_m``. Airspeeds are None when unknown
    or stale; ``airspeed_tas_mps`` is None when no air density is known to convert the calibrated one.
    """

    time_us: int
    lat_deg: float
    lon_deg: float
    alt_msl_m: float
    pos_ned_m: Vec3  # about the navigation origin
    vel_ned_mps: Vec3
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    airspeed_cas_mps: float | None
    airspeed_tas_mps: float | None
    source: str
    healthy: bool
    origin: NavOrigin
    wind_ne_mps: tuple[float, float] | None = None  # the wind (towards north, east); None: not estimated


@dataclass(frozen=True, slots=True)
class MissionUpdate:
    """A mission has been received (downloaded from the flight controller, or loaded from a file), or cleared
    (``mission`` None). Emitted by the mission client; guidance flies the newest one."""

    time_us: int
    mission: Mission | None


@dataclass(frozen=True, slots=True)
class MissionCurrent:
    """The mission item the flight controller reports as current (MISSION_CURRENT.seq)."""

    time_us: int
    seq: int


@dataclass(frozen=True, slots=True)
class HoldTarget:
    """What the heading-and-altitude hold is asked to fly."""

    heading_rad: float
    alt_msl_m: float
    airspeed_mps: float


@dataclass(frozen=True, slots=True)
class AttitudeSetpoint:
    """An attitude-and-thrust demand for the flight controller's inner loops.

    ``time_us`` is the time of the newest sample the setpoint was computed from.
    """

    time_us: int
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    thrust: float  # normalised 0..1


class RequestedMode(enum.Enum):
    """A mode the daemon may ask for: its own (GUIDED / OFFBOARD), or a fallback on stopping ([control] on_stop)."""

    EXTERNAL = "external"
    LOITER = "loiter"
    RTL = "rtl"


@dataclass(frozen=True, slots=True)
class ModeRequest:
    """Ask the flight controller to enter a mode: the one that accepts external setpoints, or a fallback."""

    time_us: int
    reason: str
    mode: RequestedMode = RequestedMode.EXTERNAL


class EngageState(enum.Enum):
    """Whether the companion is flying the aircraft."""

    STANDBY = "standby"  # not in the external-control mode, or disarmed: nothing is sent
    HOLDING = "holding"  # PX4, armed and healthy outside OFFBOARD: hold setpoints stream (proof of life), no steering
    WAITING = "waiting"  # in the right mode, but the estimate or inputs are not good enough: nothing is sent
    CONTROLLING = "controlling"  # setpoints are being sent


@dataclass(frozen=True, slots=True)
class EngageEvent:
    """A change of engagement, with the reason in words."""

    time_us: int
    state: EngageState
    reason: str


@dataclass(frozen=True, slots=True)
class TrackEstimate:
    """A trajectory tracker's estimate from GPS fixes (LKF, EKF or UKF on a constant-velocity model), beside the
    navigation estimate; positions about the navigation origin."""

    time_us: int
    kind: str
    pos_ne_m: tuple[float, float]
    vel_ne_mps: tuple[float, float]
    pos_sigma_m: float  # sqrt of the larger horizontal position variance


@dataclass(frozen=True, slots=True)
class GuidanceOutput:
    """What a guidance law makes of one navigation state: the setpoint, and its internals for the log."""

    setpoint: AttitudeSetpoint
    diagnostics: Mapping[str, float] = field(default_factory=lambda: EMPTY_DIAGNOSTICS)


@dataclass(frozen=True, slots=True)
class StepResult:
    """Everything one ``core.step(sample)`` produced.

    ``nav`` is set when the step made a new navigation estimate (a setpoint tick); ``diagnostics`` holds the
    estimator's and guidance's internals, keyed ``"nav.NAME"`` and ``"guidance.NAME"`` (read-only mapping).
    """

    time_us: int
    nav: NavState | None = None
    setpoint: AttitudeSetpoint | None = None
    mode_request: ModeRequest | None = None
    events: tuple[EngageEvent, ...] = ()
    track: TrackEstimate | None = None
    diagnostics: Mapping[str, float] = field(default_factory=lambda: EMPTY_DIAGNOSTICS)
    mission_seq: int | None = None  # guidance has moved on to this mission item (the shell tells the FC)


Sample = (ImuSample | GpsFix | AirData | BaroSample | FcStatus | FcHealth | FcAttitude | FcPosition | FcReboot
          | MissionUpdate | MissionCurrent)


class _Factory:
    """The default of a parameter whose field has a default factory (shown as the generated __init__ shows it)."""

    def __repr__(self) -> str:
        return "<factory>"


_FACTORY = _Factory()


def fast_frozen_init(cls: type) -> None:
    """Give a frozen, slotted dataclass an ``__init__`` that stores each field through its slot directly, as the
    generated one does through ``object.__setattr__`` (same parameters, defaults and default factories, the same
    result; still frozen): about 40% less per construction, and samples and step results are built for every
    message (``tests/unit/test_types_init.py`` compares the two)."""
    if hasattr(cls, "__post_init__"):
        return  # the generated __init__ calls it; this one would not
    ns: dict[str, Any] = {"_MISSING": _FACTORY}
    params: list[str] = []
    body: list[str] = []
    for f in dataclasses.fields(cls):
        if not f.init or f.kw_only:
            return  # not needed here: such a class keeps its generated __init__
        ns[f"_set_{f.name}"] = getattr(cls, f.name).__set__
        if f.default is not dataclasses.MISSING:
            ns[f"_default_{f.name}"] = f.default
            params.append(f"{f.name}=_default_{f.name}")
        elif f.default_factory is not dataclasses.MISSING:
            ns[f"_factory_{f.name}"] = f.default_factory
            params.append(f"{f.name}=_MISSING")
            body.append(f"if {f.name} is _MISSING: {f.name} = _factory_{f.name}()")
        else:
            params.append(f.name)
        body.append(f"_set_{f.name}(self, {f.name})")
    exec(f"def __init__(self, {', '.join(params)}):\n" + "".join(f"    {line}\n" for line in body or ["pass"]), ns)
    init = ns["__init__"]
    old = cls.__init__  # type: ignore[misc]
    init.__qualname__, init.__module__, init.__annotations__ = old.__qualname__, old.__module__, old.__annotations__
    cls.__init__ = init  # type: ignore[misc]


def _frozen_slotted(obj: object) -> bool:
    return (isinstance(obj, type) and dataclasses.is_dataclass(obj) and obj.__module__ == __name__
            and obj.__dataclass_params__.frozen and "__slots__" in vars(obj))  # type: ignore[attr-defined]


FAST_INIT = tuple(obj for obj in list(globals().values()) if _frozen_slotted(obj))
for _cls in FAST_INIT:
    fast_frozen_init(_cls)
del _cls

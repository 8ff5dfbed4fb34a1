"""The flight controller's parameters and the MAVLink parameter protocol
(https://mavlink.io/en/services/parameter.html): PARAM_REQUEST_LIST, PARAM_REQUEST_READ (by name or index) and
PARAM_SET, each answered with PARAM_VALUE.

A realistic subset per profile, typed as the firmware types it (MAV_PARAM_TYPE_*), the values read from the profile
so what is reported is what is flown. Some drive the emulator when set (:data:`APPLY`): the cruise airspeed
(ArduPlane TRIM_ARSPD_CM, PX4 FW_AIRSPD_TRIM), the loiter radius, the guided/offboard-loss timeout, the roll limit,
the throttle slew. Integer values go out as the firmware encodes them: ArduPilot casts them to float
(MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST), PX4 copies their bytes into the float (PARAM_ENCODE_BYTEWISE).
An unknown name or index gets no answer (as both firmwares do); a PARAM_SET of an integer is rounded and clamped to
its type.
"""

from __future__ import annotations

import dataclasses
import math
import struct
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl.fc.profile import FcProfile

REAL32 = mavlink.MAV_PARAM_TYPE_REAL32
INT8 = mavlink.MAV_PARAM_TYPE_INT8
INT16 = mavlink.MAV_PARAM_TYPE_INT16
INT32 = mavlink.MAV_PARAM_TYPE_INT32
_INT_RANGE = {INT8: (-(2**7), 2**7 - 1), INT16: (-(2**15), 2**15 - 1), INT32: (-(2**31), 2**31 - 1)}


@dataclass(frozen=True, slots=True)
class Param:
    name: str
    type: int  # MAV_PARAM_TYPE_*
    value: float


def coerce(ptype: int, value: float) -> float:
    """The value as the firmware stores it: integers rounded and clamped to their type."""
    if ptype in _INT_RANGE:
        lo, hi = _INT_RANGE[ptype]
        return float(max(lo, min(hi, round(value)))) if math.isfinite(value) else 0.0
    return float(struct.unpack("<f", struct.pack("<f", value))[0])


def encode_bytewise(ptype: int, value: float) -> float:
    """PX4's encoding: an integer's bytes copied into the float field."""
    if ptype in _INT_RANGE:
        return float(struct.unpack("<f", struct.pack("<i", int(value)))[0])
    return value


def decode_bytewise(ptype: int, raw: float) -> float:
    if ptype in _INT_RANGE:
        return float(struct.unpack("<i", struct.pack("<f", raw))[0])
    return raw


def arduplane_params(p: FcProfile) -> list[Param]:
    streams = [Param(f"SR{port}_{group}", INT16, rate) for port in (0, 1, 2)
               for group, rate in (("EXT_STAT", 1), ("EXTRA1", 1), ("EXTRA2", 1), ("EXTRA3", 1), ("POSITION", 1),
                                   ("RAW_SENS", 1), ("RC_CHAN", 1), ("PARAMS", 10))]
    return [
        Param("SYSID_THISMAV", INT16, 1), Param("SYSID_MYGCS", INT16, 255), Param("SCHED_LOOP_RATE", INT16,
                                                                                    p.loop_rate_hz),
        *streams,
        Param("FS_SHORT_ACTN", INT8, 0), Param("FS_SHORT_TIMEOUT", REAL32, 1.5),
        Param("FS_LONG_ACTN", INT8, 0), Param("FS_LONG_TIMEOUT", REAL32, 5.0), Param("FS_GCS_ENABL", INT8, 0),
        Param("THR_FAILSAFE", INT8, 1), Param("GUID_TIMEOUT", REAL32, p.guided_timeout_s),
        Param("ARSPD_FBW_MIN", INT16, 9), Param("ARSPD_FBW_MAX", INT16, 22),
        Param("TRIM_ARSPD_CM", INT32, round(p.cruise_airspeed_mps * 100)), Param("ARSPD_USE", INT8, 1),
        Param("TRIM_THROTTLE", INT8, 45), Param("THR_MAX", INT8, 100), Param("THR_MIN", INT8, 0),
        Param("THR_SLEWRATE", INT8, round(p.throttle_slew_per_s * 100)),
        Param("LIM_ROLL_CD", INT16, round(math.degrees(p.roll_limit_rad) * 100)),
        Param("LIM_PITCH_MAX", INT16, round(math.degrees(p.pitch_max_rad) * 100)),
        Param("LIM_PITCH_MIN", INT16, round(math.degrees(p.pitch_min_rad) * 100)),
        Param("WP_RADIUS", INT16, 90), Param("WP_LOITER_RAD", INT16, round(p.nav.loiter_radius_m)),
        Param("RTL_RADIUS", INT16, 0), Param("ALT_HOLD_RTL", INT32, -1),
        Param("NAVL1_PERIOD", REAL32, 17.0), Param("NAVL1_DAMPING", REAL32, 0.75),
    ]


def px4_params(p: FcProfile) -> list[Param]:
    return [
        Param("MAV_SYS_ID", INT32, 1), Param("MAV_0_MODE", INT32, 2), Param("MAV_0_RATE", INT32, 1200),
        Param("MAV_1_MODE", INT32, 0), Param("COM_OF_LOSS_T", REAL32, p.guided_timeout_s),
        Param("COM_OBL_RC_ACT", INT32, 6), Param("COM_DL_LOSS_T", INT32, 10), Param("NAV_DLL_ACT", INT32, 0),
        Param("COM_RC_LOSS_T", REAL32, 0.5),
        Param("FW_AIRSPD_MIN", REAL32, 10.0), Param("FW_AIRSPD_MAX", REAL32, 20.0),
        Param("FW_AIRSPD_TRIM", REAL32, p.cruise_airspeed_mps), Param("FW_THR_TRIM", REAL32, 0.6),
        Param("FW_THR_SLEW_MAX", REAL32, 0.0),
        Param("FW_R_LIM", REAL32, math.degrees(p.roll_limit_rad)),
        Param("FW_P_LIM_MAX", REAL32, math.degrees(p.pitch_max_rad)),
        Param("FW_P_LIM_MIN", REAL32, math.degrees(p.pitch_min_rad)),
        Param("NAV_ACC_RAD", REAL32, 10.0), Param("NAV_LOITER_RAD", REAL32, p.nav.loiter_radius_m),
        Param("NPFG_PERIOD", REAL32, 10.0), Param("NPFG_DAMPING", REAL32, 0.7),
        Param("RTL_RETURN_ALT", REAL32, 60.0), Param("MIS_TAKEOFF_ALT", REAL32, 10.0),
    ]


PARAMS: dict[str, Callable[[FcProfile], list[Param]]] = {"arduplane": arduplane_params, "px4": px4_params}


def _loiter(p: FcProfile, radius_m: float) -> FcProfile:
    """WP_LOITER_RAD / NAV_LOITER_RAD: the radius, its sign the direction (< 0 counter-clockwise)."""
    nav = dataclasses.replace(p.nav, loiter_radius_m=max(abs(radius_m), 1.0), loiter_clockwise=radius_m >= 0)
    return dataclasses.replace(p, nav=nav)


# name -> (profile, stored value) -> the profile the emulator flies from then on
APPLY: dict[str, Callable[[FcProfile, float], FcProfile]] = {
    "TRIM_ARSPD_CM": lambda p, v: dataclasses.replace(p, cruise_airspeed_mps=v / 100.0),
    "FW_AIRSPD_TRIM": lambda p, v: dataclasses.replace(p, cruise_airspeed_mps=v),
    "WP_LOITER_RAD": _loiter,
    "NAV_LOITER_RAD": _loiter,
    "GUID_TIMEOUT": lambda p, v: dataclasses.replace(p, guided_timeout_s=max(v, 0.1)),
    "COM_OF_LOSS_T": lambda p, v: dataclasses.replace(p, guided_timeout_s=max(v, 0.1)),
    "LIM_ROLL_CD": lambda p, v: dataclasses.replace(p, roll_limit_rad=math.radians(v / 100.0)),
    "FW_R_LIM": lambda p, v: dataclasses.replace(p, roll_limit_rad=math.radians(v)),
    "THR_SLEWRATE": lambda p, v: dataclasses.replace(p, throttle_slew_per_s=max(v, 1.0) / 100.0),
}


class ParamProtocol:
    """The parameter table and its messages. ``bytewise``: PX4's integer encoding, else ArduPilot's C cast.
    ``on_set(name, value)`` is told of every accepted PARAM_SET."""

    def __init__(self, params: list[Param], *, bytewise: bool,
                 on_set: Callable[[str, float], None] | None = None) -> None:
        self._params = {q.name: q for q in params}
        self._names = [q.name for q in params]
        self.bytewise = bytewise
        self.on_set = on_set
        self.sets = 0

    def __contains__(self, name: str) -> bool:
        return name in self._params

    def get(self, name: str) -> float:
        return self._params[name].value

    def set(self, name: str, value: float) -> float:
        """Store a value (coerced to its type); the stored value."""
        q = self._params[name]
        stored = coerce(q.type, value)
        self._params[name] = dataclasses.replace(q, value=stored)
        self.sets += 1
        if self.on_set:
            self.on_set(name, stored)
        return stored

    def value_message(self, name: str) -> Any:
        q = self._params[name]
        raw = encode_bytewise(q.type, q.value) if self.bytewise else q.value
        return mavlink.MAVLink_param_value_message(name.encode(), raw, q.type, len(self._names),
                                                   self._names.index(name))

    def handle(self, msg: Any, _t: float) -> list[Any]:
        kind = msg.get_type()
        if kind == "PARAM_REQUEST_LIST":
            return [self.value_message(n) for n in self._names]
        if kind == "PARAM_REQUEST_READ":
            if msg.param_index >= 0:
                if msg.param_index >= len(self._names):
                    return []
                return [self.value_message(self._names[msg.param_index])]
            name = _param_id(msg.param_id)
            return [self.value_message(name)] if name in self._params else []
        if kind == "PARAM_SET":
            name = _param_id(msg.param_id)
            if name not in self._params:
                return []
            q = self._params[name]
            value = decode_bytewise(q.type, msg.param_value) if self.bytewise else float(msg.param_value)
            self.set(name, value)
            return [self.value_message(name)]
        return []


def _param_id(raw: Any) -> str:
    text = raw.decode("ascii", "replace") if isinstance(raw, bytes) else str(raw)
    return text.split("\x00", 1)[0]

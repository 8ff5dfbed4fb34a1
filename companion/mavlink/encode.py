"""Typed outputs -> MAVLink messages. Every unit conversion of outgoing fields happens here.

SET_ATTITUDE_TARGET profiles (see docs/mavlink.md):
- ``arduplane``: type_mask 132 and yaw 0 in q. ArduPlane inverts the mask: with bit 128 set, each *cleared* rate
  bit selects that axis from q, so 132 means roll + pitch + thrust, and the rudder stays with ArduPlane's own yaw
  controller. With mask 7 ArduPlane would write the yaw of q straight to the rudder (4500 cdeg = full); the zero
  yaw in q makes even that reading harmless.
- ``px4``: type_mask 7 (attitude + thrust, body rates ignored), yaw of q = the setpoint's yaw, sent continuously
  (before OFFBOARD too: the hold setpoints of the proof of life, see ``companion/engage.py``). Mode requests carry
  PX4's main and sub mode in param2 and param3 (:func:`set_mode`).
"""

from __future__ import annotations

import math
from typing import Any

from companion.geo import euler_to_quat
from companion.mavlink.dialect import mavlink
from companion.types import AttitudeSetpoint, Profile

MASK_IGNORE_ROLL_RATE = 1
MASK_IGNORE_PITCH_RATE = 2
MASK_IGNORE_YAW_RATE = 4
MASK_IGNORE_THRUST = 64
MASK_IGNORE_ATTITUDE = 128
MASK_ATTITUDE_THRUST = MASK_IGNORE_ROLL_RATE | MASK_IGNORE_PITCH_RATE | MASK_IGNORE_YAW_RATE  # 7
MASK_ARDUPLANE_ROLL_PITCH_THRUST = MASK_IGNORE_ATTITUDE | MASK_IGNORE_YAW_RATE  # 132

PROFILE_MASKS = {Profile.ARDUPLANE: MASK_ARDUPLANE_ROLL_PITCH_THRUST, Profile.PX4: MASK_ATTITUDE_THRUST}


def set_attitude_target(
    sp: AttitudeSetpoint, profile: Profile, target_system: int, target_component: int
) -> Any:
    """SET_ATTITUDE_TARGET for a setpoint; ``time_boot_ms`` echoes the newest sample it was computed from."""
    if not all(math.isfinite(v) for v in (sp.roll_rad, sp.pitch_rad, sp.yaw_rad, sp.thrust)):
        raise ValueError(f"refusing to encode a non-finite setpoint {sp}")
    yaw = 0.0 if profile is Profile.ARDUPLANE else sp.yaw_rad
    q = euler_to_quat(sp.roll_rad, sp.pitch_rad, yaw)
    return mavlink.MAVLink_set_attitude_target_message(
        time_boot_ms=(sp.time_us // 1000) & 0xFFFFFFFF,
        target_system=target_system,
        target_component=target_component,
        type_mask=PROFILE_MASKS[profile],
        q=list(q),
        body_roll_rate=0.0,
        body_pitch_rate=0.0,
        body_yaw_rate=0.0,
        thrust=min(max(sp.thrust, 0.0), 1.0),
    )


def heartbeat() -> Any:
    """Our heartbeat: an onboard controller, not an autopilot."""
    return mavlink.MAVLink_heartbeat_message(
        type=mavlink.MAV_TYPE_ONBOARD_CONTROLLER,
        autopilot=mavlink.MAV_AUTOPILOT_INVALID,
        base_mode=0,
        custom_mode=0,
        system_status=mavlink.MAV_STATE_ACTIVE,
        mavlink_version=3,
    )


def command_long(target_system: int, target_component: int, command: int, *params: float) -> Any:
    p = [*params, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0][:7]
    return mavlink.MAVLink_command_long_message(target_system, target_component, command, 0, *p)


def set_message_interval(target_system: int, target_component: int, msg_id: int, rate_hz: float) -> Any:
    interval_us = -1.0 if rate_hz <= 0 else 1e6 / rate_hz
    return command_long(target_system, target_component, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, interval_us)


def set_mode(target_system: int, target_component: int, custom_mode: int,
             profile: Profile = Profile.ARDUPLANE) -> Any:
    """MAV_CMD_DO_SET_MODE with a custom mode. ArduPilot: param2 = the mode number. PX4: param2 = the main mode,
    param3 = the sub mode (the custom mode unpacked: main << 16 | sub << 24, px4_custom_mode.h)."""
    if profile is Profile.PX4:
        main, sub = (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
        return command_long(target_system, target_component, mavlink.MAV_CMD_DO_SET_MODE,
                            mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, float(main), float(sub))
    return command_long(
        target_system, target_component, mavlink.MAV_CMD_DO_SET_MODE,
        mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, float(custom_mode),
    )


def timesync_reply(tc1_ns: int, ts1: int) -> Any:
    return mavlink.MAVLink_timesync_message(tc1=tc1_ns, ts1=ts1)


STATUSTEXT_MAX_CHARS = 50  # the MAVLink 1 field; longer texts are cut (no chunking: the ground station shows one line)


def statustext(severity: int, text: str) -> Any:
    """STATUSTEXT to the ground station (the flight controller forwards it); ``severity`` is a MAV_SEVERITY."""
    data = text.encode("ascii", errors="replace")[:STATUSTEXT_MAX_CHARS]
    return mavlink.MAVLink_statustext_message(severity=severity, text=data)

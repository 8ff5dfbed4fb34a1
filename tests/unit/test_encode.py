"""Setpoints -> SET_ATTITUDE_TARGET per autopilot profile."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from companion.geo import quat_to_euler
from companion.mavlink import encode
from companion.types import AttitudeSetpoint, Profile


def _wire(msg: object) -> object:
    return mavlink.MAVLink(None).parse_buffer(msg.pack(mavlink.MAVLink(None, 1, 191)))[0]  # type: ignore[attr-defined]


SP = AttitudeSetpoint(12_345_678, math.radians(25), math.radians(4), math.radians(120), 0.62)


def test_arduplane_profile_mask_132_and_no_yaw_in_q() -> None:
    m = _wire(encode.set_attitude_target(SP, Profile.ARDUPLANE, 1, 1))
    assert m.type_mask == 132
    # ArduPlane's reading: inverted mask, bits 0b10000111: attitude bit set, roll and pitch rate bits clear
    use = (~m.type_mask) & 0b10000111
    assert use & 1 and use & 2 and not use & 4 and not use & 128
    roll, pitch, yaw = quat_to_euler(tuple(m.q))
    assert (roll, pitch, yaw) == pytest.approx((SP.roll_rad, SP.pitch_rad, 0.0), abs=1e-6)
    assert m.thrust == pytest.approx(0.62)
    assert m.time_boot_ms == 12_345


def test_px4_profile_mask_7_with_yaw() -> None:
    m = _wire(encode.set_attitude_target(SP, Profile.PX4, 1, 1))
    assert m.type_mask == 7
    assert quat_to_euler(tuple(m.q)) == pytest.approx((SP.roll_rad, SP.pitch_rad, SP.yaw_rad), abs=1e-6)
    assert abs(sum(c * c for c in m.q) - 1.0) < 1e-6


def test_thrust_is_clamped_and_nan_refused() -> None:
    m = _wire(encode.set_attitude_target(AttitudeSetpoint(0, 0, 0, 0, 1.7), Profile.PX4, 1, 1))
    assert m.thrust == 1.0
    with pytest.raises(ValueError, match="non-finite"):
        encode.set_attitude_target(AttitudeSetpoint(0, float("nan"), 0, 0, 0.5), Profile.PX4, 1, 1)


def test_heartbeat_is_an_onboard_controller() -> None:
    m = _wire(encode.heartbeat())
    assert (m.type, m.autopilot) == (mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_AUTOPILOT_INVALID)


def test_commands() -> None:
    m = _wire(encode.set_message_interval(1, 1, 30, 25.0))
    assert (m.command, m.param1, m.param2) == (511, 30.0, 40000.0)
    m = _wire(encode.set_mode(1, 1, 15))
    assert (m.command, m.param1, m.param2) == (176, 1.0, 15.0)

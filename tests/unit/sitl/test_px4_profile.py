"""The emulated flight controller's PX4 profile: custom modes, default streams, GPS time 0, HIGHRES_IMU without
biases, refused streams, OFFBOARD only after a setpoint stream, the offboard-loss failsafe, the mask reading."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from companion.geo import euler_to_quat
from sitl.fc.px4 import OFFBOARD_REFUSED, PX4, PX4_MODES
from sitl.run import LOOP_HZ, Simulation
from sitl.scenario import parse_scenario

SET_MODE, SET_INTERVAL = mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL


def sim(mode: str = "POSCTL", **imu: float) -> Simulation:
    sc = parse_scenario({"scenario": {"name": "t"}, "autopilot": {"profile": "px4"}, "start": {"mode": mode},
                         "sensors": {"imu": imu}}, Path("t.toml"), frozenset())
    return Simulation(sc)


def sat(roll_deg: float, pitch_deg: float, yaw_deg: float, thrust: float, mask: int = 7) -> Any:
    q = euler_to_quat(math.radians(roll_deg), math.radians(pitch_deg), math.radians(yaw_deg))
    return mavlink.MAVLink_set_attitude_target_message(0, 1, 1, mask, list(q), 0, 0, 0, thrust)


def command(cmd: int, *params: float) -> Any:
    p = [*params, 0, 0, 0, 0, 0, 0, 0][:7]
    return mavlink.MAVLink_command_long_message(1, 1, cmd, 0, *p)


def fly(s: Simulation, seconds: float, msg: Any | None = None, every: int = 2) -> list[Any]:
    out = []
    for k in range(round(seconds * LOOP_HZ)):
        if msg is not None and k % every == 0:
            s.server.handle(msg, s.time_s)
        out.extend(s.step())
    return out


def answers(s: Simulation) -> list[Any]:
    return [m for m in s.server.due_messages(s.time_s) if m.get_type() in ("COMMAND_ACK", "STATUSTEXT")]


def test_heartbeat_is_px4_with_packed_custom_modes() -> None:
    s = sim("AUTO.LOITER")
    hb = s.server.message("HEARTBEAT", 0.0)
    assert (hb.autopilot, hb.type) == (mavlink.MAV_AUTOPILOT_PX4, mavlink.MAV_TYPE_FIXED_WING)
    assert hb.custom_mode == 50593792 == 4 << 16 | 3 << 24  # AUTO.LOITER, as the recording's heartbeats say
    assert PX4_MODES["OFFBOARD"] == 393216 == 6 << 16
    assert PX4_MODES["AUTO.TAKEOFF"] == 33816576


def test_offboard_refused_without_a_setpoint_stream() -> None:
    s = sim()
    fly(s, 1.0)
    s.server.handle(command(SET_MODE, 1, 6), s.time_s)
    out = answers(s)
    assert [(m.command, m.result) for m in out if m.get_type() == "COMMAND_ACK"] == [(SET_MODE, 2)]
    assert [m.text for m in out if m.get_type() == "STATUSTEXT"] == [OFFBOARD_REFUSED]
    assert s.fc.mode == "POSCTL" and s.fc.stats.guided_refusals == 1


@pytest.mark.parametrize(("every_loops", "seconds", "accepted"), [
    (10, 1.2, True),  # 5 Hz for 1.2 s
    (10, 0.8, False),  # 5 Hz, but under a second
    (30, 2.0, False),  # 1.7 Hz: not above PX4's 2 Hz
])
def test_offboard_needs_more_than_2_hz_for_1_s(every_loops: int, seconds: float, accepted: bool) -> None:
    s = sim()
    fly(s, seconds, sat(0, 3, 0, 0.5), every=every_loops)
    s.server.handle(sat(0, 3, 0, 0.5), s.time_s)
    s.server.handle(command(SET_MODE, 1, 6), s.time_s)
    (ack,) = [m for m in answers(s) if m.get_type() == "COMMAND_ACK"]
    assert ack.result == (0 if accepted else 2)
    assert s.fc.mode == ("OFFBOARD" if accepted else "POSCTL")
    assert s.fc.stats.set_attitude_targets == 0  # none flown before OFFBOARD


def test_offboard_flies_the_setpoints_then_fails_safe_to_hold_after_com_of_loss_t() -> None:
    s = sim()
    fly(s, 1.5, sat(0, 3, 0, 0.5))
    s.server.handle(command(SET_MODE, 1, 6), s.time_s)
    assert s.fc.mode == "OFFBOARD"
    fly(s, 4.0, sat(25, 3, 45, 0.6))
    assert math.degrees(s.truth.roll_rad) == pytest.approx(25.0, abs=1.0)
    assert s.fc.demands.rudder == 0.0, "PX4 keeps its own turn coordination: q's yaw never reaches the rudder"
    assert s.fc.throttle == pytest.approx(0.6, abs=1e-6)
    t_last = s.time_s - 2 / LOOP_HZ  # the last setpoint went in two loops before the end (every second loop)
    fly(s, 0.9)
    assert s.fc.mode == "OFFBOARD"
    fly(s, 0.2)
    assert s.fc.mode == "AUTO.LOITER" and s.fc.stats.setpoint_losses == 1
    ((t_loss, _),) = [c for c in s.fc.stats.mode_changes if c[1] == "AUTO.LOITER"]
    assert 1.0 < t_loss - t_last <= 1.0 + 1.5 / LOOP_HZ
    assert s.server.message("HEARTBEAT", s.time_s).custom_mode == PX4_MODES["AUTO.LOITER"]


def test_mask_bits_ignore_attitude_and_thrust() -> None:
    msg = sat(20, 5, 0, 0.7, mask=7)
    roll, pitch = math.radians(20), math.radians(5)
    assert PX4.attitude_target_axes(msg, roll, pitch, 0.0) == pytest.approx(
        {"roll": roll, "pitch": pitch, "throttle": 0.7})
    assert PX4.attitude_target_axes(sat(20, 5, 0, 0.7, mask=7 | 64), roll, pitch, 0.0).keys() == {"roll", "pitch"}
    assert PX4.attitude_target_axes(sat(20, 5, 0, 0.7, mask=7 | 128), roll, pitch, 0.0).keys() == {"throttle"}
    big = PX4.attitude_target_axes(msg, math.radians(80), math.radians(-60), 0.0)
    assert (math.degrees(big["roll"]), math.degrees(big["pitch"])) == pytest.approx((50.0, -30.0))


def test_raw_imu_and_airspeed_refused_with_result_4_others_accepted_at_any_rate() -> None:
    s = sim()
    for msg_id in (mavlink.MAVLINK_MSG_ID_RAW_IMU, mavlink.MAVLINK_MSG_ID_AIRSPEED,
                   mavlink.MAVLINK_MSG_ID_SCALED_PRESSURE):
        s.server.handle(command(SET_INTERVAL, msg_id, 100_000), 0.0)
    s.server.handle(command(SET_INTERVAL, mavlink.MAVLINK_MSG_ID_HIGHRES_IMU, 4000), 0.0)  # 250 Hz
    assert [(m.command, m.result) for m in answers(s)] == [(SET_INTERVAL, 4), (SET_INTERVAL, 4),
                                                           (SET_INTERVAL, 0), (SET_INTERVAL, 0)]
    out = fly(s, 2.0)
    assert sum(m.get_type() == "SCALED_PRESSURE" for m in out) == 20
    assert sum(m.get_type() == "HIGHRES_IMU" for m in out) == 100  # 250 asked, capped by the 50 Hz loop


def test_gps_time_is_zero_and_highres_imu_has_the_biases_removed() -> None:
    s = sim(accel_bias_mps2=0.5, gyro_bias_radps=0.02, accel_sigma_mps2=0.0, gyro_sigma_radps=0.0)
    out = fly(s, 2.0)
    gps = [m for m in out if m.get_type() == "GPS_RAW_INT"]
    assert gps and all(m.time_usec == 0 for m in gps)
    assert any(m.fix_type == 3 for m in gps)
    imu = [m for m in out if m.get_type() == "HIGHRES_IMU"]
    raw = s.fc.readings.imu
    assert raw is not None
    last = imu[-1]
    assert (last.xgyro, last.ygyro, last.zgyro) == pytest.approx(tuple(g - 0.02 for g in raw.gyro_frd_radps),
                                                               abs=1e-6)
    assert (last.xacc, last.zacc) == pytest.approx((raw.accel_frd_mps2[0] - 0.5, raw.accel_frd_mps2[2] - 0.5),
                                                   abs=1e-6)
    assert last.time_usec == round(s.time_s * 1e6)  # HIGHRES_IMU's time is the boot clock

"""The emulated flight controller (ArduPlane profile): modes, arming, stream intervals, the mask read the ArduPlane
way, the 3 s lapse."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from companion.geo import euler_to_quat
from sitl.run import LOOP_HZ, Simulation
from sitl.scenario import parse_scenario


def sim(mode: str = "GUIDED") -> Simulation:
    sc = parse_scenario({"scenario": {"name": "t"}, "start": {"mode": mode}}, Path("t.toml"), frozenset())
    return Simulation(sc)


def sat(roll_deg: float, pitch_deg: float, yaw_deg: float, thrust: float, mask: int = 7) -> object:
    q = euler_to_quat(math.radians(roll_deg), math.radians(pitch_deg), math.radians(yaw_deg))
    return mavlink.MAVLink_set_attitude_target_message(0, 1, 1, mask, list(q), 0, 0, 0, thrust)


def fly(s: Simulation, seconds: float, msg: object | None = None, every: int = 2) -> None:
    for k in range(int(seconds * LOOP_HZ)):
        if msg is not None and k % every == 0:
            s.server.handle(msg, s.time_s)
        s.step()


def acks(s: Simulation) -> list[tuple[int, int]]:
    out = s.server.due_messages(s.time_s)
    return [(m.command, m.result) for m in out if m.get_type() == "COMMAND_ACK"]


def test_intervals_above_half_the_loop_rate_are_denied() -> None:
    s = sim()
    cmd = mavlink.MAV_CMD_SET_MESSAGE_INTERVAL
    s.server.handle(mavlink.MAVLink_command_long_message(1, 1, cmd, 0, 30, 20000, 0, 0, 0, 0, 0), 0.0)
    s.server.handle(mavlink.MAVLink_command_long_message(1, 1, cmd, 0, 30, 40000, 0, 0, 0, 0, 0), 0.0)
    s.server.handle(mavlink.MAVLink_command_long_message(1, 1, cmd, 0, 9999, 40000, 0, 0, 0, 0, 0), 0.0)
    assert acks(s) == [(cmd, mavlink.MAV_RESULT_DENIED), (cmd, mavlink.MAV_RESULT_ACCEPTED),
                       (cmd, mavlink.MAV_RESULT_UNSUPPORTED)]
    sent = 0
    for _ in range(50):
        sent += sum(m.get_type() == "ATTITUDE" for m in s.step())
    assert sent == 25  # one second at 25 Hz


def test_setpoints_only_in_guided_and_mode_and_arm_commands() -> None:
    s = sim("CRUISE")
    fly(s, 1.0, sat(30, 3, 0, 0.6))
    assert s.fc.stats.set_attitude_targets_ignored > 0
    assert abs(math.degrees(s.truth.roll_rad)) < 5
    s.server.handle(mavlink.MAVLink_command_long_message(1, 1, 176, 0, 1, 15, 0, 0, 0, 0, 0), s.time_s)
    s.server.handle(mavlink.MAVLink_command_long_message(1, 1, 400, 0, 0, 0, 0, 0, 0, 0, 0), s.time_s)
    assert acks(s) == [(176, 0), (400, 0)]
    assert s.fc.mode == "GUIDED" and s.fc.mode_number == 15 and not s.fc.armed


def test_mask_7_takes_yaw_as_rudder_mask_132_does_not() -> None:
    s = sim()
    fly(s, 2.0, sat(20, 3, 45, 0.6, mask=7))
    assert s.fc.demands.rudder == pytest.approx(1.0)  # 4500 cdeg = full rudder
    fly(s, 2.0, sat(20, 3, 0, 0.6, mask=7))
    assert s.fc.demands.rudder == 0.0
    fly(s, 2.0, sat(-20, 2, 45, 0.6, mask=132))
    assert s.fc.demands.rudder == 0.0
    assert math.degrees(s.truth.roll_rad) == pytest.approx(-20, abs=1)


def test_throttle_is_thrust_times_100_slewing_at_100_percent_per_second() -> None:
    s = sim()
    fly(s, 3.0, sat(0, 3, 0, 0.3))
    assert s.fc.throttle == pytest.approx(0.3)
    fly(s, 0.3, sat(0, 3, 0, 0.9))
    assert s.fc.throttle == pytest.approx(0.6, abs=0.03)
    mask_no_thrust = 7 | 64
    fly(s, 1.0, sat(0, 3, 0, 0.0, mask=mask_no_thrust))
    assert s.fc.throttle > 0.3  # thrust ignored: the autopilot's own speed control holds it


def test_after_3_s_without_setpoints_it_loiters_round_the_guided_entry_point() -> None:
    s = sim()
    fly(s, 2.0, sat(0, 3, 0, 0.5))
    fly(s, 2.9)
    assert s.fc.stats.guided_lapses == 0
    fly(s, 0.2)
    assert s.fc.stats.guided_lapses == 1
    assert s.fc.mode == "GUIDED"  # no mode change
    fly(s, 120.0)
    c = s.fc.orbit_center
    assert c is not None
    dist = math.hypot(s.truth.north_m - c[0], s.truth.east_m - c[1])
    assert dist == pytest.approx(s.fc.p.nav.loiter_radius_m, abs=15)

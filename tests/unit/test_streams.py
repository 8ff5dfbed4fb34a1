"""The stream service's bounded asking: refusals once with their fallback, observe-first plans, re-asks capped."""

from __future__ import annotations

from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from companion.mavlink.streams import MAX_REASKS, StreamManager, StreamState, plan_rates
from companion.types import Profile

FC = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
PARSER = mavlink.MAVLink(None)


def _fc(msg: Any) -> Any:
    return PARSER.parse_buffer(bytes(msg.pack(FC)))[0]


def _ack(result: int) -> Any:
    return _fc(mavlink.MAVLink_command_ack_message(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, result))


def _att(ms: int) -> Any:
    return _fc(mavlink.MAVLink_attitude_message(ms, 0, 0, 0, 0, 0, 0))


def test_px4_plan_substitutes_what_px4_lacks() -> None:
    rates = plan_rates(Profile.PX4, {"raw_imu": 25.0, "highres_imu": 0.0, "airspeed": 10.0, "vfr_hud": 10.0,
                                     "attitude": 25.0, "heartbeat": 0.0})
    assert rates == {"HIGHRES_IMU": 25.0, "VFR_HUD": 10.0, "ATTITUDE": 25.0}
    assert plan_rates(Profile.ARDUPLANE, {"raw_imu": 25.0, "airspeed": 10.0}) == {"RAW_IMU": 25.0, "AIRSPEED": 10.0}


def test_refused_stream_with_its_fallback_already_asked_for_adds_nothing() -> None:
    sent: list[Any] = []
    sm = StreamManager({"airspeed": 10.0, "vfr_hud": 10.0}, sent.append)
    sm.restart((1, 1), 0.0)
    assert len(sent) == 2
    sm.on_message(_ack(mavlink.MAV_RESULT_UNSUPPORTED), 0.1)  # answers AIRSPEED, the first asked
    sm.on_message(_ack(mavlink.MAV_RESULT_ACCEPTED), 0.1)
    assert len(sent) == 2 and sm.refusals() == {"AIRSPEED": {"result": 3, "fallback": "VFR_HUD"}}
    for k in range(100):  # 10 s in which nothing arrives: VFR_HUD is asked again, AIRSPEED never
        sm.tick(k * 100_000, 1.0 + k * 0.1)
    asked = [int(m.param1) for m in sent[2:]]
    assert asked and mavlink.MAVLINK_MSG_ID_AIRSPEED not in asked
    del sent[2:]
    # a different flight controller gets asked again
    sm.restart((2, 1), 20.0)
    assert len(sent) == 4 and sm.refused == {}


def test_observe_first_asks_only_for_what_falls_short_and_re_asks_at_most_max_reasks() -> None:
    sent: list[Any] = []
    sm = StreamManager({"attitude": 25.0, "scaled_pressure": 10.0}, sent.append, observe_first=True)
    sm.restart((1, 1), 0.0)
    assert sent == []
    t_ms = 0
    for k in range(2000):  # 40 s: ATTITUDE at 50 Hz, SCALED_PRESSURE never
        t_ms = k * 20
        sm.on_message(_att(t_ms), k * 0.02)
        while sent:
            sent.pop(0)
            sm.on_message(_ack(mavlink.MAV_RESULT_ACCEPTED), k * 0.02)
        sm.tick(t_ms * 1000, k * 0.02)
    s = sm.summary()
    assert s["ATTITUDE"]["state"] == "default" and s["ATTITUDE"]["requests"] == 0
    assert s["SCALED_PRESSURE"]["state"] == "short" and s["SCALED_PRESSURE"]["requests"] == 1 + MAX_REASKS
    assert sm.streams[mavlink.MAVLINK_MSG_ID_SCALED_PRESSURE].state is StreamState.SHORT
    assert not sm.all_streaming  # a short stream is not streaming

"""The emulated flight controller's ground-station protocols: missions, parameters, home, AUTOPILOT_VERSION; every
message goes through pack and parse, as a ground station (system 255, component 190) would send it."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl.fc.mission import ITEM_TIMEOUT_S, MAX_RETRIES
from sitl.fc.params import decode_bytewise
from sitl.run import Simulation
from sitl.scenario import parse_scenario

GCS = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
LAT, LON = -35.363261, 149.165230


def sim(profile: str = "arduplane", mode: str = "CRUISE") -> Simulation:
    sc = parse_scenario({"scenario": {"name": "t"}, "autopilot": {"profile": profile}, "start": {"mode": mode}},
                        Path("t.toml"), frozenset())
    return Simulation(sc)


def send(s: Simulation, msg: Any) -> list[Any]:
    """Send one message from the ground station; what the FC answers (no streams)."""
    for m in s.server.parse(bytes(msg.pack(GCS))):
        s.server.handle(m, s.time_s)
    out = list(s.server.outbox)
    s.server.outbox.clear()
    return out


def types(msgs: list[Any]) -> list[str]:
    return [m.get_type() for m in msgs]


def item_int(seq: int, lat: float, lon: float, alt: float, cmd: int = mavlink.MAV_CMD_NAV_WAYPOINT) -> Any:
    return mavlink.MAVLink_mission_item_int_message(1, 1, seq, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, cmd, 0, 1,
                                                    0, 0, 0, 0, round(lat * 1e7), round(lon * 1e7), alt)


def upload(s: Simulation, points: list[tuple[float, float, float]]) -> list[Any]:
    """The whole upload; the FC's answers in order."""
    got = send(s, mavlink.MAVLink_mission_count_message(1, 1, len(points)))
    answers = list(got)
    for seq, (lat, lon, alt) in enumerate(points):
        assert got[-1].seq == seq
        got = send(s, item_int(seq, lat, lon, alt))
        answers += got
    return answers


POINTS = [(LAT, LON, 0.0), (LAT + 0.002, LON, 100.0), (LAT + 0.002, LON + 0.003, 120.0), (LAT, LON + 0.003, 80.0)]


def test_arduplane_upload_asks_with_mission_request_and_item_0_is_home() -> None:
    s = sim()
    answers = upload(s, [(0.0, 0.0, 0.0), *POINTS[1:]])
    assert types(answers) == ["MISSION_REQUEST"] * 4 + ["MISSION_ACK"]
    assert [m.seq for m in answers[:4]] == [0, 1, 2, 3]
    assert answers[-1].type == mavlink.MAV_MISSION_ACCEPTED and answers[-1].target_system == 255
    assert answers[-1].target_component == 190
    count = send(s, mavlink.MAVLink_mission_request_list_message(1, 1))
    assert types(count) == ["MISSION_COUNT"] and count[0].count == 4
    items = [send(s, mavlink.MAVLink_mission_request_int_message(1, 1, k))[0] for k in range(4)]
    assert items[0].x == round(LAT * 1e7) and items[0].y == round(LON * 1e7)  # home, not the uploaded 0, 0
    assert items[0].frame == mavlink.MAV_FRAME_GLOBAL and items[0].z == 684.0
    assert [(m.x, m.y, m.z) for m in items[1:]] == [(round(a * 1e7), round(b * 1e7), c) for a, b, c in POINTS[1:]]
    assert [m.current for m in items] == [0, 1, 0, 0]  # the mission starts at 1
    floats = send(s, mavlink.MAVLink_mission_request_message(1, 1, 2))
    assert types(floats) == ["MISSION_ITEM"] and abs(floats[0].x - POINTS[2][0]) < 1e-6
    bad = send(s, mavlink.MAVLink_mission_request_int_message(1, 1, 4))
    assert types(bad) == ["MISSION_ACK"] and bad[0].type == mavlink.MAV_MISSION_INVALID_SEQUENCE
    current = [m for m in s.server.due_messages(s.time_s) if m.get_type() == "MISSION_CURRENT"]
    assert [(m.seq, m.total) for m in current] == [(1, 4)]


def test_px4_upload_asks_with_mission_request_int_and_keeps_every_item() -> None:
    s = sim("px4", "AUTO.LOITER")
    answers = upload(s, POINTS)
    assert types(answers) == ["MISSION_REQUEST_INT"] * 4 + ["MISSION_ACK"]
    assert send(s, mavlink.MAVLink_mission_request_list_message(1, 1))[0].count == 4
    first = send(s, mavlink.MAVLink_mission_request_int_message(1, 1, 0))[0]
    assert (first.x, first.current) == (round(LAT * 1e7), 1)


def test_out_of_sequence_item_is_asked_again_and_timeouts_retry_then_cancel() -> None:
    s = sim()
    send(s, mavlink.MAVLink_mission_count_message(1, 1, 3))
    send(s, item_int(0, LAT, LON, 0))
    again = send(s, item_int(2, LAT, LON, 50))  # 1 skipped
    assert types(again) == ["MISSION_REQUEST"] and again[0].seq == 1
    requests, acks = 0, []
    for _ in range(int((MAX_RETRIES + 2) * ITEM_TIMEOUT_S * 50)):
        for m in s.step():
            requests += m.get_type() == "MISSION_REQUEST"
            if m.get_type() == "MISSION_ACK":
                acks.append(m.type)
    assert requests == MAX_RETRIES
    assert acks == [mavlink.MAV_MISSION_OPERATION_CANCELLED]
    assert s.server.mission.uploads_cancelled == 1 and len(s.server.mission.items) == 1  # home only, as before


def test_partial_lists_fences_clear_and_set_current() -> None:
    s = sim()
    upload(s, POINTS)
    for msg in (mavlink.MAVLink_mission_write_partial_list_message(1, 1, 1, 2),
                mavlink.MAVLink_mission_request_partial_list_message(1, 1, 1, 2),
                mavlink.MAVLink_mission_count_message(1, 1, 2, mavlink.MAV_MISSION_TYPE_FENCE)):
        ack = send(s, msg)
        assert types(ack) == ["MISSION_ACK"] and ack[0].type == mavlink.MAV_MISSION_UNSUPPORTED
    assert len(s.server.mission.items) == 4  # untouched
    s.server.due_messages(s.time_s)
    send(s, mavlink.MAVLink_mission_set_current_message(1, 1, 3))
    current = [m for m in s.server.due_messages(s.time_s) if m.get_type() == "MISSION_CURRENT"]
    assert [m.seq for m in current] == [3]
    cmd = mavlink.MAV_CMD_DO_SET_MISSION_CURRENT
    acks = send(s, mavlink.MAVLink_command_long_message(1, 1, cmd, 0, 2, 0, 0, 0, 0, 0, 0))
    assert [(m.command, m.result) for m in acks] == [(cmd, mavlink.MAV_RESULT_ACCEPTED)]
    acks = send(s, mavlink.MAVLink_command_long_message(1, 1, cmd, 0, 9, 0, 0, 0, 0, 0, 0))
    assert [(m.command, m.result) for m in acks] == [(cmd, mavlink.MAV_RESULT_DENIED)]
    assert s.server.mission.current == 2
    ack = send(s, mavlink.MAVLink_mission_clear_all_message(1, 1))
    assert ack[0].type == mavlink.MAV_MISSION_ACCEPTED and len(s.server.mission.items) == 1


def test_no_mission_current_is_streamed_without_a_mission() -> None:
    s = sim()
    sent = [m.get_type() for _ in range(100) for m in s.step()]
    assert "MISSION_CURRENT" not in sent
    upload(s, POINTS)
    sent = [m.get_type() for _ in range(100) for m in s.step()]
    assert sent.count("MISSION_CURRENT") == 2  # 1 Hz, for two seconds


def test_params_list_read_set_typed_and_driving_the_cruise_airspeed() -> None:
    s = sim()
    values = send(s, mavlink.MAVLink_param_request_list_message(1, 1))
    names = [m.param_id for m in values]
    assert len(names) == values[0].param_count and len(set(names)) == len(names) > 40
    assert [m.param_index for m in values] == list(range(len(names)))
    by = {m.param_id: m for m in values}
    assert by["SR0_EXTRA1"].param_type == mavlink.MAV_PARAM_TYPE_INT16
    assert by["FS_SHORT_TIMEOUT"].param_type == mavlink.MAV_PARAM_TYPE_REAL32
    assert by["GUID_TIMEOUT"].param_value == 3.0 and by["ARSPD_FBW_MAX"].param_value == 22.0
    assert by["TRIM_ARSPD_CM"].param_value == 1200.0
    read = send(s, mavlink.MAVLink_param_request_read_message(1, 1, b"WP_LOITER_RAD", -1))
    assert [(m.param_id, m.param_value) for m in read] == [("WP_LOITER_RAD", 60.0)]
    assert send(s, mavlink.MAVLink_param_request_read_message(1, 1, b"", 3))[0].param_index == 3
    assert send(s, mavlink.MAVLink_param_request_read_message(1, 1, b"NO_SUCH", -1)) == []
    got = send(s, mavlink.MAVLink_param_set_message(1, 1, b"TRIM_ARSPD_CM", 1650.4, mavlink.MAV_PARAM_TYPE_INT32))
    assert [(m.param_id, m.param_value) for m in got] == [("TRIM_ARSPD_CM", 1650.0)]  # an integer
    assert s.fc.p.cruise_airspeed_mps == 16.5 and s.fc.own_target.airspeed_mps == 16.5
    send(s, mavlink.MAVLink_param_set_message(1, 1, b"GUID_TIMEOUT", 1.5, mavlink.MAV_PARAM_TYPE_REAL32))
    assert s.fc.p.guided_timeout_s == 1.5
    assert send(s, mavlink.MAVLink_param_set_message(1, 1, b"NO_SUCH", 1, mavlink.MAV_PARAM_TYPE_REAL32)) == []


def test_cruise_airspeed_set_by_parameter_is_flown() -> None:
    flown = []
    for cruise_cm in (None, 1500):
        s = sim()
        if cruise_cm is not None:
            send(s, mavlink.MAVLink_param_set_message(1, 1, b"TRIM_ARSPD_CM", cruise_cm, mavlink.MAV_PARAM_TYPE_INT32))
        for _ in range(40 * 50):
            s.step()
        flown.append(s.truth.airspeed_tas_mps)
    print(f"airspeed after 40 s: {flown[0]:.2f} m/s as set up, {flown[1]:.2f} m/s with TRIM_ARSPD_CM 1500")
    assert abs(flown[0] - 12.0) < 0.5
    assert flown[1] - flown[0] > 1.0  # the speed hold's proportional droop keeps it short of 15


def test_px4_params_encode_integers_bytewise() -> None:
    s = sim("px4", "AUTO.LOITER")
    by = {m.param_id: m for m in send(s, mavlink.MAVLink_param_request_list_message(1, 1))}
    com = by["COM_OBL_RC_ACT"]
    assert com.param_type == mavlink.MAV_PARAM_TYPE_INT32 and decode_bytewise(com.param_type, com.param_value) == 6
    assert by["FW_AIRSPD_TRIM"].param_value == 12.0 and by["COM_OF_LOSS_T"].param_value == 1.0
    send(s, mavlink.MAVLink_param_set_message(1, 1, b"COM_OF_LOSS_T", 0.7, mavlink.MAV_PARAM_TYPE_REAL32))
    assert math.isclose(s.fc.p.guided_timeout_s, 0.7, rel_tol=1e-6)


def test_autopilot_version_home_and_command_int() -> None:
    s = sim()
    out = send(s, mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0, 0))
    assert types(out) == ["AUTOPILOT_VERSION", "COMMAND_ACK"] and out[1].result == mavlink.MAV_RESULT_ACCEPTED
    caps = out[0].capabilities
    for bit in (mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT, mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT,
                mavlink.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET, mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2,
                mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT, mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST):
        assert caps & bit == bit
    assert caps & mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE == 0
    cap = send(s, mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 0, 1,
                                                       0, 0, 0, 0, 0, 0))
    assert types(cap) == ["AUTOPILOT_VERSION", "COMMAND_ACK"]
    home = send(s, mavlink.MAVLink_command_int_message(1, 1, mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_CMD_DO_SET_HOME,
                                                       0, 0, 0, 0, 0, 0, round((LAT + 0.001) * 1e7),
                                                       round(LON * 1e7), 600.0))
    assert types(home) == ["HOME_POSITION", "COMMAND_ACK"] and home[1].result == mavlink.MAV_RESULT_ACCEPTED
    assert home[0].latitude == round((LAT + 0.001) * 1e7) and abs(home[0].x - 111.0) < 1.0
    item0 = send(s, mavlink.MAVLink_mission_request_int_message(1, 1, 0))[0]
    assert (item0.x, item0.z) == (round((LAT + 0.001) * 1e7), 600.0)
    mode = send(s, mavlink.MAVLink_command_int_message(1, 1, 0, mavlink.MAV_CMD_DO_SET_MODE, 0, 0, 1, 12, 0, 0, 0,
                                                       0, 0))
    assert mode[0].result == mavlink.MAV_RESULT_ACCEPTED and s.fc.mode == "LOITER"
    bad = send(s, mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_DO_SET_HOME, 0, 0, 0, 0, 0, 0, 0, 0))
    assert bad[0].result == mavlink.MAV_RESULT_DENIED  # 0, 0 is no home


def test_timesync_request_is_answered_with_boot_time_and_answers_go_to_the_asking_link() -> None:
    s = sim()
    for _ in range(25):
        s.step()
    req = mavlink.MAVLink_timesync_message(0, 123456789)
    for m in s.server.parse(bytes(req.pack(GCS))):
        s.server.handle(m, s.time_s, link=1)
    assert [m.get_type() for m in s.server.outbox] == []  # nothing for the companion's link
    got = s.server.answers(1)
    assert [(m.tc1, m.ts1) for m in got] == [(500_000_000, 123456789)]
    assert s.server.answers(1) == []
    assert send(s, mavlink.MAVLink_timesync_message(7, 8)) == []  # an answer, not a request

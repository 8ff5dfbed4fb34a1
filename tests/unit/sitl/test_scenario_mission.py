"""[mission] and [autopilot]'s failsafe and stream keys: the mission is in the flight controller at start (as
uploaded), from waypoints, a QGC .plan or a QGC WPL 110 file, and flown in AUTO."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from companion.errors import ConfigError
from sitl.run import LOOP_HZ, Simulation
from sitl.scenario import load_scenario
from tests.unit.sitl.test_fc_protocols import LAT, LON, send

WPL = """QGC WPL 110
0\t1\t0\t16\t0\t0\t0\t0\t-35.363261\t149.165230\t584.0\t1
1\t0\t3\t16\t0\t0\t0\t0\t-35.359\t149.165230\t100.0\t1
2\t0\t3\t19\t30\t0\t-70\t0\t-35.359\t149.170\t100.0\t1
"""


def plan(items: list[dict[str, object]]) -> str:
    return json.dumps({"fileType": "Plan", "version": 1, "mission": {
        "version": 2, "plannedHomePosition": [LAT, LON, 584.0], "items": items}})


def scenario(tmp_path: Path, body: str) -> Path:
    path = tmp_path / "s.toml"
    path.write_text("[scenario]\nname='m'\n" + body)
    return path


def download(s: Simulation) -> list[object]:
    n = send(s, mavlink.MAVLink_mission_request_list_message(1, 1))[0].count
    return [send(s, mavlink.MAVLink_mission_request_int_message(1, 1, k))[0] for k in range(n)]


def test_waypoints_are_in_the_fc_at_start_and_flown_in_auto(tmp_path: Path) -> None:
    sc = load_scenario(scenario(tmp_path, "[start]\nmode='AUTO'\n[mission]\nloop=true\n"
                                          f"waypoints=[[{LAT + 0.003}, {LON}, 700.0], [{LAT + 0.003}, {LON + 0.004}, "
                                          "700.0]]\n"))
    s = Simulation(sc)
    items = download(s)
    assert [(m.seq, m.command, m.frame) for m in items] == [(0, 16, 0), (1, 16, 0), (2, 16, 0)]  # home + 2
    assert items[1].x == round((LAT + 0.003) * 1e7) and items[2].z == 700.0
    for _ in range(round(90 * LOOP_HZ)):
        s.step()
    reached = [seq for _, seq in s.server.navigator.reached]
    assert reached[:3] == [1, 2, 1] and s.fc.mode == "AUTO"  # looped
    assert abs(s.truth.alt_msl_m - 700.0) < 3.0


def test_plan_file_simple_items_and_complex_ones_refused(tmp_path: Path) -> None:
    wp = {"type": "SimpleItem", "command": 16, "frame": 3, "autoContinue": True,
          "params": [0, 0, 0, None, LAT + 0.002, LON, 50]}
    (tmp_path / "m.plan").write_text(plan([wp, {**wp, "command": 17, "params": [0, 0, -80, None, LAT, LON, 60]}]))
    s = Simulation(load_scenario(scenario(tmp_path, "[mission]\nfile='m.plan'\n")))
    items = download(s)[1:]
    assert [(m.command, m.frame, m.z) for m in items] == [(16, 3, 50.0), (17, 3, 60.0)]
    assert items[1].param3 == -80.0 and items[0].param4 == 0.0  # QGC's null yaw
    (tmp_path / "c.plan").write_text(plan([{"type": "ComplexItem", "complexItemType": "survey"}]))
    with pytest.raises(ConfigError, match="only SimpleItems are flown"):
        load_scenario(scenario(tmp_path, "[mission]\nfile='c.plan'\n"))


def test_wpl_file_skips_its_home_line(tmp_path: Path) -> None:
    (tmp_path / "m.waypoints").write_text(WPL)
    s = Simulation(load_scenario(scenario(tmp_path, "[mission]\nfile='m.waypoints'\n")))
    items = download(s)
    assert len(items) == 3 and items[0].x == round(LAT * 1e7) and items[0].z == 684.0  # the FC's own home
    assert (items[2].command, items[2].param1, items[2].param3) == (19, 30.0, -70.0)
    (tmp_path / "bad.waypoints").write_text(WPL.replace("2\t0\t3\t19", "5\t0\t3\t19"))
    with pytest.raises(ConfigError, match="sequence number 5, expected 2"):
        load_scenario(scenario(tmp_path, "[mission]\nfile='bad.waypoints'\n"))


def test_autopilot_failsafe_and_stream_keys(tmp_path: Path) -> None:
    sc = load_scenario(scenario(tmp_path, "[autopilot]\nprofile='px4'\nguided_timeout_s=0.6\n"
                                          "offboard_loss_action='return'\nloiter_radius_m=-90\nstream_rate_hz=4\n"
                                          "[start]\nmode='AUTO.LOITER'\n"))
    s = Simulation(sc)
    p = s.fc.p
    assert (p.guided_timeout_s, p.setpoint_loss_mode, p.nav.loiter_radius_m, p.nav.loiter_clockwise) == (
        0.6, "AUTO.RTL", 90.0, False)
    by = {m.param_id: m.param_value for m in send(s, mavlink.MAVLink_param_request_list_message(1, 1))}
    assert math.isclose(by["COM_OF_LOSS_T"], 0.6, rel_tol=1e-6) and by["NAV_LOITER_RAD"] == 90.0
    sent = [m.get_type() for _ in range(round(2 * LOOP_HZ)) for m in s.step()]
    assert sent.count("ATTITUDE") == 8 and sent.count("HEARTBEAT") == 2  # 4 Hz, the heartbeat at 1 Hz

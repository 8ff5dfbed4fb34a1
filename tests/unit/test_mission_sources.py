"""Mission sources (.plan, QGC WPL 110, a downloaded MISSION_ITEM_INT list) -> Mission, the checks, and
`companion mission check`."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from companion.cli import main
from companion.errors import ConfigError
from companion.guidance.mission import AltFrame, Home, MissionCommand
from companion.guidance.mission_check import distance_course, legs, problems, turn_radius_m
from companion.mavlink.mission_items import WireItem, from_wire_list, parse_plan, parse_wpl, to_mission

LAT, LON = 47.397742, 8.545594
REL = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT


def simple(cmd: int, lat: float, lon: float, alt: float, p1: float = 0.0, p2: float = 0.0, p3: float = 0.0,
           frame: int = REL) -> dict[str, Any]:
    return {"type": "SimpleItem", "command": cmd, "frame": frame, "params": [p1, p2, p3, None, lat, lon, alt],
            "autoContinue": True, "doJumpId": 1}


def plan(items: list[dict[str, Any]], home: list[float] | None = None) -> str:
    return json.dumps({"fileType": "Plan", "version": 1, "mission": {
        "items": items, "plannedHomePosition": home or [LAT, LON, 488.0], "version": 2}})


GROUND_SPEED_NOTE = ("item 2 (MAV_CMD_DO_CHANGE_SPEED): param1 SPEED_TYPE_GROUNDSPEED: not flown (the companion "
                     "flies airspeed), the airspeed stays")
# 1 km north, then 1 km east, a 3-turn loiter, RTL; a DO_CHANGE_SPEED between
PLAN = plan([
    simple(16, LAT + 0.008993, LON, 100.0, p2=15.0),
    simple(178, 0.0, 0.0, 0.0, 1.0, 14.0, -1.0, frame=mavlink.MAV_FRAME_MISSION),
    simple(16, LAT + 0.008993, LON + 0.013312, 120.0),
    simple(18, LAT, LON + 0.013312, 120.0, p1=3.0, p3=-80.0),
    simple(20, 0.0, 0.0, 0.0),
])


def test_a_plan_becomes_the_mission_guidance_flies() -> None:
    f = parse_plan(PLAN, "t.plan")
    assert f.planned_home == Home(LAT, LON, 488.0)
    conv = to_mission(enumerate(f.items, start=1), f.planned_home, "t.plan")
    assert conv.errors == ()
    # a ground speed change is not flown (documented): listed, the airspeed stays
    assert conv.ignored == (GROUND_SPEED_NOTE,)
    m = conv.mission
    assert m is not None and [i.seq for i in m.items] == [1, 3, 4, 5]
    wp, _, loiter, rtl = m.items
    assert wp.command is MissionCommand.WAYPOINT and wp.acceptance_radius_m == 15.0
    assert wp.alt_frame is AltFrame.RELATIVE_HOME and wp.alt_msl_m(m.home) == pytest.approx(588.0)
    assert loiter.command is MissionCommand.LOITER_TURNS and loiter.loiter_turns == 3.0
    assert loiter.loiter_radius_m == 80.0 and loiter.clockwise is False  # negative radius: counter-clockwise
    assert rtl.command is MissionCommand.RETURN_TO_LAUNCH
    got = legs(m)
    assert [(leg.from_seq, leg.to_seq) for leg in got] == [(None, 1), (1, 3), (3, 4), (4, 5)]
    assert got[0].distance_m == pytest.approx(1000.0, rel=2e-3)
    assert math.degrees(got[0].course_rad) == pytest.approx(0.0, abs=0.01)
    assert got[1].distance_m == pytest.approx(1000.0, rel=3e-3)
    assert math.degrees(got[1].course_rad) == pytest.approx(90.0, abs=0.1)
    assert got[1].alt_change_m == pytest.approx(20.0)
    assert math.degrees(got[2].course_rad) == pytest.approx(180.0, abs=0.01)
    assert got[3].distance_m == pytest.approx(1000.0, rel=3e-3)  # back to home
    assert problems(m, turn_radius_m=turn_radius_m(14.0, math.radians(30)), floor_m=30.0) == []


def test_complex_items_are_refused_naming_the_item() -> None:
    bad = plan([simple(16, LAT, LON, 100.0), {"type": "ComplexItem", "complexItemType": "survey"}])
    with pytest.raises(ConfigError, match=r"t.plan: mission item 1 is a 'survey' \(a ComplexItem\)"):
        parse_plan(bad, "t.plan")


WPL = """QGC WPL 110
0\t1\t0\t16\t0\t0\t0\t0\t47.397742\t8.545594\t488.0\t1
1\t0\t3\t16\t0\t0\t0\t0\t47.400000\t8.545594\t100.0\t1
2\t0\t0\t17\t0\t0\t60\t0\t47.400000\t8.550000\t600.0\t1
"""


def test_a_wpl_file_home_first_then_the_mission() -> None:
    f = parse_wpl(WPL, "t.txt")
    assert f.planned_home == Home(47.397742, 8.545594, 488.0)
    conv = to_mission(enumerate(f.items, start=1), f.planned_home, "t.txt")
    m = conv.mission
    assert m is not None and [i.command for i in m.items] == [MissionCommand.WAYPOINT, MissionCommand.LOITER_UNLIMITED]
    assert m.items[1].alt_frame is AltFrame.AMSL and m.items[1].loiter_radius_m == 60.0 and m.items[1].clockwise
    with pytest.raises(ConfigError, match=r"t.txt:3: expected 12 fields, got 11"):
        parse_wpl(WPL.replace("\t1\n2", "\n2"), "t.txt")
    with pytest.raises(ConfigError, match="not a QGC WPL 110 file"):
        parse_wpl("QGC WPL 120\n", "t.txt")


def wire(cmd: int, lat: float, lon: float, alt: float, frame: int = REL, p: tuple[float, ...] = (0, 0, 0, 0)
         ) -> WireItem:
    return WireItem(cmd, frame, (float(p[0]), float(p[1]), float(p[2]), float(p[3])), round(lat * 1e7),
                    round(lon * 1e7), alt)


def test_a_downloaded_list_arduplane_item_0_is_home_px4_takes_home_position() -> None:
    home0 = wire(16, LAT, LON, 488.0, mavlink.MAV_FRAME_GLOBAL)
    wp = wire(16, LAT + 0.01, LON, 100.0)
    ap = from_wire_list([home0, wp], home_in_list=True, home=None, source="fc")
    assert ap.mission is not None and ap.mission.home == Home(LAT, LON, 488.0) and ap.mission.items[0].seq == 1
    px4 = from_wire_list([wp], home_in_list=False, home=None, source="fc")
    assert px4.mission is None
    assert px4.errors == ("items 0: altitude relative to home, and no home is known",)
    px4 = from_wire_list([wp], home_in_list=False, home=Home(LAT, LON, 500.0), source="fc")
    assert px4.mission is not None and px4.mission.items[0].seq == 0
    assert px4.mission.items[0].alt_msl_m(px4.mission.home) == pytest.approx(600.0)


def test_validation_names_item_and_field() -> None:
    items = [
        wire(16, LAT + 0.01, LON, 100.0),
        wire(21, LAT, LON, 0.0),  # NAV_LAND: navigation, not flown
        wire(16, LAT, LON, 100.0, mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT),
        wire(16, 0.0, 0.0, 100.0),
        wire(30000, LAT, LON, 100.0),
        wire(18, LAT, LON, 100.0, p=(0, 0, 50, 0)),
    ]
    conv = to_mission(enumerate(items, start=1), Home(LAT, LON, 488.0), "t")
    assert conv.mission is None
    assert conv.errors[0].startswith("item 2 (MAV_CMD_NAV_LAND): command: navigation command not supported")
    assert conv.errors[1:] == (
        "item 3 (MAV_CMD_NAV_WAYPOINT): frame: MAV_FRAME_GLOBAL_TERRAIN_ALT not supported (AMSL or relative to "
        "home only)",
        "item 4 (MAV_CMD_NAV_WAYPOINT): lat/lon: 0/0 (no position)",
        "item 5 (command 30000): command: unknown command 30000",
        "item 6 (MAV_CMD_NAV_LOITER_TURNS): param1 (turns): 0, expected > 0",
    )
    assert to_mission((), None, "t").errors == ("empty mission: no navigation item",)


def test_short_legs_low_altitudes_and_tight_loiters_are_problems() -> None:
    r = turn_radius_m(12.0, math.radians(30.0))
    assert r == pytest.approx(12.0**2 / (9.80665 * math.tan(math.radians(30.0))))  # 25.4 m
    d, _ = distance_course(LAT, LON, LAT + 0.0004, LON)
    assert d == pytest.approx(44.5, abs=0.2)
    items = [wire(16, LAT + 0.01, LON, 100.0), wire(16, LAT + 0.0104, LON, 10.0),
             wire(17, LAT, LON, 100.0, p=(0, 0, 20, 0)), wire(16, LAT, LON + 0.01, 700.0, mavlink.MAV_FRAME_GLOBAL)]
    m = to_mission(enumerate(items, start=1), Home(LAT, LON, 488.0), "t").mission
    assert m is not None
    assert problems(m, turn_radius_m=r, floor_m=30.0) == [
        f"item 2: position: the leg from item 1 is {d:.1f} m, shorter than two turn radii ({2 * r:.1f} m)",
        "item 2: altitude: 10.0 m above home, below the floor of 30.0 m",
        f"item 3: loiter radius: 20.0 m, below the turn radius ({r:.1f} m)",
    ]
    # an AMSL item is checked through home: 700 - 488 = 212 m above home, fine; without home it cannot be
    no_home = to_mission([(4, items[3])], None, "t").mission
    assert no_home is not None
    assert problems(no_home, turn_radius_m=r, floor_m=30.0) == [
        "item 4: altitude: 700.0 m AMSL cannot be checked against the floor (30.0 m above home): no home is known"]


def test_cli_mission_check_prints_legs_and_exits_0_1_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    good = tmp_path / "good.plan"
    good.write_text(PLAN)
    assert main(["mission", "check", str(good), "--airspeed", "14", "--max-bank", "30"]) == 0
    out = capsys.readouterr().out
    assert "turn radius 34.6 m (airspeed 14 m/s, bank 30 deg), floor 30.0 m above home" in out
    assert "   2     1     3      1001.8        90.0         +20.0" in out
    assert "warning: " + GROUND_SPEED_NOTE in out
    assert out.rstrip().endswith("OK")
    assert main(["mission", "check", str(good), "--floor", "110"]) == 1
    out = capsys.readouterr().out
    assert "problem: item 1: altitude: 100.0 m above home, below the floor of 110.0 m" in out
    assert out.rstrip().endswith("1 problem")
    wpl = tmp_path / "m.waypoints"
    wpl.write_text(WPL)
    assert main(["mission", "check", str(wpl)]) == 0
    bad = tmp_path / "bad.plan"
    bad.write_text("{")
    assert main(["mission", "check", str(bad)]) == 2
    assert "bad.plan: not a QGC .plan file" in capsys.readouterr().err
    assert main(["mission", "check", str(tmp_path / "missing.plan")]) == 2
    assert main(["mission", "check", str(good), "--airspeed", "0"]) == 2


def speed(kind: float, v: float) -> WireItem:
    return WireItem(mavlink.MAV_CMD_DO_CHANGE_SPEED, mavlink.MAV_FRAME_MISSION, (kind, v, -1.0, 0.0))


# WP1, speed 15, WP3, WP4, no change (-1), WP6, back to default (-2), WP8
SPEED_LIST = [wire(16, LAT + 0.01, LON, 100.0), speed(0, 15.0), wire(16, LAT + 0.01, LON + 0.01, 100.0),
              wire(16, LAT, LON + 0.01, 100.0), speed(0, -1.0), wire(16, LAT, LON, 100.0), speed(0, -2.0),
              wire(16, LAT + 0.01, LON, 100.0)]
SPEED_EXPECTED = [(1, None), (3, 15.0), (4, 15.0), (6, 15.0), (8, None)]


def _wpl(items: list[WireItem]) -> str:
    lines = ["QGC WPL 110", f"0\t1\t0\t16\t0\t0\t0\t0\t{LAT}\t{LON}\t488.0\t1"]
    for k, it in enumerate(items, start=1):
        p = "\t".join(f"{v:g}" for v in it.params)
        lines.append(f"{k}\t0\t{it.frame}\t{it.command}\t{p}\t{it.lat_deg:.7f}\t{it.lon_deg:.7f}\t{it.z:g}\t1")
    return "\n".join(lines) + "\n"


def _plan(items: list[WireItem]) -> str:
    return plan([simple(it.command, it.lat_deg, it.lon_deg, it.z, *it.params[:3], frame=it.frame) for it in items])


@pytest.mark.parametrize("source", ["plan", "wpl", "downloaded"])
def test_do_change_speed_sets_the_airspeed_of_the_items_after_it(source: str) -> None:
    # GIVEN a mission with an airspeed change to 15 m/s, a "no change" (-1) and a "back to default" (-2)
    if source == "plan":
        f = parse_plan(_plan(SPEED_LIST), "t.plan")
        conv = to_mission(enumerate(f.items, start=1), f.planned_home, "t.plan")
    elif source == "wpl":
        f = parse_wpl(_wpl(SPEED_LIST), "t.txt")
        conv = to_mission(enumerate(f.items, start=1), f.planned_home, "t.txt")
    else:  # ArduPlane's list: home first
        conv = from_wire_list([wire(16, LAT, LON, 488.0, mavlink.MAV_FRAME_GLOBAL), *SPEED_LIST], home_in_list=True,
                              home=None, source="fc")
    # WHEN it is converted THEN each navigation item after the change carries its airspeed, until -2 resets it
    assert conv.errors == () and conv.ignored == ()
    assert conv.mission is not None
    assert [(i.seq, i.airspeed_mps) for i in conv.mission.items] == SPEED_EXPECTED
    assert [leg.airspeed_mps for leg in legs(conv.mission)] == [v for _, v in SPEED_EXPECTED]


def test_speed_types_other_than_airspeed_and_odd_speeds_are_listed_and_change_nothing() -> None:
    # GIVEN ground, climb and descent speed changes, and a speed of 0
    items = [wire(16, LAT + 0.01, LON, 100.0), speed(1, 18.0), speed(2, 3.0), speed(3, 2.0), speed(0, 0.0),
             wire(16, LAT, LON, 100.0), speed(0, math.inf)]
    conv = to_mission(enumerate(items, start=1), Home(LAT, LON, 488.0), "t")
    # THEN each is listed, the airspeed stays the configured one; an infinite speed is an error
    assert [t.split(": ", 1)[1] for t in conv.ignored] == [
        "param1 SPEED_TYPE_GROUNDSPEED: not flown (the companion flies airspeed), the airspeed stays",
        "param1 SPEED_TYPE_CLIMB_SPEED: not flown (the companion flies airspeed), the airspeed stays",
        "param1 SPEED_TYPE_DESCENT_SPEED: not flown (the companion flies airspeed), the airspeed stays",
        "param2 (speed) 0: no change"]
    assert conv.errors == ("item 7 (MAV_CMD_DO_CHANGE_SPEED): param2 (speed): inf, not finite",)


def test_an_airspeed_below_the_minimum_or_above_the_maximum_is_a_problem(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # GIVEN a mission asking for 7 m/s, then 30 m/s, then 15 m/s
    items = [speed(0, 7.0), wire(16, LAT + 0.01, LON, 100.0), wire(16, LAT + 0.01, LON + 0.01, 100.0),
             speed(0, 30.0), wire(16, LAT, LON + 0.01, 100.0), speed(0, 15.0), wire(16, LAT, LON, 100.0)]
    m = to_mission(enumerate(items, start=1), Home(LAT, LON, 488.0), "t").mission
    assert m is not None
    # WHEN it is checked against 9..22 m/s THEN each bad change is named once, with the bound it breaks
    r = turn_radius_m(12.0, math.radians(30.0))
    assert problems(m, turn_radius_m=r, floor_m=30.0, airspeed_limits_mps=(9.0, 22.0)) == [
        "item 1: speed: 7 m/s, below the minimum airspeed (9 m/s)",
        "item 4: speed: 30 m/s, above the maximum airspeed (22 m/s)"]
    # AND `companion mission check` says so (limits from [guidance]) and exits 1
    f = tmp_path / "speeds.waypoints"
    f.write_text(_wpl(items))
    assert main(["mission", "check", str(f)]) == 1
    out = capsys.readouterr().out
    assert "problem: item 1: speed: 7 m/s, below the minimum airspeed (9 m/s)" in out
    assert "problem: item 4: speed: 30 m/s, above the maximum airspeed (22 m/s)" in out
    assert "   3     3     5      1112.0       180.0          +0.0          30.0" in out  # the legs say the airspeed


def test_a_speed_change_after_the_last_navigation_item_is_listed_not_dropped_silently() -> None:
    # GIVEN a mission whose last item is a DO_CHANGE_SPEED (nothing is flown after it)
    items = [wire(16, LAT + 0.01, LON, 100.0), speed(0, 20.0)]
    conv = to_mission(enumerate(items, start=1), Home(LAT, LON, 488.0), "t")
    # THEN it is listed as ignored, naming the item, and the waypoint keeps the configured airspeed
    assert conv.errors == ()
    assert conv.mission is not None and conv.mission.items[0].airspeed_mps is None
    assert len(conv.ignored) == 1 and conv.ignored[0].startswith("item 2 (MAV_CMD_DO_CHANGE_SPEED)")
    assert "after the last navigation item" in conv.ignored[0]


def test_a_speed_changes_throttle_is_listed_as_not_flown() -> None:
    # GIVEN a DO_CHANGE_SPEED that sets the throttle (param3 60 %) and no speed (-1)
    items = [WireItem(mavlink.MAV_CMD_DO_CHANGE_SPEED, mavlink.MAV_FRAME_MISSION, (0.0, -1.0, 60.0, 0.0)),
             wire(16, LAT + 0.01, LON, 100.0)]
    conv = to_mission(enumerate(items, start=1), Home(LAT, LON, 488.0), "t")
    # THEN the throttle is said not to be flown (TECS sets the throttle)
    assert conv.errors == ()
    assert len(conv.ignored) == 1 and "param3 (throttle) 60" in conv.ignored[0]


def test_mission_check_takes_the_turn_radius_at_the_airspeed_of_each_leg_and_loiter() -> None:
    # GIVEN a leg of about 115 m and a 60 m loiter, fine at 14 m/s (turn radius 34.6 m at 30 deg), both flown at
    # 22 m/s after a DO_CHANGE_SPEED (turn radius 85.5 m: two of them are more than the leg, one more than the loiter)
    bank = math.radians(30.0)
    r14 = turn_radius_m(14.0, bank)
    items = [wire(16, LAT + 0.0027, LON, 100.0), speed(0, 22.0), wire(16, LAT + 0.0027, LON + 0.0015, 100.0),
             WireItem(mavlink.MAV_CMD_NAV_LOITER_UNLIM, REL, (0.0, 0.0, 60.0, 0.0), round((LAT + 0.0054) * 1e7),
                      round((LON + 0.0015) * 1e7), 100.0)]
    conv = to_mission(enumerate(items, start=1), Home(LAT, LON, 488.0), "t")
    assert conv.mission is not None and conv.errors == ()
    # WHEN checked with the turn radius at 14 m/s
    found = problems(conv.mission, turn_radius_m=r14, floor_m=None, airspeed_mps=14.0)
    # THEN the leg to item 3 (about 115 m, flown at 22 m/s) and the loiter (60 m at 22 m/s) are problems
    assert any(p.startswith("item 3: position: the leg from item 1") for p in found), found
    assert any(p.startswith("item 4: loiter radius: 60.0 m") for p in found), found
    # AND at the configured airspeed throughout they are not
    plain = [it for k, it in enumerate(items) if k != 1]
    conv2 = to_mission(enumerate(plain, start=1), Home(LAT, LON, 488.0), "t")
    assert conv2.mission is not None
    assert problems(conv2.mission, turn_radius_m=r14, floor_m=None, airspeed_mps=14.0) == []

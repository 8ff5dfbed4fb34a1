"""The emulated flight controller's AUTO (sitl/fc/navigation.py) at the end of a mission whose last item is no
place to fly to (a DO_CHANGE_SPEED)."""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl.fc.mission import MissionItem, MissionProtocol
from sitl.fc.navigation import MissionNavigator
from sitl.fc.px4 import PX4
from sitl.plant import Truth

LAT, LON, HOME_ALT = 47.0, 8.0, 400.0
M_PER_DEG = 111_320.0


def to_ne(lat: float, lon: float) -> tuple[float, float]:
    return (lat - LAT) * M_PER_DEG, (lon - LON) * M_PER_DEG * math.cos(math.radians(LAT))


def truth(n: float, e: float, alt: float) -> Truth:
    return Truth(0.0, (n, e, -(alt - HOME_ALT)), alt, (12.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0, 0.0, 0.0, (0.0,) * 3,
                 12.0, 0.05, 0.0, 0.0, 0.0, (0.0, 0.0, 0.0))


def test_px4_holds_round_the_last_waypoint_when_the_mission_ends_with_a_speed_change() -> None:
    # GIVEN a PX4 mission: a waypoint 500 m north at 100 m above home, then a DO_CHANGE_SPEED (no position: 0/0)
    home = MissionItem(mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_FRAME_GLOBAL, (0.0,) * 4, round(LAT * 1e7),
                       round(LON * 1e7), HOME_ALT)
    mission = MissionProtocol(home_in_list=False, request_int=True, home=home)
    wp_lat = LAT + 500.0 / M_PER_DEG
    mission.load([
        MissionItem(mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, (0.0,) * 4,
                    round(wp_lat * 1e7), round(LON * 1e7), 100.0),
        MissionItem(mavlink.MAV_CMD_DO_CHANGE_SPEED, mavlink.MAV_FRAME_MISSION, (0.0, 15.0, -1.0, 0.0)),
    ])
    nav = MissionNavigator(PX4, mission, to_ne)
    nav.step("AUTO.MISSION", truth(0.0, 0.0, HOME_ALT + 100.0), 0.0)
    # WHEN the aircraft reaches the waypoint and the speed change is done
    cmd = None
    for k in range(5):
        cmd = nav.step("AUTO.MISSION", truth(500.0, 0.0, HOME_ALT + 100.0), 1.0 + k)
    # THEN it holds round the waypoint at its altitude (not round 0/0 at 0 m AMSL), each item done once
    assert cmd is not None and nav._hold is not None
    wn, we = to_ne(wp_lat, LON)
    assert math.hypot(nav._hold[0] - wn, nav._hold[1] - we) < 1.0
    assert cmd.alt_msl_m == HOME_ALT + 100.0
    assert [seq for _, seq in nav.reached] == [0, 1]

"""The emulated flight controller's own navigation: AUTO flying an uploaded mission with its L1 follower, the loiter
items, RTL at the end (ArduPlane) or a hold round the last point (PX4), LOITER's direction."""

from __future__ import annotations

import itertools
import math

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl.fc.navigation import l1_roll
from sitl.run import LOOP_HZ, Simulation
from tests.unit.sitl.test_fc_protocols import LAT, LON, send, sim, upload

DLAT = 500 / 111_320
DLON = 500 / (111_320 * math.cos(math.radians(LAT)))
SQUARE = [(LAT + DLAT, LON, 30.0), (LAT + DLAT, LON + DLON, 30.0), (LAT, LON + DLON, 0.0)]  # relative altitudes


def fly(s: Simulation, seconds: float) -> list[tuple[float, float, float, float, str]]:
    """(t, north, east, alt, mode) every loop."""
    out = []
    for _ in range(round(seconds * LOOP_HZ)):
        s.step()
        t = s.truth
        out.append((s.time_s, t.north_m, t.east_m, t.alt_msl_m, s.fc.mode))
    return out


def test_l1_bank_is_2_v2_sin_eta_over_l1() -> None:
    # 20 m/s north, on the line a -> b (northwards) but 30 m west of it: eta from the L1 point
    v, period, damping = 20.0, 17.0, 0.75
    l1 = damping * period * v / math.pi
    roll = l1_roll((0.0, -30.0), (v, 0.0), (-1000.0, 0.0), (1000.0, 0.0), period, damping)
    eta = math.atan2(30.0, math.sqrt(l1 * l1 - 900.0))
    assert math.isclose(roll, math.atan(2 * v * v * math.sin(eta) / l1 / 9.80665), rel_tol=1e-6)
    assert math.isclose(math.degrees(roll), 20.4, abs_tol=0.1)  # to the right, towards the leg


def test_arduplane_auto_flies_the_square_then_rtl_circles_home() -> None:
    s = sim()
    upload(s, [(0.0, 0.0, 0.0), *SQUARE])
    s.fc.set_mode("AUTO", 0.0)
    track = fly(s, 200.0)
    nav = s.server.navigator
    assert [seq for _, seq in nav.reached] == [1, 2, 3]
    t1, t2, t3 = (t for t, _ in nav.reached)
    assert 30.0 < t1 < 36.0 and 70.0 < t2 < 78.0 and 110.0 < t3 < 118.0  # 410 m, then 500 m legs at 12 m/s
    leg2 = [(n, e, alt) for t, n, e, alt, _ in track if t1 + 15.0 < t < t2]
    xtrack = max(abs(n - 500.0) for n, _, _ in leg2)
    alt_err = max(abs(alt - 714.0) for _, _, alt in leg2)
    print(f"leg 2: cross-track <= {xtrack:.1f} m, altitude error <= {alt_err:.1f} m; reached at {t1:.1f}, {t2:.1f}, "
          f"{t3:.1f} s")
    assert xtrack < 5.0 and alt_err < 2.0
    assert s.fc.mode == "RTL" and s.fc.stats.mode_changes[-1][1] == "RTL"
    circle = [math.hypot(n, e) for t, n, e, _, _ in track if t > 170.0]
    assert min(circle) > 50.0 and max(circle) < 70.0  # round home at WP_LOITER_RAD 60


def test_px4_auto_mission_holds_round_the_last_point() -> None:
    s = sim("px4", "AUTO.LOITER")
    upload(s, SQUARE)
    s.fc.set_mode("AUTO.MISSION", 0.0)
    track = fly(s, 200.0)
    assert [seq for _, seq in s.server.navigator.reached] == [0, 1, 2]
    assert s.fc.mode == "AUTO.MISSION"
    last = [math.hypot(n - 0.0, e - 500.0) for t, n, e, _, _ in track if t > 180.0]
    radius = s.fc.p.nav.loiter_radius_m
    assert radius - 15.0 < min(last) and max(last) < radius + 15.0


def test_loiter_turns_then_the_next_item_and_mission_loop() -> None:
    s = sim()
    upload(s, [(0.0, 0.0, 0.0), (LAT, LON, 0.0)])
    center = (LAT + DLAT / 2, LON)
    turns = mavlink.MAVLink_mission_item_int_message(1, 1, 1, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                                                     mavlink.MAV_CMD_NAV_LOITER_TURNS, 0, 1, 2, 0, -80.0, 0,
                                                     round(center[0] * 1e7), round(center[1] * 1e7), 0.0)
    send(s, mavlink.MAVLink_mission_count_message(1, 1, 3))
    send(s, mavlink.MAVLink_mission_item_int_message(1, 1, 0, 0, 16, 0, 1, 0, 0, 0, 0, 0, 0, 0))
    send(s, turns)
    wp = send(s, mavlink.MAVLink_mission_item_int_message(1, 1, 2, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, 16, 0, 1,
                                                          0, 0, 0, 0, round(LAT * 1e7), round(LON * 1e7), 0.0))
    assert wp[-1].get_type() == "MISSION_ACK"
    s.server.navigator.loop = True
    s.fc.set_mode("AUTO", 0.0)
    track = fly(s, 150.0)
    reached = s.server.navigator.reached
    t_turns = reached[0][0]
    # two turns of 80 m radius (1005 m at 12 m/s = 84 s) after the 170 m run-in
    assert reached[0][1] == 1 and 85.0 < t_turns < 110.0
    on_circle = [math.hypot(n - 250.0, e) for t, n, e, _, _ in track if 30.0 < t < t_turns]
    assert min(on_circle) > 70.0 and max(on_circle) < 90.0
    # counter-clockwise (radius < 0): the bearing from the centre decreases
    b0 = [math.atan2(e, n - 250.0) for t, n, e, _, _ in track if 40.0 < t < 41.0]
    assert b0[-1] < b0[0]
    assert [seq for _, seq in reached] == [1, 2] and s.server.mission.current == 1  # looped to the first item
    assert s.fc.mode == "AUTO"


def test_loiter_direction_from_wp_loiter_rad_sign() -> None:
    bearings_swept = []
    for radius in (60, -60):
        s = sim("arduplane", "LOITER")
        send(s, mavlink.MAVLink_param_set_message(1, 1, b"WP_LOITER_RAD", radius, mavlink.MAV_PARAM_TYPE_INT16))
        s.fc.set_mode("LOITER", 0.0)
        track = fly(s, 60.0)
        c = s.fc.orbit_center
        assert c is not None
        dists = [math.hypot(n - c[0], e - c[1]) for t, n, e, _, _ in track if t > 30.0]
        assert min(dists) > 50.0 and max(dists) < 70.0
        b = [math.atan2(e - c[1], n - c[0]) for t, n, e, _, _ in track if t > 30.0]
        bearings_swept.append(sum(math.remainder(y - x, 2 * math.pi) for x, y in itertools.pairwise(b)))
    assert bearings_swept[0] > 3.0 and bearings_swept[1] < -3.0

"""NPFG path following in numbers, GIVEN/WHEN/THEN like PX4's NpfgTest: each expected heading and bank is worked by
hand from the law (companion/guidance/lateral.py) with its defaults written out here:
    p = 4 pi damping / period,  bound = max(Vg, 2) * period * damping,  e = min(|track error| / bound, 1)
    look-ahead = pi/2 (e - 1)^2 from the direction to the path;  bearing = cos(la) towards + sin(la) tangent
    air-velocity reference = sqrt(V^2 - w_perp^2) bearing - w_perp normal   (feasible)
    a = p V sin(heading error) (+ on circles V k Vg^2 / sqrt(V^2 - w_perp^2)),  bank = atan(a / g) within 35 deg
North-east axes; headings from north, clockwise; a positive bank turns right.
"""

from __future__ import annotations

import math

import pytest

from companion.config import NpfgConfig
from companion.guidance.lateral import Circle, Line, Npfg, turn_radius_m

G = 9.80665
PERIOD, DAMPING, MAX_BANK = 10.0, 0.7071, math.radians(35.0)
P = 4.0 * math.pi * DAMPING / PERIOD
V = 15.0
NORTH = Line((0.0, 0.0), (1000.0, 0.0))


def law() -> Npfg:
    return Npfg(NpfgConfig(period_s=PERIOD, damping=DAMPING, max_bank_rad=MAX_BANK, roll_time_const_s=0.5,
                           airspeed_buffer_mps=1.5, min_ground_speed_mps=2.0))


def deg(rad: float) -> float:
    return math.degrees(rad)


def test_no_wind_on_track_flies_the_path_heading_wings_level() -> None:
    # GIVEN on a northbound line, heading north at 15 m/s, no wind
    cmd = law().update(NORTH, (100.0, 0.0), (V, 0.0), 0.0, V, (0.0, 0.0))
    # THEN the reference is the path heading and the bank zero; the track-error bound 15 * 10 * 0.7071 = 106.07 m
    assert deg(cmd.heading_ref_rad) == pytest.approx(0.0, abs=1e-9)
    assert cmd.bank_rad == pytest.approx(0.0, abs=1e-12)
    assert cmd.track_error_bound_m == pytest.approx(106.065, abs=1e-3)
    assert cmd.feasibility == 1.0 and not cmd.infeasible


def test_no_wind_small_offset_turns_back_at_the_look_ahead_angle() -> None:
    # GIVEN 10.6065 m right (east) of the line (e = 0.1), heading north
    offset = 0.1 * V * PERIOD * DAMPING
    cmd = law().update(NORTH, (100.0, offset), (V, 0.0), 0.0, V, None)
    # THEN look-ahead = pi/2 * 0.81 = 72.9 deg from west: a bearing 17.1 deg left of north
    la = 0.5 * math.pi * 0.81
    assert deg(cmd.heading_ref_rad) == pytest.approx(-(90.0 - deg(la)), abs=1e-6)
    # and a = p V sin(-17.1 deg) = -3.92 m/s^2: bank atan(-3.92 / g) = -21.79 deg
    a = P * V * math.sin(-(0.5 * math.pi - la))
    assert cmd.lateral_accel_mps2 == pytest.approx(a, rel=1e-9)
    assert deg(cmd.bank_rad) == pytest.approx(deg(math.atan(a / G)), abs=1e-9)
    assert deg(cmd.bank_rad) == pytest.approx(-21.79, abs=0.01)
    assert cmd.point.cross_track_m == pytest.approx(offset)


def test_no_wind_far_off_track_heads_straight_for_the_path_at_the_bank_limit() -> None:
    # GIVEN 200 m west of the line (beyond the 106 m bound), heading north
    cmd = law().update(NORTH, (100.0, -200.0), (V, 0.0), 0.0, V, None)
    # THEN the bearing is due east, a = p V sin(90 deg) = 13.33 m/s^2 -> 53.6 deg, limited to 35
    assert deg(cmd.heading_ref_rad) == pytest.approx(90.0, abs=1e-9)
    assert cmd.lateral_accel_mps2 == pytest.approx(P * V, rel=1e-9)
    assert deg(cmd.bank_rad) == pytest.approx(35.0)


def test_cross_wind_crabs_into_the_wind_on_track() -> None:
    # GIVEN a 5 m/s wind towards the east across the northbound line, on track
    law_ = law()
    ref, feas = law_.air_velocity_ref((0.0, 5.0), (1.0, 0.0), V)
    # THEN the air velocity is (sqrt(15^2 - 5^2), -5): heading -19.47 deg, ground speed 14.14 m/s along the path
    assert ref == pytest.approx((math.sqrt(200.0), -5.0), abs=1e-9)
    assert feas == 1.0
    heading = math.atan2(-5.0, math.sqrt(200.0))
    cmd = law_.update(NORTH, (100.0, 0.0), (math.sqrt(200.0), 0.0), heading, V, (0.0, 5.0))
    assert deg(cmd.heading_ref_rad) == pytest.approx(-19.471, abs=1e-3)
    assert cmd.bank_rad == pytest.approx(0.0, abs=1e-9)  # already crabbing at that heading
    # and flying the path heading instead, it turns left towards the crab angle: p V sin(-19.47 deg) -> -24.37 deg
    cmd = law_.update(NORTH, (100.0, 0.0), (V, 5.0), 0.0, V, (0.0, 5.0))
    assert deg(cmd.bank_rad) == pytest.approx(deg(math.atan(P * V * math.sin(heading) / G)), abs=1e-9)
    assert deg(cmd.bank_rad) == pytest.approx(-24.37, abs=0.01)


def test_without_a_wind_estimate_it_flies_as_in_calm_air() -> None:
    cmd = law().update(NORTH, (100.0, 0.0), (V, 5.0), 0.0, V, None)
    assert cmd.heading_ref_rad == pytest.approx(0.0, abs=1e-12) and cmd.bank_rad == pytest.approx(0.0, abs=1e-12)


def test_head_wind_close_to_airspeed_still_feasible_but_inside_the_margin() -> None:
    # GIVEN a 14 m/s head wind at 15 m/s airspeed: (15 - 14) / 1.5 = 0.667 of the margin
    ref, feas = law().air_velocity_ref((-14.0, 0.0), (1.0, 0.0), V)
    # THEN feasibility sin^2(pi/2 * 0.667) = 0.75, and the reference still points along the path (into the wind)
    assert feas == pytest.approx(0.75, abs=1e-9)
    assert ref == pytest.approx((V, 0.0), abs=1e-9)


def test_head_wind_above_airspeed_holds_into_the_wind_and_reports_infeasible() -> None:
    # GIVEN 20 m/s of head wind at 15 m/s
    cmd = law().update(NORTH, (100.0, 0.0), (-5.0, 0.0), 0.0, V, (-20.0, 0.0))
    # THEN into the wind (north), feasibility 0: the aircraft loses the least ground it can (5 m/s backwards)
    assert cmd.feasibility == 0.0 and cmd.infeasible
    assert deg(cmd.heading_ref_rad) == pytest.approx(0.0, abs=1e-9)
    assert cmd.bank_rad == pytest.approx(0.0, abs=1e-9)


def test_cross_wind_above_airspeed_points_into_the_wind_leaning_to_the_bearing() -> None:
    # GIVEN 20 m/s towards the east across the northbound line at 15 m/s
    ref, feas = law().air_velocity_ref((0.0, 20.0), (1.0, 0.0), V)
    # THEN sqrt(20^2 - 15^2) * north - wind = (13.23, -20) normalised: heading -56.5 deg, feasibility 0
    assert feas == 0.0
    assert deg(math.atan2(ref[1], ref[0])) == pytest.approx(deg(math.atan2(-20.0, math.sqrt(175.0))), abs=1e-9)
    assert math.hypot(*ref) == pytest.approx(V)


def test_tail_wind_faster_than_airspeed_is_feasible() -> None:
    # GIVEN 20 m/s of tail wind: only the cross component limits a bearing, and it is zero
    ref, feas = law().air_velocity_ref((20.0, 0.0), (1.0, 0.0), V)
    assert feas == 1.0 and ref == pytest.approx((V, 0.0))


def test_on_a_circle_the_curvature_feed_forward_banks_for_the_turn() -> None:
    # GIVEN on a clockwise 100 m circle (west of its centre, heading north), calm
    circle = Circle((0.0, 0.0), 100.0, clockwise=True)
    cmd = law().update(circle, (0.0, -100.0), (V, 0.0), 0.0, V, None)
    # THEN a = V^2 / R = 2.25 m/s^2: bank atan(2.25 / g) = 12.92 deg to the right
    assert cmd.lateral_accel_mps2 == pytest.approx(2.25, rel=1e-9)
    assert deg(cmd.bank_rad) == pytest.approx(12.92, abs=0.01)
    # and anticlockwise, the same to the left, heading south there
    cmd = law().update(Circle((0.0, 0.0), 100.0, clockwise=False), (0.0, -100.0), (-V, 0.0), math.pi, V, None)
    assert deg(cmd.bank_rad) == pytest.approx(-12.92, abs=0.01)


def test_on_a_circle_with_tail_wind_the_feed_forward_uses_the_ground_speed() -> None:
    # GIVEN 5 m/s of tail wind where the clockwise circle runs north: ground speed 20 m/s along it
    circle = Circle((0.0, 0.0), 100.0, clockwise=True)
    cmd = law().update(circle, (0.0, -100.0), (20.0, 0.0), 0.0, V, (5.0, 0.0))
    # THEN a = V k Vg^2 / sqrt(V^2 - 0) = 15 * 0.01 * 400 / 15 = 4 m/s^2: 22.19 deg
    assert cmd.lateral_accel_mps2 == pytest.approx(4.0, rel=1e-9)
    assert deg(cmd.bank_rad) == pytest.approx(22.19, abs=0.01)


def test_circle_geometry_inside_and_outside() -> None:
    circle = Circle((0.0, 0.0), 100.0, clockwise=True)
    outside, inside = circle.locate((0.0, -130.0)), circle.locate((0.0, -60.0))
    assert outside.track_error_m == pytest.approx(30.0) and outside.towards_ne == pytest.approx((0.0, 1.0))
    assert inside.track_error_m == pytest.approx(40.0) and inside.towards_ne == pytest.approx((0.0, -1.0))
    assert outside.cross_track_m == pytest.approx(30.0)  # outside a clockwise circle is right of it


def test_the_period_is_raised_to_what_the_roll_loop_can_follow() -> None:
    fast = Npfg(NpfgConfig(period_s=2.0, damping=DAMPING, roll_time_const_s=0.5))
    assert fast.period_s == pytest.approx(4.0 * math.pi * DAMPING * 0.5)
    assert fast.p_gain == pytest.approx(1.0 / 0.5)


def test_turn_radius() -> None:
    assert turn_radius_m(22.0, math.radians(35.0)) == pytest.approx(70.48, abs=0.01)

"""The mission metrics in numbers: GIVEN a flight drawn by hand against a mission, WHEN the tracker walks it, THEN these
cross-track, altitude, radius and progress figures, these waypoints reached and missed (sitl/run/mission_metrics.py)."""

from __future__ import annotations

import itertools
import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl.plant import Truth
from sitl.run.mission_metrics import CAPTURE_S, Leg, MissionTracker

DT = 0.02
ALT = 100.0
RECT = [(0.0, 0.0), (300.0, 0.0), (300.0, 200.0), (0.0, 200.0)]  # north 300 m, east 200 m


def truth(t: float, n: float, e: float, vn: float, ve: float, alt: float = ALT, tas: float = 12.0,
          roll: float = 0.0) -> Truth:
    return Truth(t, (n, e, -alt), alt, (vn, ve, 0.0), (0.0, 0.0, 0.0), roll, 0.0, math.atan2(ve, vn), (0.0,) * 3,
                 tas, 0.05, 0.0, 0.0, math.atan2(ve, vn), (0.0, 0.0, 0.0))


def rectangle(accept_m: float = 10.0) -> list[Leg]:
    return [Leg(k, ne, ALT, accept_m) for k, ne in enumerate(RECT)]


def fly_polyline(tracker: MissionTracker, points: list[tuple[float, float]], speed: float, offset_m: float,
                 t0: float = 0.0, alt: float = ALT, in_window: bool = True) -> float:
    """Fly each segment at ``speed``, ``offset_m`` to its right, with an instant turn at each corner."""
    t = t0
    for (an, ae), (bn, be) in itertools.pairwise(points):
        length = math.hypot(bn - an, be - ae)
        un, ue = (bn - an) / length, (be - ae) / length
        s = 0.0
        while s <= length:
            n, e = an + un * s - ue * offset_m, ae + ue * s + un * offset_m  # right of the leg: (-ue, un)
            tracker.sample(t, truth(t, n, e, un * speed, ue * speed, alt), in_window)
            s += speed * DT
            t += DT
    return t


def test_a_rectangle_flown_2_m_right_of_every_leg_and_1_5_m_high_gives_2_m_and_1_5_m() -> None:
    tracker = MissionTracker(rectangle(), airspeed_target_mps=12.0)
    tracker.sample(0.0, truth(0.0, -100.0, 0.0, 12.0, 0.0), True)  # the entry leg starts on the line
    t = fly_polyline(tracker, [(-100.0, 0.0), *RECT, RECT[0]], 12.0, 2.0, alt=ALT + 1.5)
    tracker.finish(t, truth(t, 0.0, 0.0, 0.0, -12.0))
    r = tracker.result()
    assert r["xtrack_rms_m"] == pytest.approx(2.0, abs=1e-9)
    assert r["xtrack_max_m"] == pytest.approx(2.0, abs=1e-9)
    assert r["alt_err_rms_m"] == pytest.approx(1.5, abs=1e-9)
    assert r["waypoints_reached"] == 4 and r["waypoints_total"] == 4 and r["waypoints_missed"] == 0
    assert r["legs_captured"] == 4  # the entry leg to the first waypoint, then three sides (no loop: done at the 4th)
    # the east leg: reached 10 m early (190 m gained), after the polyline has flown 10 m more across it from the
    # switch at the last corner: 190 m in 200 m / 12 m/s = 11.4 m/s (the 2 m offset takes a little more)
    assert r["progress_min_mps"] == pytest.approx(11.4, abs=0.1)
    assert r["loiter_radius_err_rms_m"] is None


def test_nothing_is_sampled_before_capture_nor_in_the_turn_zone_at_the_leg_end() -> None:
    """8 m off the leg (outside the 5 m capture band) for 20 s, then 1 m off: only the 1 m counts, and only once it
    has held for the capture time; the last acceptance radius before the waypoint is not sampled."""
    tracker = MissionTracker([Leg(0, (600.0, 0.0), ALT, 30.0)], airspeed_target_mps=12.0)
    t, n = 0.0, 0.0
    tracker.sample(t, truth(t, 0.0, 0.0, 12.0, 0.0), True)  # the leg starts here
    samples = []
    while n < 600.0:
        off = 8.0 if t < 20.0 else 1.0
        tracker.sample(t, truth(t, n, off, 12.0, 0.0), True)
        if t >= 20.0 + CAPTURE_S and 600.0 - n >= 30.0:
            samples.append(off)
        n += 12.0 * DT
        t += DT
    r = tracker.result()
    assert r["xtrack_max_m"] == pytest.approx(1.0, abs=1e-9)
    assert tracker.xtrack.n == pytest.approx(len(samples), abs=2)
    assert r["waypoints_reached"] == 1


def test_course_off_the_leg_blocks_capture() -> None:
    """On the line but crabbing 20 deg over the ground (course, not heading, is judged): never captured."""
    tracker = MissionTracker([Leg(0, (600.0, 0.0), ALT, 30.0)], airspeed_target_mps=12.0)
    c = math.radians(20.0)
    for k in range(1000):
        t = k * DT
        tracker.sample(t, truth(t, 12.0 * t, 0.0, 12.0 * math.cos(c), 12.0 * math.sin(c)), True)
    assert tracker.result()["legs_captured"] == 0 and tracker.result()["xtrack_rms_m"] is None


def test_a_corner_cut_wide_of_the_acceptance_radius_is_a_miss_and_the_tracker_follows_onto_the_next_leg() -> None:
    tracker = MissionTracker(rectangle(accept_m=10.0), airspeed_target_mps=12.0)
    # from the start to the first waypoint, then 60 m short of the second corner straight across to the next leg (it
    # crosses the first leg's end plane 60 m wide of its line: not reached)
    t = fly_polyline(tracker, [(-50.0, 0.0), (0.0, 0.0), (240.0, 0.0), (300.0, 60.0), (300.0, 200.0)], 12.0, 0.0)
    r = tracker.result()
    assert r["waypoints_missed"] == 1
    assert r["waypoints_reached"] == 2  # the first and the third (the east corner), not the one cut
    assert tracker.idx == 3  # on to the south leg
    # the cut is cross-track of the leg it left, up to where the turn zone (the last 10 m) begins: 50 m off
    assert r["xtrack_max_m"] == pytest.approx(50.0, abs=0.3)
    assert t > 0


def test_a_loiter_flown_1_m_outside_its_radius_then_left_on_a_tangent() -> None:
    leg = Leg(0, (0.0, 0.0), ALT, 30.0, radius_m=60.0, command=mavlink.MAV_CMD_NAV_LOITER_TURNS)
    tracker = MissionTracker([leg, Leg(1, (500.0, 0.0), ALT, 30.0)], airspeed_target_mps=12.0)
    r_fly, w = 61.0, 12.0 / 61.0
    t = 0.0
    while t < 2 * math.pi / w:  # one turn, from the north point clockwise
        a = w * t
        n, e = r_fly * math.cos(a), r_fly * math.sin(a)
        tracker.sample(t, truth(t, n, e, -12.0 * math.sin(a), 12.0 * math.cos(a), roll=0.2), True)
        t += DT
    assert 0 in tracker.reached and tracker.idx == 0  # reached, and still on it
    t_exit = t
    while t < t_exit + 20.0:  # away east along the tangent at the north point: off the circle, then gone
        e = 12.0 * (t - t_exit)
        tracker.sample(t, truth(t, r_fly, e, 0.0, 12.0), True)
        t += DT
    r = tracker.result()
    assert tracker.idx == 1  # on to the next item
    # the next leg starts at the last point within 5 m of the circle: sqrt(65^2 - 61^2) = 22.4 m along the tangent
    assert tracker.leg_from is not None
    assert tracker.leg_from == pytest.approx((r_fly, math.sqrt(65.0**2 - r_fly**2)), abs=0.25)
    # the way out beyond the 5 m band is not the circle's error; inside it, it is: the turn's 1 m (after the 3 s of
    # capture), then the tangent's sqrt(61^2 + e^2) - 60 while under 5 m
    tangent = [math.hypot(r_fly, 12.0 * k * DT) - 60.0 for k in range(2000)]
    errs = [1.0] * (round((t_exit - CAPTURE_S) / DT) - 1) + [x for x in tangent if x < 5.0]
    assert r["loiter_radius_err_rms_m"] == pytest.approx(math.sqrt(sum(x * x for x in errs) / len(errs)), abs=0.01)
    assert r["loiter_radius_err_max_m"] == pytest.approx(5.0, abs=0.05)
    assert r["bank_max_deg"] == pytest.approx(math.degrees(0.2))


def test_progress_into_a_strong_wind_is_the_along_track_ground_speed() -> None:
    tracker = MissionTracker([Leg(0, (600.0, 0.0), ALT, 30.0)], airspeed_target_mps=12.0)
    t = 0.0
    while t < 60.0:
        tracker.sample(t, truth(t, 2.4 * t, 0.0, 2.4, 0.0), True)
        t += DT
    tracker.finish(t, truth(t, 2.4 * t, 0.0, 2.4, 0.0))
    assert tracker.result()["progress_min_mps"] == pytest.approx(2.4, rel=1e-3)



def _climb_and_speed_flight(home_alt_msl_m: float) -> dict[str, float | int | None]:
    """300 m north at 100 m and 12 m/s, then 200 m east at 15 m/s climbing to 120 m along the straight line (the
    ramp), judged against legs whose second item follows a DO_CHANGE_SPEED to 15 m/s."""
    legs = [Leg(0, (300.0, 0.0), ALT, 10.0), Leg(1, (300.0, 200.0), ALT + 20.0, 10.0, airspeed_mps=15.0)]
    tracker = MissionTracker(legs, airspeed_target_mps=12.0, home_alt_msl_m=home_alt_msl_m)
    t = fly_polyline(tracker, [(0.0, 0.0), (300.0, 0.0)], 12.0, 0.0)
    e = 0.0
    while e <= 200.0:
        tracker.sample(t, truth(t, 300.0, e, 0.0, 15.0, alt=ALT + 20.0 * e / 200.0, tas=15.0), True)
        e += 15.0 * DT
        t += DT
    tracker.finish(t, truth(t, 300.0, 200.0, 0.0, 15.0, alt=ALT + 20.0))
    return tracker.result()


def test_a_climb_begun_high_enough_is_judged_against_the_ramp_and_each_leg_against_its_airspeed() -> None:
    # GIVEN home 40 m below the mission WHEN the aircraft flies the ramp THEN no altitude error, and the fast leg is
    # judged against 15 m/s (the residue: calibrated against true airspeed at 100 m, 0.5%)
    r = _climb_and_speed_flight(home_alt_msl_m=ALT - 40.0)
    assert r["alt_err_rms_m"] == pytest.approx(0.0, abs=1e-6)
    assert r["airspeed_err_rms_mps"] is not None and r["airspeed_err_rms_mps"] < 0.1
    # GIVEN home 10 m below instead: the climb is ArduPlane's step, the same flight is 20 m low at the leg's start
    r = _climb_and_speed_flight(home_alt_msl_m=ALT - 10.0)
    assert r["alt_err_max_m"] is not None and r["alt_err_max_m"] > 15.0


def test_legs_take_the_airspeed_of_the_do_change_speed_before_them() -> None:
    from companion.geo import LocalFrame
    from sitl.fc.mission import MissionItem, waypoint
    from sitl.run.mission_metrics import legs_from_items

    def speed(kind: float, v: float) -> MissionItem:
        return MissionItem(mavlink.MAV_CMD_DO_CHANGE_SPEED, mavlink.MAV_FRAME_MISSION, (kind, v, -1.0, 0.0))

    wp = waypoint(-35.0, 149.001, ALT, mavlink.MAV_FRAME_GLOBAL)
    items = [wp, speed(0, 15.0), wp, speed(1, 20.0), wp, speed(0, -1.0), wp, speed(0, -2.0), wp]
    legs = legs_from_items(items, LocalFrame(-35.0, 149.0, 0.0), 0.0, 10.0, 60.0)
    assert [(leg.seq, leg.airspeed_mps) for leg in legs] == [(0, None), (2, 15.0), (4, 15.0), (6, 15.0), (8, None)]

"""The mission follower (NPFG + TECS) flying missions on a point-mass aircraft (tests/unit/_fw_model.py), and its
bookkeeping: which item it flies, when it moves on, why it cannot fly."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from typing import Any

import pytest

from companion.config import CompanionConfig, ControlConfig, GuidanceConfig, NpfgConfig, TecsConfig
from companion.factory import build_core
from companion.guidance.follow import MissionGuidance
from companion.guidance.mission import AltFrame, Home, Mission, MissionCommand, MissionItem
from companion.types import (
    Autopilot,
    FcAttitude,
    FcStatus,
    GpsFix,
    MissionCurrent,
    MissionUpdate,
)
from tests.unit._fw_model import ORIGIN, Plane, latlon

WP = MissionCommand.WAYPOINT
HOME = Home(*latlon(0.0, 0.0), 0.0)


def item(seq: int, n: float, e: float, alt: float = 110.0, command: MissionCommand = WP,
         frame: AltFrame = AltFrame.AMSL, **kw: Any) -> MissionItem:
    return MissionItem(seq, command, *latlon(n, e), alt, frame, **kw)


def rectangle(length_m: float, width_m: float, laps: int = 2, alt: float = 110.0) -> Mission:
    corners = [(length_m, 0.0), (length_m, width_m), (0.0, width_m), (0.0, 0.0)] * laps
    return Mission(tuple(item(i + 1, n, e, alt) for i, (n, e) in enumerate(corners)), HOME, "test")


def follower(plane: Plane, **guidance: Any) -> MissionGuidance:
    return MissionGuidance(GuidanceConfig(airspeed_mps=plane.v_trim, **guidance), NpfgConfig(),
                           TecsConfig(throttle_trim=plane.throttle_trim))


@dataclasses.dataclass
class Flown:
    seqs: list[int]
    cross_track_m: list[float]  # on the straight legs after capture
    alt_err_m: list[float]
    speed_err_mps: list[float]
    final_loiter: bool
    radius_err_m: list[float]  # on the final loiter, after a settling half-turn


def fly(plane: Plane, law: MissionGuidance, seconds: float, dt: float = 0.04,
        each: Callable[[float, Mapping[str, float]], None] | None = None) -> Flown:
    out = Flown([], [], [], [], False, [])
    final_since: float | None = None
    for _ in range(round(seconds / dt)):
        result = law.update(plane.nav())
        d, sp = result.diagnostics, result.setpoint
        seq = law.mission_seq()
        if seq is not None and (not out.seqs or out.seqs[-1] != seq):
            out.seqs.append(seq)
        # after capture: from 30 % of a leg (not the first) to the switch point
        leg = d.get("leg_m", 0.0)
        if len(out.seqs) > 1 and 0.3 * leg < d.get("along_track_m", 0.0) < leg - d.get("switch_dist_m", 0.0):
            out.cross_track_m.append(d["cross_track_m"])
            out.alt_err_m.append(d["alt_err_m"])
            out.speed_err_mps.append(plane.v_trim - plane.v)
        if d.get("final_loiter"):
            out.final_loiter = True
            final_since = plane.time_s if final_since is None else final_since
            if plane.time_s - final_since > 20.0:
                out.radius_err_m.append(d["cross_track_m"])
        if each is not None:
            each(plane.time_s, d)
        plane.step(dt, sp.roll_rad, sp.pitch_rad, sp.thrust)
    return out


def rms(values: list[float]) -> float:
    return math.sqrt(sum(v * v for v in values) / len(values))


@pytest.mark.parametrize(("v_trim", "wind_e", "size_m", "xt_rms", "xt_max"), [
    (10.4, 0.0, 300.0, 0.5, 2.5),  # XB-MIA, calm
    (10.4, 3.0, 300.0, 1.0, 6.5),  # XB-MIA, 3 m/s cross wind on the north-south legs
    (22.0, 0.0, 600.0, 2.5, 8.0),  # a 22 m/s aircraft, the same configuration
])
def test_a_rectangle_is_flown_lap_after_lap_on_track(v_trim: float, wind_e: float, size_m: float, xt_rms: float,
                                                     xt_max: float) -> None:
    # GIVEN a two-lap rectangle 10 m above the aircraft, which starts at its first corner heading along the first leg
    plane = Plane(v_trim=v_trim, wind_ne=(0.0, wind_e), h=100.0)
    law = follower(plane)
    law.observe(MissionUpdate(0, rectangle(size_m, size_m / 2)))
    # WHEN it flies for long enough
    flown = fly(plane, law, 2 * 3 * size_m / v_trim + 120.0)
    # THEN every waypoint in order, then the loiter at the last; on track and on height on every captured leg
    assert flown.seqs == list(range(1, 9))
    assert flown.final_loiter
    print(f"\nV {v_trim} m/s, wind {wind_e} m/s: cross-track rms {rms(flown.cross_track_m):.2f} m, max "
          f"{max(map(abs, flown.cross_track_m)):.2f} m, altitude rms {rms(flown.alt_err_m):.3f} m, airspeed rms "
          f"{rms(flown.speed_err_mps):.3f} m/s, loiter radius error rms {rms(flown.radius_err_m):.2f} m")
    assert rms(flown.cross_track_m) < xt_rms
    assert max(map(abs, flown.cross_track_m)) < xt_max
    assert rms(flown.alt_err_m) < 0.3
    assert rms(flown.speed_err_mps) < 0.2
    assert rms(flown.radius_err_m) < 1.0  # the curvature feed-forward holds the circle


def test_loiter_turns_are_counted_then_the_mission_goes_on() -> None:
    # GIVEN a waypoint, 2 turns anticlockwise of radius 50 m about a point 300 m north, then a waypoint
    plane = Plane(h=110.0)
    law = follower(plane)
    loiter = item(2, 300.0, 0.0, command=MissionCommand.LOITER_TURNS, loiter_radius_m=50.0, clockwise=False,
                  loiter_turns=2.0)
    law.observe(MissionUpdate(0, Mission((item(1, 100.0, 0.0), loiter, item(3, 300.0, 400.0)), HOME, "t")))
    swept: list[tuple[float, float]] = []  # (time, angle swept about the centre) while on the loiter
    flown = fly(plane, law, 200.0, each=lambda t, d: swept.append((t, d["loiter_angle_rad"]))
                if "loiter_angle_rad" in d else None)
    # THEN it leaves after two turns anticlockwise (2 x 2 pi 50 m / 10.4 m/s = 60 s of circling)
    assert flown.seqs == [1, 2, 3]
    assert swept[-1][1] == pytest.approx(-4.0 * math.pi, abs=0.05)
    circling = [t for t, a in swept if a != 0.0]
    assert circling[-1] - circling[0] == pytest.approx(4.0 * math.pi * 50.0 / 10.4, rel=0.05)


def test_return_to_launch_flies_home_at_its_altitude_and_loiters_there() -> None:
    plane = Plane(h=110.0)
    law = follower(plane, rtl_alt_rel_m=60.0)
    rtl = MissionItem(2, MissionCommand.RETURN_TO_LAUNCH, 0.0, 0.0, 0.0, AltFrame.RELATIVE_HOME)
    home = Home(*latlon(-200.0, 0.0), 40.0)
    law.observe(MissionUpdate(0, Mission((item(1, 200.0, 0.0), rtl), home, "t")))
    flown = fly(plane, law, 150.0)
    assert flown.seqs == [1, 2] and flown.final_loiter
    d = law.update(plane.nav()).diagnostics
    assert d["alt_target_m"] == pytest.approx(100.0)  # home 40 m + 60 m
    assert math.hypot(plane.n + 200.0, plane.e) == pytest.approx(40.0, abs=3.0)  # on the default 40 m circle


def test_mission_current_jumps_and_a_stale_echo_of_the_item_just_left_is_ignored() -> None:
    plane = Plane(h=110.0)
    law = follower(plane)
    law.observe(MissionUpdate(0, rectangle(300.0, 150.0, laps=1)))
    fly(plane, law, 30.0)  # just past the first corner (switched at about 27 s)
    assert law.mission_seq() == 2
    t_us = round(plane.time_s * 1e6)
    law.observe(MissionCurrent(t_us, 1))  # the FC has not heard yet: still says 1
    assert law.mission_seq() == 2
    law.observe(MissionCurrent(t_us + 100_000, 2))  # it has caught up
    law.observe(MissionCurrent(t_us + 200_000, 4))  # and a GCS jumps to the last corner
    assert law.mission_seq() == 4
    law.observe(MissionCurrent(t_us + 300_000, 3))  # and back to the third
    assert law.mission_seq() == 3
    d = law.update(plane.nav()).diagnostics
    assert d["along_track_m"] == pytest.approx(0.0, abs=1e-6)  # the leg starts where the aircraft is


def test_a_new_mission_keeps_the_item_being_flown_when_it_has_the_same_seq() -> None:
    plane = Plane(h=110.0)
    law = follower(plane)
    law.observe(MissionUpdate(0, rectangle(300.0, 150.0, laps=1)))
    fly(plane, law, 40.0)
    assert law.mission_seq() == 2
    moved = Mission((item(1, 300.0, 0.0), item(2, 300.0, 200.0), item(3, 0.0, 200.0)), HOME, "edited")
    law.observe(MissionUpdate(1, moved))
    assert law.mission_seq() == 2
    law.observe(MissionUpdate(2, Mission((item(7, 0.0, 500.0),), HOME, "other")))
    assert law.mission_seq() == 7


@pytest.mark.parametrize(("mission", "why"), [
    (None, "no mission"),
    (Mission((), HOME, "t"), "mission has no navigation item"),
    (Mission((item(1, 0.0, 100.0, 50.0, frame=AltFrame.RELATIVE_HOME),), None, "t"),
     "mission altitudes relative to home and no home"),
    (Mission((item(1, 0.0, 100.0), MissionItem(2, MissionCommand.RETURN_TO_LAUNCH, 0.0, 0.0, 0.0, AltFrame.AMSL)),
             None, "t"), "mission returns to launch and has no home"),
])
def test_not_ready_says_why(mission: Mission | None, why: str) -> None:
    law = follower(Plane())
    law.observe(MissionUpdate(0, mission))
    assert law.not_ready() == why
    assert law.mission_seq() is None or mission is not None


def test_the_turn_is_anticipated_from_the_turn_radius() -> None:
    # GIVEN a right-angle corner at 22 m/s with a 35 deg bank limit: R = 22^2 / (g tan 35) = 70.5 m
    plane = Plane(v_trim=22.0, h=110.0)
    law = follower(plane, acceptance_radius_m=5.0)
    law.observe(MissionUpdate(0, Mission((item(1, 500.0, 0.0), item(2, 500.0, 500.0)), HOME, "t")))
    d = law.update(plane.nav()).diagnostics
    # THEN the switch distance is R tan(90 deg / 2) = R
    assert d["switch_dist_m"] == pytest.approx(22.0**2 / (9.80665 * math.tan(math.radians(35.0))), rel=1e-3)


def test_build_core_with_the_mission_law_steers_towards_the_first_waypoint() -> None:
    # GIVEN the daemon's core with [guidance] law = "mission", GUIDED and armed, flying north at 100 m
    core = build_core(CompanionConfig(control=ControlConfig(), guidance=GuidanceConfig(law="mission")))
    wp_lat, wp_lon = latlon(0.0, 400.0)  # a waypoint 400 m east
    mission = Mission((MissionItem(1, WP, wp_lat, wp_lon, 130.0, AltFrame.AMSL),), HOME, "test")
    results = []
    for k in range(50):
        t = k * 40_000
        if k == 0:
            results.append(core.step(FcStatus(t, Autopilot.ARDUPILOT, "GUIDED", 15, True, True, 4)))
        if k == 10:
            results.append(core.step(MissionUpdate(t, mission)))
        if k % 5 == 0:
            results.append(core.step(GpsFix(t, 3, ORIGIN.lat_deg, ORIGIN.lon_deg, 100.0, 12.0, 0.0, 12, 0.8, 1.2)))
        results.append(core.step(FcAttitude(t, 0.0, 0.05, 0.0, (0.0, 0.0, 0.0))))
    before = [r for r in results if r.setpoint is not None and r.time_us < 400_000]
    after = [r for r in results if r.setpoint is not None]
    # THEN nothing before the mission; after it, a right bank (east of north) at the limit and a climb
    assert before == []
    assert after
    last = after[-1]
    assert last.setpoint is not None
    assert last.setpoint.roll_rad == pytest.approx(math.radians(35.0))
    assert last.setpoint.pitch_rad > 0.0
    assert last.mission_seq is None and any(r.mission_seq == 1 for r in after)
    assert last.diagnostics["guidance.heading_ref_rad"] == pytest.approx(math.pi / 2, abs=0.05)


def test_wind_at_80_percent_of_airspeed_every_waypoint_is_still_reached() -> None:
    # GIVEN 8.3 m/s towards the east at 10.4 m/s airspeed: feasible on every leg (ground speed 2.1 m/s into it)
    plane = Plane(wind_ne=(0.0, 8.3), h=110.0)
    law = follower(plane)
    law.observe(MissionUpdate(0, rectangle(300.0, 150.0, laps=1)))
    infeasible: list[float] = []
    flown = fly(plane, law, 400.0, each=lambda t, d: infeasible.append(d["infeasible"]))
    # THEN it makes progress all the way round, on track after capture, and never calls a bearing infeasible
    assert flown.seqs == [1, 2, 3, 4] and flown.final_loiter
    xt = flown.cross_track_m
    print(f"\n80 % wind: cross-track rms {rms(xt):.2f} m, max {max(map(abs, xt)):.2f} m")
    assert rms(flown.cross_track_m) < 3.0
    assert max(infeasible) == 0.0


def test_wind_above_airspeed_holds_into_it_and_reports_infeasible() -> None:
    # GIVEN a leg due north into a 12 m/s head wind at 10.4 m/s airspeed
    plane = Plane(wind_ne=(-12.0, 0.0), h=110.0)
    law = follower(plane)
    law.observe(MissionUpdate(0, Mission((item(1, 1000.0, 0.0),), HOME, "t")))
    seen: list[Mapping[str, float]] = []
    fly(plane, law, 60.0, each=lambda t, d: seen.append(dict(d)))
    # THEN infeasible reported throughout, the aircraft pointed into the wind on the track, losing only the
    # difference (1.6 m/s: under 100 m in a minute), not control
    assert all(d["infeasible"] == 1.0 and d["feasibility"] == 0.0 for d in seen[25:])
    assert abs(math.degrees(plane.psi)) < 2.0
    assert -110.0 < plane.n < -80.0 and abs(plane.e) < 2.0
    assert max(abs(d["bank_cmd_rad"]) for d in seen[25:]) < math.radians(5.0)


def test_a_speed_change_is_the_airspeed_target_from_its_item_on_within_the_limits() -> None:
    # GIVEN a mission whose second leg asks for 2 m/s more (a DO_CHANGE_SPEED before item 3) and whose third asks
    # for more than the maximum airspeed
    plane = Plane(h=110.0)
    law = follower(plane, airspeed_max_mps=plane.v_trim + 3.0)
    fast = plane.v_trim + 2.0
    items = (item(1, 300.0, 0.0), item(3, 300.0, 600.0, airspeed_mps=fast, airspeed_from_seq=2),
             item(5, 0.0, 600.0, airspeed_mps=40.0, airspeed_from_seq=4))
    law.observe(MissionUpdate(0, Mission(items, HOME, "t")))
    targets: dict[int, set[float]] = {}
    speeds: list[float] = []

    def each(_t: float, d: Mapping[str, float]) -> None:
        seq = law.mission_seq()
        assert seq is not None
        targets.setdefault(seq, set()).add(d["airspeed_target_mps"])
        if seq == 3 and d.get("along_track_m", 0.0) > 0.5 * d.get("leg_m", 1e9):
            speeds.append(plane.v)

    # WHEN it flies them
    flown = fly(plane, law, 130.0, each=each)
    # THEN TECS is asked for the configured airspeed to item 1, the new one from item 3 on, the maximum after that
    assert flown.seqs[:3] == [1, 3, 5]
    assert targets[1] == {plane.v_trim}
    assert targets[3] == {fast}
    assert targets[5] == {plane.v_trim + 3.0}
    # AND the aircraft flies it: the second half of the second leg at the new airspeed
    assert sum(speeds) / len(speeds) == pytest.approx(fast, abs=0.3)


def test_the_altitude_target_ramps_along_the_leg_and_tecs_still_bounds_the_climb() -> None:
    # GIVEN a leg from a waypoint at 110 m to one 600 m on at 140 m, then a steep one: +100 m in 300 m (at 10.4 m/s
    # the ramp climbs 3.5 m/s, beyond a climb limit of 2 m/s)
    plane = Plane(h=110.0)
    law = MissionGuidance(GuidanceConfig(airspeed_mps=plane.v_trim), NpfgConfig(),
                          TecsConfig(throttle_trim=plane.throttle_trim, climb_max_mps=2.0))
    items = (item(1, 150.0, 0.0, alt=110.0), item(2, 750.0, 0.0, alt=140.0), item(3, 1050.0, 0.0, alt=240.0))
    law.observe(MissionUpdate(0, Mission(items, HOME, "t")))
    on_leg2: list[tuple[float, float]] = []  # (share of the leg flown, altitude target)
    climb_dem: list[float] = []

    def each(_t: float, d: Mapping[str, float]) -> None:
        climb_dem.append(d["tecs.climb_dem_mps"])
        if law.mission_seq() == 2 and "leg_m" in d:
            on_leg2.append((d["along_track_m"] / d["leg_m"], d["alt_target_m"]))

    # WHEN it flies them
    fly(plane, law, 120.0, each=each)
    # THEN on the second leg the target is the straight line from 110 m to 140 m by the share flown, not a step
    assert on_leg2
    for share, alt in on_leg2:
        assert alt == pytest.approx(110.0 + 30.0 * min(max(share, 0.0), 1.0), abs=1e-6)
    mid = min(on_leg2, key=lambda sa: abs(sa[0] - 0.5))
    assert mid[1] == pytest.approx(125.0, abs=0.5)
    # AND the climb demanded never exceeds the climb limit, also on the steep third leg
    assert max(climb_dem) <= 2.0 + 1e-9
    assert max(climb_dem) == pytest.approx(2.0, abs=1e-6)  # the steep leg reaches the limit


def test_a_loiter_flown_faster_after_a_speed_change_is_widened_for_that_speed() -> None:
    # GIVEN a loiter of radius 30 m that a DO_CHANGE_SPEED asks to fly at 20 m/s (the configured airspeed ~10 m/s)
    from companion.guidance.mission_check import turn_radius_m

    plane = Plane(h=110.0)
    law = follower(plane)
    fast = 20.0
    loiter = item(3, 400.0, 0.0, command=MissionCommand.LOITER_UNLIMITED, loiter_radius_m=30.0,
                  airspeed_mps=fast, airspeed_from_seq=2)
    law.observe(MissionUpdate(0, Mission((item(1, 100.0, 0.0), loiter), HOME, "t")))
    radii: list[float] = []
    fly(plane, law, 60.0, each=lambda t, d: radii.append(d["loiter_radius_m"]) if "loiter_angle_rad" in d else None)
    # THEN the circle is at least 1.25 turn radii at 20 m/s, not at the configured airspeed
    assert radii
    assert min(radii) >= 1.25 * turn_radius_m(fast, NpfgConfig().max_bank_rad) - 1e-6

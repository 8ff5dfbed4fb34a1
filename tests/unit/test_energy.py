"""TECS on a point-mass energy model (tests/unit/_fw_model.py; not the SITL): height steps, underspeed, turns, no
airspeed sensor, and one configuration for a 10.4 m/s and a 22 m/s aircraft."""

from __future__ import annotations

import dataclasses
import math

import pytest

from companion.config import TecsConfig
from companion.guidance.energy import AIRSPEED_NONE, AIRSPEED_SYNTHETIC, EnergyCommand, Tecs
from tests.unit._fw_model import Plane

DT = 0.04


@dataclasses.dataclass
class Trace:
    t: list[float] = dataclasses.field(default_factory=list)
    h: list[float] = dataclasses.field(default_factory=list)
    climb: list[float] = dataclasses.field(default_factory=list)
    v: list[float] = dataclasses.field(default_factory=list)
    cmds: list[EnergyCommand] = dataclasses.field(default_factory=list)


def fly(plane: Plane, tecs: Tecs, seconds: float, h_target: float, v_target: float, roll: float = 0.0,
        airspeed: bool = True) -> Trace:
    out = Trace()
    for _ in range(round(seconds / DT)):
        climb = plane.v * math.sin(plane.gamma)
        cmd = tecs.update(round(plane.time_s * 1e6), plane.h, climb, plane.v if airspeed else None, h_target,
                          v_target, plane.theta, plane.phi)
        out.t.append(plane.time_s)
        out.h.append(plane.h)
        out.climb.append(climb)
        out.v.append(plane.v)
        out.cmds.append(cmd)
        plane.step(DT, roll, cmd.pitch_rad, cmd.throttle)
    return out


def config(plane: Plane, **kw: float) -> TecsConfig:
    return TecsConfig(throttle_trim=plane.throttle_trim, climb_max_mps=plane.climb_max, **kw)


@pytest.mark.parametrize(("v_trim", "limit"), [(10.4, 1.5), (22.0, 3.0)])
def test_a_height_step_climbs_within_the_climb_limit_without_overshoot(v_trim: float, limit: float) -> None:
    # GIVEN level trimmed flight at 100 m, target 150 m, a climb limit (the full-throttle climb is 5 m/s; at 10.4 m/s
    # the 15 deg pitch limit allows about 2 m/s: asin(2 / 10.4) = 11 deg + 4 deg of angle of attack)
    plane = Plane(v_trim=v_trim, h=100.0)
    tecs = Tecs(config(plane, climb_rate_mps=limit))
    fly(plane, tecs, 5.0, 100.0, v_trim)  # settle
    # WHEN the target steps up 50 m
    tr = fly(plane, tecs, 60.0, 150.0, v_trim)
    # THEN it climbs at no more than the limit (and near it), arrives, and overshoots by less than 0.5 m
    print(f"\nV {v_trim}: max climb {max(tr.climb):.2f} m/s, overshoot {max(tr.h) - 150.0:.2f} m, "
          f"airspeed {min(tr.v):.2f}..{max(tr.v):.2f} m/s, final error {tr.h[-1] - 150.0:+.2f} m")
    assert max(tr.climb) < limit * 1.1
    assert max(tr.climb) > limit * 0.9
    assert max(tr.h) - 150.0 < 0.5
    assert abs(tr.h[-1] - 150.0) < 0.3
    assert max(abs(v - v_trim) for v in tr.v) < 0.05 * v_trim  # speed held while climbing
    # the 50 m at the limit, then the exponential arrival (5 s time constant): within 1 m 50 / limit + 15 s later
    assert next(t for t, h in zip(tr.t, tr.h, strict=True) if h > 149.0) - tr.t[0] < 50.0 / limit + 15.0


def test_a_descent_is_limited_by_the_sink_limit() -> None:
    plane = Plane(h=200.0)
    tecs = Tecs(config(plane, sink_max_mps=2.0))
    tr = fly(plane, tecs, 60.0, 150.0, plane.v_trim)
    assert min(tr.climb) > -2.0 * 1.1
    assert min(tr.climb) < -2.0 * 0.9
    assert min(tr.h) - 150.0 > -0.5


def test_underspeed_gives_full_throttle_and_pitches_down_first() -> None:
    # GIVEN 7 m/s in a 10.4 m/s aircraft (below 0.8 x target) and 20 m below the target height
    plane = Plane(h=100.0, v=7.0)
    tecs = Tecs(config(plane))
    cmd = fly(plane, tecs, DT, 120.0, plane.v_trim).cmds[0]
    # THEN full throttle and speed weight 2 (pitch flies airspeed): the pitch is down though the aircraft is low
    assert cmd.underspeed and cmd.throttle == 1.0 and cmd.speed_weight == 2.0
    assert cmd.pitch_rad < plane.alpha_trim - math.radians(2.0)
    # and it recovers: back above (0.8 + 0.05) x target, it climbs again
    tr = fly(plane, tecs, 30.0, 120.0, plane.v_trim)
    recovered = next(i for i, c in enumerate(tr.cmds) if not c.underspeed)
    assert tr.cmds[recovered].airspeed_mps > 0.85 * plane.v_trim  # its airspeed estimate, filtered
    assert tr.v[recovered] > 0.8 * plane.v_trim
    assert tr.h[-1] > 110.0


def test_a_steady_turn_asks_for_more_throttle() -> None:
    # GIVEN trimmed level flight, WHEN banked 30 deg (load factor 1.155)
    plane = Plane(h=100.0)
    tecs = Tecs(config(plane))
    level = fly(plane, tecs, 20.0, 100.0, plane.v_trim).cmds[-1].throttle
    turning = fly(plane, tecs, 30.0, 100.0, plane.v_trim, roll=math.radians(30.0))
    # THEN once the bank is there (1 s: 29 deg), the feed-forward has added about
    # (1/cos^2 30 - 1) x 0.05 x V / (climb_max + sink_min) = 0.025
    step = (1.0 / math.cos(math.radians(30.0)) ** 2 - 1.0) * 0.05 * plane.v_trim / (5.0 + 2.0)
    assert turning.cmds[25].throttle - level == pytest.approx(step, abs=0.01)
    # and after the turn settles it still holds height and speed, on more throttle
    assert turning.cmds[-1].throttle > level + 0.02
    assert abs(turning.h[-1] - 100.0) < 0.5
    assert abs(turning.v[-1] - plane.v_trim) < 0.3


def test_without_airspeed_it_flies_height_first_and_says_so() -> None:
    # GIVEN no airspeed and no wind estimate, 10 m low
    plane = Plane(h=90.0)
    tecs = Tecs(config(plane))
    tr = fly(plane, tecs, 40.0, 100.0, plane.v_trim, airspeed=False)
    # THEN speed weight 0 (height priority), the source reported, the height reached, the speed not lost
    assert all(c.speed_weight == 0.0 and c.airspeed_source == AIRSPEED_NONE for c in tr.cmds)
    assert abs(tr.h[-1] - 100.0) < 0.5
    assert min(tr.v) > 0.85 * plane.v_trim


def test_a_synthetic_airspeed_is_reported_as_such() -> None:
    plane = Plane(h=100.0)
    cmd = Tecs(config(plane)).update(0, 100.0, 0.0, 10.0, 100.0, 10.4, 0.05, 0.0, synthetic=True)
    assert cmd.airspeed_source == AIRSPEED_SYNTHETIC and cmd.speed_weight == 1.0


def test_the_throttle_integrator_does_not_wind_up_while_saturated() -> None:
    # GIVEN a target 500 m up, an aircraft that climbs 2 m/s at full throttle configured as climbing 5
    plane = Plane(h=100.0, climb_max=2.0)
    tecs = Tecs(TecsConfig(throttle_trim=plane.throttle_trim, climb_max_mps=5.0, climb_rate_mps=5.0))
    tr = fly(plane, tecs, 60.0, 600.0, plane.v_trim)
    saturated = [c for c in tr.cmds if c.throttle >= 1.0]
    assert len(saturated) > 100
    # THEN the integrator stays bounded by the throttle range (it is frozen while the throttle is at its limit)
    assert max(abs(c.throttle_integ) for c in tr.cmds) <= 1.0
    # and when the target comes back to the present height, the throttle leaves its limit within 2 s
    back = fly(plane, tecs, 10.0, plane.h, plane.v_trim)
    assert next(t for t, c in zip(back.t, back.cmds, strict=True) if c.throttle < 1.0) - back.t[0] < 2.0


def test_reset_starts_from_rest() -> None:
    plane = Plane(h=100.0)
    tecs = Tecs(config(plane))
    fly(plane, tecs, 10.0, 130.0, plane.v_trim)
    tecs.reset()
    cmd = tecs.update(0, 100.0, 0.0, plane.v_trim, 100.0, plane.v_trim, plane.alpha_trim, 0.0)
    assert cmd.throttle_integ == 0.0
    assert cmd.throttle == pytest.approx(plane.throttle_trim)
    assert cmd.pitch_rad == pytest.approx(plane.alpha_trim)  # bumpless: the attitude it flies at


@pytest.mark.parametrize("v_target", [8.5, 13.0])
@pytest.mark.parametrize("trim_error", [0.0, -0.1])
def test_an_off_trim_airspeed_leaves_no_steady_height_or_speed_error(v_target: float, trim_error: float) -> None:
    # GIVEN an aircraft trimmed at 10.4 m/s, a throttle_trim right or 0.1 below its own (as the SITL's XB-MIA flies
    # the default 0.5 at about 0.72), 30 m below the target
    plane = Plane(h=100.0)
    tecs = Tecs(TecsConfig(throttle_trim=plane.throttle_trim + trim_error, climb_max_mps=plane.climb_max))
    # WHEN it is asked for an airspeed off its trim
    tr = fly(plane, tecs, 60.0, 130.0, v_target)
    # THEN the integrators remove the height and speed errors: none is left after 60 s
    print(f"\nV_t {v_target} trim error {trim_error:+}: final height error {tr.h[-1] - 130.0:+.3f} m, "
          f"airspeed error {tr.v[-1] - v_target:+.3f} m/s, throttle integrator {tr.cmds[-1].throttle_integ:+.3f}")
    last = range(len(tr.t) - round(10.0 / DT), len(tr.t))
    assert max(abs(tr.h[i] - 130.0) for i in last) < 0.05
    assert max(abs(tr.v[i] - v_target) for i in last) < 0.05


"""Seed 1's pitch loops flown by the emulated flight controller on the 6-DOF XB-MIA, the companion in the loop."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from companion.errors import ConfigError
from sitl.fc.attitude import ArduPlaneAttitude
from sitl.fc.pitch_seed1 import CompensatorPitch, LqrPitch, Seed1Attitude
from sitl.run.metrics import METRIC_KEYS
from sitl.run.simulation import Simulation
from sitl.scenario import parse_scenario
from studies import seed1_flight


@pytest.mark.parametrize(("name", "kind"), [("seed1_compensator", CompensatorPitch), ("seed1_lqr", LqrPitch)])
def test_the_scenario_key_puts_the_seed_loop_on_the_pitch_axis(name: str, kind: type) -> None:
    sim = Simulation(seed1_flight.scenario(name, 10.0))
    att = sim.fc.attitude
    assert isinstance(att, Seed1Attitude) and isinstance(att.pitch, kind)
    assert isinstance(att.inner, ArduPlaneAttitude) and att.rate_hz == att.inner.rate_hz == 50.0
    assert att.pitch.trim.airspeed_mps == pytest.approx(10.36)
    default = Simulation(seed1_flight.scenario("default", 10.0))
    assert isinstance(default.fc.attitude, ArduPlaneAttitude)


def test_the_seed_loops_need_the_6dof() -> None:
    data = {"scenario": {"name": "x"}, "aircraft": {"model": "xb-mia"}, "autopilot": {"pitch_controller": "seed1_lqr"}}
    sc = parse_scenario(data, Path("<test>"), METRIC_KEYS)
    with pytest.raises(ConfigError, match="6-DOF"):
        Simulation(sc)
    with pytest.raises(ConfigError, match="pitch_controller"):
        parse_scenario({"scenario": {"name": "x"}, "autopilot": {"pitch_controller": "pid"}}, Path("<t>"),
                       METRIC_KEYS)


def test_flown_altitude_step_each_loop() -> None:
    flown = {c: seed1_flight.fly(c, 10.0) for c in seed1_flight.CONTROLLERS}
    for c, f in flown.items():
        assert f.engaged_at_s is not None and f.engaged_at_s < 5.0, c
        assert f.alt_err_rms_settled_m < 0.8, c  # the companion's hold settles with every loop
        assert 12.0 < f.rise_s < 25.0, c  # the companion's climb, not the pitch loop, sets the rise
        assert f.pitch_err_rms_settled_deg < 4.0, c
        assert not math.isnan(f.elevator_std)
    # the compensator's direct term (57 rad of elevator per rad of error) chatters the elevator on the companion's
    # stepwise setpoints and the estimate's noise; the LQR and the default loop do not
    assert flown["seed1_compensator"].elevator_saturated > 0.3
    assert flown["seed1_lqr"].elevator_saturated < 0.1
    assert flown["default"].elevator_saturated < 0.05


def test_without_the_companions_steps_the_compensator_does_not_chatter() -> None:
    rows = {c: seed1_flight.own_hold(c) for c in seed1_flight.CONTROLLERS}
    for c, r in rows.items():
        assert r.elevator_saturated == 0.0, c
        assert r.pitch_err_rms_deg < 0.3, c
    # but it passes on 5 times the default loop's elevator noise (its high-frequency gain)
    assert rows["seed1_compensator"].elevator_std > 3 * rows["default"].elevator_std

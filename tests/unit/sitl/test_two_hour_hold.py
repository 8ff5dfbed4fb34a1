"""Two simulated hours of heading hold (in process, for speed): 89 km east, and the altitude still holds, because
the GPS and the truth use the same earth (sitl/earth.py). With the tangent plane, the GPS read d^2/2R = 625 m too
high by the end and the companion flew the aircraft down after it."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from sitl.run import Runner
from sitl.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[3]
HEADING_HOLD = ROOT / "sitl" / "scenarios" / "heading-hold.toml"


@pytest.mark.timeout(600)
def test_two_hour_heading_hold_passes_with_the_altitude_held(tmp_path: Path) -> None:
    sc = load_scenario(HEADING_HOLD)
    sc = dataclasses.replace(sc, scenario=dataclasses.replace(sc.scenario, duration_s=7200.0))
    runner = Runner(sc, tmp_path, in_process=True)
    m = runner.run()
    assert m["pass"], m["failures"]
    assert m["sim_time_s"] == 7200.0
    truth = runner.sim.truth
    assert truth.east_m > 85e3  # 12 m/s east for two hours
    g = m["guidance"]
    assert g["alt_err_max_m"] < sc.thresholds["alt_err_max_m"]
    assert g["alt_err_rms_m"] < 1.5
    assert abs(truth.alt_msl_m - sc.hold_alt_m) < 3.0  # at the end, 89 km out
    gps = runner.sim.sensors.gps
    assert gps is not None and abs(gps.alt_m - truth.alt_msl_m) < 4.0  # the GPS's noise (0.8 m sigma), not 625 m
    c = m["control"]
    assert m["link"]["missed_deadlines"] == 0 and c["setpoints_stale"] == 0
    assert c["setpoint_rate_hz"] == pytest.approx(25.0, abs=0.1)

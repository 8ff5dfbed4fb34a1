"""The fault seam is in every loop's path and every byte's; the daemon's config is data; the in-process port flies."""

from __future__ import annotations

import dataclasses
import json
import math
import re
import tomllib
from pathlib import Path

import pytest

from companion.config import parse_config
from companion.errors import ConfigError
from sitl.faults import FaultSeam
from sitl.run import Runner, Simulation
from sitl.run.port import daemon_config, daemon_config_text
from sitl.scenario import Scenario, load_scenario, parse_scenario
from sitl.sensors import SensorReadings

ROOT = Path(__file__).resolve().parents[3]
HEADING_HOLD = ROOT / "sitl" / "scenarios" / "heading-hold.toml"


def scenario(mode: str = "GUIDED") -> Scenario:
    return parse_scenario({"scenario": {"name": "t"}, "start": {"mode": mode}}, Path("t.toml"), frozenset())


class NoGps(FaultSeam):
    """A stand-in fault: the flight controller never gets a fix."""

    def on_readings(self, readings: SensorReadings) -> SensorReadings:
        return dataclasses.replace(super().on_readings(readings), gps=None)


def test_every_loop_passes_the_seam() -> None:
    seam = FaultSeam()
    sim = Simulation(scenario(), seam)
    for _ in range(50):
        sim.step()
    assert seam.counts.truths == 51 and seam.counts.readings == 51  # set-up + one a loop


def test_what_the_seam_does_reaches_the_flight_controller() -> None:
    sim = Simulation(scenario(), NoGps())
    for _ in range(50):
        sim.step()
    assert sim.sensors.gps is not None  # the receiver has a fix...
    assert sim.fc.readings.gps is None  # ...the flight controller never sees it
    gps = sim.server.message("GPS_RAW_INT", sim.time_s)
    assert gps.fix_type == 1 and gps.lat == 0


def test_daemon_config_is_written_as_toml_and_reads_back_as_the_companion_config() -> None:
    sc = load_scenario(HEADING_HOLD)
    text = daemon_config_text(sc, "udpin:127.0.0.1:14550")
    data = tomllib.loads(text)
    assert data == daemon_config(sc, "udpin:127.0.0.1:14550")
    assert data["hold"] == {"heading_deg": 90.0, "alt_msl_m": 690.0, "airspeed_mps": 12.0}
    cfg = parse_config(data, "<test>")
    assert cfg.link.url == "udpin:127.0.0.1:14550"
    assert cfg.hold.heading_rad == math.radians(90.0) and cfg.hold.alt_msl_m == 690.0 and cfg.control.request_guided


def test_in_process_flies_heading_hold_through_the_seam(tmp_path: Path) -> None:
    sc = load_scenario(HEADING_HOLD)
    sc = dataclasses.replace(sc, scenario=dataclasses.replace(sc.scenario, duration_s=20.0, settle_s=10.0))
    runner = Runner(sc, tmp_path, in_process=True)
    m = runner.run()
    assert m["link"]["missed_deadlines"] == 0
    assert m["engaged_at_s"] == pytest.approx(1.0, abs=0.05)
    assert m["control"]["setpoint_rate_hz"] == pytest.approx(25.0, abs=0.5)
    assert m["link"]["mode_changes"][0][1] == "GUIDED"
    counts = runner.sim.faults.counts
    assert counts.truths == 1001 and counts.downlink_bytes > 80_000 and counts.uplink_bytes > 10_000
    summary = json.loads((tmp_path / "companion-summary.json").read_text())
    assert summary["setpoints_sent"] >= 450


def test_in_process_takes_neither_companion_nor_realtime(tmp_path: Path) -> None:
    from sitl.run import SitlError

    sc = load_scenario(HEADING_HOLD)
    with pytest.raises(SitlError, match="--in-process"):
        Runner(sc, tmp_path, in_process=True, companion="127.0.0.1:14550")


@pytest.mark.parametrize(("table", "said"), [
    ({"faults": [{"kind": "gps_dropout", "at_s": 30.0, "duration_s": 5.0}]}, "faults[0] at_s = 30"),
    ({"companion": {"kill_at_s": 45.0}}, "companion.kill_at_s = 45"),
    ({"companion": 5}, "companion = 5: must be a table"),
    ({"mission": {"waypoints": [1, 2, 3]}}, "mission.waypoints[0] = 1: expected [lat_deg, lon_deg, alt_m]"),
    ({"mission": {"waypoints": [[-35.0, 149.0, 1e300]]}}, "mission.waypoints[0] = [-35.0, 149.0, 1e+300]"),
    ({"mission": {"waypoints": [[-35.0, 149.0, math.nan]]}}, "mission.waypoints[0] = [-35.0, 149.0, nan]"),
])
def test_what_would_never_happen_or_is_no_table_is_refused(table: dict[str, object], said: str) -> None:
    # a fault at or after the end of a 30 s flight never acts: the scenario would pass without testing it
    with pytest.raises(ConfigError, match=re.escape(said)):
        parse_scenario({"scenario": {"name": "t", "duration_s": 30.0, "settle_s": 5.0}, **table}, Path("t.toml"),
                       frozenset())


def test_a_scenario_that_is_not_text_is_refused_by_name(tmp_path: Path) -> None:
    path = tmp_path / "flight.mcap"
    path.write_bytes(b"\x89MCAP0\r\n" + bytes(range(256)))
    with pytest.raises(ConfigError, match="not a scenario"):
        load_scenario(path)

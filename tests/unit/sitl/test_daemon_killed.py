"""``[companion] kill_at_s``: the daemon dies mid-flight, the flight goes on with the flight controller alone, and
the metrics record how long the flight controller took to fall back (ArduPlane GUID_TIMEOUT 3 s into its own loiter,
PX4 COM_OF_LOSS_T 1 s into its offboard-loss mode), in process (the UDP path: tests/integration/test_missions.py)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from sitl.run import Runner
from sitl.scenario import load_scenario

SCENARIOS = Path(__file__).resolve().parents[3] / "sitl" / "scenarios"


@pytest.mark.parametrize(("name", "timeout_s", "mode"), [("heading-hold.toml", 3.0, "GUIDED (own loiter)"),
                                                         ("heading-hold-px4.toml", 1.0, "AUTO.LOITER")])
def test_a_killed_daemon_leaves_the_flight_controller_to_fall_back_after_its_timeout(
        tmp_path: Path, name: str, timeout_s: float, mode: str) -> None:
    sc = load_scenario(SCENARIOS / name)
    sc = dataclasses.replace(sc, scenario=dataclasses.replace(sc.scenario, duration_s=22.0, settle_s=5.0),
                             companion=dataclasses.replace(sc.companion, kill_at_s=15.0), thresholds={})
    m = Runner(sc, tmp_path, in_process=True).run()
    assert m["daemon_killed_at_s"] == pytest.approx(15.0, abs=0.021)
    # the last setpoint taken is the loop before the kill; the lapse is seen on the first loop past the timeout
    assert m["guidance"]["fallback_s"] == pytest.approx(timeout_s + 0.03, abs=0.03)
    assert m["fallback_mode"] == mode
    assert m["sim_time_s"] == pytest.approx(22.0)  # the flight went on to the end
    assert m["pass"], m["failures"]


def test_the_mission_metrics_stop_at_the_kill(tmp_path: Path) -> None:
    """After the kill the FC circles on its own: that is not the companion's cross-track (37 m rms was seen when it
    counted); the tracker closes at the kill, with what the companion flew."""
    sc = load_scenario(SCENARIOS / "mission-daemon-killed-px4.toml")
    m = Runner(sc, tmp_path, in_process=True).run()
    g = m["guidance"]
    assert m["pass"], m["failures"]
    assert g["waypoints_reached"] == 1 and g["legs_captured"] >= 1  # the entry, then half of the north leg
    assert g["xtrack_max_m"] < 5.0  # captured on the north leg when it was killed


def test_a_kill_while_the_flight_controller_flies_its_own_mode_measures_nothing_and_fails(tmp_path: Path) -> None:
    """A daemon killed while the FC flies its own mode (the companion passive): no fallback to see; the run says so
    rather than report one."""
    sc = load_scenario(SCENARIOS / "heading-hold.toml")
    sc = dataclasses.replace(sc, scenario=dataclasses.replace(sc.scenario, duration_s=12.0, settle_s=1.0),
                             companion=dataclasses.replace(sc.companion, engage=False, kill_at_s=5.0),
                             thresholds={})
    m = Runner(sc, tmp_path, in_process=True).run()
    assert m["guidance"]["fallback_s"] is None
    assert not m["pass"]
    assert any("no fallback to measure" in f for f in m["failures"]), m["failures"]

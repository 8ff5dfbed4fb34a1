"""``[companion]``: what the daemon the simulator starts is told to fly, written into its companion.toml."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from companion.errors import ConfigError
from sitl.run.port import daemon_config, daemon_config_text
from sitl.scenario import load_scenario

SCENARIOS = Path(__file__).resolve().parents[3] / "sitl" / "scenarios"


def test_a_mission_scenario_tells_the_daemon_to_fly_the_mission_at_the_scenarios_airspeed() -> None:
    sc = load_scenario(SCENARIOS / "mission-rectangle.toml")
    cfg = daemon_config(sc, "udpin:127.0.0.1:1")
    assert cfg["guidance"] == {"law": "mission", "airspeed_mps": 12.0, "acceptance_radius_m": 30.0}
    assert cfg["control"]["request_guided"] is True
    assert "nav" not in cfg  # the pass-through estimator: the daemon's default


def test_the_gps_dropout_mission_flies_on_the_ins_ekf_and_the_written_file_says_so(tmp_path: Path) -> None:
    sc = load_scenario(SCENARIOS / "mission-gps-dropout.toml")
    data = tomllib.loads(daemon_config_text(sc, "udpin:127.0.0.1:1", tmp_path))
    assert data["nav"]["estimator"] == "ins_ekf"
    assert data["guidance"]["law"] == "mission"


def test_a_passive_companion_never_asks_for_the_guided_mode_and_a_hold_has_no_guidance_section() -> None:
    import dataclasses

    sc = load_scenario(SCENARIOS / "heading-hold.toml")
    assert sc.companion.guidance == "hold" and "guidance" not in daemon_config(sc, "udpin:127.0.0.1:1")
    passive = dataclasses.replace(sc, companion=dataclasses.replace(sc.companion, engage=False))
    assert daemon_config(passive, "udpin:127.0.0.1:1")["control"]["request_guided"] is False


def test_mission_guidance_without_a_mission_is_refused(tmp_path: Path) -> None:
    text = (SCENARIOS / "calm.toml").read_text() + '\n[companion]\nguidance = "mission"\n'
    path = tmp_path / "calm-mission.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=r'companion.guidance = "mission" needs a \[mission\]'):
        load_scenario(path)


def test_a_loaded_scenario_sets_the_fcs_acceptance_radius() -> None:
    from sitl.run.simulation import Simulation

    for name, param in (("mission-rectangle.toml", "WP_RADIUS"), ("mission-rectangle-px4.toml", "NAV_ACC_RAD")):
        sim = Simulation(load_scenario(SCENARIOS / name))
        assert sim.server.params.get(param) == 30.0
        assert sim.server.navigator.tuning.wp_radius_m == 30.0

"""The scenario library: every file loads (its faults and keys valid); a representative few fly in process and pass
their own [pass] thresholds."""

from __future__ import annotations

from pathlib import Path

import pytest

from sitl.faults import KINDS
from sitl.run import Runner
from sitl.scenario import load_scenario

SCENARIOS = Path(__file__).resolve().parents[3] / "sitl" / "scenarios"
FILES = sorted(SCENARIOS.glob("*.toml"))
FLOWN = ("calm", "turbulence-severe", "fault-gps-dropout", "fault-fc-reboot")


@pytest.mark.parametrize("path", FILES, ids=[p.stem for p in FILES])
def test_every_scenario_loads(path: Path) -> None:
    sc = load_scenario(path)
    assert sc.scenario.name == path.stem
    assert sc.thresholds


def test_the_library_has_calm_crosswind_each_turbulence_level_and_each_fault_kind() -> None:
    names = {p.stem for p in FILES}
    wanted = {"calm", "crosswind", "turbulence-light", "turbulence-moderate", "turbulence-severe"}
    wanted |= {"fault-" + k.replace("_", "-") for k in KINDS}
    assert wanted - names == set()
    for kind in KINDS:
        sc = load_scenario(SCENARIOS / f"fault-{kind.replace('_', '-')}.toml")
        assert [type(f) for f in sc.faults] == [KINDS[kind]]


@pytest.mark.parametrize("name", FLOWN)
def test_representative_scenarios_fly_in_process_and_pass(name: str, tmp_path: Path) -> None:
    result = Runner(load_scenario(SCENARIOS / f"{name}.toml"), tmp_path, in_process=True).run()
    assert result["failures"] == [] and result["pass"] is True

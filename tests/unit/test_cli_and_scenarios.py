"""The command lines' contract: bad input gets one line naming the problem and exit 2; scenarios say what they lack."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from companion.errors import ConfigError
from sitl.run.metrics import METRIC_KEYS
from sitl.scenario import load_scenario, parse_scenario

ROOT = Path(__file__).resolve().parents[2]


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", *args], capture_output=True, text=True, timeout=60, check=False,
                          cwd=ROOT)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[scenario]\nname='x'\n[mission]\nwaypoints=[]\n", "[mission] is not implemented yet"),
        ("[scenario]\nname='x'\n[[faults]]\nat_s=1\n", "[faults] is not implemented yet"),
        ("[scenario]\nname='x'\n[wind]\nturbulence='severe'\n", "wind.turbulence = 'severe': not a known choice"),
        ("[scenario]\nname='x'\n[aircraft]\nmodel='jsbsim-c172p'\n", "or jsbsim:<an aircraft of the jsbsim package>"),
        ("[scenario]\nname='x'\n[autopilot]\nprofile='px5'\n", "autopilot.profile = 'px5': not a known choice"),
        ("[scenario]\nname='x'\n[autopilot]\nprofile='px4'\n", "start.mode = 'CRUISE' is not a px4 mode"),
        ("[scenario]\nname='x'\n[pass]\nxtrack=1\n", "pass.xtrack: not a metric"),
        ("[scenario]\nname='x'\n[sensors.gps]\nrate_hz=0\n", "sensors.gps.rate_hz = 0.0: below the minimum"),
        ("[sensors.gps]\nrate_hz=5\n", "the [scenario] section is required"),
        ("[scenario]\nname='x'\n[weather]\n", "unknown section [weather]"),
        ("[scenario]\nname='x'\n[pass]\nalt_err_max_m=nan\n", "pass.alt_err_max_m = nan: not a finite number"),
        ("[scenario]\nname='x'\n[pass]\nspeed_factor=-inf\n", "pass.speed_factor = -inf: not a finite number"),
        ("[scenario]\nname='x'\n[pass]\nalt_err_max_m=inf\n", "pass.alt_err_max_m = inf: not a finite number"),
        ("[scenario]\nname='x'\nduration_s=30\nsettle_s=30\n", "scenario.duration_s = 30 is not longer than"),
        ("[scenario]\nname='x'\nduration_s=10\n", "scenario.duration_s = 10 is not longer than scenario.settle_s = 30"),
    ],
)
def test_scenarios_refuse_what_they_do_not_implement(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "s.toml"
    path.write_text(text)
    with pytest.raises(ConfigError) as err:
        load_scenario(path)
    assert message in str(err.value) and str(path) in str(err.value)


def test_the_shipped_scenario_loads_with_defaults_filled() -> None:
    sc = load_scenario(ROOT / "sitl" / "scenarios" / "heading-hold.toml")
    assert sc.hold.heading_deg == 90.0 and sc.sensors.gps.latency_s == 0.085
    bare = parse_scenario({"scenario": {"name": "b"}}, Path("b.toml"), METRIC_KEYS)
    assert bare.hold_alt_m == bare.start.alt_m and bare.sensors.imu.rate_hz == 50.0


def test_companion_cli_bad_config_is_one_line_and_exit_2(tmp_path: Path) -> None:
    cfg = tmp_path / "c.toml"
    cfg.write_text("[control]\nsetpoint_rate_hz = 5\n")
    proc = run("companion", "run", "--config", str(cfg))
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0
    assert "control.setpoint_rate_hz = 5.0: below the minimum" in proc.stderr


def test_sitl_cli_bad_scenario_is_one_line_and_exit_2(tmp_path: Path) -> None:
    proc = run("sitl", "run", str(tmp_path / "missing.toml"), "--out", str(tmp_path / "o"))
    assert proc.returncode == 2
    assert "cannot read the scenario" in proc.stderr and proc.stderr.strip().count("\n") == 0

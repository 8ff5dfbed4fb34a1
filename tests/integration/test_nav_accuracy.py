"""The navigation filter's accuracy in the SITL (issue #9): the standard flight on both profiles, a 30 s GPS outage
and a 50 m GPS glitch, seeded, the companion passive (the emulated flight controller flies the mission in AUTO), our
``ins_ekf`` scored against the simulator's truth from the recorded logs (``nav.*`` of metrics.json).

Shortened for CI (the figures of the full flights are in docs/navigation.md): the standard flights to 240 s (the
goals hold after the first 60 s, so 180 s are scored of the 540 of the 10-minute file), the outage flight 180 s
(outage 100-130 s), the glitch flight 150 s (glitch 90-95 s): in process, about 100 s of wall time in all on a
quiet machine (372 s measured under heavy load).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import pytest

from companion.logs.layout import DIAGNOSTICS
from companion.logs.mcapio import scan
from sitl.run import Runner
from sitl.run.metrics import daemon_logs
from sitl.scenario import load_scenario

SCENARIOS = Path(__file__).resolve().parents[2] / "sitl" / "scenarios"
# about 30 s of wall time a flight on a quiet machine; several times that on a loaded one (2 shared cores)
pytestmark = [pytest.mark.integration, pytest.mark.timeout(1200)]


def fly(name: str, tmp_path: Path, duration_s: float | None = None) -> dict[str, Any]:
    sc = load_scenario(SCENARIOS / f"{name}.toml")
    if duration_s is not None:
        sc = dataclasses.replace(sc, scenario=dataclasses.replace(sc.scenario, duration_s=duration_s))
    return Runner(sc, tmp_path, in_process=True, truth_mcap=True).run()


def last_diagnostics(run_dir: Path) -> dict[str, float]:
    last: dict[str, float] = {}
    for p in daemon_logs(run_dir):
        for r in scan(p, topics=frozenset((DIAGNOSTICS,))):
            last = json.loads(r.data)["values"]
    return last


def check_standard(m: dict[str, Any]) -> None:
    assert m["pass"], m["failures"]
    nav = m["nav"]
    assert m["window_s"][0] == pytest.approx(60.0, abs=0.05)
    assert nav["pos_err_h_rms_m"] <= 1.0
    assert nav["pos_err_h_rms_m"] <= 0.7 * nav["gps_err_h_rms_m"]
    assert nav["gps_err_h_rms_m"] > 1.5  # the GPS of the standard flight really is that noisy
    assert nav["vel_err_rms_mps"] <= 0.2
    assert nav["roll_err_rms_deg"] <= 1.0 and nav["pitch_err_rms_deg"] <= 1.0
    assert nav["yaw_err_rms_deg"] <= 3.0
    assert nav["wind_err_rms_mps"] <= 1.0
    for k in ("gps_vel", "gps_pos", "gps_hgt", "tas", "baro"):
        assert 0.0 < nav[f"tr_{k}_p95"] < 0.5, (k, nav[f"tr_{k}_p95"])
    # the flight controller's own estimate, scored the same way beside ours (its GPS-following position)
    assert nav["fc_pos_err_h_rms_m"] > nav["pos_err_h_rms_m"]
    assert all(nav[f"fc_{k}"] is not None for k in ("roll_err_rms_deg", "pitch_err_rms_deg", "yaw_err_rms_deg"))
    assert m["link"]["set_attitude_targets"] == 0 and m["link"]["mode_changes"] == []  # passive: it never steered


def test_standard_flight_arduplane_25hz_imu(tmp_path: Path) -> None:
    m = fly("nav-standard", tmp_path, duration_s=240.0)
    check_standard(m)


def test_standard_flight_px4_highres_imu_250hz(tmp_path: Path) -> None:
    m = fly("nav-standard-px4", tmp_path, duration_s=240.0)
    check_standard(m)
    summary = json.loads((tmp_path / "companion-summary.json").read_text())
    assert summary["decoded"]["HIGHRES_IMU"] >= 0.99 * 250.0 * 240.0  # the filter really ran on the 250 Hz IMU


def test_a_30_s_gps_outage_drifts_less_than_20_m_and_reconverges(tmp_path: Path) -> None:
    m = fly("nav-gps-outage", tmp_path)
    assert m["pass"], m["failures"]
    nav = m["nav"]
    assert 0.0 < nav["outage_drift_h_m"] <= 20.0
    assert nav["outage_reconverge_s"] is not None and nav["outage_reconverge_s"] <= 10.0
    assert nav["outage_jump_m"] <= nav["outage_drift_h_m"]
    d = last_diagnostics(tmp_path)
    assert d["nav.aiding"] == 2.0 and d["nav.gps_resets"] == 0.0  # back on GPS by fusion, no reset needed


def test_a_50_m_gps_glitch_is_rejected(tmp_path: Path) -> None:
    m = fly("nav-gps-glitch", tmp_path)
    assert m["pass"], m["failures"]
    nav = m["nav"]
    assert nav["pos_err_h_max_m"] <= 5.0 and nav["pos_err_h_rms_m"] <= 1.0
    d = last_diagnostics(tmp_path)
    assert d["nav.gps_rejected"] >= 20  # the 25 glitched fixes (5 s at 5 Hz), gated out
    assert d["nav.gps_resets"] == 0.0

"""The daemon flies the emulator's PX4 profile end to end: it streams hold setpoints (PX4's proof of life), its
switch to OFFBOARD is accepted, and it holds heading and altitude (the heading-hold scenario's thresholds); with
nothing streaming the switch is refused, as real PX4 refuses it."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

import sitl.run.port
from sitl.run import Runner
from sitl.scenario import load_scenario

REPO = Path(__file__).resolve().parents[2]
HEADING_HOLD_PX4 = REPO / "sitl" / "scenarios" / "heading-hold-px4.toml"
pytestmark = pytest.mark.integration


def _check_flight(m: dict[str, Any], summary: dict[str, Any]) -> None:
    assert m["pass"], m["failures"]
    g, c, link = m["guidance"], m["control"], m["link"]
    assert g["heading_err_max_deg"] < 10.0 and g["alt_err_max_m"] < 10.0
    assert c["setpoint_rate_hz"] == pytest.approx(25.0, abs=1.0)
    assert c["rudder_max_abs"] == 0.0
    # PX4: hold setpoints first (ignored outside OFFBOARD), the switch asked after >= 1 s of them and accepted
    assert 20 <= link["set_attitude_targets_ignored"] <= 30, link
    assert link["mode_changes"][0][1] == "OFFBOARD" and 1.0 <= link["mode_changes"][0][0] <= 1.2, link
    assert link["guided_refusals"] == 0 and link["setpoint_losses"] == 0
    assert m["engaged_at_s"] is not None and m["engaged_at_s"] < 1.5
    assert summary["mode_requests"] == 1 and summary["fc_reboots"] == 0 and not summary["rejected"]
    assert summary["stream_refusals"] == {}
    states = {name: s["state"] for name, s in summary["streams"].items()}
    assert states["ATTITUDE"] == "default" and states["HIGHRES_IMU"] == "default", states
    assert "RAW_IMU" not in states and "AIRSPEED" not in states


def test_daemon_flies_the_px4_profile_over_udp(tmp_path: Path) -> None:
    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "sitl", "run", str(HEADING_HOLD_PX4), "--out", str(out)],
                          capture_output=True, text=True, timeout=300,
                          env={**os.environ, "PYTHONPATH": str(REPO)}, check=False)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    m = json.loads((out / "metrics.json").read_text())
    summary = json.loads((out / "companion-summary.json").read_text())
    _check_flight(m, summary)
    assert m["link"]["interval_requests"] in (1, 2)  # SCALED_PRESSURE only (twice if the start-up ack timed out)


def test_daemon_flies_the_px4_profile_in_process(tmp_path: Path) -> None:
    runner = Runner(load_scenario(HEADING_HOLD_PX4), tmp_path, in_process=True)
    m = runner.run()
    summary = json.loads((tmp_path / "companion-summary.json").read_text())
    _check_flight(m, summary)
    assert m["link"]["interval_requests"] == 1


def test_offboard_refused_when_nothing_streams(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The skeleton's behaviour (no setpoint before OFFBOARD): PX4 refuses the switch and nobody flies."""
    real = sitl.run.port.daemon_config

    def no_hold(sc: Any, url: str) -> dict[str, Any]:
        cfg = real(sc, url)
        cfg["control"]["offboard_hold"] = False
        return cfg

    monkeypatch.setattr(sitl.run.port, "daemon_config", no_hold)
    sc = load_scenario(HEADING_HOLD_PX4)
    runner = Runner(sc, tmp_path, in_process=True)
    refusals: list[Any] = []
    send = runner._send

    def spy(msgs: list[Any]) -> None:
        refusals.extend(m for m in msgs if m.get_type() in ("STATUSTEXT", "COMMAND_ACK"))
        send(msgs)

    monkeypatch.setattr(runner, "_send", spy)
    m = runner.run()
    link = m["link"]
    assert link["mode_changes"] == [] and link["guided_refusals"] == 1, link
    assert link["set_attitude_targets"] == 0 and link["set_attitude_targets_ignored"] == 0
    assert m["engaged_at_s"] is None and not m["pass"]
    acks = [r for r in refusals if r.get_type() == "COMMAND_ACK" and r.command == 176]
    texts = [r.text for r in refusals if r.get_type() == "STATUSTEXT"]
    assert [a.result for a in acks] == [2]  # MAV_RESULT_DENIED
    assert texts == ["Switching to Offboard is currently not available"]


def test_px4_in_process_flies_the_same_flight_as_over_udp(tmp_path: Path) -> None:
    scenario = tmp_path / "short.toml"
    scenario.write_text(HEADING_HOLD_PX4.read_text().replace("duration_s = 120", "duration_s = 40"))
    truths = []
    for name, extra in (("udp", []), ("in-process", ["--in-process"])):
        out = tmp_path / name
        subprocess.run([sys.executable, "-m", "sitl", "run", str(scenario), "--out", str(out), *extra],
                       capture_output=True, timeout=300, env={**os.environ, "PYTHONPATH": str(REPO)}, check=True)
        truths.append((out / "truth.csv").read_text())
    assert truths[0].count("\n") == 401
    assert truths[0] == truths[1]

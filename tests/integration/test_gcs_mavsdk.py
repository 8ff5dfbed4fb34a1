"""MAVSDK 4.x (the ``mavsdk`` package, ctypes over the C++ library) as a ground station on the second port, both
profiles: connect, telemetry (position, attitude, flight mode, armed, health), parameters get and set, a MissionRaw
upload/download round trip, arm, mode changes (hold, start mission, return to launch). MAVSDK runs in a child
process (tests/integration/mavsdk_gcs.py) so that a crash in the C++ library cannot take pytest down."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from tests.integration.test_gcs_mavutil import LAT, LON, free_port, simulator

pytest.importorskip("mavsdk")  # a dev dependency; pyproject pins it
pytestmark = pytest.mark.integration
DRIVER = Path(__file__).with_name("mavsdk_gcs.py")


def run_mavsdk(tmp_path: Path, profile: str, mode: str) -> dict[str, dict[str, Any]]:
    port = free_port()
    with simulator(tmp_path, profile, mode, port):
        done = subprocess.run([sys.executable, str(DRIVER), str(port), profile], capture_output=True, text=True,
                              timeout=180, check=False)
    steps = {}
    for line in done.stdout.splitlines():
        if line.startswith("{"):
            s = json.loads(line)
            steps[s["step"]] = s
    assert done.returncode == 0, done.stderr[-2000:]
    return steps


def ok(steps: dict[str, dict[str, Any]], name: str) -> Any:
    assert name in steps, f"MAVSDK never got to {name}: {sorted(steps)}"
    assert steps[name]["ok"], steps[name]
    return steps[name]["value"]


def check_common(steps: dict[str, dict[str, Any]], mission_offset: int) -> None:
    pos = ok(steps, "position")
    assert abs(pos["lat"] - LAT) < 0.01 and abs(pos["lon"] - LON) < 0.01 and abs(pos["abs_alt"] - 684.0) < 20.0
    att = ok(steps, "attitude")
    assert abs(att["roll"]) < 45.0 and abs(att["pitch"]) < 20.0
    assert ok(steps, "armed") is True
    health = ok(steps, "health")
    for key in ("is_gyrometer_calibration_ok", "is_accelerometer_calibration_ok", "is_local_position_ok",
                "is_global_position_ok", "is_home_position_ok", "is_armable"):
        assert health[key] is True, health
    assert ok(steps, "mission_upload") == "1"  # MissionRaw Result.SUCCESS
    got = ok(steps, "mission_download")
    want = [(LAT + 0.004, LON, 60.0), (LAT + 0.004, LON + 0.005, 80.0), (LAT, LON + 0.005, 80.0)]
    assert [(m["x"], m["y"], m["z"]) for m in got[mission_offset:]] == [
        (round(a * 1e7), round(b * 1e7), c) for a, b, c in want]
    for name in ("arm", "hold", "start_mission", "return_to_launch"):
        assert ok(steps, name) == "1", name  # Action / MissionRaw SUCCESS
    assert ok(steps, "mode_after_hold") == "HOLD"
    assert ok(steps, "mode_after_start") == "MISSION"
    assert ok(steps, "mode_after_rtl") == "RETURN_TO_LAUNCH"


def test_mavsdk_arduplane(tmp_path: Path) -> None:
    steps = run_mavsdk(tmp_path, "arduplane", "CRUISE")
    check_common(steps, mission_offset=1)
    assert ok(steps, "mission_download")[0]["frame"] == 0  # item 0: home, MAV_FRAME_GLOBAL
    assert ok(steps, "param_get_int") == 1200 and ok(steps, "param_get_int_after") == 1400
    assert ok(steps, "param_get_float") == 3.0


def test_mavsdk_px4(tmp_path: Path) -> None:
    steps = run_mavsdk(tmp_path, "px4", "AUTO.LOITER")
    check_common(steps, mission_offset=0)
    assert ok(steps, "param_get_int") == 6  # COM_OBL_RC_ACT, bytewise-encoded INT32
    assert ok(steps, "param_get_float_after") == 14.0

"""MAVSDK (the ``mavsdk`` 4.x package) as a ground station against the emulator's second port, one step at a time.

Run by test_gcs_mavsdk.py in a child process (a crash in the C++ library cannot take pytest down):
``python mavsdk_gcs.py PORT PROFILE``. Prints one JSON line per step: {"step", "ok", "value" | "error"}.
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Callable
from typing import Any


def step(name: str, fn: Callable[[], Any]) -> Any:
    try:
        value = fn()
    except Exception as exc:  # every refusal is reported, not raised: the test says which are expected
        print(json.dumps({"step": name, "ok": False, "error": f"{type(exc).__name__}: {exc}"}), flush=True)
        return None
    print(json.dumps({"step": name, "ok": True, "value": value}, default=str), flush=True)
    return value


def wait_for(pred: Callable[[], Any], timeout_s: float) -> Any:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = pred()
        if value:
            return value
        time.sleep(0.2)
    raise TimeoutError(f"not within {timeout_s} s")


def main(port: int, profile: str) -> None:
    from mavsdk import ComponentType, Configuration, Mavsdk
    from mavsdk.plugins.action import Action
    from mavsdk.plugins.mission_raw import MissionItem, MissionRaw
    from mavsdk.plugins.param import Param
    from mavsdk.plugins.telemetry import Telemetry

    sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    try:
        step("connect", lambda: str(sdk.add_any_connection(f"udpin://127.0.0.1:{port}")))
        system = step("system", lambda: wait_for(lambda: next(iter(sdk.get_systems()), None), 30.0))
        if system is None:
            return
        tel = Telemetry(system)
        time.sleep(3.0)  # a few heartbeats and streams
        def position() -> dict[str, float] | None:
            p = tel.position()
            return {"lat": p.latitude_deg, "lon": p.longitude_deg, "rel_alt": p.relative_altitude_m,
                    "abs_alt": p.absolute_altitude_m} if p.latitude_deg != 0 else None

        def attitude() -> dict[str, float]:
            a = tel.attitude_euler()
            return {"roll": a.roll_deg, "pitch": a.pitch_deg, "yaw": a.yaw_deg}

        step("position", lambda: wait_for(position, 10.0))
        step("attitude", attitude)
        step("flight_mode", lambda: tel.flight_mode().name)
        step("armed", tel.armed)
        step("health", lambda: {k: v for k, v in vars(tel.health()).items() if not k.startswith("_")})
        param = Param(system)
        if profile == "arduplane":
            step("param_get_int", lambda: param.get_param_int("TRIM_ARSPD_CM"))
            step("param_set_int", lambda: str(param.set_param_int("TRIM_ARSPD_CM", 1400)))
            step("param_get_int_after", lambda: param.get_param_int("TRIM_ARSPD_CM"))
            step("param_get_float", lambda: param.get_param_float("GUID_TIMEOUT"))
        else:
            step("param_get_int", lambda: param.get_param_int("COM_OBL_RC_ACT"))
            step("param_set_float", lambda: str(param.set_param_float("FW_AIRSPD_TRIM", 14.0)))
            step("param_get_float_after", lambda: param.get_param_float("FW_AIRSPD_TRIM"))
        mission = MissionRaw(system)
        lat0, lon0 = -35.363261, 149.165230
        base = [(lat0 + 0.004, lon0, 60.0), (lat0 + 0.004, lon0 + 0.005, 80.0), (lat0, lon0 + 0.005, 80.0)]
        if profile == "arduplane":
            base = [(lat0, lon0, 0.0), *base]  # item 0: home, as a GCS uploads to ArduPilot
        items = [MissionItem(seq=k, frame=3, command=16, current=int(k == 0), autocontinue=1, param1=0, param2=0,
                             param3=0, param4=0, x=round(lat * 1e7), y=round(lon * 1e7), z=alt, mission_type=0)
                 for k, (lat, lon, alt) in enumerate(base)]
        step("mission_upload", lambda: str(mission.upload_mission(items)))
        step("mission_download", lambda: [{"seq": m.seq, "command": m.command, "x": m.x, "y": m.y, "z": m.z,
                                           "frame": m.frame} for m in mission.download_mission()])
        action = Action(system)
        step("arm", lambda: str(action.arm()))
        step("armed_after", lambda: wait_for(tel.armed, 5.0))
        step("hold", lambda: str(action.hold()))
        step("mode_after_hold", lambda: wait_for(lambda: tel.flight_mode().name == "HOLD" and "HOLD", 5.0))
        step("start_mission", lambda: str(mission.start_mission()))
        step("mode_after_start", lambda: wait_for(lambda: tel.flight_mode().name == "MISSION" and "MISSION", 5.0))
        step("return_to_launch", lambda: str(action.return_to_launch()))
        step("mode_after_rtl", lambda: wait_for(lambda: tel.flight_mode().name == "RETURN_TO_LAUNCH"
                                                 and "RETURN_TO_LAUNCH", 5.0))
    finally:
        sdk.destroy()


if __name__ == "__main__":
    main(int(sys.argv[1]), sys.argv[2])

"""The emulated flight controller's own STATUSTEXT, as real ArduPlane 4.7 sent them in
../shared/data/arduplane-sitl-guided-attitude.tlog: "Throttle armed" on arming, "ArduPilot Ready" once up after a
boot, and nothing on mode changes (that recording holds none for any of its mode changes); the PX4 profile's
refusal text is tested with the PX4 profile."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from companion.mavlink.tlog import read_tlog
from sitl.run import Simulation
from sitl.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[3]


def _texts(msgs: list[Any]) -> list[tuple[int, str]]:
    return [(int(m.severity), m.text) for m in msgs if m.get_type() == "STATUSTEXT"]


def _command(command: int, *params: float) -> Any:
    p = [*params, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0][:7]
    return mavlink.MAVLink_command_long_message(1, 1, command, 0, *p)


def test_arming_disarming_and_booting_say_what_arduplane_says_and_mode_changes_say_nothing() -> None:
    sim = Simulation(load_scenario(ROOT / "sitl/scenarios/heading-hold.toml"))
    server = sim.server
    server.due_messages(0.0)
    server.handle(_command(mavlink.MAV_CMD_DO_SET_MODE, 1, 12), 0.1)  # LOITER
    assert _texts(server.due_messages(0.1)) == []
    server.handle(_command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0.0), 0.2)
    assert _texts(server.due_messages(0.2)) == [(mavlink.MAV_SEVERITY_INFO, "Throttle disarmed")]
    server.handle(_command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0.0), 0.3)  # already disarmed: nothing new
    assert _texts(server.due_messages(0.3)) == []
    server.handle(_command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0), 0.4)
    assert _texts(server.due_messages(0.4)) == [(mavlink.MAV_SEVERITY_INFO, "Throttle armed")]
    server.reboot(0.5, "CRUISE")
    assert _texts(server.due_messages(0.5)) == [(mavlink.MAV_SEVERITY_INFO, "ArduPilot Ready")]


def test_the_texts_are_the_ones_the_real_recording_holds(shared_data: Path) -> None:
    texts = {m.text for _, m in read_tlog(shared_data / "arduplane-sitl-guided-attitude.tlog")
             if m.get_type() == "STATUSTEXT" and m.get_srcSystem() == 1}
    assert {"Throttle armed", "ArduPilot Ready"} <= texts
    assert not any(t.startswith("Mode") for t in texts)

"""The in-process driver without MAVLink bytes (``Runner(direct=True)``, ``sitl run --direct``) flies the same flight
as the in-process MAVLink path: the same core, decoder and link logic on the same messages, only not packed, framed
and parsed. What differs is the wire's float32 rounding (the direct path keeps float64), so the metrics agree to a
relative 1e-4 (seen: 1e-7 over 60 s), the counts exactly; and the wall-clock latencies, which are not compared."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import pytest

from sitl.run import Runner
from sitl.run.port import SitlError
from sitl.scenario import Scenario, load_scenario

REPO = Path(__file__).resolve().parents[3]
SCENARIOS = REPO / "sitl" / "scenarios"
REL_TOL = 1e-4
COMPARED = {
    "guidance": ("alt_err_rms_m", "alt_err_max_m", "airspeed_err_rms_mps", "heading_err_rms_deg",
                 "heading_err_max_deg"),
    "nav": ("pos_err_h_rms_m", "pos_err_v_rms_m", "vel_err_rms_mps", "roll_err_rms_deg", "pitch_err_rms_deg",
            "yaw_err_rms_deg", "gps_err_h_rms_m"),
    "control": ("setpoint_rate_hz", "setpoint_gap_max_s", "setpoints_stale", "rudder_max_abs"),
}
COUNTS = ("set_attitude_targets", "timesync_answers", "guided_lapses", "setpoint_losses", "unanswered_loops",
          "stale_setpoints", "interval_requests")


def short(name: str, duration_s: float) -> Scenario:
    sc = load_scenario(SCENARIOS / name)
    return dataclasses.replace(sc, scenario=dataclasses.replace(sc.scenario, duration_s=duration_s,
                                                                settle_s=min(sc.scenario.settle_s, duration_s / 3)))


def fly(sc: Scenario, out: Path, *, direct: bool) -> dict[str, Any]:
    return Runner(sc, out, in_process=True, direct=direct).run()


def assert_same_flight(a: dict[str, Any], b: dict[str, Any]) -> None:
    assert a["pass"] == b["pass"]
    assert a["failures"] == b["failures"]
    assert a["engaged_at_s"] == b["engaged_at_s"]
    for section, keys in COMPARED.items():
        for key in keys:
            x, y = a[section][key], b[section][key]
            assert (x is None) == (y is None), key
            if x is not None:
                assert math.isclose(x, y, rel_tol=REL_TOL, abs_tol=1e-9), (key, x, y)
    for key in COUNTS:
        assert a["link"][key] == b["link"][key], key
    assert a["link"]["mode_changes"] == b["link"]["mode_changes"]


def test_direct_flies_the_mavlink_paths_flight(tmp_path: Path) -> None:
    sc = short("crosswind.toml", 30.0)
    over_bytes = fly(sc, tmp_path / "bytes", direct=False)
    direct = fly(sc, tmp_path / "direct", direct=True)
    assert direct["companion"] == "companion in process, direct (no MAVLink bytes)"
    assert over_bytes["pass"] and over_bytes["link"]["set_attitude_targets"] > 300  # a real flight, compared
    assert over_bytes["nav"]["pos_err_h_rms_m"] is not None  # the daemon's log was read both ways
    assert_same_flight(over_bytes, direct)


def test_direct_carries_a_link_loss_as_the_bytes_do(tmp_path: Path) -> None:
    sc = load_scenario(SCENARIOS / "fault-link-loss.toml")
    over_bytes = fly(sc, tmp_path / "bytes", direct=False)
    direct = fly(sc, tmp_path / "direct", direct=True)
    assert over_bytes["link"]["setpoint_losses"] + over_bytes["link"]["guided_lapses"] >= 1  # the fault acted
    assert_same_flight(over_bytes, direct)


def test_direct_refuses_a_packet_fault(tmp_path: Path) -> None:
    with pytest.raises(SitlError, match="a packet fault needs them"):
        Runner(load_scenario(SCENARIOS / "fault-packet-loss.toml"), tmp_path, direct=True)

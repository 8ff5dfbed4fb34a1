"""pymavlink's mavutil as a ground station on the second port (``sitl run --gcs-port``), the companion flying on
the first (in process): heartbeat, mode mapping by name for both profiles, a mission round trip with mavwp's
loader, parameters, AUTOPILOT_VERSION. Nothing here was written for the emulator: it is the stock client."""

from __future__ import annotations

import contextlib
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from pymavlink import mavutil, mavwp

REPO = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.integration
LAT, LON = -35.363261, 149.165230
WPL = f"""QGC WPL 110
0\t1\t0\t16\t0\t0\t0\t0\t{LAT}\t{LON}\t584.0\t1
1\t0\t3\t16\t0\t0\t0\t0\t{LAT + 0.004}\t{LON}\t60.0\t1
2\t0\t3\t16\t0\t0\t0\t0\t{LAT + 0.004}\t{LON + 0.005}\t80.0\t1
3\t0\t3\t19\t20\t0\t-70\t0\t{LAT}\t{LON + 0.005}\t80.0\t1
4\t0\t3\t20\t0\t0\t0\t0\t0\t0\t0\t1
"""


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@contextlib.contextmanager
def simulator(tmp_path: Path, profile: str, mode: str, port: int) -> Iterator[subprocess.Popen[bytes]]:
    sc = tmp_path / f"{profile}.toml"
    sc.write_text(f"[scenario]\nname='gcs'\nduration_s=400\n[autopilot]\nprofile='{profile}'\n[start]\nmode='{mode}'\n")
    log = open(tmp_path / "sitl.log", "wb")  # noqa: SIM115 - closed below
    proc = subprocess.Popen([sys.executable, "-m", "sitl", "run", str(sc), "--out", str(tmp_path / "out"),
                             "--in-process", "--gcs-port", str(port)], stdout=log, stderr=subprocess.STDOUT, cwd=REPO)
    try:
        yield proc
    finally:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)
        log.close()


@contextlib.contextmanager
def connect(port: int) -> Iterator[Any]:
    gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255, source_component=190)
    try:
        yield gcs
    finally:
        gcs.close()


def wait(gcs: Any, kind: str | list[str], timeout_s: float = 5.0, **match: Any) -> Any:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        m = gcs.recv_match(type=kind, blocking=True, timeout=0.5)
        if m is not None and all(getattr(m, k) == v for k, v in match.items()):
            return m
    raise AssertionError(f"no {kind} {match or ''} within {timeout_s} s")


def wait_mode(gcs: Any, name: str, timeout_s: float = 5.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        wait(gcs, "HEARTBEAT")
        if gcs.flightmode == name:
            return
    raise AssertionError(f"mode {gcs.flightmode}, not {name}")


def upload(gcs: Any, loader: Any) -> Any:
    gcs.waypoint_clear_all_send()
    wait(gcs, "MISSION_ACK")
    gcs.waypoint_count_send(loader.count())
    while True:
        m = wait(gcs, ["MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK"])
        if m.get_type() == "MISSION_ACK":
            return m
        item = loader.wp(m.seq)
        item.target_system, item.target_component = gcs.target_system, gcs.target_component
        gcs.mav.send(item)


def download(gcs: Any) -> list[Any]:
    gcs.waypoint_request_list_send()
    n = wait(gcs, "MISSION_COUNT").count
    items = []
    for seq in range(n):
        gcs.waypoint_request_send(seq)
        items.append(wait(gcs, "MISSION_ITEM", seq=seq))
    gcs.mav.mission_ack_send(gcs.target_system, gcs.target_component, 0)
    return items


def test_mavutil_arduplane(tmp_path: Path) -> None:
    port = free_port()
    with connect(port) as gcs, simulator(tmp_path, "arduplane", "CRUISE", port):
        hb = gcs.wait_heartbeat(timeout=30)
        assert hb is not None and hb.autopilot == mavutil.mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
        assert gcs.target_system == 1
        names = gcs.mode_mapping()
        for ours in ("MANUAL", "CIRCLE", "FBWA", "CRUISE", "AUTO", "RTL", "LOITER", "GUIDED"):
            assert ours in names
        # parameters
        gcs.param_fetch_one("TRIM_ARSPD_CM")
        v = wait(gcs, "PARAM_VALUE", param_id="TRIM_ARSPD_CM")
        assert v.param_value == 1200.0 and v.param_type == mavutil.mavlink.MAV_PARAM_TYPE_INT32
        gcs.param_set_send("WP_RADIUS", 40, mavutil.mavlink.MAV_PARAM_TYPE_INT16)
        assert wait(gcs, "PARAM_VALUE", param_id="WP_RADIUS").param_value == 40.0
        gcs.param_fetch_all()
        first = wait(gcs, "PARAM_VALUE")
        seen = {first.param_id}
        while len(seen) < first.param_count:
            seen.add(wait(gcs, "PARAM_VALUE").param_id)
        # AUTOPILOT_VERSION
        gcs.mav.command_long_send(1, 1, mavutil.mavlink.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0, 0)
        ver = wait(gcs, "AUTOPILOT_VERSION")
        assert ver.capabilities & mavutil.mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
        # the mission round trip, with mavwp's loader
        (tmp_path / "m.waypoints").write_text(WPL)
        loader = mavwp.MAVWPLoader(target_system=1, target_component=1)
        assert loader.load(str(tmp_path / "m.waypoints")) == 5
        ack = upload(gcs, loader)
        assert ack.type == mavutil.mavlink.MAV_MISSION_ACCEPTED
        got = download(gcs)
        assert len(got) == 5
        assert abs(got[0].x - LAT) < 1e-5 and got[0].z == 684.0  # the FC's home (float32 degrees: ~0.4 m)
        for seq in range(1, 5):
            want = loader.wp(seq)
            assert (got[seq].command, got[seq].frame) == (want.command, want.frame)
            assert abs(got[seq].x - want.x) < 1e-5 and abs(got[seq].y - want.y) < 1e-5 and got[seq].z == want.z
        assert got[3].param1 == 20.0 and got[3].param3 == -70.0
        # modes by name, as mavutil maps them
        for name in ("LOITER", "AUTO"):
            gcs.set_mode(name)
            assert wait(gcs, "COMMAND_ACK", command=176).result == 0
            wait_mode(gcs, name)
        current = wait(gcs, "MISSION_CURRENT")
        assert current.seq == 1 and current.total == 5


def test_mavutil_px4(tmp_path: Path) -> None:
    port = free_port()
    with connect(port) as gcs, simulator(tmp_path, "px4", "AUTO.LOITER", port):
        hb = gcs.wait_heartbeat(timeout=30)
        assert hb is not None and hb.autopilot == mavutil.mavlink.MAV_AUTOPILOT_PX4
        wait_mode(gcs, "LOITER")  # AUTO.LOITER as mavutil names it
        for name in ("POSCTL", "MISSION", "RTL", "LOITER"):
            gcs.set_mode(name)
            assert wait(gcs, "COMMAND_ACK", command=176).result == 0
            wait_mode(gcs, name)
        gcs.param_fetch_one("COM_OF_LOSS_T")
        assert wait(gcs, "PARAM_VALUE", param_id="COM_OF_LOSS_T").param_value == 1.0
        (tmp_path / "m.waypoints").write_text(WPL)
        loader = mavwp.MAVWPLoader(target_system=1, target_component=1)
        loader.load(str(tmp_path / "m.waypoints"))
        loader.remove(loader.wp(0))  # PX4's list has no home
        ack = upload(gcs, loader)
        assert ack.type == mavutil.mavlink.MAV_MISSION_ACCEPTED
        got = download(gcs)
        assert [m.command for m in got] == [16, 16, 19, 20]
        assert abs(got[1].y - (LON + 0.005)) < 1e-5

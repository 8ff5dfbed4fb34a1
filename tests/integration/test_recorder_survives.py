"""The flight log survives a SIGKILL of the daemon mid-flight (recovered at the next start, at most 1 s lost) and a
full disk (a 2 MiB tmpfs: control goes on, the error is logged once, what was written before is intact)."""

from __future__ import annotations

import contextlib
import json
import logging
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from companion.config import RecordConfig
from companion.logs.mcapio import ScanReport, scan
from companion.recorder import Recorder
from sitl.run.simulation import Simulation
from sitl.scenario import load_scenario

REPO = Path(__file__).resolve().parents[2]
HEADING_HOLD = REPO / "sitl" / "scenarios" / "heading-hold.toml"
pytestmark = pytest.mark.integration
sys.path.insert(0, str(REPO / "tests" / "unit"))
from _sitl_flight import flight_config, start_flight  # noqa: E402


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_sigkill_mid_flight_loses_at_most_one_second(tmp_path: Path) -> None:
    port, logs = _free_port(), tmp_path / "logs"
    config = tmp_path / "companion.toml"
    config.write_text(f'[link]\nurl = "udpin:127.0.0.1:{port}"\n[control]\nrequest_guided = true\n'
                      f'[hold]\nheading_deg = 90\nalt_msl_m = 690\nairspeed_mps = 12\n[record]\ndir = "{logs}"\n')
    daemon = subprocess.Popen([sys.executable, "-m", "companion", "run", "--config", str(config)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                              env={**os.environ, "PYTHONPATH": str(REPO)})
    sim = Simulation(load_scenario(HEADING_HOLD))
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setblocking(False)
    try:
        heard, deadline = False, time.monotonic() + 60
        while not heard:  # heartbeats until the daemon answers
            assert time.monotonic() < deadline and daemon.poll() is None, "the daemon did not start"
            sock.sendto(sim.server.pack(sim.server.message("HEARTBEAT", 0.0)), ("127.0.0.1", port))
            time.sleep(0.2)
            with contextlib.suppress(BlockingIOError):
                heard = bool(sock.recv(65535))
        wall0 = time.monotonic()
        while sim.time_s < 6.0:  # six seconds of flight at real time
            msgs = sim.step()
            sock.sendto(b"".join(sim.server.pack(m) for m in msgs), ("127.0.0.1", port))
            with contextlib.suppress(BlockingIOError):
                while True:
                    for m in sim.server.parse(sock.recv(65535)):
                        sim.server.handle(m, sim.time_s)
            time.sleep(max(0.0, wall0 + sim.time_s - time.monotonic()))
        time.sleep(0.05)  # the daemon has the last loop
        killed_at_ns = time.monotonic_ns()
        last_sent_fc_s = sim.time_s
        daemon.send_signal(signal.SIGKILL)
        daemon.wait(10)
    finally:
        sock.close()
        if daemon.poll() is None:
            daemon.kill()
    (part,) = logs.glob("*.mcap.part")  # no footer: what a killed writer leaves
    rec = Recorder(RecordConfig(dir=str(logs), fsync=False))  # the next start
    rec.close()
    (info,) = rec.summary()["recovered"]
    assert not part.exists()
    rep = ScanReport(str(logs / info["name"]))
    fc_last_s, log_last_ns = 0.0, 0
    for r in scan(logs / info["name"], rep):
        if r.topic == "/fc/attitude":
            fc_last_s = max(fc_last_s, json.loads(r.data)["time_us"] / 1e6)
            log_last_ns = max(log_last_ns, r.log_ns)
    assert rep.complete and info["messages"] > 600  # six seconds: ~130 typed records a second, the raw in blocks
    assert last_sent_fc_s - fc_last_s <= 1.0, f"lost {last_sent_fc_s - fc_last_s:.2f} s of flight"
    assert (killed_at_ns - log_last_ns) / 1e9 <= 1.0  # on the same monotonic clock as the daemon's log_time


@pytest.fixture
def small_disk(tmp_path: Path) -> Path:
    mnt = tmp_path / "disk"
    mnt.mkdir()
    proc = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(mnt)], capture_output=True,
                          text=True, check=False)
    if proc.returncode != 0:
        pytest.skip(f"cannot mount a 2 MiB tmpfs here: {proc.stderr.strip()}")
    yield mnt
    subprocess.run(["umount", str(mnt)], check=False)


def test_a_full_disk_stops_the_log_not_the_flight(small_disk: Path, tmp_path: Path,
                                                   caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level(logging.INFO)
    cfg = flight_config(small_disk, min_free_bytes=0, chunk_bytes=16 * 1024, fsync=True)
    flight = start_flight(cfg)
    for _ in range(60):  # 240 s of flight: more than 2 MiB of log
        flight.fly(4.0)
        time.sleep(0.06)
    rec = flight.service.sink
    s = rec.summary()  # type: ignore[attr-defined]
    assert s["failed"] and "No space left on device" in s["failed"]
    before = flight.service.summary()["setpoints_sent"]
    flight.fly(20.0)
    assert flight.service.summary()["setpoints_sent"] - before == pytest.approx(500, abs=2)  # 25 Hz goes on
    rec.close()
    assert flight.service.summary()["faults"] == {}
    errors = [r for r in caplog.records if r.levelno >= logging.ERROR]
    assert len(errors) == 1 and "recording stopped" in errors[0].getMessage()
    # nothing else is lost: the file is cut back to its last complete record; what is missing is the chunk that
    # failed and the one still in memory (two 16 KiB chunks: under 0.5 s of this flight)
    (part,) = small_disk.glob("*.mcap.part")
    rep = ScanReport(str(part))
    last_fc_s = max(r.publish_ns for r in scan(part, rep) if r.topic == "/fc/attitude") / 1e9
    assert rep.lost_bytes == 0 and rep.messages > 10_000
    assert s["failed_at_fc_s"] - last_fc_s < 1.0
    # the next start on the full disk keeps the leftover for later rather than losing it
    again = Recorder(cfg.record)
    again.close()
    assert part.exists() or again.summary()["recovered"]

"""The real daemon flies the real simulator over loopback UDP, as separate processes."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
HEADING_HOLD = REPO / "sitl" / "scenarios" / "heading-hold.toml"
pytestmark = pytest.mark.integration


def _env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(REPO)}


def test_daemon_turns_to_and_holds_heading_and_altitude(tmp_path: Path) -> None:
    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "sitl", "run", str(HEADING_HOLD), "--out", str(out)],
                          capture_output=True, text=True, timeout=300, env=_env(), check=False)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "speed factor" in proc.stdout
    m = json.loads((out / "metrics.json").read_text())
    assert m["pass"], m["failures"]
    g, c = m["guidance"], m["control"]
    # from north to east: 90 deg of turn, then held within 10 deg; 6 m of climb, then held within 10 m
    assert g["heading_err_max_deg"] < 10.0
    assert g["alt_err_max_m"] < 10.0
    assert c["setpoint_rate_hz"] == pytest.approx(25.0, abs=1.0)
    assert c["rudder_max_abs"] == 0.0, "the ArduPlane profile must never command the rudder"
    assert m["link"]["interval_requests"] >= 8 and m["link"]["missed_deadlines"] == 0
    assert m["link"]["mode_changes"][0][1] == "GUIDED"  # asked for by the daemon over MAVLink
    assert m["speed_factor"] > 1.0
    assert m["link"]["guided_lapses"] == 0
    summary = json.loads((out / "companion-summary.json").read_text())
    assert summary["setpoints_sent"] > 2500 and not summary["rejected"]
    assert (out / "truth.csv").read_text().count("\n") > 1000


def test_same_seed_same_flight(tmp_path: Path) -> None:
    """Lockstep makes a seed reproduce the same flight, bit for bit, through two real processes."""
    scenario = tmp_path / "short.toml"
    scenario.write_text(HEADING_HOLD.read_text().replace("duration_s = 120", "duration_s = 40"))
    truths = []
    for name in ("a", "b"):
        out = tmp_path / name
        subprocess.run([sys.executable, "-m", "sitl", "run", str(scenario), "--out", str(out)], capture_output=True,
                       timeout=300, env=_env(), check=True)
        truths.append((out / "truth.csv").read_text())
    assert truths[0] == truths[1]


def test_in_process_flies_the_same_flight_as_over_udp(tmp_path: Path) -> None:
    """The same seed gives the same truth, bit for bit, whether the companion is a process over UDP or a service in
    the simulator's process: the daemon is driven by message timestamps, never by its clock, and lockstep hands it
    the same bytes in the same order either way."""
    scenario = tmp_path / "short.toml"
    scenario.write_text(HEADING_HOLD.read_text().replace("duration_s = 120", "duration_s = 40"))
    truths, metrics = [], []
    for name, extra in (("udp", []), ("in-process", ["--in-process"])):
        out = tmp_path / name
        subprocess.run([sys.executable, "-m", "sitl", "run", str(scenario), "--out", str(out), *extra],
                       capture_output=True, timeout=300, env=_env(), check=True)
        truths.append((out / "truth.csv").read_text())
        metrics.append(json.loads((out / "metrics.json").read_text()))
    assert truths[0].count("\n") == 401
    assert truths[0] == truths[1]
    assert metrics[0]["guidance"] == metrics[1]["guidance"]
    udp, inproc = (dict(m["link"]) for m in metrics)
    # The one difference: the emulator's acks go out with the first loop, and over UDP the start-up takes over a
    # second after the daemon's stream requests (the first TIMESYNC barrier usually waits out its 1 s), so the
    # daemon's 1 s ack timeout asks each of the 8 streams again; in process the barrier answers at once. A request
    # for the same rate keeps the stream's phase, so the flight is the same. Under load the start-up can outlast
    # more than one ack timeout: the 8 requests come again once per timeout.
    requests = udp.pop("interval_requests")
    assert inproc.pop("interval_requests") == 8 and requests >= 8 and requests % 8 == 0
    assert udp == inproc


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _sitl(scenario: Path, out: Path, port: int) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, "-u", "-m", "sitl", "run", str(scenario), "--out", str(out),
                             "--companion", f"127.0.0.1:{port}"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, env=_env())


def test_daemon_survives_the_simulator_being_killed_and_restarted(tmp_path: Path) -> None:
    port = _free_port()
    config = tmp_path / "companion.toml"
    config.write_text(f'[link]\nurl = "udpin:127.0.0.1:{port}"\n[control]\nrequest_guided = true\n'
                      "[hold]\nheading_deg = 90\nalt_msl_m = 690\nairspeed_mps = 12\n")
    summary = tmp_path / "summary.json"
    daemon = subprocess.Popen([sys.executable, "-m", "companion", "run", "--config", str(config), "--summary",
                               str(summary)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=_env())
    long = tmp_path / "long.toml"
    long.write_text(HEADING_HOLD.read_text().replace("duration_s = 120", "duration_s = 3000"))
    try:
        first = _sitl(long, tmp_path / "first", port)
        assert first.stdout is not None
        deadline = time.monotonic() + 120
        seen = ""
        for line in first.stdout:  # wait until the companion is flying, well into the flight
            seen += line
            if "flown by companion" in line and float(line.split("t=")[1].split()[0]) >= 20.0:
                break
            assert time.monotonic() < deadline, seen
        first.send_signal(signal.SIGKILL)  # no goodbye: the flight controller is simply gone
        first.wait(10)
        first.stdout.close()
        time.sleep(4.0)  # longer than the 3 s loss timeout
        assert daemon.poll() is None, "the daemon must survive losing its flight controller"

        second = subprocess.run([sys.executable, "-m", "sitl", "run", str(HEADING_HOLD), "--out",
                                 str(tmp_path / "second"), "--companion", f"127.0.0.1:{port}"],
                                capture_output=True, text=True, timeout=300, env=_env(), check=False)
        assert second.returncode == 0, second.stdout + second.stderr
        m = json.loads((tmp_path / "second" / "metrics.json").read_text())
        assert m["link"]["interval_requests"] >= 8, "streams requested again on the new flight controller"
        assert m["link"]["mode_changes"][0][1] == "GUIDED", "GUIDED requested again after the reboot"
        assert m["engaged_at_s"] is not None and m["guidance"]["heading_err_max_deg"] < 10.0
        assert daemon.poll() is None
    finally:
        daemon.send_signal(signal.SIGTERM)
        log = daemon.communicate(timeout=20)[0]
    assert daemon.returncode == 0, log
    s = json.loads(summary.read_text())
    assert s["fc_reboots"] >= 1 or s["link_counters"].get("fc_reboots", 0) >= 1, log
    assert "link streaming -> disconnected" in log or "link connected -> disconnected" in log, log

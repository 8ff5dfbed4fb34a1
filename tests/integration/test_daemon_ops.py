"""Operations on a real `companion run` child: SIGHUP reloads what is safe and names the rest, a bad file is refused
and the daemon flies on; systemd's notify messages and the logs directory."""

from __future__ import annotations

import contextlib
import json
import os
import queue
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterable
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.integration


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def config_text(port: int, alt_m: float, heading_deg: float, level: str) -> str:
    return (f'[link]\nurl = "udpin:127.0.0.1:{port}"\n[hold]\nalt_msl_m = {alt_m}\nheading_deg = {heading_deg}\n'
            f'[log]\nlevel = "{level}"\n')


class Lines:
    def __init__(self, stream: Iterable[str]) -> None:
        self.q: queue.Queue[str] = queue.Queue()
        self.all: list[str] = []
        threading.Thread(target=self._pump, args=(stream,), daemon=True).start()

    def _pump(self, stream: Iterable[str]) -> None:
        with contextlib.suppress(ValueError):  # closed under us at the end
            for line in stream:
                self.q.put(line)

    def wait_for(self, text: str, timeout_s: float = 20.0) -> str:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            try:
                line = self.q.get(timeout=0.1)
            except queue.Empty:
                continue
            self.all.append(line)
            if text in line:
                return line
        raise AssertionError(f"no line with {text!r} within {timeout_s} s:\n{''.join(self.all)}")


def test_sighup_reloads_a_running_daemon_and_a_bad_file_is_refused(tmp_path: Path) -> None:
    port = free_udp_port()
    cfg = tmp_path / "companion.toml"
    cfg.write_text(config_text(port, 100.0, 0.0, "info"))
    logs = tmp_path / "logs"
    logs.mkdir()
    notify = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    name = f"companion-ops-test-{os.getpid()}"
    notify.bind("\0" + name)
    notify.settimeout(0.1)
    env = {**os.environ, "PYTHONPATH": str(REPO), "LOGS_DIRECTORY": str(logs), "NOTIFY_SOCKET": "@" + name,
           "WATCHDOG_USEC": "1000000"}
    env.pop("WATCHDOG_PID", None)
    proc = subprocess.Popen([sys.executable, "-m", "companion", "run", "--config", str(cfg)], env=env,
                            stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stderr is not None
        lines = Lines(proc.stderr)
        started = lines.wait_for("companion daemon starting")
        assert "watchdog every 0.5 s" in started
        cfg.write_text(config_text(free_udp_port(), 150.0, 45.0, "debug"))
        proc.send_signal(signal.SIGHUP)
        line = lines.wait_for("reload: applied")
        applied, restart = line.split("needs a restart (not applied):")
        assert "hold.heading_deg = 45" in applied and "hold.alt_msl_m = 150" in applied
        assert "log.level = debug" in applied
        assert restart.strip() == "link.url"
        cfg.write_text("[hold]\nalt_msl_m = 'high'\n")
        proc.send_signal(signal.SIGHUP)
        refused = lines.wait_for("reload refused")
        assert "hold.alt_msl_m" in refused and "the running configuration stays" in refused
        time.sleep(1.5)
        assert proc.poll() is None  # still flying on the configuration it had
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(10.0) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(5.0)
        if proc.stderr is not None:
            proc.stderr.close()
    messages = []
    while True:
        try:
            messages.append(notify.recv(4096).decode())
        except TimeoutError:
            break
    notify.close()
    assert messages[0] == f"STATUS=starting on udpin:127.0.0.1:{port}"
    assert messages.count("WATCHDOG=1") >= 4  # every 0.5 s (half of WATCHDOG_USEC) of the 2 s or more it ran
    assert messages[-1].startswith("STOPPING=1\n")
    summary = json.loads((logs / "companion-summary.json").read_text())
    assert summary["reloads"] == 1 and summary["link_state"] == "disconnected"

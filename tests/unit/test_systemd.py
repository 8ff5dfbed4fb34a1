"""systemd's side of the daemon: sd_notify (READY, STATUS, WATCHDOG from the loop itself, STOPPING), the state and
logs directories, SIGHUP's reload, STATUSTEXT's rate limit; and the unit's hardening score."""

from __future__ import annotations

import itertools
import math
import os
import shutil
import socket
import subprocess
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from companion.announce import Severity, StatusTextLimiter
from companion.config import parse_config
from companion.guidance.hold import HeadingAltitudeHold
from companion.mavlink.dialect import mavlink
from companion.mavlink.transport import MemoryTransport
from companion.service import CompanionService
from companion.systemd import Notifier, logs_directory, resolve_state_path, state_directory
from companion.types import EngageEvent, EngageState

ROOT = Path(__file__).resolve().parents[2]
UNIT = ROOT / "systemd" / "companion.service"
_names = itertools.count()


class FakeSystemd:
    """A NOTIFY_SOCKET: an abstract datagram socket that records every message with its arrival time."""

    def __init__(self) -> None:
        self.name = f"companion-test-{os.getpid()}-{next(_names)}"
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self.sock.bind("\0" + self.name)
        self.sock.settimeout(0.05)
        self.messages: list[tuple[float, str]] = []
        self._done = threading.Event()
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    @property
    def address(self) -> str:
        return "@" + self.name

    def _read(self) -> None:
        while not self._done.is_set():
            try:
                data = self.sock.recv(4096)
            except TimeoutError:
                continue
            except OSError:
                return
            self.messages.append((time.monotonic(), data.decode()))

    def close(self) -> None:
        self._done.set()
        self._thread.join(2.0)
        self.sock.close()

    def times(self, text: str) -> list[float]:
        return [t for t, m in self.messages if text in m.split("\n")]


@pytest.fixture
def fake_systemd(monkeypatch: pytest.MonkeyPatch) -> Iterator[FakeSystemd]:
    fake = FakeSystemd()
    monkeypatch.setenv("NOTIFY_SOCKET", fake.address)
    monkeypatch.setenv("WATCHDOG_USEC", "100000")  # WatchdogSec=0.1 s: pet every 50 ms
    monkeypatch.delenv("WATCHDOG_PID", raising=False)
    yield fake
    fake.close()


def test_notifier_reads_the_watchdog_period_and_is_silent_outside_systemd() -> None:
    assert Notifier({}).watchdog_period_s is None and not Notifier({}).enabled
    assert not Notifier({}).notify("READY=1")
    env = {"NOTIFY_SOCKET": "@x", "WATCHDOG_USEC": "30000000"}
    assert Notifier(env).watchdog_period_s == 15.0  # half of WatchdogSec=30
    assert Notifier({**env, "WATCHDOG_PID": str(os.getpid())}).watchdog_period_s == 15.0
    assert Notifier({**env, "WATCHDOG_PID": "1"}).watchdog_period_s is None  # for another process
    assert Notifier({**env, "WATCHDOG_USEC": "0"}).watchdog_period_s is None
    assert Notifier({"WATCHDOG_USEC": "30000000"}).watchdog_period_s is None  # no socket, no watchdog


def test_notifier_pets_at_half_the_period_on_its_clock(fake_systemd: FakeSystemd) -> None:
    now = [0.0]
    n = Notifier({"NOTIFY_SOCKET": fake_systemd.address, "WATCHDOG_USEC": "500000"}, clock=lambda: now[0])
    assert n.watchdog_period_s == 0.25
    for k in range(100):  # 12.5 s of loop at 125 ms
        now[0] = k * 0.125
        n.pet()
    n.ready("streaming")
    n.ready("streaming")  # once only
    n.status("link streaming")
    n.status("link streaming")  # unchanged: not sent
    n.stopping()
    deadline = time.monotonic() + 2.0
    while len(fake_systemd.messages) < 53 and time.monotonic() < deadline:
        time.sleep(0.01)
    msgs = [m for _, m in fake_systemd.messages]
    assert msgs.count("WATCHDOG=1") == 50  # every other loop: each 250 ms of the injected clock
    assert msgs[50:] == ["READY=1\nSTATUS=streaming", "STATUS=link streaming", "STOPPING=1\nSTATUS=stopping"]
    n.close()


def test_the_watchdog_is_petted_by_the_loop_and_stops_while_the_loop_hangs(
    fake_systemd: FakeSystemd, monkeypatch: pytest.MonkeyPatch
) -> None:
    service = CompanionService(parse_config({}), transport=MemoryTransport())
    real_step = service.step
    t0 = time.monotonic()
    hung: list[float] = []

    def step(timeout_s: float = 0.0) -> None:
        now = time.monotonic()
        if now - t0 >= 0.5 and not hung:
            hung.append(now)
            time.sleep(1.5)  # the loop hangs (a blocking read, a deadlock): nothing else pets for it
            hung.append(time.monotonic())
        real_step(0.0)
        time.sleep(0.005)
        if now - t0 >= 2.5:
            service.stop_event.set()

    monkeypatch.setattr(service, "step", step)
    assert service.run() == 0
    time.sleep(0.2)
    pets = fake_systemd.times("WATCHDOG=1")
    before = [t for t in pets if t < hung[0]]
    during = [t for t in pets if hung[0] + 0.01 < t < hung[1]]
    after = [t for t in pets if t > hung[1]]
    # every ~50 ms (a loaded machine may hold the loop back a little; the hang is 1.5 s)
    assert len(before) >= 5 and max(b - a for a, b in itertools.pairwise(before)) < 0.3
    assert during == []  # systemd would kill the daemon after WatchdogSec without a pet
    assert len(after) >= 5
    last = fake_systemd.messages[-1][1]
    assert last.startswith("STOPPING=1\nSTATUS=stopping: link ")
    assert any(m.startswith("STATUS=starting on memory") for _, m in fake_systemd.messages)


def test_ready_once_streaming_and_status_lines_in_flight(fake_systemd: FakeSystemd, tmp_path: Path) -> None:
    import dataclasses

    from sitl.run import Runner
    from sitl.scenario import load_scenario

    sc = load_scenario(ROOT / "sitl" / "scenarios" / "heading-hold.toml")
    sc = dataclasses.replace(sc, scenario=dataclasses.replace(sc.scenario, duration_s=12.0, settle_s=5.0))
    Runner(sc, tmp_path, in_process=True).run()
    time.sleep(0.2)
    msgs = [m for _, m in fake_systemd.messages]
    ready = [m for m in msgs if m.startswith("READY=1")]
    assert len(ready) == 1 and "STATUS=link streaming" in ready[0]
    statuses = [m for m in msgs if m.startswith("STATUS=")]
    # every 2 s of the (simulated) clock and at each change: 12 s -> about 6, one of them controlling
    assert 5 <= len(statuses) <= 10
    assert any(m.startswith("STATUS=link streaming, controlling, setpoints ") for m in statuses)


def test_state_and_logs_directories_come_from_systemd() -> None:
    env = {"STATE_DIRECTORY": "/var/lib/companion", "LOGS_DIRECTORY": "/var/log/companion:/var/log/other"}
    assert state_directory(env) == Path("/var/lib/companion")
    assert logs_directory(env) == Path("/var/log/companion")
    assert state_directory({}) is None and logs_directory({}) is None
    assert resolve_state_path("signing.key", env) == Path("/var/lib/companion/signing.key")
    assert resolve_state_path("/etc/k", env) == Path("/etc/k")
    assert resolve_state_path("signing.key", {}) == Path("signing.key")


def test_statustext_limiter_one_a_second_and_the_same_text_once_in_ten_seconds() -> None:
    lim = StatusTextLimiter()
    sent: list[tuple[float, str]] = []
    for k in range(3000):  # 30 s at 10 ms; a flapping engagement offers two texts every 100 ms
        t = k * 0.01
        if k % 10 == 0:
            lim.offer(Severity.NOTICE, "companion engaged: ready", t)
            lim.offer(Severity.WARNING, "companion disengaged: mode", t)
        if k == 1500:
            lim.offer(Severity.ERROR, "companion fault: ValueError", t)
        out = lim.due(t)
        if out is not None:
            sent.append((t, out.text))
    times = [t for t, _ in sent]
    assert min(b - a for a, b in itertools.pairwise(times)) >= 1.0 - 1e-9
    for text in {x for _, x in sent}:
        ts = [t for t, x in sent if x == text]
        assert all(b - a >= 10.0 - 1e-9 for a, b in itertools.pairwise(ts))
    assert [x for _, x in sent].count("companion engaged: ready") == 3  # t = 0, 10, 20
    assert [x for _, x in sent].count("companion disengaged: mode") == 3  # t = 1, 11, 21
    assert (15.0, "companion fault: ValueError") in sent
    assert len(sent) == 7 and lim.suppressed == 600 - 6


def statustexts(transport: MemoryTransport) -> list[tuple[int, str]]:
    mav = mavlink.MAVLink(None)
    out = []
    for chunk in transport.sent:
        for msg in mav.parse_buffer(chunk) or []:
            if msg.get_type() == "STATUSTEXT":
                out.append((msg.severity, msg.text))
    return out


def test_engage_disengage_and_faults_reach_the_ground_station_rate_limited() -> None:
    now = [100.0]
    transport = MemoryTransport()
    service = CompanionService(parse_config({}), transport=transport, clock=lambda: now[0])
    service.step(0.0)  # opens the link
    for k in range(50):  # 5 s: engage and disengage every 100 ms, and a fault each time
        now[0] = 100.0 + k * 0.1
        state = EngageState.CONTROLLING if k % 2 == 0 else EngageState.STANDBY
        service._on_engage_event(EngageEvent(k * 100_000, state, "flap"))
        service._fault(ValueError("bad"))
        service.step(0.0)
    texts = statustexts(transport)
    # in the order they first came (the first fault beside the first engagement), one a second, then nothing new
    # for 10 s: the same three texts again are suppressed
    assert texts == [(5, "companion engaged: flap"), (3, "companion fault: ValueError"),
                     (4, "companion disengaged: flap")]
    assert service.summary()["statustexts"] == {"sent": 3, "suppressed": 100 - 3}  # 25 + 25 changes, 50 faults


def test_reload_applies_log_level_and_hold_targets_and_names_the_rest() -> None:
    service = CompanionService(parse_config({"log": {"level": "info"}}), transport=MemoryTransport())
    new = parse_config({"log": {"level": "debug"}, "hold": {"heading_deg": 270, "alt_msl_m": 150.0,
                                                            "max_bank_deg": 20},
                        "link": {"url": "udpin:127.0.0.1:14999"}})
    applied, restart = service.reload(new)
    assert applied == ["hold.heading_rad", "hold.alt_msl_m", "log.level"]
    assert restart == ["link.url", "hold.max_bank_rad"]
    guidance = service.core.guidance
    assert isinstance(guidance, HeadingAltitudeHold)
    assert guidance.target.heading_rad == math.radians(270) and guidance.target.alt_msl_m == 150.0
    assert service.config.hold.max_bank_rad == math.radians(30)  # not applied
    assert service.config.link.url == "udpin:127.0.0.1:14551"
    import logging

    assert logging.getLogger().level == logging.DEBUG
    logging.getLogger().setLevel(logging.WARNING)


SCORE_LIMIT = 2.0


def test_the_unit_scores_2_or_better_in_systemd_analyze_security() -> None:
    tool = shutil.which("systemd-analyze")
    if tool is None:
        pytest.skip("systemd-analyze is not installed here: the unit's exposure score cannot be measured")
    proc = subprocess.run([tool, "security", "--offline=yes", str(UNIT)], capture_output=True, text=True,
                          timeout=60, check=False)
    line = next((x for x in proc.stdout.splitlines() if "Overall exposure level" in x), None)
    assert line is not None, proc.stdout + proc.stderr
    score = float(line.split(":")[1].split()[0])
    assert score <= SCORE_LIMIT, proc.stdout


def test_statustext_limiter_stays_bounded_whatever_it_is_offered() -> None:
    lim = StatusTextLimiter()
    for k in range(20_000):  # 200 s, a new text every 10 ms
        t = k * 0.01
        lim.offer(Severity.ERROR, f"companion fault: Kind{k}", t)
        lim.due(t)
        assert len(lim._pending) <= 8 and len(lim._text_sent_s) <= 65
    assert lim.sent == 200 and lim.sent + lim.suppressed + len(lim._pending) == 20_000

"""A sink's thread steps aside for input the loop has not read yet (companion/idle_gate.py), and the link tells it
when its transport holds such input (``Link.transport_has_input``)."""

from __future__ import annotations

import socket
import time

import pytest

from companion import idle_gate
from companion.idle_gate import IdleGate
from companion.mavlink.link import Link
from companion.mavlink.transport import MemoryTransport, UdpInTransport


@pytest.fixture
def sleeps(monkeypatch: pytest.MonkeyPatch) -> list[float]:
    slept: list[float] = []
    monkeypatch.setattr(idle_gate.time, "sleep", slept.append)
    return slept


def test_the_thread_steps_aside_while_input_waits_unread(sleeps: list[float]) -> None:
    gate = IdleGate()
    waiting = [True]
    gate.input_waiting = lambda: waiting[0]
    gate.wait(backlog=1, max_defer_s=0.1, batch=8)
    assert sleeps == [idle_gate.INPUT_YIELD_S] and gate.yields == 1
    waiting[0] = False
    gate.wait(backlog=1, max_defer_s=0.1, batch=8)
    assert len(sleeps) == 1 and gate.yields == 1


def test_without_a_probe_or_while_the_loop_is_busy_it_does_not_probe(sleeps: list[float]) -> None:
    gate = IdleGate()
    gate.wait(backlog=1, max_defer_s=0.01, batch=8)  # no link attached: as before
    asked: list[int] = []
    gate.input_waiting = lambda: bool(asked.append(1)) or True
    gate.busy()
    gate.wait(backlog=1, max_defer_s=0.01, batch=8)  # busy: it waits on the loop instead (and times out here)
    assert sleeps == [] and asked == [] and gate.yields == 0


def test_the_link_says_when_its_udp_transport_holds_unread_input() -> None:
    tr = UdpInTransport("127.0.0.1", 0)
    link = Link(tr, time.monotonic)
    assert not link.transport_has_input()  # not open yet
    tr.open()
    try:
        assert not link.transport_has_input()
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.sendto(b"\xfd\x00", ("127.0.0.1", tr.local_port))
            deadline = time.monotonic() + 2.0
            while not link.transport_has_input() and time.monotonic() < deadline:
                time.sleep(0.001)
            assert link.transport_has_input()
            tr.read(0.1)
            assert not link.transport_has_input()
    finally:
        tr.close()
    assert not link.transport_has_input()  # closed


def test_a_transport_that_cannot_tell_says_no() -> None:
    assert not Link(MemoryTransport(), time.monotonic).transport_has_input()

"""companion.sink: the tee hands everything on to each of its sinks."""

from __future__ import annotations

from typing import Any

from companion.sink import NullSink, TeeSink


class _IdleSink:
    def __init__(self) -> None:
        self.calls: list[str] = []

    def record(self, sample: Any, result: Any) -> None:
        self.calls.append("record")

    def close(self) -> None:
        self.calls.append("close")

    def loop_idle(self) -> None:
        self.calls.append("idle")

    def loop_busy(self) -> None:
        self.calls.append("busy")


def test_the_tee_passes_the_loops_idle_points_to_the_sinks_that_take_them() -> None:
    # GIVEN the recorder (idle points) and the live view (none) behind a tee, as the service builds it
    rec = _IdleSink()
    tee = TeeSink([rec, NullSink()])
    # WHEN the service's loop says busy, then idle
    tee.loop_busy()
    tee.loop_idle()
    # THEN the recorder hears both (else with the live view on, its writer never defers to the loop)
    assert rec.calls == ["busy", "idle"]


def test_the_service_with_the_recorder_behind_a_tee_still_tells_it_when_idle() -> None:
    from companion.config import CompanionConfig
    from companion.mavlink.transport import MemoryTransport
    from companion.service import CompanionService

    rec = _IdleSink()
    svc = CompanionService(CompanionConfig(), MemoryTransport(), clock=lambda: 0.0, sink=TeeSink([rec, NullSink()]))
    svc.step(0.0)
    assert "idle" in rec.calls

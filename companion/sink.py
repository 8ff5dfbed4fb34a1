"""Where every (sample, step result) pair goes: the seam for the flight log (the MCAP recorder lands here).

The service hands each sample and the :class:`~companion.types.StepResult` it produced to one :class:`StepSink`.
Pure interface; :class:`NullSink` drops everything.
"""

from __future__ import annotations

import threading
from typing import Protocol

from companion.types import Sample, StepResult


class StepSink(Protocol):
    def record(self, sample: Sample, result: StepResult) -> None:
        """Take one step's input and output. Must not raise for ordinary input; the service counts what it does."""
        ...

    def close(self) -> None:
        """Flush and release whatever the sink holds (called once, when the service stops)."""
        ...


class NullSink:
    """Records nothing."""

    def record(self, sample: Sample, result: StepResult) -> None:
        pass

    def close(self) -> None:
        pass


class TeeSink:
    """Hands every pair to each of its sinks in turn (the recorder and the live view); ``attach``, ``close`` and the
    loop's idle points (``loop_idle``, ``loop_busy``: companion/recorder.py) go to each sink that has them. Each sink
    only queues (neither waits on disk or network in the caller's thread)."""

    def __init__(self, sinks: list[StepSink]) -> None:
        self.sinks = list(sinks)

    def record(self, sample: Sample, result: StepResult) -> None:
        for sink in self.sinks:
            sink.record(sample, result)

    def attach(self, link: object) -> None:
        for sink in self.sinks:
            attach = getattr(sink, "attach", None)
            if attach is not None:
                attach(link)

    def loop_idle(self) -> None:
        for sink in self.sinks:
            idle = getattr(sink, "loop_idle", None)
            if idle is not None:
                idle()

    def loop_busy(self) -> None:
        for sink in self.sinks:
            busy = getattr(sink, "loop_busy", None)
            if busy is not None:
                busy()

    def close(self) -> None:
        for sink in self.sinks:
            sink.close()


class IdleGate:
    """The loop's idle points for a sink's own thread whose work holds the GIL (the recorder's writer, the live view):
    the loop says :meth:`idle` before it waits for input and :meth:`busy` when input arrives; the thread calls
    :meth:`wait` before each record and stops there while the loop is busy, at most ``max_defer_s`` at a time, after
    which it works through ``max(batch, backlog)`` records before it looks again (so a loop that is never idle still
    gets its whole log: a fixed batch per deferral would cap the thread at ``batch / max_defer_s`` records/s)."""

    def __init__(self) -> None:
        self._idle = threading.Event()
        self._idle.set()  # a caller that never says (tests, tools) is always idle
        self._unchecked = 0  # records the thread may still handle without looking at the loop

    def idle(self) -> None:
        self._idle.set()

    def busy(self) -> None:
        self._idle.clear()

    def wait(self, backlog: int, max_defer_s: float, batch: int) -> None:
        if self._unchecked > 0:
            self._unchecked -= 1
            return
        if not self._idle.is_set() and not self._idle.wait(max_defer_s):
            self._unchecked = max(batch, backlog)

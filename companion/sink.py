"""Where every (sample, step result) pair goes: the seam for the flight log (the MCAP recorder lands here).

The service hands each sample and the :class:`~companion.types.StepResult` it produced to one :class:`StepSink`.
Pure interface; :class:`NullSink` drops everything.
"""

from __future__ import annotations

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

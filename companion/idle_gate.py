"""The control loop's idle points, shared with the threads of sinks that do their work beside it (the recorder's
writer, the live view). Not part of the pure core: it holds a :class:`threading.Event`."""

from __future__ import annotations

import threading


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

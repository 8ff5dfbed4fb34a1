"""The control loop's idle points, shared with the threads of sinks that do their work beside it (the recorder's
writer, the live view). Not part of the pure core: it holds a :class:`threading.Event`."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

INPUT_YIELD_S = 0.0002  # how long the thread steps aside for input the loop has not woken for yet


class IdleGate:
    """The loop's idle points for a sink's own thread whose work holds the GIL (the recorder's writer, the live view):
    the loop says :meth:`idle` before it waits for input and :meth:`busy` when input arrives; the thread calls
    :meth:`wait` before each record and stops there while the loop is busy, at most ``max_defer_s`` at a time, after
    which it works through ``max(batch, backlog)`` records before it looks again (so a loop that is never idle still
    gets its whole log: a fixed batch per deferral would cap the thread at ``batch / max_defer_s`` records/s).

    The loop can only say :meth:`busy` once it holds the GIL, and the thread, mid-record, holds it for up to the
    interpreter's switch interval after the loop has woken. So before each record the thread also asks
    ``input_waiting`` (the link's transport has bytes the loop has not read: a select with no wait) and, if so,
    sleeps :data:`INPUT_YIELD_S`, GIL released, for the loop to take it and say busy. Measured over UDP: the loop's
    wake-up p99 2.5-3.1 ms with a recorder, 0.5 ms without one (docs/performance.md)."""

    def __init__(self) -> None:
        self._idle = threading.Event()
        self._idle.set()  # a caller that never says (tests, tools) is always idle
        self._unchecked = 0  # records the thread may still handle without looking at the loop
        self.input_waiting: Callable[[], bool] | None = None  # set when the sink attaches to a link
        self.yields = 0  # times the thread stepped aside for input

    # Only the loop sets and clears the event, so it may look first: an Event's set and clear each take its lock
    # (and set notifies), and the loop says idle twice a step.
    def idle(self) -> None:
        if not self._idle.is_set():
            self._idle.set()

    def busy(self) -> None:
        if self._idle.is_set():
            self._idle.clear()

    def wait(self, backlog: int, max_defer_s: float, batch: int) -> None:
        if self._unchecked > 0:
            self._unchecked -= 1
            return
        input_waiting = self.input_waiting
        if self._idle.is_set() and input_waiting is not None and input_waiting():
            self.yields += 1
            time.sleep(INPUT_YIELD_S)  # the loop takes the GIL now and says busy (then we wait below)
        if not self._idle.is_set() and not self._idle.wait(max_defer_s):
            self._unchecked = max(batch, backlog)

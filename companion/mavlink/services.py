"""Link services: small protocols side by side, hosted in a list by :class:`~companion.mavlink.link.Link`.

Each service is told when a flight controller is (re)connected or has rebooted (``restart``), sees in order every
message from a sender that may speak (``on_message``: the locked flight controller, an allowed ground station, and
before a lock a candidate autopilot; it filters further for itself), and is ticked every loop iteration (``tick``).
Stream management (:class:`~companion.mavlink.streams.StreamManager`) and the TIMESYNC answer
(:class:`TimeSyncResponder`) are the first two; the mission and parameter clients come next. A new protocol is a new
service in the list, not a new branch in the link.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol

from companion.mavlink import encode
from companion.mavlink.dialect import mavlink


class LinkService(Protocol):
    def restart(self, target: tuple[int, int], wall_s: float) -> None:
        """A flight controller (system, component) was (re)connected, or it rebooted: start over with it."""
        ...

    def on_message(self, msg: Any, wall_s: float) -> None:
        """One received message from a sender that may speak (see :class:`~companion.mavlink.link.Speaker`)."""
        ...

    def tick(self, fc_time_us: int, wall_s: float) -> None:
        """Periodic upkeep (retries, timeouts), once per loop iteration while connected."""
        ...

    def summary(self) -> dict[str, Any]:
        """What the service has done, for the daemon's summary (JSON-able)."""
        ...


class TimeSyncResponder:
    """Answers TIMESYNC requests (tc1 = 0) with our clock in nanoseconds, echoing the request's ts1.

    The answer is sent synchronously, while the request is being handled, so a peer that sends a request after a
    batch of samples gets its answer only after every setpoint those samples produced has been sent (the SITL's
    lockstep relies on this). Our time is the injected clock's (seconds, as nanoseconds).
    """

    def __init__(self, send: Callable[[Any], None], clock: Callable[[], float]) -> None:
        self._send = send
        self._clock = clock
        self.replies = 0

    def restart(self, target: tuple[int, int], wall_s: float) -> None:
        pass

    def on_message(self, msg: Any, wall_s: float) -> None:
        if msg.get_msgId() == mavlink.MAVLINK_MSG_ID_TIMESYNC and msg.tc1 == 0:
            # tc1 = 0 marks a request: a clock that reads 0 (a simulation at its start) must still answer
            self._send(encode.timesync_reply(max(1, round(self._clock() * 1e9)), msg.ts1))
            self.replies += 1

    def tick(self, fc_time_us: int, wall_s: float) -> None:
        pass

    def summary(self) -> dict[str, Any]:
        return {"replies": self.replies}

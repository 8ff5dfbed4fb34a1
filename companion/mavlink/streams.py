"""Stream set-up: ask for each message at its rate, check the ACK, measure what arrives, re-ask when it falls short.

Rates are measured on the flight controller's clock (the newest message timestamp), so they mean the same in real
time and in a faster-than-real-time lockstep simulation. Requests are retried on the wall clock when unacknowledged.
"""

from __future__ import annotations

import dataclasses
import enum
import logging
from collections.abc import Callable, Mapping
from typing import Any

from companion.mavlink import encode
from companion.mavlink.dialect import mavlink

log = logging.getLogger(__name__)

ACK_TIMEOUT_S = 1.0
MAX_TRIES = 3
MIN_RATE_HZ = 1.0  # after DENIED answers we halve the rate, down to this


class StreamState(enum.Enum):
    UNREQUESTED = "unrequested"
    PENDING = "pending"  # asked, no ACK yet
    ACCEPTED = "accepted"
    DENIED = "denied"  # refused even at the lowest rate we ask for
    FAILED = "failed"  # no ACK after MAX_TRIES


@dataclasses.dataclass(slots=True)
class StreamStatus:
    name: str
    msg_id: int
    wanted_hz: float
    asked_hz: float = 0.0
    state: StreamState = StreamState.UNREQUESTED
    tries: int = 0
    sent_wall_s: float = 0.0
    count: int = 0
    measured_hz: float | None = None
    requests: int = 0


class StreamManager:
    """Requests message intervals and keeps them. A :class:`~companion.mavlink.services.LinkService`."""

    def __init__(
        self,
        rates_hz: Mapping[str, float],
        send: Callable[[Any], None],
        window_s: float = 2.0,
        min_fraction: float = 0.7,
    ) -> None:
        self._send = send
        self._window_us = int(window_s * 1e6)
        self._min_fraction = min_fraction
        self.streams: dict[int, StreamStatus] = {}
        for name, hz in rates_hz.items():
            if hz > 0:
                msg_id = getattr(mavlink, f"MAVLINK_MSG_ID_{name.upper()}")
                self.streams[msg_id] = StreamStatus(name.upper(), msg_id, hz, asked_hz=hz)
        self.target: tuple[int, int] | None = None  # set by restart(); messages from others are not counted
        self._window_start_us: int | None = None
        self._judge = False  # the first window after a restart is not judged: rates are still ramping up

    def restart(self, target: tuple[int, int], wall_s: float) -> None:
        """Ask for everything again: after (re)connection or a flight-controller reboot."""
        self.target = target
        self._window_start_us = None
        self._judge = False
        for s in self.streams.values():
            s.asked_hz = s.wanted_hz
            s.tries = 0
            s.measured_hz = None  # rates measured before are not this connection's: STREAMING waits for a window
            s.count = 0
            self._request(s, wall_s)

    def _request(self, s: StreamStatus, wall_s: float) -> None:
        if self.target is None:
            return
        s.state = StreamState.PENDING
        s.tries += 1
        s.requests += 1
        s.sent_wall_s = wall_s
        self._send(encode.set_message_interval(*self.target, s.msg_id, s.asked_hz))

    def on_message(self, msg: Any, wall_s: float) -> None:
        """Count the streams' messages from the flight controller and take its ACKs to our requests."""
        if self.target is None or (msg.get_srcSystem(), msg.get_srcComponent()) != self.target:
            return
        msg_id = msg.get_msgId()
        if msg_id == mavlink.MAVLINK_MSG_ID_COMMAND_ACK:
            self._on_ack(msg, wall_s)
        s = self.streams.get(msg_id)
        if s is not None:
            s.count += 1

    def _on_ack(self, msg: Any, wall_s: float) -> None:
        if msg.command != mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            return
        pending = [s for s in self.streams.values() if s.state is StreamState.PENDING]
        if not pending:
            return
        # ACKs carry no message id: they answer our requests in order.
        s = min(pending, key=lambda st: st.sent_wall_s)
        if msg.result == mavlink.MAV_RESULT_ACCEPTED:
            s.state = StreamState.ACCEPTED
        elif msg.result == mavlink.MAV_RESULT_DENIED and s.asked_hz / 2 >= MIN_RATE_HZ:
            log.warning("flight controller denied %s at %.1f Hz; asking for %.1f Hz", s.name, s.asked_hz,
                        s.asked_hz / 2)
            s.asked_hz /= 2
            s.tries = 0
            self._request(s, wall_s)
        else:
            s.state = StreamState.DENIED
            log.warning("flight controller refused %s at %.1f Hz (result %d)", s.name, s.asked_hz, msg.result)

    def tick(self, fc_time_us: int, wall_s: float) -> None:
        """Retry unacknowledged requests; at the end of each window, measure rates and re-ask those below par."""
        for s in self.streams.values():
            if s.state is StreamState.PENDING and wall_s - s.sent_wall_s > ACK_TIMEOUT_S:
                if s.tries < MAX_TRIES:
                    self._request(s, wall_s)
                else:
                    s.state = StreamState.FAILED
                    log.warning("no answer to the interval request for %s after %d tries", s.name, s.tries)
        if self._window_start_us is None:
            self._window_start_us = fc_time_us
            for s in self.streams.values():
                s.count = 0
            return
        elapsed_us = fc_time_us - self._window_start_us
        if elapsed_us < self._window_us:
            return
        for s in self.streams.values():
            s.measured_hz = s.count * 1e6 / elapsed_us
            s.count = 0
            if self._judge and s.state is StreamState.ACCEPTED and s.measured_hz < self._min_fraction * s.asked_hz:
                log.info("%s arrives at %.1f Hz of %.1f Hz asked: asking again", s.name, s.measured_hz, s.asked_hz)
                s.tries = 0
                self._request(s, wall_s)
        self._window_start_us = fc_time_us
        self._judge = True

    @property
    def all_streaming(self) -> bool:
        return bool(self.streams) and all(
            s.measured_hz is not None and s.measured_hz >= self._min_fraction * s.asked_hz
            for s in self.streams.values()
            if s.state is not StreamState.DENIED
        )

    def summary(self) -> dict[str, dict[str, Any]]:
        return {
            s.name: {"asked_hz": s.asked_hz, "measured_hz": s.measured_hz, "state": s.state.value,
                     "requests": s.requests}
            for s in self.streams.values()
        }

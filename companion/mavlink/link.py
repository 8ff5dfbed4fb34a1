"""The link to the flight controller: open with back-off, parse, heartbeat, liveness and stream upkeep.

State: DISCONNECTED (no autopilot heard within the loss timeout) -> CONNECTED (its heartbeat heard) -> STREAMING
(every requested stream arrives at >= 70 % of its rate). Transports that fail (a TCP peer restarts, a serial device
disappears) are reopened inside the process with exponential back-off; every (re)connection and every
flight-controller reboot restarts the link services (re-requesting the streams).

The link hosts a list of :class:`~companion.mavlink.services.LinkService` (stream management first; TIMESYNC, and
the mission and parameter clients, beside it): it restarts them on (re)connection and reboot, hands them every
message in order, and ticks them; it has no branch per protocol. ``state_changes`` keeps the last
``STATE_HISTORY`` changes.
"""

from __future__ import annotations

import collections
import contextlib
import enum
import logging
from collections.abc import Callable, Mapping
from typing import Any

from companion.errors import LinkError
from companion.mavlink import encode
from companion.mavlink.dialect import mavlink, new_codec
from companion.mavlink.framing import Framer
from companion.mavlink.services import LinkService
from companion.mavlink.streams import StreamManager
from companion.mavlink.transport import Transport

log = logging.getLogger(__name__)

STATE_HISTORY = 64  # link state changes kept in Link.state_changes


class LinkState(enum.Enum):
    DISCONNECTED = "disconnected"
    CONNECTED = "connected"
    STREAMING = "streaming"


class Link:
    def __init__(
        self,
        transport: Transport,
        clock: Callable[[], float],
        *,
        system_id: int = 1,
        component_id: int = 191,
        stream_rates_hz: Mapping[str, float] | None = None,
        heartbeat_hz: float = 1.0,
        loss_timeout_s: float = 3.0,
        reconnect_min_s: float = 0.5,
        reconnect_max_s: float = 8.0,
        stream_window_s: float = 2.0,
        min_rate_fraction: float = 0.7,
    ) -> None:
        self.transport = transport
        self._clock = clock
        self._codec = new_codec(system_id, component_id)
        self._framer = Framer(new_codec(system_id, component_id))
        self._heartbeat_period_s = 1.0 / heartbeat_hz
        self._loss_timeout_s = loss_timeout_s
        self._backoff_min_s = reconnect_min_s
        self._backoff_max_s = reconnect_max_s
        self._backoff_s = reconnect_min_s
        self._next_open_s = 0.0
        self.is_open = False
        self.state = LinkState.DISCONNECTED
        self.target: tuple[int, int] | None = None
        self.streams = StreamManager(stream_rates_hz or {}, self.send, stream_window_s, min_rate_fraction)
        self.services: list[LinkService] = [self.streams]
        self.last_fc_heard_s: float | None = None
        self._last_hb_wall_s = -1e9
        self._last_hb_fc_us = -(10**12)
        self.counters: collections.Counter[str] = collections.Counter()
        self.state_changes: collections.deque[tuple[float, LinkState]] = collections.deque(maxlen=STATE_HISTORY)
        self._poll_wall_s = 0.0
        # Taps (the flight recorder): the good frames of each read ("in", concatenated, before they are handled) and
        # every frame sent ("out", once written), byte for byte, and every state change. Called in line; they must
        # be cheap and not raise.
        self.frame_taps: list[Callable[[str, bytes], None]] = []
        self.state_taps: list[Callable[[str], None]] = []

    # -- transport ----------------------------------------------------------------------------------------------
    def _ensure_open(self, now: float) -> bool:
        if self.is_open:
            return True
        if now < self._next_open_s:
            return False
        try:
            self.transport.open()
        except LinkError as exc:
            log.warning("%s; retrying in %.1f s", exc, self._backoff_s)
            self._next_open_s = now + self._backoff_s
            self._backoff_s = min(self._backoff_s * 2.0, self._backoff_max_s)
            self.counters["open_failures"] += 1
            return False
        log.info("opened %s", self.transport.description)
        self.is_open = True
        self.counters["opens"] += 1
        return True

    def _transport_failed(self, exc: LinkError, now: float) -> None:
        log.warning("%s: reopening", exc)
        self.counters["transport_failures"] += 1
        self.is_open = False
        with contextlib.suppress(OSError):
            self.transport.close()
        self._next_open_s = now + self._backoff_s
        self._backoff_s = min(self._backoff_s * 2.0, self._backoff_max_s)
        self._set_state(LinkState.DISCONNECTED, now)

    def send(self, msg: Any) -> None:
        if not self.is_open:
            return
        frame = msg.pack(self._codec)
        try:
            self.transport.write(frame)
        except LinkError as exc:
            self._transport_failed(exc, self._clock())
            return
        for tap in self.frame_taps:
            tap("out", frame)
        self.counters["sent_" + msg.get_type()] += 1

    def poll(self, timeout_s: float, handle: Callable[[Any], None] | None = None) -> list[Any]:
        """Messages that arrived within the timeout, in order. Bad bytes are counted and dropped.

        Without ``handle`` each message is observed (liveness, the services) here; with it, ``handle(msg)`` is called
        for each in order instead and must call :meth:`observe` itself (the service does, so that its own work on a
        message, and any failure, stays in message order with the link's).
        """
        now = self._poll_wall_s = self._clock()
        if not self._ensure_open(now):
            return []
        try:
            data = self.transport.read(timeout_s)
        except LinkError as exc:
            self._transport_failed(exc, now)
            return []
        if not data:
            return []
        messages = self._framer.feed(data)
        self.counters["bad_frames"] = self._framer.bad_frames
        self.counters["skipped_bytes"] = self._framer.skipped_bytes
        self.counters["unknown_messages"] = self._framer.unknown_ids
        if self.frame_taps and messages:
            frames = b"".join(msg.get_msgbuf() for msg in messages)
            for tap in self.frame_taps:
                tap("in", frames)
        for msg in messages:
            if handle is None:
                self.observe(msg)
            else:
                handle(msg)
        return messages

    # -- what we learn from the stream --------------------------------------------------------------------------
    def observe(self, msg: Any) -> None:
        """Learn from one message polled just now (liveness, the flight controller's identity) and pass it to the
        services."""
        now = self._poll_wall_s
        msg_id = msg.get_msgId()
        if msg_id == mavlink.MAVLINK_MSG_ID_HEARTBEAT and msg.autopilot != mavlink.MAV_AUTOPILOT_INVALID:
            target = (msg.get_srcSystem(), msg.get_srcComponent())
            self.last_fc_heard_s = now
            self._backoff_s = self._backoff_min_s
            if self.state is LinkState.DISCONNECTED or target != self.target:
                self.target = target
                log.info("flight controller %d/%d heard (autopilot %d)", *target, msg.autopilot)
                self._set_state(LinkState.CONNECTED, now)
                self._restart_services(target, now)
        elif self.target is not None and (msg.get_srcSystem(), msg.get_srcComponent()) == self.target:
            self.last_fc_heard_s = now
        for service in self.services:
            service.on_message(msg, now)

    def _restart_services(self, target: tuple[int, int], wall_s: float) -> None:
        for service in self.services:
            service.restart(target, wall_s)

    def on_reboot(self) -> None:
        """The flight controller rebooted (its clock went back): its stream rates are gone."""
        if self.target is not None:
            log.warning("flight controller rebooted: requesting streams again")
            self.counters["fc_reboots"] += 1
            self._restart_services(self.target, self._clock())
            self._set_state(LinkState.CONNECTED, self._clock())

    def housekeeping(self, fc_time_us: int) -> None:
        """Heartbeat, liveness and stream upkeep; call every loop iteration."""
        now = self._clock()
        hb_due_fc = fc_time_us - self._last_hb_fc_us >= self._heartbeat_period_s * 1e6
        hb_due_wall = now - self._last_hb_wall_s >= self._heartbeat_period_s
        if self.is_open and (hb_due_fc or hb_due_wall):
            self.send(encode.heartbeat())
            self._last_hb_wall_s = now
            self._last_hb_fc_us = fc_time_us
        if self.state is LinkState.DISCONNECTED:
            return
        if self.last_fc_heard_s is not None and now - self.last_fc_heard_s > self._loss_timeout_s:
            log.warning("no message from the flight controller for %.1f s: link lost", now - self.last_fc_heard_s)
            self._set_state(LinkState.DISCONNECTED, now)
            return
        for service in self.services:
            service.tick(fc_time_us, now)
        if self.state is LinkState.CONNECTED and self.streams.all_streaming:
            self._set_state(LinkState.STREAMING, now)
        elif self.state is LinkState.STREAMING and not self.streams.all_streaming:
            self._set_state(LinkState.CONNECTED, now)

    def _set_state(self, state: LinkState, now: float) -> None:
        if state is not self.state:
            log.info("link %s -> %s", self.state.value, state.value)
            self.state = state
            self.state_changes.append((now, state))
            for tap in self.state_taps:
                tap(state.value)

    def close(self) -> None:
        if self.is_open:
            self.transport.close()
            self.is_open = False

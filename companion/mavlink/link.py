"""The link to the flight controller: open with back-off, parse, heartbeat, liveness and stream upkeep.

State: DISCONNECTED (no autopilot heard within the loss timeout) -> CONNECTED (its heartbeat heard) -> STREAMING
(every requested stream arrives at >= 70 % of its rate). Transports that fail (a TCP peer restarts, a serial device
disappears) are reopened inside the process with exponential back-off; every (re)connection and every
flight-controller reboot restarts the link services (re-requesting the streams).

The link hosts a list of :class:`~companion.mavlink.services.LinkService` (stream management first; TIMESYNC, and
the mission and parameter clients, beside it): it restarts them on (re)connection and reboot, hands them every
message from an allowed speaker in order, and ticks them; it has no branch per protocol. ``state_changes`` keeps the
last ``STATE_HISTORY`` changes.

Who may speak (:meth:`Link.observe` says, as a :class:`Speaker`): the flight controller is the configured system and
component id (``fc_system_id``/``fc_component_id``; 0 = any) whose autopilot heartbeats arrive ``fc_lock_heartbeats``
times consistently (same autopilot and type, the packet sequence moving on; 1 heartbeat is enough when the system
id is configured). Once locked it stays the target until the link is lost (silence for ``loss_timeout_s``, or the
transport failing): a heartbeat from anyone else never re-targets the link or restarts the services. Only the
flight controller's messages drive the decoder and the core; ground stations in ``gcs_system_ids`` reach the
services (the commands we accept: TIMESYNC today); before a lock, candidate autopilots reach them too (TIMESYNC, so
a lockstep simulator can start; the stream service ignores all but its target). Everything else is counted by
sender (``foreign_senders``, at most ``FOREIGN_SENDERS_MAX``) and ignored. On a transport with ``lock_peer``
(udpin, tcpin) the peer is locked to the flight controller's address when it is locked, and unlocked on link loss.

Bounded input: one :meth:`Link.poll` feeds the framer at most ``input_bytes_per_poll`` bytes and hands out at most
``input_frames_per_poll`` messages; the rest waits (in the link's queue, the framer's buffer or the transport) for
the next iteration, so a burst never keeps the loop from its deadlines. While input is waiting, the transport is
read without blocking.

Signing (:class:`~companion.mavlink.signing.Signing`, optional): attached to the codec that packs what we send and
to the framer's codec; ticked with the UNIX clock in :meth:`housekeeping`, closed with the link. The framer's
counters (unsigned and badly signed frames among them) are copied into ``counters``.
"""

from __future__ import annotations

import collections
import contextlib
import enum
import logging
import select
import time
from collections.abc import Callable, Iterable, Mapping
from typing import Any

from companion.errors import LinkError
from companion.mavlink import encode
from companion.mavlink.dialect import mavlink, new_codec, stamp_header
from companion.mavlink.framing import Framer
from companion.mavlink.services import LinkService
from companion.mavlink.signing import Signing
from companion.mavlink.streams import StreamManager
from companion.mavlink.transport import Address, Transport

log = logging.getLogger(__name__)

STATE_HISTORY = 64  # link state changes kept in Link.state_changes
FOREIGN_SENDERS_MAX = 64  # (system, component) pairs counted apart in Link.foreign_senders; more in "foreign_other"
CANDIDATES_MAX = 16  # autopilots counted towards a lock at once (the least recently heard is forgotten first)
INPUT_BYTES_PER_POLL = 8192  # bytes fed to the framer per poll (a worst-case 8 KiB costs a few ms)
INPUT_FRAMES_PER_POLL = 128  # messages handed out per poll; ~1.3 s of all default streams
# A candidate's heartbeats count as consistent when the packet sequence has moved on (1..255): the sequence counts
# every message on the link (PX4 sends ~400/s, so between two of its 1 Hz heartbeats it moves by anything), and only an
# exact replay of a heartbeat repeats it.
LOCK_SEQ_MAX_STEP = 255


class Speaker(enum.Enum):
    """Who sent a message, as far as the link trusts it."""

    FC = "fc"  # the locked flight controller: drives the decoder, the core and the services
    GCS = "gcs"  # an allowed ground station: reaches the services (the commands we accept)
    CANDIDATE = "candidate"  # before a lock, an autopilot being counted: reaches the services
    OTHER = "other"  # counted by sender and ignored


_FROM_KEYS = {s._name_: "from_" + s.value for s in Speaker}  # the link's counter per speaker (by name: cheap)


class LinkState(enum.Enum):
    DISCONNECTED = "disconnected"
    CONNECTED = "connected"
    STREAMING = "streaming"


# read for every message and loop iteration: an enum member read from its class costs ~0.2 us in Python 3.11
# (EnumType has a __getattr__), a module global a tenth of that
_FC, _GCS, _OTHER = Speaker.FC, Speaker.GCS, Speaker.OTHER
_ID_HEARTBEAT = mavlink.MAVLINK_MSG_ID_HEARTBEAT
_DISCONNECTED, _CONNECTED, _STREAMING = LinkState.DISCONNECTED, LinkState.CONNECTED, LinkState.STREAMING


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
        fc_system_id: int = 0,
        fc_component_id: int = 0,
        fc_lock_heartbeats: int = 3,
        gcs_system_ids: Iterable[int] = (),
        signing: Signing | None = None,
        unix_clock: Callable[[], float] = time.time,
        input_bytes_per_poll: int = INPUT_BYTES_PER_POLL,
        input_frames_per_poll: int = INPUT_FRAMES_PER_POLL,
        observe_streams_first: bool = False,
    ) -> None:
        self.transport = transport
        self._clock = clock
        self._unix_clock = unix_clock
        self._codec = new_codec(system_id, component_id)
        self.framer_codec = new_codec(system_id, component_id)
        self._framer = Framer(self.framer_codec)
        self.signing = signing
        if signing is not None:
            signing.attach(self._codec)
            signing.attach(self.framer_codec)
        self._fc_system_id = fc_system_id
        self._fc_component_id = fc_component_id
        self._lock_heartbeats = 1 if fc_system_id else fc_lock_heartbeats
        self.gcs_system_ids = frozenset(gcs_system_ids)
        # candidate -> (consistent heartbeats, autopilot, type, last sequence number)
        self._candidates: collections.OrderedDict[tuple[int, int], tuple[int, int, int, int]] = (
            collections.OrderedDict())
        self.foreign_senders: dict[tuple[int, int], int] = {}
        self._bytes_budget = input_bytes_per_poll
        self._frames_budget = input_frames_per_poll
        self._queued_bytes: collections.deque[tuple[bytes, Address | None]] = collections.deque()
        self._queued_msgs: collections.deque[tuple[Any, Address | None]] = collections.deque()
        self._msg_addr: Address | None = None
        self._framer_counted = False  # the framer's counters are in self.counters (once, then after every feed)
        read_datagrams = getattr(transport, "read_datagrams", None)
        self._read_datagrams: Callable[[float], list[tuple[bytes, Address]]] | None = read_datagrams
        self._heartbeat_period_s = 1.0 / heartbeat_hz
        self._loss_timeout_s = loss_timeout_s
        self._backoff_min_s = reconnect_min_s
        self._backoff_max_s = reconnect_max_s
        self._backoff_s = reconnect_min_s
        self._next_open_s = 0.0
        self.is_open = False
        self.state = LinkState.DISCONNECTED
        self.target: tuple[int, int] | None = None
        self.streams = StreamManager(stream_rates_hz or {}, self.send, stream_window_s, min_rate_fraction,
                                     observe_first=observe_streams_first)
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
        # The simulator's in-process driver (sitl/run/port.py, DirectDaemonPort): when set, what send() would pack
        # and write is handed over whole instead, its header stamped as pack would (no bytes, no frame taps).
        self.message_out: Callable[[Any], None] | None = None

    # -- transport ----------------------------------------------------------------------------------------------
    def transport_has_input(self) -> bool:
        """True when the transport holds input the loop has not read yet (a select that does not wait); False when
        it cannot tell (a transport without ``waitable``, closed, or closing under us: callable from any thread).
        A sink's thread steps aside on it (companion/idle_gate.py)."""
        waitable = getattr(self.transport, "waitable", None)
        target = waitable() if waitable is not None else None
        if target is None:
            return False
        try:
            return bool(select.select([target], [], [], 0.0)[0])
        except (OSError, ValueError):
            return False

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
        self._queued_bytes.clear()  # what the failed connection delivered is not this one's
        self._queued_msgs.clear()
        with contextlib.suppress(OSError):
            self.transport.close()
        self._next_open_s = now + self._backoff_s
        self._backoff_s = min(self._backoff_s * 2.0, self._backoff_max_s)
        self._lose_fc(now)

    def send(self, msg: Any) -> None:
        if not self.is_open:
            return
        if self.message_out is not None:
            codec = self._codec
            stamp_header(msg, codec.seq, codec.srcSystem, codec.srcComponent)
            codec.seq = (codec.seq + 1) % 256
            self.message_out(msg)
            self.counters["sent_" + msg.get_type()] += 1
            return
        try:
            data = msg.pack(self._codec)
            self._codec.seq = (self._codec.seq + 1) % 256  # what pymavlink's MAVLink.send does after pack
            self.transport.write(data)
        except LinkError as exc:
            self._transport_failed(exc, self._clock())
            return
        for tap in self.frame_taps:
            tap("out", data)
        self.counters["sent_" + msg.get_type()] += 1

    def poll(self, timeout_s: float, handle: Callable[[Any], None] | None = None) -> list[Any]:
        """Messages that arrived within the timeout, in order, at most ``input_frames_per_poll`` of them (the rest
        next time). Bad bytes are counted and dropped.

        Without ``handle`` each message is observed (liveness, the services) here; with it, ``handle(msg)`` is called
        for each in order instead and must call :meth:`observe` itself (the service does, so that its own work on a
        message, and any failure, stays in message order with the link's).
        """
        now = self._poll_wall_s = self._clock()
        if not self._ensure_open(now):
            return []
        if not self._queued_msgs:
            if not self._read(0.0 if self._queued_bytes else timeout_s, now):
                return []
            self._frame()
        queue = self._queued_msgs
        batch = [queue.popleft() for _ in range(min(self._frames_budget, len(queue)))]
        messages: list[Any] = [msg for msg, _ in batch]
        if self.frame_taps and messages:
            frames = b"".join([msg.get_msgbuf() for msg in messages])  # (a list: join makes one of a generator)
            for tap in self.frame_taps:
                tap("in", frames)
        for msg, self._msg_addr in batch:
            if handle is None:
                self.observe(msg)
            else:
                handle(msg)
        self._msg_addr = None
        return messages

    def deliver(self, messages: list[Any], handle: Callable[[Any], None]) -> None:
        """Messages handed over whole, not read as bytes (the simulator's in-process driver): each handled as
        :meth:`poll` hands them out (``handle`` observes), in order, from no address; no frame taps (no bytes)."""
        now = self._poll_wall_s = self._clock()
        if not self._ensure_open(now):
            return
        self._msg_addr = None
        for msg in messages:
            handle(msg)

    def _read(self, timeout_s: float, now: float) -> bool:
        """Read from the transport unless a poll's worth of bytes is already waiting; False if it failed."""
        if sum(len(data) for data, _ in self._queued_bytes) >= self._bytes_budget:
            return True
        try:
            if self._read_datagrams is not None:
                self._queued_bytes.extend((data, addr) for data, addr in self._read_datagrams(timeout_s) if data)
            else:
                data = self.transport.read(timeout_s)
                if data:
                    self._queued_bytes.append((data, getattr(self.transport, "last_peer", None)))
        except LinkError as exc:
            self._transport_failed(exc, now)
            return False
        return True

    def _frame(self) -> None:
        """Feed the framer up to a poll's worth of the waiting bytes; queue the messages with their sender."""
        budget = self._bytes_budget
        queued = self._queued_bytes
        if not queued and self._framer_counted:
            return  # nothing fed: the framer's counters are as they were
        while budget > 0 and queued:
            data, addr = queued.popleft()
            if len(data) > budget:
                data, rest = data[:budget], data[budget:]
                queued.appendleft((rest, addr))
            budget -= len(data)
            self._queued_msgs.extend([(msg, addr) for msg in self._framer.feed(data)])
        self._framer_counted = True
        framer = self._framer
        self.counters["bad_frames"] = framer.bad_frames
        self.counters["skipped_bytes"] = framer.skipped_bytes
        self.counters["unknown_messages"] = framer.unknown_ids
        self.counters["unsigned_frames"] = framer.unsigned
        self.counters["bad_signatures"] = framer.bad_signatures
        for name, value in framer.counters().items():
            self.counters["framer_" + name] = value

    @property
    def input_waiting(self) -> bool:
        """Input read but not yet handed out (the next poll does not block)."""
        return bool(self._queued_msgs or self._queued_bytes)

    # -- what we learn from the stream --------------------------------------------------------------------------
    def observe(self, msg: Any) -> Speaker:
        """Learn from one message polled just now (liveness, who the flight controller is), pass it to the services
        if its sender may speak, and say who sent it."""
        now = self._poll_wall_s
        src = (int(msg.get_srcSystem()), int(msg.get_srcComponent()))
        target = self.target
        if target is not None and src == target:  # nearly every message: the flight controller's
            self.last_fc_heard_s = now
            if msg.get_msgId() == _ID_HEARTBEAT:
                self._backoff_s = self._backoff_min_s
            self.counters["from_fc"] += 1
            for service in self.services:
                service.on_message(msg, now)
            return _FC
        if target is None:
            speaker = self._before_lock(msg, src, now)
        elif src[0] in self.gcs_system_ids:
            speaker = _GCS
        else:
            speaker = _OTHER
        self.counters[_FROM_KEYS[speaker._name_]] += 1
        if speaker is _OTHER:
            self._foreign(src)
            return speaker
        for service in self.services:
            service.on_message(msg, now)
        return speaker

    def _foreign(self, src: tuple[int, int]) -> None:
        if src in self.foreign_senders:
            self.foreign_senders[src] += 1
        elif len(self.foreign_senders) < FOREIGN_SENDERS_MAX:
            self.foreign_senders[src] = 1
        else:
            self.counters["foreign_other"] += 1

    def _fc_allowed(self, src: tuple[int, int]) -> bool:
        return (not self._fc_system_id or src[0] == self._fc_system_id) and (
            not self._fc_component_id or src[1] == self._fc_component_id)

    def _before_lock(self, msg: Any, src: tuple[int, int], now: float) -> Speaker:
        """No flight controller yet: count candidate autopilots' heartbeats; lock the first consistent one."""
        if src[0] in self.gcs_system_ids:
            return Speaker.GCS
        if not self._fc_allowed(src):
            return Speaker.OTHER
        is_autopilot_hb = (msg.get_msgId() == mavlink.MAVLINK_MSG_ID_HEARTBEAT
                           and msg.autopilot != mavlink.MAV_AUTOPILOT_INVALID)
        known = self._candidates.get(src)
        if not is_autopilot_hb:
            return Speaker.CANDIDATE if known is not None else Speaker.OTHER
        seq = int(msg.get_seq())
        if known is not None and known[1:3] == (msg.autopilot, msg.type) and (
                known[3] == seq == 0 or 1 <= (seq - known[3]) % 256 <= LOCK_SEQ_MAX_STEP):
            count = known[0] + 1  # (a sender whose sequence stays 0 is an emulator: counted too)
        else:
            count = 1
        self._candidates[src] = (count, int(msg.autopilot), int(msg.type), seq)
        self._candidates.move_to_end(src)
        while len(self._candidates) > CANDIDATES_MAX:
            self._candidates.popitem(last=False)
        if count < self._lock_heartbeats:
            return Speaker.CANDIDATE
        self._lock_fc(src, int(msg.autopilot), now)
        return Speaker.FC

    def _lock_fc(self, target: tuple[int, int], autopilot: int, now: float) -> None:
        self.target = target
        self._candidates.clear()
        self.last_fc_heard_s = now
        self._backoff_s = self._backoff_min_s
        self.counters["fc_locks"] += 1
        log.info("flight controller %d/%d locked (autopilot %d)", *target, autopilot)
        lock_peer = getattr(self.transport, "lock_peer", None)
        addr = self._msg_addr
        if lock_peer is not None and addr is not None:
            lock_peer(addr)
            log.info("%s: talking only to %s:%d now", self.transport.description, *addr)
        self._set_state(LinkState.CONNECTED, now)
        self._restart_services(target, now)

    def _lose_fc(self, now: float) -> None:
        """Link lost: the flight controller is released (the next one is locked afresh), the peer unlocked."""
        self._set_state(LinkState.DISCONNECTED, now)
        if self.target is not None:
            log.info("flight controller %d/%d released", *self.target)
        self.target = None
        self._candidates.clear()
        unlock_peer = getattr(self.transport, "unlock_peer", None)
        if unlock_peer is not None:
            unlock_peer()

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
        if self.signing is not None:
            self.signing.tick(self._unix_clock(), now)
        hb_due_fc = fc_time_us - self._last_hb_fc_us >= self._heartbeat_period_s * 1e6
        hb_due_wall = now - self._last_hb_wall_s >= self._heartbeat_period_s
        if self.is_open and (hb_due_fc or hb_due_wall):
            self.send(encode.heartbeat())
            self._last_hb_wall_s = now
            self._last_hb_fc_us = fc_time_us
        if self.state is _DISCONNECTED:
            return
        if self.last_fc_heard_s is not None and now - self.last_fc_heard_s > self._loss_timeout_s:
            log.warning("no message from the flight controller for %.1f s: link lost", now - self.last_fc_heard_s)
            self._lose_fc(now)
            return
        for service in self.services:
            service.tick(fc_time_us, now)
        state = self.state  # (a service may have changed it)
        if state is _CONNECTED and self.streams.all_streaming:
            self._set_state(_STREAMING, now)
        elif state is _STREAMING and not self.streams.all_streaming:
            self._set_state(_CONNECTED, now)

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
        if self.signing is not None:
            self.signing.close(self._clock())

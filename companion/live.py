"""The live view: the flight log's channels served to Foxglove while flying, over its WebSocket protocol.

A :class:`~companion.sink.StepSink` like the recorder, and like it never in the control loop's way: ``record`` and the
link's state tap only append to a bounded queue (full: the record is dropped and counted); a thread of its own drains it
every ``POLL_S`` and hands the records to the ``foxglove-sdk`` package's WebSocket server (Foxglove's reference
implementation of the protocol; its server runs on its own threads, in Rust, and drops the oldest messages for a slow
client). Like the recorder's writer it builds records only while the loop waits for input (``loop_idle``, ``loop_busy``;
at most ``MAX_DEFER_S`` late). The channels are the MCAP file's typed ones (:mod:`companion.logs.layout`): the same
topics, the same JSON Schemas named after their types, the same JSON payloads, the same thinning (``[record]
sample_max_hz`` and ``foxglove_hz``), ``log_time`` the local monotonic clock as in the file. The raw MAVLink channels
are not served (Foxglove has no decoder for them). Every channel is advertised at start; records are built and
serialised only while some client is subscribed to something.

The server listens on ``[live] host`` (loopback by default; any other address is logged as a warning, the protocol
has no authentication) and ``port``. Without the ``foxglove-sdk`` package (the ``[live]`` extra), or when the port
cannot be bound, :func:`open_live_view` logs an error and the daemon flies on without a live view.
"""

from __future__ import annotations

import collections
import ipaddress
import logging
import threading
import time
from collections.abc import Callable
from typing import Any

from companion.config import LiveConfig, RecordConfig
from companion.idle_gate import IdleGate
from companion.logs import foxglove as fg
from companion.logs.layout import (
    FG_LOG,
    FG_TRUTH,
    LINK,
    RECORDER,
    TOPIC_TYPES,
    TRUTH,
    LinkStatus,
    Thinning,
    log_line,
    result_records,
    sample_records,
)
from companion.logs.schema import fast_dumps, schema_bytes, schema_name
from companion.types import Sample, StepResult

log = logging.getLogger(__name__)

POLL_S = 0.05
MAX_DEFER_S = 0.1  # the longest the live thread waits for the loop to be idle at a time (as the recorder's writer)
DEFER_BATCH = 50  # then it serves what is queued, at least this many records, before it waits again
SERVER_NAME = "companion-nav"
# the topics a flight has (the simulator's truth and the recorder's own status are not the live view's)
LIVE_TOPICS = {t: cls for t, cls in TOPIC_TYPES.items() if t not in (TRUTH, FG_TRUTH, RECORDER)}
_SAMPLE, _LINK = 0, 1


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


class LiveView:
    """Serves every (sample, step result) pair's records and the link's state changes to Foxglove clients."""

    def __init__(self, cfg: LiveConfig, record: RecordConfig | None = None, *,
                 clock: Callable[[], float] = time.monotonic) -> None:
        import foxglove  # the [live] extra; ImportError when absent (open_live_view says so)

        record = record or RecordConfig()
        self.cfg = cfg
        self._clock = clock
        if not is_loopback(cfg.host):
            log.warning("live view: listening on %s, not loopback: anyone who can reach port %d sees the flight "
                        "(the protocol has no authentication)", cfg.host, cfg.port)
        self._ctx = foxglove.Context()
        self._channels: dict[str, Any] = {}
        for topic, cls in LIVE_TOPICS.items():
            schema = foxglove.Schema(name=schema_name(cls), encoding="jsonschema", data=schema_bytes(cls))
            self._channels[topic] = foxglove.Channel(topic, schema=schema, message_encoding="json",
                                                     context=self._ctx)
        self.server = foxglove.start_server(name=SERVER_NAME, host=cfg.host, port=cfg.port, context=self._ctx)
        self.port: int = self.server.port
        self._queue: collections.deque[tuple[Any, ...]] = collections.deque()
        self._max_queue = cfg.queue_size
        self._thin = Thinning(record.sample_max_hz, record.foxglove_hz)
        self._fc_time_us = 0
        self.dropped = 0  # the caller's thread
        self.sent = 0  # the live thread: messages handed to the server
        self.skipped = 0  # records not built: no client subscribed
        self._stop = threading.Event()
        self._gate = IdleGate()  # the loop waits for input: the live thread may hold the GIL
        self._thread = threading.Thread(target=self._run, name="live-view", daemon=True)
        self._thread.start()
        log.info("live view for Foxglove on ws://%s:%d", cfg.host, self.port)

    # -- the caller's side: never blocks, never raises ----------------------------------------------------------
    def record(self, sample: Sample, result: StepResult) -> None:
        if len(self._queue) >= self._max_queue:
            self.dropped += 1
            return
        self._queue.append((_SAMPLE, int(self._clock() * 1e9), sample, result))

    def on_link_state(self, state: str) -> None:
        if len(self._queue) >= self._max_queue:
            self.dropped += 1
            return
        self._queue.append((_LINK, int(self._clock() * 1e9), state))

    def attach(self, link: Any) -> None:
        """Follow a :class:`companion.mavlink.link.Link`'s state changes (the raw frames are not served)."""
        link.state_taps.append(self.on_link_state)
        self._gate.input_waiting = getattr(link, "transport_has_input", None)  # step aside for input not yet read

    def loop_idle(self) -> None:
        """The loop is about to wait for input: the live thread may work (companion/recorder.py's idle points)."""
        self._gate.idle()

    def loop_busy(self) -> None:
        """Input has arrived: the live thread stops at its next record until :meth:`loop_idle` (or ``MAX_DEFER_S``)."""
        self._gate.busy()

    def _wait_idle(self) -> None:
        self._gate.wait(len(self._queue), MAX_DEFER_S, DEFER_BATCH)  # busy for long: serve the backlog anyway

    def close(self) -> None:
        self._gate.idle()  # the loop has stopped
        self._stop.set()
        self._thread.join(timeout=10.0)
        self.server.stop()

    def summary(self) -> dict[str, Any]:
        return {"url": f"ws://{self.cfg.host}:{self.port}", "sent": self.sent, "dropped": self.dropped,
                "skipped_unsubscribed": self.skipped}

    # -- the live thread ----------------------------------------------------------------------------------------
    def _run(self) -> None:
        while not self._stop.wait(POLL_S):
            try:
                self._drain()
            except Exception as exc:  # a live-view bug must not take the daemon down; it costs those records
                log.exception("live view: %s", exc)

    def _subscribed(self) -> bool:
        return any(ch.has_sinks() for ch in self._channels.values())

    def _drain(self) -> None:
        q = self._queue
        watched = self._subscribed()
        while q:
            if watched:
                self._wait_idle()
            item = q.popleft()
            log_ns = item[1]
            if item[0] == _SAMPLE:
                sample, result = item[2], item[3]
                self._fc_time_us = sample.time_us
                # the thinning runs on every record, watched or not, so that its choices match the file's
                due_sample, due_nav = self._thin.sample_due(sample), self._thin.nav_due(result)
                if not watched:
                    self.skipped += 1
                    continue
                records = (sample_records(sample) if due_sample else []) + result_records(result, due_nav)
            else:
                if not watched:
                    self.skipped += 1
                    continue
                records = [(LINK, LinkStatus(self._fc_time_us, item[2])),
                           (FG_LOG, log_line(self._fc_time_us, fg.LOG_INFO, f"link {item[2]}", "link"))]
            for topic, value in records:
                ch = self._channels.get(topic)
                if ch is not None and ch.has_sinks():
                    ch.log(fast_dumps(value), log_time=log_ns)
                    self.sent += 1


def open_live_view(cfg: LiveConfig, record: RecordConfig | None = None, *,
                   clock: Callable[[], float] = time.monotonic) -> LiveView | None:
    """A :class:`LiveView`, or None (with one error line) when the package is missing or the port is taken."""
    try:
        return LiveView(cfg, record, clock=clock)
    except ImportError:
        log.error("live view off: [live] enabled needs the foxglove-sdk package (pip install 'companion-nav[live]')")
    except Exception as exc:  # the server could not start (port taken, bad address): fly on without it
        log.error("live view off: could not serve on %s:%d: %s", cfg.host, cfg.port, exc)
    return None

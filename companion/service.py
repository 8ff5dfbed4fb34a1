"""The daemon: link, decode, core, encode, in one loop. The imperative shell around the pure core.

One thread does everything that a setpoint depends on, in message order: read, decode, step the core, send.
TIMESYNC requests are answered in that same order, so a peer that sends a request after a batch of samples gets
its answer only after every setpoint those samples produced has been sent (the SITL's lockstep relies on this;
see docs/architecture.md). Wall time is used only for link liveness, reconnection and retries.
"""

from __future__ import annotations

import dataclasses
import logging
import os
import signal
import socket
import threading
import time
from collections import Counter
from collections.abc import Callable
from typing import Any

from companion.config import CompanionConfig
from companion.core import CompanionCore
from companion.mavlink import encode
from companion.mavlink.decode import Decoder
from companion.mavlink.dialect import mavlink
from companion.mavlink.link import Link, LinkState
from companion.mavlink.modes import external_control_mode
from companion.mavlink.transport import Transport, transport_from_url
from companion.nmea import NmeaGps
from companion.types import AttitudeSetpoint, EngageEvent, EngageState, GpsFix, ModeRequest, TrackEstimate

log = logging.getLogger(__name__)

POLL_S = 0.02
STATUS_PERIOD_S = 10.0


def sd_notify(message: str) -> None:
    """Tell systemd (Type=notify) how we are; a no-op outside systemd."""
    addr = os.environ.get("NOTIFY_SOCKET")
    if not addr:
        return
    if addr.startswith("@"):
        addr = "\0" + addr[1:]
    try:
        with socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM) as sock:
            sock.sendto(message.encode(), addr)
    except OSError as exc:
        log.debug("sd_notify failed: %s", exc)


class NmeaReader(threading.Thread):
    """Reads NMEA lines from a serial GPS on its own thread; the loop takes them without waiting."""

    def __init__(self, device: str, baud: int) -> None:
        super().__init__(name="nmea", daemon=True)
        self._device, self._baud = device, baud
        self._lines: list[str] = []
        self._lock = threading.Lock()
        self.stop = threading.Event()

    def run(self) -> None:
        import serial

        while not self.stop.is_set():
            try:
                with serial.Serial(self._device, self._baud, timeout=0.5) as port:
                    while not self.stop.is_set():
                        line = port.readline().decode("ascii", errors="replace")
                        if line:
                            with self._lock:
                                self._lines.append(line)
            except (serial.SerialException, OSError) as exc:
                log.warning("NMEA GPS %s: %s; retrying in 2 s", self._device, exc)
                self.stop.wait(2.0)

    def take(self) -> list[str]:
        with self._lock:
            lines, self._lines = self._lines, []
        return lines


@dataclasses.dataclass
class ServiceStats:
    setpoints_sent: int = 0
    mode_requests: int = 0
    timesync_replies: int = 0
    track_estimates: int = 0
    last_track: TrackEstimate | None = None
    engage_events: list[str] = dataclasses.field(default_factory=list)


class CompanionService:
    def __init__(
        self,
        config: CompanionConfig,
        transport: Transport | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.config = config
        link_cfg = config.link
        self.link = Link(
            transport or transport_from_url(link_cfg.url, link_cfg.baud),
            clock,
            system_id=link_cfg.system_id,
            component_id=link_cfg.component_id,
            stream_rates_hz={f.name: getattr(config.streams, f.name) for f in dataclasses.fields(config.streams)},
            heartbeat_hz=link_cfg.heartbeat_hz,
            loss_timeout_s=link_cfg.loss_timeout_s,
            reconnect_min_s=link_cfg.reconnect_min_s,
            reconnect_max_s=link_cfg.reconnect_max_s,
            stream_window_s=link_cfg.stream_window_s,
            min_rate_fraction=link_cfg.min_rate_fraction,
        )
        self.decoder = Decoder()
        self.core = CompanionCore(config.control, config.hold, config.tracker)
        self.stats = ServiceStats()
        self._clock = clock
        self._reboots_seen = 0
        self._profile = config.control.profile
        self._nmea: NmeaGps | None = None
        self._nmea_reader: NmeaReader | None = None
        if config.gps.nmea_device:
            self._nmea = NmeaGps()
            self._nmea_reader = NmeaReader(config.gps.nmea_device, config.gps.nmea_baud)
        self._last_status_s = clock()
        self._last_link_state = self.link.state
        self._was_controlling = False
        self.stop_event = threading.Event()

    # -- one iteration ------------------------------------------------------------------------------------------
    def step(self, timeout_s: float = POLL_S) -> None:
        for msg in self.link.poll(timeout_s):
            self.handle(msg)
        if self._nmea is not None and self._nmea_reader is not None:
            for line in self._nmea_reader.take():
                fix = self._nmea.feed(line, self.decoder.fc_time_us)
                if fix is not None:
                    self._run_core(fix)
        self.link.housekeeping(self.decoder.fc_time_us)
        self._report()

    def handle(self, msg: Any) -> None:
        msg_id = msg.get_msgId()
        if msg_id == mavlink.MAVLINK_MSG_ID_TIMESYNC:
            if msg.tc1 == 0:  # a request: answer with our clock, echoing theirs
                self.link.send(encode.timesync_reply(time.monotonic_ns(), msg.ts1))
                self.stats.timesync_replies += 1
            return
        samples = self.decoder.decode(msg)
        if self.decoder.reboots != self._reboots_seen:
            self._reboots_seen = self.decoder.reboots
            self.core.reset()
            self.link.on_reboot()
        for sample in samples:
            if self._nmea is not None and isinstance(sample, GpsFix):
                continue  # the attached NMEA receiver is the GPS in use
            self._run_core(sample)

    def _run_core(self, sample: Any) -> None:
        for out in self.core.step(sample):
            if isinstance(out, AttitudeSetpoint):
                self._send_setpoint(out)
            elif isinstance(out, ModeRequest):
                self._request_mode(out)
            elif isinstance(out, TrackEstimate):
                self.stats.track_estimates += 1
                self.stats.last_track = out  # recorded to MCAP once the recorder lands
            elif isinstance(out, EngageEvent):
                self.stats.engage_events.append(f"{out.time_us / 1e6:.2f}s {out.state.value}: {out.reason}")
                if out.state is EngageState.CONTROLLING:
                    log.info("controlling: %s", out.reason)
                elif self._was_controlling:
                    log.warning("stopped controlling (%s): %s", out.state.value, out.reason)
                else:
                    log.info("not controlling (%s): %s", out.state.value, out.reason)
                self._was_controlling = out.state is EngageState.CONTROLLING

    def _send_setpoint(self, sp: AttitudeSetpoint) -> None:
        target = self.link.target
        if target is None:
            return
        self.link.send(encode.set_attitude_target(sp, self._profile, *target))
        self.stats.setpoints_sent += 1

    def _request_mode(self, req: ModeRequest) -> None:
        target = self.link.target
        if target is None:
            return
        mode = external_control_mode(self._profile)
        log.info("asking the flight controller for its external-control mode (%d): %s", mode, req.reason)
        self.link.send(encode.set_mode(*target, mode))
        self.stats.mode_requests += 1

    def _report(self) -> None:
        now = self._clock()
        if self.link.state is not self._last_link_state:
            self._last_link_state = self.link.state
            if self.link.state is LinkState.STREAMING:
                sd_notify("READY=1\nSTATUS=streaming")
            sd_notify(f"STATUS=link {self.link.state.value}, {self.core.state.value}")
        if now - self._last_status_s >= STATUS_PERIOD_S:
            self._last_status_s = now
            sd_notify("WATCHDOG=1")
            log.info("status: %s", self.status_line())

    def status_line(self) -> str:
        bad = sum(self.decoder.rejected.values())
        return (
            f"link {self.link.state.value}, {self.core.state.value}, fc time {self.decoder.fc_time_us / 1e6:.1f} s, "
            f"setpoints {self.stats.setpoints_sent}, rejected messages {bad}, "
            f"bad frames {self.link.counters['bad_frames']}, reopens {self.link.counters['opens']}"
        )

    def summary(self) -> dict[str, Any]:
        return {
            "link_state": self.link.state.value,
            "engage_state": self.core.state.value,
            "setpoints_sent": self.stats.setpoints_sent,
            "mode_requests": self.stats.mode_requests,
            "timesync_replies": self.stats.timesync_replies,
            "track_estimates": self.stats.track_estimates,
            "last_track": None if self.stats.last_track is None else dataclasses.asdict(self.stats.last_track),
            "fc_reboots": self.decoder.reboots,
            "decoded": dict(self.decoder.decoded),
            "rejected": dict(self.decoder.rejected),
            "link_counters": dict(Counter(self.link.counters)),
            "streams": self.link.streams.summary(),
            "engage_events": self.stats.engage_events[-20:],
        }

    # -- the loop -----------------------------------------------------------------------------------------------
    def run(self) -> int:
        def on_signal(signum: int, _frame: object) -> None:
            log.info("signal %d: stopping", signum)
            self.stop_event.set()

        signal.signal(signal.SIGTERM, on_signal)
        signal.signal(signal.SIGINT, on_signal)
        if self._nmea_reader is not None:
            self._nmea_reader.start()
        log.info("companion daemon starting on %s (profile %s, pass-through estimate)",
                 self.link.transport.description, self._profile)
        try:
            while not self.stop_event.is_set():
                self.step()
        finally:
            if self._nmea_reader is not None:
                self._nmea_reader.stop.set()
            self.link.close()
            sd_notify("STOPPING=1")
            log.info("stopped: %s", self.status_line())
        return 0

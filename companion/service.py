"""The daemon: link, decode, core, encode, in one loop. The imperative shell around the pure core.

One thread does everything that a setpoint depends on, in message order: read, decode, step the core, send.
TIMESYNC requests are answered in that same order, so a peer that sends a request after a batch of samples gets
its answer only after every setpoint those samples produced has been sent (the SITL's lockstep relies on this;
see docs/architecture.md). Wall time is used only for link liveness, reconnection and retries, and it is always the
injected clock's (the SITL runs the service in-process on a simulated clock).

The loop never dies of input: an exception while handling one message or one sample (decode, core, encode, a link
service) is caught at that boundary, counted by exception type (``summary()["faults"]``) and logged at most once per
type per ``FAULT_LOG_PERIOD_S``; the daemon goes on. Everything it keeps is bounded: ``ServiceStats.engage_events``
(``ENGAGE_HISTORY``), the link's state changes, the decoder's reject reasons, the fault types (``MAX_FAULT_TYPES``).
"""

from __future__ import annotations

import dataclasses
import logging
import signal
import sys
import threading
import time
from collections import Counter, deque
from collections.abc import Callable
from pathlib import Path
from typing import Any

from companion.announce import Severity, StatusTextLimiter
from companion.config import SECTIONS as CONFIG_SECTIONS
from companion.config import CompanionConfig
from companion.errors import CompanionError
from companion.factory import build_core
from companion.guidance.hold import HeadingAltitudeHold
from companion.mavlink import encode
from companion.mavlink.decode import Decoder
from companion.mavlink.link import Link, LinkState, Speaker
from companion.mavlink.mission_client import MissionClient
from companion.mavlink.modes import requested_mode
from companion.mavlink.services import TimeSyncResponder
from companion.mavlink.signing import Signing, SigningConfig
from companion.mavlink.streams import PLANS, plan_rates
from companion.mavlink.transport import Transport, transport_from_url
from companion.nmea import NmeaGps
from companion.sink import NullSink, StepSink, TeeSink
from companion.systemd import Notifier
from companion.types import (
    AttitudeSetpoint,
    EngageEvent,
    EngageState,
    FcReboot,
    GpsFix,
    HoldTarget,
    MissionUpdate,
    ModeRequest,
    Profile,
    RequestedMode,
    Sample,
    TrackEstimate,
)

# read for every message: an enum member read from its class costs ~0.2 us in Python 3.11 (EnumType has a
# __getattr__), a module global a tenth of that
_FC = Speaker.FC
_STREAMING = LinkState.STREAMING

GIL_SWITCH_INTERVAL_S = 0.0005
log = logging.getLogger(__name__)

POLL_S = 0.02
STATUS_PERIOD_S = 10.0  # the status log line
NOTIFY_STATUS_PERIOD_S = 2.0  # systemd's STATUS= line (at once on a link or engagement change)
# what SIGHUP applies to the running daemon; every other key needs a restart (and the reload says which)
RELOADABLE = frozenset({"log.level", "hold.heading_rad", "hold.alt_msl_m", "hold.airspeed_mps"})
ENGAGE_HISTORY = 100  # engagement changes kept in ServiceStats.engage_events
MAX_FAULT_TYPES = 32  # distinct exception types counted apart; more go under OTHER_FAULTS
OTHER_FAULTS = "other"
FAULT_LOG_PERIOD_S = 10.0  # at most one log line per exception type per this long (injected clock)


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


def signing_config(config: CompanionConfig) -> SigningConfig | None:
    """The ``[signing]`` section as the signing module takes it (key relative to the state directory); None if off."""
    section = config.signing
    if not section.key_file:
        return None
    state_dir = Path(config.paths.state_dir)
    return SigningConfig(key_path=state_dir / section.key_file, link_id=section.link_id, require=section.require,
                         allow_unsigned=frozenset(section.allow_unsigned),
                         timestamp_path=state_dir / "signing.timestamp")


@dataclasses.dataclass
class ServiceStats:
    setpoints_sent: int = 0
    mode_requests: int = 0
    track_estimates: int = 0
    last_track: TrackEstimate | None = None
    engage_events: deque[str] = dataclasses.field(default_factory=lambda: deque(maxlen=ENGAGE_HISTORY))
    faults: Counter[str] = dataclasses.field(default_factory=Counter)  # by exception type name


class CompanionService:
    def __init__(
        self,
        config: CompanionConfig,
        transport: Transport | None = None,
        clock: Callable[[], float] = time.monotonic,
        sink: StepSink | None = None,
        unix_clock: Callable[[], float] = time.time,
    ) -> None:
        self.config = config
        link_cfg = config.link
        signing_cfg = signing_config(config)
        signing = None if signing_cfg is None else Signing.open(signing_cfg, unix_s=unix_clock(), mono_s=clock())
        self.link = Link(
            transport or transport_from_url(link_cfg.url, link_cfg.baud),
            clock,
            system_id=link_cfg.system_id,
            component_id=link_cfg.component_id,
            stream_rates_hz=plan_rates(config.control.profile, {f.name: getattr(config.streams, f.name)
                                                                for f in dataclasses.fields(config.streams)}),
            heartbeat_hz=link_cfg.heartbeat_hz,
            loss_timeout_s=link_cfg.loss_timeout_s,
            reconnect_min_s=link_cfg.reconnect_min_s,
            reconnect_max_s=link_cfg.reconnect_max_s,
            stream_window_s=link_cfg.stream_window_s,
            min_rate_fraction=link_cfg.min_rate_fraction,
            fc_system_id=link_cfg.fc_system_id,
            fc_component_id=link_cfg.fc_component_id,
            fc_lock_heartbeats=link_cfg.fc_lock_heartbeats,
            gcs_system_ids=link_cfg.gcs_system_ids,
            signing=signing,
            unix_clock=unix_clock,
            observe_streams_first=PLANS[config.control.profile].observe_first,
        )
        self.timesync = TimeSyncResponder(self.link.send, clock)
        self.link.services.append(self.timesync)
        self.missions = MissionClient(self.link.send, system_id=link_cfg.system_id,
                                      component_id=link_cfg.component_id,
                                      home_in_list=config.control.profile is Profile.ARDUPLANE)
        self.link.services.append(self.missions)
        self.decoder = Decoder()
        self.core = build_core(config)
        if sink is None and config.record.dir:
            from companion.recorder import Recorder

            sink = Recorder(config.record, config=config, clock=clock)
        self.recorder_sink = sink  # the flight log's (its summary is the status's "recorder")
        self.live: Any = None
        if config.live.enabled:
            from companion.live import open_live_view

            self.live = open_live_view(config.live, config.record, clock=clock)
        if self.live is not None:
            sink = self.live if sink is None else TeeSink([sink, self.live])
        self.sink: StepSink = sink if sink is not None else NullSink()
        attach = getattr(self.sink, "attach", None)  # a recorder taps the link's frames and state
        if attach is not None:
            attach(self.link)
        # a recorder works while the loop waits for input and pauses while it handles it (companion/recorder.py)
        self._sink_idle: Callable[[], None] = getattr(self.sink, "loop_idle", _nothing)
        self._sink_busy: Callable[[], None] = getattr(self.sink, "loop_busy", _nothing)
        self._busy = False
        self.stats = ServiceStats()
        self._clock = clock
        self._fault_logged_s: dict[str, float] = {}
        self._profile = config.control.profile
        self._nmea: NmeaGps | None = None
        self._nmea_reader: NmeaReader | None = None
        if config.gps.nmea_device:
            self._nmea = NmeaGps()
            self._nmea_reader = NmeaReader(config.gps.nmea_device, config.gps.nmea_baud)
        self._last_status_s = clock()
        self._last_link_state = self.link.state
        self._was_controlling = False
        self._fc_locks_seen = 0
        self.stop_event = threading.Event()
        self.notifier = Notifier(clock=clock)
        self.announcer = StatusTextLimiter()
        self._last_notify_status_s: float | None = None
        self._reload_requested = False
        self.reloads = 0

    # -- one iteration ------------------------------------------------------------------------------------------
    def step(self, timeout_s: float = POLL_S) -> None:
        self._busy = False
        self._sink_idle()  # the loop waits for input now: the recorder's turn
        self.link.poll(timeout_s, self.handle)
        if self._nmea is not None and self._nmea_reader is not None:
            for line in self._nmea_reader.take():
                try:
                    fix = self._nmea.feed(line, self.decoder.fc_time_us)
                except Exception as exc:  # one bad line must not stop the loop
                    self._fault(exc)
                    continue
                if fix is not None:
                    self._run_core(fix)
        self.link.housekeeping(self.decoder.fc_time_us)
        self._report()
        self._busy = False
        self._sink_idle()  # done until the next input (the in-process simulator runs now, too)

    def step_messages(self, messages: list[Any]) -> None:
        """One iteration on messages handed over whole instead of read from the link (the simulator's in-process
        driver, sitl/run/port.py): the same handling, in order, then the same housekeeping as :meth:`step`."""
        self._busy = False
        self.link.deliver(messages, self.handle)
        self.link.housekeeping(self.decoder.fc_time_us)
        self._report()
        self._sink_idle()  # back to the simulator: the recorder's turn

    def handle(self, msg: Any) -> None:
        """One message, in arrival order: the link and its services (TIMESYNC answered here), then, if the flight
        controller sent it, its samples."""
        if not self._busy:  # the first message since the loop was idle: the recorder pauses
            self._busy = True
            self._sink_busy()
        link = self.link
        try:
            if link.observe(msg) is not _FC:
                return  # counted by the link; only the flight controller drives the decoder and the core
            target = link.target
            if target is not None and link.counters["fc_locks"] != self._fc_locks_seen:
                self._fc_locks_seen = link.counters["fc_locks"]
                self.decoder.lock_fc(*target)  # locked (again): the decoder follows
            samples = self.decoder.decode(msg)
        except Exception as exc:  # the loop never dies of input
            self._fault(exc)
            return
        run_core = self._run_core
        if self._nmea is None:
            for sample in samples:
                run_core(sample)
        else:
            for sample in samples:
                if not isinstance(sample, GpsFix):  # the attached NMEA receiver is the GPS in use
                    run_core(sample)
        if not self.missions.pending:
            return
        for sample in self.missions.take(self.decoder.fc_time_us):  # what the mission client made of it
            if isinstance(sample, MissionUpdate) and sample.mission is None and self.missions.errors:
                self._announce(Severity.WARNING, f"mission refused: {self.missions.errors[0]}")
            self._run_core(sample)

    def _run_core(self, sample: Sample) -> None:
        """One sample through the core and onto the link; a failure is counted and the loop goes on."""
        try:
            if isinstance(sample, FcReboot):
                self.link.on_reboot()
            result = self.core.step(sample)
            if result.setpoint is not None:
                self._send_setpoint(result.setpoint)
            if result.mode_request is not None:
                self._request_mode(result.mode_request)
            if result.mission_seq is not None:
                self.missions.set_current(result.mission_seq)  # the FC, back in AUTO, continues from there
            if result.track is not None:
                self.stats.track_estimates += 1
                self.stats.last_track = result.track
            for event in result.events:
                self._on_engage_event(event)
            self.core.settle()  # the filter's delayed fusions, once everything the step sends is out
            self.sink.record(sample, result)
        except Exception as exc:  # the loop never dies of input
            self._fault(exc)

    def _on_engage_event(self, out: EngageEvent) -> None:
        self.stats.engage_events.append(f"{out.time_us / 1e6:.2f}s {out.state.value}: {out.reason}")
        if out.state is EngageState.CONTROLLING:
            log.info("controlling: %s", out.reason)
            self._announce(Severity.NOTICE, f"companion engaged: {out.reason}")
        elif self._was_controlling:
            log.warning("stopped controlling (%s): %s", out.state.value, out.reason)
            self._announce(Severity.WARNING, f"companion disengaged: {out.reason}")
        else:
            log.info("not controlling (%s): %s", out.state.value, out.reason)
        self._was_controlling = out.state is EngageState.CONTROLLING

    def _fault(self, exc: Exception) -> None:
        kind = type(exc).__name__
        if kind not in self.stats.faults and len(self.stats.faults) >= MAX_FAULT_TYPES:
            kind = OTHER_FAULTS
        self.stats.faults[kind] += 1
        self._announce(Severity.ERROR, f"companion fault: {kind}")
        now = self._clock()
        last = self._fault_logged_s.get(kind)
        if last is None or now - last >= FAULT_LOG_PERIOD_S:
            self._fault_logged_s[kind] = now
            log.error("dropped one input after %s: %s (%d so far; at most one line per %.0f s)", kind, exc,
                      self.stats.faults[kind], FAULT_LOG_PERIOD_S, exc_info=exc)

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
        mode = requested_mode(self._profile, req.mode)
        if req.mode is RequestedMode.EXTERNAL:
            log.info("asking the flight controller for its external-control mode (%d): %s", mode, req.reason)
        else:
            log.warning("asking the flight controller for %s (%d): %s", req.mode.value.upper(), mode, req.reason)
            self._announce(Severity.WARNING, f"companion asks {req.mode.value.upper()}: {req.reason}")
        self.link.send(encode.set_mode(*target, mode, self._profile))
        self.stats.mode_requests += 1

    def _report(self) -> None:
        now = self._clock()
        changed = self.link.state is not self._last_link_state
        if changed:
            self._last_link_state = self.link.state
            if self.link.state is _STREAMING:
                self.notifier.ready(self.notify_status())
        if self.notifier.enabled and (changed or self._last_notify_status_s is None
                                      or now - self._last_notify_status_s >= NOTIFY_STATUS_PERIOD_S):
            self._last_notify_status_s = now
            self.notifier.status(self.notify_status())
        if now - self._last_status_s >= STATUS_PERIOD_S:
            self._last_status_s = now
            log.info("status: %s", self.status_line())
        announcement = self.announcer.due(now)
        if announcement is not None:
            self.link.send(encode.statustext(int(announcement.severity), announcement.text))

    def _announce(self, severity: Severity, text: str) -> None:
        """A STATUSTEXT for the ground station, rate-limited (companion/announce.py); sent from :meth:`_report`."""
        self.announcer.offer(severity, text, self._clock())

    def notify_status(self) -> str:
        """systemd's STATUS= line: link, engagement, setpoints."""
        return (f"link {self.link.state.value}, {self.core.state.value}, setpoints {self.stats.setpoints_sent}, "
                f"faults {sum(self.stats.faults.values())}")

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
            "timesync_replies": self.timesync.replies,
            "mission": self.missions.summary(),
            "track_estimates": self.stats.track_estimates,
            "last_track": None if self.stats.last_track is None else dataclasses.asdict(self.stats.last_track),
            "fc_reboots": self.decoder.reboots,
            "reboot_claims_rejected": self.decoder.reboot_claims_rejected,
            "fc_target": None if self.link.target is None else list(self.link.target),
            "foreign_senders": {f"{s}/{c}": n for (s, c), n in list(self.link.foreign_senders.items())[:16]},
            "decoded": dict(self.decoder.decoded),
            "rejected": dict(self.decoder.rejected),
            "link_counters": dict(Counter(self.link.counters)),
            "streams": self.link.streams.summary(),
            "stream_refusals": self.link.streams.refusals(),
            "engage_events": list(self.stats.engage_events)[-20:],
            "faults": dict(self.stats.faults),
            "statustexts": {"sent": self.announcer.sent, "suppressed": self.announcer.suppressed},
            "reloads": self.reloads,
            "recorder": getattr(self.recorder_sink, "summary", dict)(),  # the flight recorder's, when recording
            "live": {} if self.live is None else self.live.summary(),  # the live view's, when serving
        }

    # -- reload -----------------------------------------------------------------------------------------------
    def reload(self, new: CompanionConfig) -> tuple[list[str], list[str]]:
        """Apply what is safe to change in flight (``RELOADABLE``: log level, hold targets) from a new configuration;
        return (applied, needs a restart), as ``section.key`` names. One log line says both."""
        changed = _changed_keys(self.config, new)
        applied = [k for k in changed if k in RELOADABLE]
        restart = [k for k in changed if k not in RELOADABLE]
        if "log.level" in applied:
            logging.getLogger().setLevel(new.log.level.value.upper())
        hold = dataclasses.replace(self.config.hold, heading_rad=new.hold.heading_rad, alt_msl_m=new.hold.alt_msl_m,
                                   airspeed_mps=new.hold.airspeed_mps)
        guidance = self.core.guidance
        if isinstance(guidance, HeadingAltitudeHold):
            guidance.target = HoldTarget(hold.heading_rad, hold.alt_msl_m, hold.airspeed_mps)
        self.config = dataclasses.replace(self.config, hold=hold, log=new.log)
        self.reloads += 1
        log.warning("reload: applied %s; needs a restart (not applied): %s",
                    ", ".join(_value(new, k) for k in applied) or "nothing",
                    ", ".join(_user_key(k) for k in restart) or "nothing")
        return applied, restart

    def _reload_from(self, load: Callable[[], CompanionConfig] | None) -> None:
        self._reload_requested = False
        if load is None:
            log.warning("reload: SIGHUP ignored (no configuration file to read again)")
            return
        try:
            new = load()
        except CompanionError as exc:
            log.error("reload refused, the running configuration stays: %s", exc)
            return
        self.reload(new)

    # -- the loop -----------------------------------------------------------------------------------------------
    def run(self, reload_config: Callable[[], CompanionConfig] | None = None) -> int:
        """The daemon's loop until SIGTERM/SIGINT. SIGHUP reads the configuration again with ``reload_config`` and
        applies what is safe (:meth:`reload`). The loop itself pets systemd's watchdog, once per iteration at most
        every half WatchdogSec: if it hangs, systemd kills and restarts the daemon."""
        def on_signal(signum: int, _frame: object) -> None:
            log.info("signal %d: stopping", signum)
            self.stop_event.set()

        def on_hup(_signum: int, _frame: object) -> None:
            self._reload_requested = True  # applied by the loop, between two iterations

        # the recorder's thread may hold the GIL for Python's default switch interval (5 ms) while a setpoint waits;
        # a shorter interval hands the loop the GIL back sooner
        sys.setswitchinterval(GIL_SWITCH_INTERVAL_S)
        handlers = {signal.SIGTERM: on_signal, signal.SIGINT: on_signal, signal.SIGHUP: on_hup}
        previous = {sig: signal.signal(sig, handler) for sig, handler in handlers.items()}
        if self._nmea_reader is not None:
            self._nmea_reader.start()
        log.info("companion daemon starting on %s (profile %s, estimator %s, guidance %s%s)",
                 self.link.transport.description, self._profile.value, self.config.nav.estimator,
                 self.config.guidance.law,
                 f", watchdog every {self.notifier.watchdog_period_s:.1f} s"
                 if self.notifier.watchdog_period_s is not None else "")
        self.notifier.status(f"starting on {self.link.transport.description}")
        try:
            while not self.stop_event.is_set():
                self.step()
                self.notifier.pet()
                if self._reload_requested:
                    self._reload_from(reload_config)
        finally:
            self.notifier.stopping(f"stopping: {self.notify_status()}")
            if self._nmea_reader is not None:
                self._nmea_reader.stop.set()
            self.link.close()
            self.sink.close()
            self.notifier.close()
            for sig, handler in previous.items():
                signal.signal(sig, handler)
            log.info("stopped: %s", self.status_line())
        return 0


def _nothing() -> None:
    pass


def _changed_keys(old: CompanionConfig, new: CompanionConfig) -> list[str]:
    """``section.field`` of every field that differs between two configurations."""
    out = []
    for section in dataclasses.fields(old):
        a, b = getattr(old, section.name), getattr(new, section.name)
        out += [f"{section.name}.{f.name}" for f in dataclasses.fields(a) if getattr(a, f.name) != getattr(b, f.name)]
    return out


def _user_key(key: str) -> str:
    """``hold.heading_rad`` -> ``hold.heading_deg``: the name users write in the file."""
    section, name = key.split(".")
    field = next(f for f in dataclasses.fields(CONFIG_SECTIONS[section]) if f.name == name)
    return f"{section}.{field.metadata.get('key') or name}"


def _value(config: CompanionConfig, key: str) -> str:
    """The value as users write it (degrees where the file says degrees)."""
    section, name = key.split(".")
    part = getattr(config, section)
    field = next(f for f in dataclasses.fields(part) if f.name == name)
    value = getattr(part, name)
    scale = field.metadata.get("scale")
    if scale:
        return f"{_user_key(key)} = {value / scale:g}"
    return f"{_user_key(key)} = {getattr(value, 'value', value)}"

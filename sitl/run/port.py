"""How the simulator reaches the companion: a :class:`DaemonPort` carries MAVLink bytes both ways.

- :class:`UdpDaemonPort`: the real ``companion run`` as a child process over loopback UDP (or a daemon already
  listening at HOST:PORT), exactly as in flight. On Linux the kernel stamps both ways (``SO_TIMESTAMPING``, software
  stamps, CLOCK_REALTIME): each datagram sent gets its transmit timestamp (loopback's transmit, inside our
  ``sendto``: ``last_tx_wall_ns``), each datagram received its receive timestamp (on loopback taken inside the
  daemon's ``sendto``: ``last_rx_wall_ns``), so "on the wire" is neither process's wake-up; without them (the kernel
  gives none on this path), the time right after ``sendto`` returned and right after the read returned. Once the
  kernel stamps the path, a datagram whose stamp is missing has no transmit time (None; no user-space time mixed in),
  nor has one ``sendto`` refused; a stamp that comes back late is drained while waiting (a pending one would make
  every wait spin) and kept for its key;
- :class:`InProcessDaemonPort`: a :class:`companion.service.CompanionService` in this process on a
  :class:`MemoryTransport` and the simulation's clock. After each loop's bytes it steps the service once
  (``step(0.0)``) and collects what it wrote: no sockets, no second process, for fast campaigns;
- :class:`DirectDaemonPort`: the same service, handed the flight controller's messages whole (no packing, framing
  or parsing either way: the headers stamped as packing would), its messages handed back whole; the same core,
  decoder and link logic fly. No bytes: no raw frames in either log, and no packet faults (refused).

The daemon's configuration for a scenario is built as data (:func:`daemon_config`) and written with a TOML writer.
"""

from __future__ import annotations

import collections
import contextlib
import ctypes
import json
import math
import select
import signal
import socket
import struct
import subprocess
import sys
import time
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any, BinaryIO, Protocol

import tomli_w

from companion.errors import CompanionError
from sitl.scenario import Scenario

if TYPE_CHECKING:
    from companion.config import CompanionConfig

PX4_GPS_STREAM_HZ = 8.0  # sitl/fc/px4.py: GPS_RAW_INT's default rate
PX4_IMU_STREAM_HZ = 50.0  # sitl/fc/px4.py: HIGHRES_IMU's default rate
# Linux's SO_TIMESTAMPING (= its SCM_TIMESTAMPING control message; asm-generic values, Python's socket module lacks
# them; Documentation/networking/timestamping.rst): software stamps on transmit and receive, CLOCK_REALTIME, as three
# struct timespec (the first the software one); a transmit stamp comes back on the error queue, without the payload
# (OPT_TSONLY), keyed by the datagram's number since the option was set (OPT_ID: sock_extended_err's ee_data)
SO_TIMESTAMPING = 37
SOF_TIMESTAMPING_TX_SOFTWARE = 1 << 1
SOF_TIMESTAMPING_RX_SOFTWARE = 1 << 3
SOF_TIMESTAMPING_SOFTWARE = 1 << 4
SOF_TIMESTAMPING_OPT_ID = 1 << 7
SOF_TIMESTAMPING_OPT_TSONLY = 1 << 11
TIMESTAMPING_FLAGS = (SOF_TIMESTAMPING_TX_SOFTWARE | SOF_TIMESTAMPING_RX_SOFTWARE | SOF_TIMESTAMPING_SOFTWARE
                      | SOF_TIMESTAMPING_OPT_ID | SOF_TIMESTAMPING_OPT_TSONLY)
_TIMESPEC = struct.Struct("@ll")
_EXTENDED_ERR = struct.Struct("=IBBBBII")  # struct sock_extended_err: errno, origin, type, code, pad, info, data
_CMSG_BYTES = 512


class SitlError(CompanionError):
    """The simulation could not run (the daemon did not start, a port was taken)."""


class DaemonPort(Protocol):
    description: str
    # CLOCK_REALTIME ns: when the last ``send``'s bytes were on the wire (the kernel's transmit timestamp where the
    # port has one, else right after the send returned; in process: right before the hand-over, which runs the
    # daemon), and when the chunk ``receive`` last returned was (the kernel's receive timestamp, else right after
    # the read returned)
    last_tx_wall_ns: int | None
    last_rx_wall_ns: int | None

    def start(self) -> None: ...

    def send(self, data: bytes) -> None: ...

    def receive(self, timeout_s: float) -> bytes | None:
        """The next chunk of bytes from the daemon within the timeout, or None."""
        ...

    def alive(self) -> bool: ...

    def exit_code(self) -> int | None:
        """The daemon's exit code once it has exited (None while it runs, or if it is not ours)."""
        ...

    def stop(self) -> int | None:
        """Stop the daemon (if this port started it); its exit code, None if it was not ours."""
        ...

    def log_tail(self) -> str: ...

    def kill(self) -> None:
        """Kill the daemon at once, as a crash would (the scenario's ``[companion] kill_at_s``)."""
        ...


def daemon_config(sc: Scenario, url: str) -> dict[str, Any]:
    """The companion configuration for flying this scenario, as data."""
    data: dict[str, Any] = {
        "link": {"url": url, "fc_system_id": sc.autopilot.system_id},  # the daemon's FC: locked on its first heartbeat
        "control": {"profile": sc.autopilot.profile, "request_guided": sc.companion.engage,
                    "offboard_hold": sc.companion.engage},
        "hold": {"heading_deg": sc.hold.heading_deg, "alt_msl_m": sc.hold_alt_m, "airspeed_mps": sc.hold_airspeed_mps},
    }
    if sc.companion.estimator != "passthrough":
        # the receiver's lag is known to whoever installs it (EK3_GPS_DELAY): the filter is told the simulated one,
        # as the sensor model has it: the state of the loop at or before the fix's time of validity (50 Hz loops)
        lag_s = math.ceil(sc.sensors.gps.latency_s * 50.0 - 1e-6) / 50.0
        if sc.autopilot.profile == "px4":
            # PX4's GPS_RAW_INT carries no fix time (SIH: time_usec 0): a fix is stamped when it arrives, on average
            # half a period of the stream (8 Hz) after the receiver made it
            lag_s += 0.5 / PX4_GPS_STREAM_HZ
        data["nav"] = {"estimator": sc.companion.estimator, "gps_delay_s": lag_s, **sc.companion_nav}
        if sc.autopilot.profile == "px4":
            data["nav"]["imu_bias_corrected"] = True  # HIGHRES_IMU has PX4's biases removed
    if sc.autopilot.profile == "px4" and sc.sensors.imu.rate_hz > PX4_IMU_STREAM_HZ:
        # an IMU faster than PX4's default onboard HIGHRES_IMU: the companion asks for it at the IMU's rate, as one
        # would configure a companion for a fast IMU (PX4 takes any SET_MESSAGE_INTERVAL)
        data["streams"] = {"highres_imu": sc.sensors.imu.rate_hz}
    if sc.companion.guidance == "mission":  # fly the mission the FC was loaded with (the daemon downloads it)
        guidance: dict[str, Any] = {"law": "mission", "airspeed_mps": sc.hold_airspeed_mps}
        if sc.mission.acceptance_radius_m is not None:
            guidance["acceptance_radius_m"] = sc.mission.acceptance_radius_m
        data["guidance"] = guidance
    return data


def record_section(out_dir: Path) -> dict[str, Any]:
    """The daemon's ``[record]`` section for a run: its flight log goes into the run's folder."""
    return {"dir": str(out_dir.resolve()), "fsync": False}


def daemon_config_text(sc: Scenario, url: str, record_dir: Path | None = None) -> str:
    data = daemon_config(sc, url)
    if record_dir is not None:
        data["record"] = record_section(record_dir)
    return "# written by `sitl run` for this scenario\n" + tomli_w.dumps(data)


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _die_with_parent() -> None:
    """In the child: get SIGTERM when the simulator dies, so no daemon is left behind."""
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG


class UdpDaemonPort:
    def __init__(self, sc: Scenario, out_dir: Path, external: str | None = None) -> None:
        self.sc = sc
        self.out = out_dir
        self.external = external
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        # the kernel's stamps (the option's number is Linux's); elsewhere, or if refused: our own clock
        self.kernel_timestamps = False
        if sys.platform.startswith("linux"):
            with contextlib.suppress(OSError):
                self.sock.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPING, TIMESTAMPING_FLAGS)
                self.kernel_timestamps = True
        self._sent = 0  # datagrams handed to sendto since the option was set: the next one's OPT_ID key
        self._tx_stamped = False  # a transmit stamp has come back: the kernel stamps this path
        self._late: dict[int, int] = {}  # transmit stamps drained while receiving, by OPT_ID key
        self.last_tx_wall_ns: int | None = None
        self.last_rx_wall_ns: int | None = None
        self.daemon: subprocess.Popen[bytes] | None = None
        self._logf: BinaryIO | None = None
        self.addr: tuple[str, int] = ("127.0.0.1", 0)
        self.description = "companion over UDP"

    def start(self) -> None:
        if self.external:
            host, _, port = self.external.rpartition(":")
            if not port.isdigit():
                raise SitlError(f"--companion {self.external!r}: expected HOST:PORT of a daemon listening on udpin")
            self.addr = (host or "127.0.0.1", int(port))
            self.description = f"companion at {self.addr[0]}:{self.addr[1]}"
            return
        free_port = _free_udp_port()
        self.addr = ("127.0.0.1", free_port)
        self.description = f"companion child process at 127.0.0.1:{free_port}"
        cfg = self.out / "companion.toml"
        cfg.write_text(daemon_config_text(self.sc, f"udpin:127.0.0.1:{free_port}", self.out), encoding="utf-8")
        self._logf = logf = open(self.out / "companion.log", "wb")  # noqa: SIM115 - lives as long as the child
        cmd = [sys.executable, "-m", "companion", "run", "--config", str(cfg),
               "--summary", str(self.out / "companion-summary.json")]
        self.daemon = subprocess.Popen(cmd, stdout=logf, stderr=subprocess.STDOUT,
                                       preexec_fn=_die_with_parent)  # noqa: PLW1509 - no threads yet

    def send(self, data: bytes) -> None:
        sent = False
        with contextlib.suppress(OSError):  # nobody listening yet: UDP drops it
            self.sock.sendto(data, self.addr)
            self._sent += 1
            sent = True
        after_ns = time.time_ns()
        stamps = self._tx_stamps() if self.kernel_timestamps else {}
        stamps.update(self._late)
        self._late.clear()
        if stamps:  # loopback stamps within sendto: this datagram's is there now (the count follows the kernel's)
            self._tx_stamped = True
            self._sent = max(self._sent, max(stamps) + 1)
        if not sent:  # nothing went on the wire
            self.last_tx_wall_ns = None
        elif self._tx_stamped:  # the kernel stamps this path: its stamp or nothing (no user-space time mixed in)
            self.last_tx_wall_ns = stamps.get(self._sent - 1)
        else:
            self.last_tx_wall_ns = after_ns

    def _tx_stamps(self) -> dict[int, int]:
        """Drain the error queue: the transmit stamps waiting there, by datagram number (it must not stay readable:
        a pending entry would wake every wait in :meth:`receive`)."""
        out: dict[int, int] = {}
        self.sock.settimeout(0.0)
        while True:
            try:
                _, ancillary, _, _ = self.sock.recvmsg(0, _CMSG_BYTES, socket.MSG_ERRQUEUE)
            except OSError:  # empty (BlockingIOError) or an ICMP error: done
                return out
            stamp = key = None
            for level, kind, cdata in ancillary:
                if level == socket.SOL_SOCKET and kind == SO_TIMESTAMPING and len(cdata) >= _TIMESPEC.size:
                    sec, nsec = _TIMESPEC.unpack_from(cdata)
                    stamp = int(sec) * 1_000_000_000 + int(nsec)
                elif len(cdata) >= _EXTENDED_ERR.size:  # IP_RECVERR: the stamp's sock_extended_err
                    key = int(_EXTENDED_ERR.unpack_from(cdata)[6])
            if stamp is not None and key is not None:
                out[key] = stamp

    def receive(self, timeout_s: float) -> bytes | None:
        if not self.kernel_timestamps:
            self.sock.settimeout(max(timeout_s, 0.0))
            try:
                data, ancillary, _, _ = self.sock.recvmsg(65535, _CMSG_BYTES)
            except OSError:  # timeouts included
                return None
        else:
            # a transmit stamp that comes after send's drain makes the socket readable without data: a blocking read
            # would spin on it until the timeout (poll reports the error queue, the read finds nothing); drain it
            deadline = time.monotonic() + max(timeout_s, 0.0)
            while True:
                self.sock.settimeout(0.0)
                try:
                    data, ancillary, _, _ = self.sock.recvmsg(65535, _CMSG_BYTES)
                    break
                except BlockingIOError:
                    pass
                except OSError:
                    return None
                self._late.update(self._tx_stamps())
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    return None
                select.select([self.sock], [], [], remaining)
        stamp = _kernel_stamp_ns(ancillary) if self.kernel_timestamps else None
        self.last_rx_wall_ns = stamp if stamp is not None else time.time_ns()
        return data

    def alive(self) -> bool:
        return self.daemon is None or self.daemon.poll() is None

    def exit_code(self) -> int | None:
        return None if self.daemon is None else self.daemon.returncode

    def stop(self) -> int | None:
        try:
            if self.daemon is None:
                return None
            self.daemon.send_signal(signal.SIGTERM)
            try:
                return self.daemon.wait(10.0)
            except subprocess.TimeoutExpired:
                self.daemon.kill()
                return self.daemon.wait(5.0)
        finally:
            self.sock.close()
            if self._logf is not None:
                self._logf.close()

    def kill(self) -> None:
        if self.daemon is None:
            raise SitlError("--companion: the daemon is not ours to kill (companion.kill_at_s)")
        self.daemon.send_signal(signal.SIGKILL)
        self.daemon.wait(10.0)

    def log_tail(self) -> str:
        path = self.out / "companion.log"
        return path.read_text(errors="replace")[-2000:] if path.exists() else ""


def _kernel_stamp_ns(ancillary: list[tuple[int, int, bytes]]) -> int | None:
    """The software SCM_TIMESTAMPING stamp among a datagram's control messages (CLOCK_REALTIME ns), if any."""
    for level, kind, data in ancillary:
        if level == socket.SOL_SOCKET and kind == SO_TIMESTAMPING and len(data) >= _TIMESPEC.size:
            sec, nsec = _TIMESPEC.unpack_from(data)
            return int(sec) * 1_000_000_000 + int(nsec)
    return None


class InProcessDaemonPort:
    """``send`` steps the service: its input is "on the wire" right before the hand-over, what it sent when that
    step returned (the setpoint latency in process is the service's step, in this process; not when the simulator
    gets round to collecting it, e.g. after pacing a ground station to the wall clock)."""

    def __init__(self, sc: Scenario, out_dir: Path, clock: Callable[[], float],
                 config: CompanionConfig | None = None) -> None:
        """``config``: the daemon's configuration, when a caller flies its own (default: the scenario's,
        :func:`daemon_config`, recording into ``out_dir``)."""
        from companion.config import parse_config
        from companion.mavlink.transport import MemoryTransport
        from companion.service import CompanionService

        self.out = out_dir
        if config is None:
            data = daemon_config(sc, "udpin:127.0.0.1:0")
            data["record"] = record_section(out_dir)
            config = parse_config(data, "<sitl --in-process>")
        self.config = config
        self.transport = MemoryTransport()
        self.service = CompanionService(self.config, transport=self.transport, clock=clock)
        # what the service wrote, each chunk with the time its step returned (CLOCK_REALTIME ns)
        self._inbox: collections.deque[tuple[bytes, int]] = collections.deque()
        self.description = "companion in process"
        self._tail = ""
        self.died_of: BaseException | None = None  # what escaped the service: the in-process daemon is dead
        self.last_tx_wall_ns: int | None = None
        self.last_rx_wall_ns: int | None = None

    def start(self) -> None:
        self._step()  # opens the transport

    def _step(self) -> None:
        if self.died_of is not None:
            return
        try:
            self.service.step(0.0)
        except Exception as exc:  # the daemon would have died of it: so does the flight (Runner checks alive())
            self.died_of = exc
            self._tail = "".join(traceback.format_exception(exc))
        done_ns = time.time_ns()  # its output "on the wire": not when the simulator gets round to collecting it
        self._inbox.extend((chunk, done_ns) for chunk in self.transport.sent)
        self.transport.sent.clear()

    def send(self, data: bytes) -> None:
        self.last_tx_wall_ns = time.time_ns()
        if self.died_of is None:
            self.transport.feed(data)
            self._step()

    def receive(self, timeout_s: float) -> bytes | None:
        if not self._inbox:
            return None
        data, self.last_rx_wall_ns = self._inbox.popleft()  # no wire: when the step that wrote it returned
        return data

    def alive(self) -> bool:
        return self.died_of is None

    def exit_code(self) -> int | None:
        return None if self.died_of is None else 1

    def stop(self) -> int | None:
        self.service.sink.close()  # the flight log gets its footer
        summary = self.out / "companion-summary.json"
        summary.write_text(json.dumps(self.service.summary(), indent=2), encoding="utf-8")
        return self.exit_code()

    def kill(self) -> None:
        self.died_of = SitlError("killed by the scenario (companion.kill_at_s)")
        self._inbox.clear()

    def log_tail(self) -> str:
        return self._tail


class DirectDaemonPort(InProcessDaemonPort):
    """The in-process companion without MAVLink bytes: messages in, messages out (``Runner`` checks ``direct``)."""

    direct = True

    def __init__(self, sc: Scenario, out_dir: Path, clock: Callable[[], float],
                 config: CompanionConfig | None = None) -> None:
        super().__init__(sc, out_dir, clock, config)
        self.description = "companion in process, direct (no MAVLink bytes)"
        self._out: list[Any] = []
        self._out_ns: int | None = None  # when the step that wrote them returned
        self.service.link.message_out = self._out.append

    def start(self) -> None:
        self.send_messages([])  # opens the transport

    def send_messages(self, msgs: list[Any]) -> None:
        self.last_tx_wall_ns = time.time_ns()
        if self.died_of is not None:
            return
        try:
            self.service.step_messages(msgs)
        except Exception as exc:  # as InProcessDaemonPort: the daemon would have died of it
            self.died_of = exc
            self._tail = "".join(traceback.format_exception(exc))
        self._out_ns = time.time_ns()

    def receive_messages(self) -> list[Any]:
        out = self._out[:]
        self._out.clear()
        self.last_rx_wall_ns = self._out_ns  # no wire: when the step that wrote them returned
        return out

"""Byte transports for MAVLink: UDP (in and out), TCP (client and server), serial, and an in-memory twin.

A transport moves bytes and nothing else. ``open`` raises :class:`LinkError` when the far end cannot be reached;
``read`` returns what arrived within the timeout (``b""`` if nothing) and raises :class:`LinkError` when the
transport has failed (a TCP peer closed, a serial device vanished), after which the link reopens it.
"""

from __future__ import annotations

import collections
import select
import socket
import threading
from typing import Any, Protocol

from companion.errors import LinkError

_UDP_MAX = 65535


class Transport(Protocol):
    description: str

    def open(self) -> None: ...

    def close(self) -> None: ...

    def read(self, timeout_s: float) -> bytes: ...

    def write(self, data: bytes) -> None: ...


def _host_port(spec: str, url: str) -> tuple[str, int]:
    host, sep, port = spec.rpartition(":")
    if not sep or not port.isdigit() or not 0 < int(port) < 65536:
        raise LinkError(f"link URL {url!r}: expected HOST:PORT after the scheme")
    return host or "0.0.0.0", int(port)


class UdpInTransport:
    """Listen on a local UDP port; reply to whoever sent the newest datagram (pymavlink's ``udpin``)."""

    def __init__(self, host: str, port: int) -> None:
        self.description = f"udpin:{host}:{port}"
        self._addr = (host, port)
        self._sock: socket.socket | None = None
        self.peer: tuple[str, int] | None = None

    def open(self) -> None:
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        try:
            sock.bind(self._addr)
        except OSError as exc:
            sock.close()
            raise LinkError(f"{self.description}: cannot bind: {exc.strerror}") from exc
        sock.setblocking(False)
        self._sock = sock

    @property
    def local_port(self) -> int:
        assert self._sock is not None
        return int(self._sock.getsockname()[1])

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None

    def read(self, timeout_s: float) -> bytes:
        sock = self._require()
        ready, _, _ = select.select([sock], [], [], max(timeout_s, 0.0))
        if not ready:
            return b""
        chunks = []
        while True:
            try:
                data, addr = sock.recvfrom(_UDP_MAX)
            except BlockingIOError:
                break
            except ConnectionRefusedError:  # ICMP from a peer that went away: not fatal for a listener
                continue
            self.peer = addr
            chunks.append(data)
        return b"".join(chunks)

    def write(self, data: bytes) -> None:
        sock = self._require()
        if self.peer is None:
            return  # nobody to talk to yet; the far end speaks first
        try:
            sock.sendto(data, self.peer)
        except (BlockingIOError, ConnectionRefusedError):
            pass  # a full buffer or an absent peer drops a datagram, as UDP does
        except OSError as exc:
            raise LinkError(f"{self.description}: send failed: {exc.strerror}") from exc

    def _require(self) -> socket.socket:
        if self._sock is None:
            raise LinkError(f"{self.description}: not open")
        return self._sock


class UdpOutTransport(UdpInTransport):
    """Send to a fixed UDP address from an ephemeral port (pymavlink's ``udpout``)."""

    def __init__(self, host: str, port: int) -> None:
        super().__init__("0.0.0.0", 0)
        self.description = f"udpout:{host}:{port}"
        self._target = (host, port)

    def open(self) -> None:
        super().open()
        self.peer = self._target

    def read(self, timeout_s: float) -> bytes:
        data = super().read(timeout_s)
        self.peer = self._target
        return data


class _StreamTransport:
    """Common reading and writing for connected byte streams (TCP sockets)."""

    description = ""
    _sock: socket.socket | None = None

    def read(self, timeout_s: float) -> bytes:
        sock = self._connected()
        if sock is None:
            return b""
        ready, _, _ = select.select([sock], [], [], max(timeout_s, 0.0))
        if not ready:
            return b""
        try:
            data = sock.recv(_UDP_MAX)
        except BlockingIOError:
            return b""
        except OSError as exc:
            self.close()
            raise LinkError(f"{self.description}: read failed: {exc.strerror}") from exc
        if not data:
            self.close()
            raise LinkError(f"{self.description}: peer closed the connection")
        return data

    def write(self, data: bytes) -> None:
        sock = self._connected()
        if sock is None:
            return
        try:
            sock.sendall(data)
        except OSError as exc:
            self.close()
            raise LinkError(f"{self.description}: write failed: {exc.strerror}") from exc

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None

    def _connected(self) -> socket.socket | None:
        if self._sock is None:
            raise LinkError(f"{self.description}: not open")
        return self._sock


class TcpClientTransport(_StreamTransport):
    """Connect to a TCP server (ArduPilot SITL's 5760, a telemetry radio bridge)."""

    def __init__(self, host: str, port: int) -> None:
        self.description = f"tcp:{host}:{port}"
        self._addr = (host, port)

    def open(self) -> None:
        try:
            sock = socket.create_connection(self._addr, timeout=2.0)
        except OSError as exc:
            raise LinkError(f"{self.description}: cannot connect: {exc.strerror or exc}") from exc
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        sock.setblocking(False)
        self._sock = sock


class TcpServerTransport(_StreamTransport):
    """Listen for one TCP client at a time; a new client replaces the old one."""

    def __init__(self, host: str, port: int) -> None:
        self.description = f"tcpin:{host}:{port}"
        self._addr = (host, port)
        self._listener: socket.socket | None = None

    def open(self) -> None:
        if self._listener is None:
            listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            try:
                listener.bind(self._addr)
            except OSError as exc:
                listener.close()
                raise LinkError(f"{self.description}: cannot bind: {exc.strerror}") from exc
            listener.listen(1)
            listener.setblocking(False)
            self._listener = listener

    def _connected(self) -> socket.socket | None:
        if self._listener is None:
            raise LinkError(f"{self.description}: not open")
        ready, _, _ = select.select([self._listener], [], [], 0.0)
        if ready:
            conn, _ = self._listener.accept()
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            conn.setblocking(False)
            self.close()
            self._sock = conn
        return self._sock

    def shutdown(self) -> None:
        self.close()
        if self._listener is not None:
            self._listener.close()
            self._listener = None


class SerialTransport:
    """A serial port (UART, USB CDC). A device that disappears raises LinkError; the link reopens it."""

    def __init__(self, device: str, baud: int) -> None:
        self.description = f"serial:{device}@{baud}"
        self._device = device
        self._baud = baud
        self._port: Any = None

    def open(self) -> None:
        import serial  # imported here: only serial links need pyserial

        try:
            self._port = serial.Serial(self._device, self._baud, timeout=0, write_timeout=0.1)
        except (serial.SerialException, OSError) as exc:
            raise LinkError(f"{self.description}: cannot open: {exc}") from exc

    def close(self) -> None:
        if self._port is not None:
            self._port.close()
            self._port = None

    def read(self, timeout_s: float) -> bytes:
        import serial

        port = self._port
        if port is None:
            raise LinkError(f"{self.description}: not open")
        try:
            ready, _, _ = select.select([port], [], [], max(timeout_s, 0.0))
            if not ready:
                return b""
            data: bytes = port.read(port.in_waiting or 1)
        except (serial.SerialException, OSError) as exc:
            self.close()
            raise LinkError(f"{self.description}: read failed: {exc}") from exc
        return data

    def write(self, data: bytes) -> None:
        import serial

        if self._port is None:
            raise LinkError(f"{self.description}: not open")
        try:
            self._port.write(data)
        except serial.SerialTimeoutException:
            pass  # a full output buffer drops bytes rather than stall the loop
        except (serial.SerialException, OSError) as exc:
            self.close()
            raise LinkError(f"{self.description}: write failed: {exc}") from exc


class MemoryTransport:
    """An in-memory twin for tests: ``feed`` bytes in, read ``sent`` out. ``fail`` simulates a dead device."""

    def __init__(self) -> None:
        self.description = "memory"
        self.inbox: collections.deque[bytes] = collections.deque()
        self.sent: list[bytes] = []
        self.is_open = False
        self.open_count = 0
        self.refuse_open = False
        self._fail = False
        self._lock = threading.Lock()

    def open(self) -> None:
        if self.refuse_open:
            raise LinkError("memory: refused")
        self.is_open = True
        self._fail = False
        self.open_count += 1

    def close(self) -> None:
        self.is_open = False

    def feed(self, data: bytes) -> None:
        with self._lock:
            self.inbox.append(data)

    def fail(self) -> None:
        self._fail = True

    def read(self, timeout_s: float) -> bytes:
        if not self.is_open:
            raise LinkError("memory: not open")
        if self._fail:
            self.is_open = False
            raise LinkError("memory: device gone")
        with self._lock:
            data = b"".join(self.inbox)
            self.inbox.clear()
        return data

    def write(self, data: bytes) -> None:
        if not self.is_open:
            raise LinkError("memory: not open")
        self.sent.append(data)


def transport_from_url(url: str, baud: int = 921600) -> Transport:
    """Build a transport from a pymavlink-style URL."""
    scheme, sep, rest = url.partition(":")
    if url.startswith("/") or url.upper().startswith("COM"):
        device, _, baud_text = url.partition(",")
        return SerialTransport(device, int(baud_text) if baud_text.isdigit() else baud)
    if not sep:
        raise LinkError(f"link URL {url!r}: expected udpin:, udpout:, tcp:, tcpin: or a /dev/... serial path")
    if scheme in {"udpin", "udp"}:
        return UdpInTransport(*_host_port(rest, url))
    if scheme == "udpout":
        return UdpOutTransport(*_host_port(rest, url))
    if scheme == "tcp":
        return TcpClientTransport(*_host_port(rest, url))
    if scheme == "tcpin":
        return TcpServerTransport(*_host_port(rest, url))
    if scheme == "serial":
        device, _, baud_text = rest.partition(",")
        return SerialTransport(device, int(baud_text) if baud_text.isdigit() else baud)
    raise LinkError(f"link URL {url!r}: unknown scheme {scheme!r}; use udpin, udpout, tcp, tcpin or serial")

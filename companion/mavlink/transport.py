"""Byte transports for MAVLink: UDP (in and out), TCP (client and server), serial, and an in-memory twin.

A transport moves bytes and nothing else. ``open`` raises :class:`LinkError` when the far end cannot be reached;
``read`` returns what arrived within the timeout (``b""`` if nothing) and raises :class:`LinkError` when the
transport has failed (a TCP peer closed, a serial device vanished), after which the link reopens it.
"""

from __future__ import annotations

import collections
import errno
import ipaddress
import re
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


_MAX_BAUD = 12_000_000
_MIN_BAUD = 50
_FOREIGN_SENDERS_MAX = 64
_HOST_NAME = re.compile(r"^(?=.{1,253}$)[A-Za-z0-9]([A-Za-z0-9-]{0,61}[A-Za-z0-9])?"
                        r"(\.[A-Za-z0-9]([A-Za-z0-9-]{0,61}[A-Za-z0-9])?)*\.?$")
LOOPBACK = "127.0.0.1"
READ_BUDGET_BYTES = 1 << 16
EVERY_INTERFACE = "0.0.0.0"


def check_host(host: str, what: str) -> str:
    """An IPv4 address or a host name, checked without I/O; IPv6 is refused in one line."""
    if ":" in host or host.startswith("["):
        raise LinkError(f"{what}: IPv6 addresses ({host}) are not supported; use an IPv4 address or a name")
    if re.fullmatch(r"[0-9.]+", host):
        try:
            ipaddress.IPv4Address(host)
        except ValueError:
            raise LinkError(f"{what}: {host!r} is not a valid IPv4 address") from None
        return host
    if not _HOST_NAME.match(host):
        raise LinkError(f"{what}: {host!r} is not a valid host name or IPv4 address")
    return host


def check_port(port: int, what: str, *, allow_zero: bool = False) -> int:
    if not (0 if allow_zero else 1) <= port <= 65535:
        raise LinkError(f"{what}: port {port} is out of range 1..65535")
    return port


def check_baud(baud: int, what: str) -> int:
    if not _MIN_BAUD <= baud <= _MAX_BAUD:
        raise LinkError(f"{what}: baud {baud} is out of range {_MIN_BAUD}..{_MAX_BAUD}")
    return baud


def resolve(host: str, port: int, what: str, kind: int = socket.SOCK_DGRAM) -> tuple[str, int]:
    """The IPv4 address of host (a name is looked up here, at open); one LinkError line if it does not resolve."""
    try:
        infos = socket.getaddrinfo(host, port, socket.AF_INET, kind)
    except (socket.gaierror, UnicodeError) as exc:
        raise LinkError(f"{what}: cannot resolve host {host!r}: {getattr(exc, 'strerror', None) or exc}") from None
    return str(infos[0][4][0]), port


def _bind_error(what: str, addr: tuple[str, int], exc: OSError) -> LinkError:
    if exc.errno == errno.EADDRINUSE:
        return LinkError(f"{what}: {addr[0]}:{addr[1]} is already in use (another daemon on the same port?)")
    if exc.errno == errno.EADDRNOTAVAIL:
        return LinkError(f"{what}: {addr[0]} is not an address of this machine")
    if exc.errno == errno.EACCES:
        return LinkError(f"{what}: no permission to listen on port {addr[1]}")
    return LinkError(f"{what}: cannot bind {addr[0]}:{addr[1]}: {exc.strerror}")


def route_source(host: str, port: int = 9) -> str:
    """The local address the routing table uses to reach host (connect() on a UDP socket sends nothing)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.connect((host, port))
        except OSError as exc:
            raise LinkError(f"udpout:{host}:{port}: no route to {host}: {exc.strerror}") from None
        return str(s.getsockname()[0])


def _host_port(spec: str, url: str, *, listener: bool) -> tuple[str, int]:
    if spec.startswith("[") or spec.count(":") > 1:
        raise LinkError(f"link URL {url!r}: IPv6 addresses are not supported; use an IPv4 address or a name")
    host, sep, port = spec.rpartition(":")
    if not sep or not port.isdigit():
        raise LinkError(f"link URL {url!r}: expected HOST:PORT after the scheme")
    if not host:
        if not listener:
            raise LinkError(f"link URL {url!r}: expected HOST:PORT after the scheme (the host is missing)")
        host = LOOPBACK  # an empty host listens on loopback, never on every interface (write 0.0.0.0 for that)
    check_port(int(port), f"link URL {url!r}")
    check_host(host, f"link URL {url!r}")
    return host, int(port)


Address = tuple[str, int]


class UdpInTransport:
    """Listen on a local UDP port (pymavlink's ``udpin``), without SO_REUSEADDR: a port in use is an error.

    Until a peer is locked it replies to whoever sent the newest datagram; ``lock_peer(addr)`` (the flight
    controller's address, once the link trusts it) drops datagrams from everyone else, counted by sender in
    ``foreign_senders`` (at most 64 addresses; the rest in ``foreign_other``), and sends only to that peer.
    ``read_datagrams`` gives each datagram with its sender; ``read`` joins them (``last_peer`` is the newest
    sender). One read takes at most ``max_read_bytes`` (dropped ones included); the rest waits in the kernel for
    the next read, so a flood cannot keep the loop on input past its deadlines.
    """

    def __init__(self, host: str, port: int, max_read_bytes: int = READ_BUDGET_BYTES) -> None:
        self.description = f"udpin:{host}:{port}"
        self.max_read_bytes = max_read_bytes
        check_host(host, self.description)
        check_port(port, self.description, allow_zero=True)
        self._host, self._port = host, port
        self._sock: socket.socket | None = None
        self.last_peer: Address | None = None
        self.locked_peer: Address | None = None
        self.foreign_senders: dict[Address, int] = {}
        self.foreign_other = 0
        self.foreign_datagrams = 0

    @property
    def peer(self) -> Address | None:
        """Where writes go: the locked peer, else the newest sender."""
        return self.locked_peer or self.last_peer

    def lock_peer(self, addr: Address) -> None:
        self.locked_peer = (str(addr[0]), int(addr[1]))

    def unlock_peer(self) -> None:
        self.locked_peer = None

    def _new_socket(self) -> socket.socket:
        addr = resolve(self._host, self._port, self.description)
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        try:
            sock.bind(addr)
        except OSError as exc:
            sock.close()
            raise _bind_error(self.description, addr, exc) from None
        return sock

    def open(self) -> None:
        sock = self._new_socket()
        sock.setblocking(False)
        self._sock = sock

    @property
    def local_port(self) -> int:
        assert self._sock is not None
        return int(self._sock.getsockname()[1])

    @property
    def local_address(self) -> Address:
        assert self._sock is not None
        host, port = self._sock.getsockname()
        return str(host), int(port)

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None

    def _foreign(self, addr: Address) -> None:
        self.foreign_datagrams += 1
        if addr in self.foreign_senders:
            self.foreign_senders[addr] += 1
        elif len(self.foreign_senders) < _FOREIGN_SENDERS_MAX:
            self.foreign_senders[addr] = 1
        else:
            self.foreign_other += 1

    def waitable(self) -> Any:
        """What ``select`` can wait on for input now (None while closed)."""
        return self._sock

    def read_datagrams(self, timeout_s: float) -> list[tuple[bytes, Address]]:
        """Datagrams that arrived within the timeout, each with its sender; others' are dropped once locked."""
        sock = self._require()
        ready, _, _ = select.select([sock], [], [], max(timeout_s, 0.0))
        if not ready:
            return []
        out: list[tuple[bytes, Address]] = []
        budget = self.max_read_bytes
        while budget > 0:
            try:
                data, raw = sock.recvfrom(_UDP_MAX)
            except BlockingIOError:
                break
            except ConnectionRefusedError:  # ICMP from a peer that went away: not fatal for a listener
                continue
            except OSError as exc:
                raise LinkError(f"{self.description}: read failed: {exc.strerror}") from exc
            budget -= len(data) or 1
            addr = (str(raw[0]), int(raw[1]))
            if self.locked_peer is not None and addr != self.locked_peer:
                self._foreign(addr)
                continue
            self.last_peer = addr
            out.append((data, addr))
        return out

    def read(self, timeout_s: float) -> bytes:
        return b"".join(data for data, _ in self.read_datagrams(timeout_s))

    def write(self, data: bytes) -> None:
        sock = self._require()
        peer = self.peer
        if peer is None:
            return  # nobody to talk to yet; the far end speaks first
        try:
            sock.sendto(data, peer)
        except (BlockingIOError, ConnectionRefusedError):
            pass  # a full buffer or an absent peer drops a datagram, as UDP does
        except OSError as exc:
            raise LinkError(f"{self.description}: send failed: {exc.strerror}") from exc

    def _require(self) -> socket.socket:
        if self._sock is None:
            raise LinkError(f"{self.description}: not open")
        return self._sock


class UdpOutTransport(UdpInTransport):
    """Send to a fixed UDP address (pymavlink's ``udpout``) from an ephemeral port.

    The local end is bound to loopback when the target is loopback, else to the address the route to the target
    uses (not every interface); ``bind_host`` sets it explicitly. The socket is connected to the target, so the
    kernel delivers only the target's datagrams, and the peer is locked to the target.
    """

    def __init__(self, host: str, port: int, bind_host: str | None = None,
                 max_read_bytes: int = READ_BUDGET_BYTES) -> None:
        super().__init__(bind_host or LOOPBACK, 0, max_read_bytes)
        self.description = f"udpout:{host}:{port}"
        check_host(host, self.description)
        check_port(port, self.description)
        self._target_host, self._target_port = host, port
        self._bind_host = bind_host

    def open(self) -> None:
        target = resolve(self._target_host, self._target_port, self.description)
        if self._bind_host is not None:
            local = resolve(self._bind_host, 0, self.description)[0]
        elif ipaddress.IPv4Address(target[0]).is_loopback:
            local = LOOPBACK
        else:
            local = route_source(target[0], target[1])
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        try:
            sock.bind((local, 0))
            sock.connect(target)
        except OSError as exc:
            sock.close()
            raise _bind_error(self.description, (local, 0), exc) from None
        sock.setblocking(False)
        self._sock = sock
        self.lock_peer(target)


class _StreamTransport:
    """Common reading and writing for connected byte streams (TCP sockets)."""

    description = ""
    _sock: socket.socket | None = None

    def waitable(self) -> Any:
        """What ``select`` can wait on for input now (None while not connected)."""
        return self._sock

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
        check_host(host, self.description)
        check_port(port, self.description)
        self._host, self._port = host, port

    def open(self) -> None:
        addr = resolve(self._host, self._port, self.description, socket.SOCK_STREAM)
        try:
            sock = socket.create_connection(addr, timeout=2.0)
        except OSError as exc:
            raise LinkError(f"{self.description}: cannot connect: {exc.strerror or exc}") from exc
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        sock.setblocking(False)
        self._sock = sock


class TcpServerTransport(_StreamTransport):
    """Listen for one TCP client at a time; a new client replaces the old one.

    The listening rules are udpin's: the host given (loopback for an empty one, every interface only for an
    explicit 0.0.0.0). SO_REUSEADDR is set so a restart can rebind over connections in TIME_WAIT; on Linux it does
    not let a second listener share the port, so a port in use is still an error at open.

    ``lock_peer(addr)`` keeps the client from addr's host: a connection from any other host is closed at once and
    counted in ``refused_clients`` (a reconnect from the locked host, on a new port, still replaces the old one).
    ``last_peer`` is the connected client's address.
    """

    def __init__(self, host: str, port: int) -> None:
        self.description = f"tcpin:{host}:{port}"
        check_host(host, self.description)
        check_port(port, self.description, allow_zero=True)
        self._host, self._port = host, port
        self._listener: socket.socket | None = None
        self.last_peer: Address | None = None
        self.locked_host: str | None = None
        self.refused_clients = 0

    def lock_peer(self, addr: Address) -> None:
        self.locked_host = str(addr[0])

    def unlock_peer(self) -> None:
        self.locked_host = None

    @property
    def local_address(self) -> Address:
        assert self._listener is not None
        host, port = self._listener.getsockname()
        return str(host), int(port)

    def open(self) -> None:
        if self._listener is None:
            addr = resolve(self._host, self._port, self.description, socket.SOCK_STREAM)
            listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            try:
                listener.bind(addr)
            except OSError as exc:
                listener.close()
                raise _bind_error(self.description, addr, exc) from None
            listener.listen(1)
            listener.setblocking(False)
            self._listener = listener

    def _connected(self) -> socket.socket | None:
        if self._listener is None:
            raise LinkError(f"{self.description}: not open")
        ready, _, _ = select.select([self._listener], [], [], 0.0)
        if ready:
            try:
                conn, raw = self._listener.accept()
            except (BlockingIOError, ConnectionAbortedError):
                return self._sock
            addr = (str(raw[0]), int(raw[1]))
            if self.locked_host is not None and addr[0] != self.locked_host:
                conn.close()
                self.refused_clients += 1
                return self._sock
            self.last_peer = addr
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
        if not device:
            raise LinkError("serial link: the device path is empty")
        check_baud(baud, self.description)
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

    def waitable(self) -> Any:
        """What ``select`` can wait on for input now (None while closed)."""
        return self._port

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


def _serial(device: str, baud_text: str, baud: int, url: str) -> SerialTransport:
    if baud_text:
        if not baud_text.isdigit():
            raise LinkError(f"link URL {url!r}: the baud after the comma must be a number, not {baud_text!r}")
        baud = int(baud_text)
    check_baud(baud, f"link URL {url!r}")
    return SerialTransport(device, baud)


def transport_from_url(url: str, baud: int = 921600) -> Transport:
    """Build a transport from a pymavlink-style URL; a malformed one is one LinkError line.

    Listeners (udpin, tcpin) with an empty host listen on 127.0.0.1; every interface only when written 0.0.0.0.
    IPv6 is not supported. Names are resolved at open.
    """
    scheme, sep, rest = url.partition(":")
    if url.startswith("/") or url.upper().startswith("COM"):
        device, _, baud_text = url.partition(",")
        return _serial(device, baud_text, baud, url)
    if not sep:
        raise LinkError(f"link URL {url!r}: expected udpin:, udpout:, tcp:, tcpin: or a /dev/... serial path")
    if scheme in {"udpin", "udp"}:
        return UdpInTransport(*_host_port(rest, url, listener=True))
    if scheme == "udpout":
        return UdpOutTransport(*_host_port(rest, url, listener=False))
    if scheme == "tcp":
        return TcpClientTransport(*_host_port(rest, url, listener=False))
    if scheme == "tcpin":
        return TcpServerTransport(*_host_port(rest, url, listener=True))
    if scheme == "serial":
        device, _, baud_text = rest.partition(",")
        return _serial(device, baud_text, baud, url)
    raise LinkError(f"link URL {url!r}: unknown scheme {scheme!r}; use udpin, udpout, tcp, tcpin or serial")

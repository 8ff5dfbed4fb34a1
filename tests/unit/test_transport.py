"""Sockets on loopback: no shared ports, no accidental every-interface listeners, a lockable peer, one-line errors."""

from __future__ import annotations

import socket
from collections.abc import Iterator

import pytest

from companion.errors import LinkError
from companion.mavlink.transport import (
    TcpServerTransport,
    UdpInTransport,
    UdpOutTransport,
    route_source,
    transport_from_url,
)


def free_port(kind: int = socket.SOCK_DGRAM) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture
def udpin() -> Iterator[UdpInTransport]:
    tr = UdpInTransport("127.0.0.1", 0)
    tr.open()
    yield tr
    tr.close()


def sender() -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.settimeout(1.0)
    return s


def addr_of(s: socket.socket) -> tuple[str, int]:
    host, port = s.getsockname()
    return str(host), int(port)


def read_all(tr: UdpInTransport, n: int) -> list[tuple[bytes, tuple[str, int]]]:
    out: list[tuple[bytes, tuple[str, int]]] = []
    for _ in range(50):
        out += tr.read_datagrams(0.05)
        if len(out) >= n:
            break
    return out


def test_a_second_udpin_on_the_same_port_is_an_error_naming_the_address() -> None:
    port = free_port()
    first = transport_from_url(f"udpin:127.0.0.1:{port}")
    first.open()
    try:
        second = transport_from_url(f"udpin:127.0.0.1:{port}")
        with pytest.raises(LinkError, match=rf"^udpin:127.0.0.1:{port}: 127.0.0.1:{port} is already in use"):
            second.open()
    finally:
        first.close()


def test_an_empty_host_listens_on_loopback_only() -> None:
    port = free_port()
    tr = transport_from_url(f"udpin::{port}")
    assert tr.description == f"udpin:127.0.0.1:{port}"
    assert isinstance(tr, UdpInTransport)
    tr.open()
    try:
        assert tr.local_address == ("127.0.0.1", port)
    finally:
        tr.close()
    tcp_port = free_port(socket.SOCK_STREAM)
    tcp = transport_from_url(f"tcpin::{tcp_port}")
    assert isinstance(tcp, TcpServerTransport)
    tcp.open()
    try:
        assert tcp.local_address == ("127.0.0.1", tcp_port)
    finally:
        tcp.shutdown()
    assert transport_from_url("udpin:0.0.0.0:14550").description == "udpin:0.0.0.0:14550"  # only when written


def test_tcpin_port_in_use_is_an_error() -> None:
    first = TcpServerTransport("127.0.0.1", 0)
    first.open()
    try:
        port = first.local_address[1]
        with pytest.raises(LinkError, match="already in use"):
            TcpServerTransport("127.0.0.1", port).open()
    finally:
        first.shutdown()


def test_udpin_replies_to_the_last_sender_until_a_peer_is_locked(udpin: UdpInTransport) -> None:
    fc, stranger = sender(), sender()
    target = udpin.local_address
    try:
        fc.sendto(b"fc-1", target)
        got = read_all(udpin, 1)
        assert got == [(b"fc-1", addr_of(fc))] and udpin.last_peer == addr_of(fc)
        stranger.sendto(b"hijack", target)
        assert read_all(udpin, 1) == [(b"hijack", addr_of(stranger))]
        udpin.write(b"reply")  # before locking: to whoever sent last, as today
        assert stranger.recvfrom(100)[0] == b"reply"

        udpin.lock_peer(addr_of(fc))  # the link's one call, once it trusts the flight controller
        for _ in range(3):
            stranger.sendto(b"hijack", target)
        fc.sendto(b"fc-2", target)
        assert read_all(udpin, 1) == [(b"fc-2", addr_of(fc))]
        assert udpin.foreign_senders == {addr_of(stranger): 3} and udpin.foreign_datagrams == 3
        stranger.sendto(b"hijack", target)
        assert udpin.read(0.2) == b""  # read() too: the stranger's datagram is dropped
        udpin.write(b"setpoint")
        assert fc.recvfrom(100)[0] == b"setpoint"
        stranger.settimeout(0.2)
        with pytest.raises(TimeoutError):
            stranger.recvfrom(100)
        assert udpin.peer == addr_of(fc)

        udpin.unlock_peer()
        stranger.sendto(b"again", target)
        assert read_all(udpin, 1) == [(b"again", addr_of(stranger))]
    finally:
        fc.close()
        stranger.close()


def test_foreign_senders_are_counted_in_a_bounded_map(udpin: UdpInTransport) -> None:
    udpin.lock_peer(("127.0.0.1", 9))
    socks = [sender() for _ in range(70)]
    try:
        for s in socks:
            s.sendto(b"x", udpin.local_address)
        for _ in range(50):
            udpin.read_datagrams(0.02)
            if udpin.foreign_datagrams >= 70:
                break
        assert udpin.foreign_datagrams == 70
        assert len(udpin.foreign_senders) == 64 and udpin.foreign_other == 6
    finally:
        for s in socks:
            s.close()


def test_udpout_binds_loopback_for_a_loopback_target_and_hears_only_the_target() -> None:
    fc, stranger = sender(), sender()
    try:
        host, port = addr_of(fc)
        tr = transport_from_url(f"udpout:{host}:{port}")
        assert isinstance(tr, UdpOutTransport)
        tr.open()
        try:
            local = tr.local_address
            assert local[0] == "127.0.0.1" and local[1] != 0
            tr.write(b"hello")
            data, src = fc.recvfrom(100)
            assert data == b"hello" and src == local
            stranger.sendto(b"hijack", local)
            fc.sendto(b"answer", local)
            got = read_all(tr, 1)
            assert got == [(b"answer", (host, port))]  # the socket is connected: the kernel drops the stranger's
        finally:
            tr.close()
        explicit = UdpOutTransport(host, port, bind_host="127.0.0.1")
        explicit.open()
        assert explicit.local_address[0] == "127.0.0.1"
        explicit.close()
    finally:
        fc.close()
        stranger.close()


def test_route_source_is_the_address_the_route_uses() -> None:
    assert route_source("127.0.0.2") == "127.0.0.1"  # connect() on UDP: a routing look-up, nothing sent


@pytest.mark.parametrize(
    ("url", "message"),
    [
        ("udpin:[::1]:14550", "IPv6 addresses are not supported"),
        ("udpin:::14550", "IPv6 addresses are not supported"),
        ("tcp:fe80::1:5760", "IPv6 addresses are not supported"),
        ("udpin:127.0.0.1:0", "port 0 is out of range 1..65535"),
        ("tcp:127.0.0.1:99999", "port 99999 is out of range"),
        ("udpin:127.0.0.1:-1", "expected HOST:PORT"),
        ("udpin:host", "expected HOST:PORT"),
        ("udpout::14550", "the host is missing"),
        ("udpin:300.1.2.3:14550", "not a valid IPv4 address"),
        ("tcp:bad_host!:5760", "not a valid host name"),
        ("carrier-pigeon:1", "unknown scheme"),
        ("localhost", "expected udpin:"),
        ("/dev/ttyUSB0,99999999", "baud 99999999 is out of range 50..12000000"),
        ("/dev/ttyUSB0,fast", "must be a number"),
        ("serial:/dev/ttyUSB0,0", "baud 0 is out of range"),
        ("serial:,57600", "device path is empty"),
    ],
)
def test_malformed_urls_are_one_clear_line(url: str, message: str) -> None:
    with pytest.raises(LinkError, match=message) as info:
        transport_from_url(url)
    text = str(info.value)
    assert "\n" not in text and (url in text or "device path" in text)


def test_a_listener_on_an_address_that_is_not_local_is_one_line() -> None:
    tr = transport_from_url("udpin:192.0.2.1:14550")  # TEST-NET-1: no interface here has it; bind sends nothing
    with pytest.raises(LinkError, match=r"^udpin:192.0.2.1:14550: 192.0.2.1 is not an address of this machine$"):
        tr.open()
    tcp = transport_from_url("tcpin:192.0.2.1:5760")
    with pytest.raises(LinkError, match="is not an address of this machine"):
        tcp.open()


def test_a_name_that_does_not_resolve_is_one_line(monkeypatch: pytest.MonkeyPatch) -> None:
    def no_dns(*_args: object, **_kw: object) -> list[object]:
        raise socket.gaierror(socket.EAI_NONAME, "Name or service not known")

    monkeypatch.setattr(socket, "getaddrinfo", no_dns)  # no DNS traffic from a test
    for url in ("udpin:fc.invalid:14550", "udpout:fc.invalid:14550", "tcp:fc.invalid:5760", "tcpin:fc.invalid:1"):
        with pytest.raises(LinkError, match=r"cannot resolve host 'fc.invalid': Name or service not known$"):
            transport_from_url(url).open()


def test_the_baud_argument_is_range_checked_too() -> None:
    assert transport_from_url("/dev/ttyACM0", 57600).description == "serial:/dev/ttyACM0@57600"
    with pytest.raises(LinkError, match="baud 10 is out of range"):
        transport_from_url("/dev/ttyACM0", 10)


def test_one_read_takes_at_most_its_budget_and_leaves_the_rest_queued() -> None:
    tr = UdpInTransport("127.0.0.1", 0, max_read_bytes=10_000)
    tr.open()
    s = sender()
    try:
        for _ in range(10):
            s.sendto(b"x" * 2000, tr.local_address)
        first = tr.read_datagrams(0.5)
        assert len(first) == 5  # 5 x 2000 bytes reach the budget; the other five wait
        rest = read_all(tr, 5)
        assert len(rest) == 5
    finally:
        s.close()
        tr.close()


def test_tcpin_locked_to_a_host_refuses_clients_from_other_hosts() -> None:
    server = TcpServerTransport("127.0.0.1", 0)  # the intruder comes from 127.0.0.2, on loopback too
    server.open()
    port = server.local_address[1]
    fc = socket.create_connection(("127.0.0.1", port))
    try:
        assert server.read(0.05) == b"" and server.last_peer is not None
        server.lock_peer(server.last_peer)
        intruder = socket.socket()
        intruder.bind(("127.0.0.2", 0))
        intruder.connect(("127.0.0.1", port))
        for _ in range(20):
            server.read(0.01)
            if server.refused_clients:
                break
        assert server.refused_clients == 1 and server.last_peer[0] == "127.0.0.1"
        fc.sendall(b"still here")
        got = b""
        for _ in range(20):
            got += server.read(0.05)
            if got:
                break
        assert got == b"still here"
        intruder.settimeout(1.0)
        assert intruder.recv(10) == b""  # closed by the server
        intruder.close()
    finally:
        fc.close()
        server.shutdown()

"""The link: states, heartbeats, stream requests and ACKs, measured rates, bad bytes, reopening."""

from __future__ import annotations

import socket
import threading
import time
from typing import Any

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from companion.errors import LinkError
from companion.mavlink.link import Link, LinkState
from companion.mavlink.transport import MemoryTransport, TcpClientTransport, transport_from_url

FC = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)


class FakeClock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def hb(mode: int = 15) -> bytes:
    return bytes(mavlink.MAVLink_heartbeat_message(1, 3, 129, mode, 4, 3).pack(FC))


def att(ms: int) -> bytes:
    return bytes(mavlink.MAVLink_attitude_message(ms, 0.1, -0.05, 1.5, 0.01, 0.02, 0.03).pack(FC))


def ack(result: int) -> bytes:
    return bytes(mavlink.MAVLink_command_ack_message(511, result).pack(FC))


def sent_messages(tr: MemoryTransport) -> list[object]:
    parser = mavlink.MAVLink(None)
    return [m for data in tr.sent for m in parser.parse_buffer(data)]


def make(rates: dict[str, float] | None = None, fc_system_id: int = 1, **kwargs: Any) -> tuple[
        Link, MemoryTransport, FakeClock]:
    """A link whose flight controller is configured as 1 (locked on its first heartbeat) unless told otherwise."""
    tr, clock = MemoryTransport(), FakeClock()
    link = Link(tr, clock, stream_rates_hz=rates or {"attitude": 25.0}, fc_system_id=fc_system_id, **kwargs)
    return link, tr, clock


def test_disconnected_connected_streaming_then_lost_after_3_s() -> None:
    link, tr, clock = make()
    link.poll(0)
    assert link.state is LinkState.DISCONNECTED
    tr.feed(hb())
    link.poll(0)
    assert link.state is LinkState.CONNECTED
    assert link.target == (1, 1)
    tr.feed(ack(mavlink.MAV_RESULT_ACCEPTED))
    link.poll(0)
    for i in range(0, 3001, 40):  # 3 s of 25 Hz attitude on the FC clock
        tr.feed(att(i))
        link.poll(0)
        link.housekeeping(i * 1000)
        clock.t += 0.01
    assert link.state is LinkState.STREAMING
    clock.t += 3.1
    link.housekeeping(3_000_000)
    assert link.state is LinkState.DISCONNECTED


def test_heartbeat_at_1_hz_on_either_clock() -> None:
    link, tr, clock = make()
    link.poll(0)
    for _ in range(10):
        link.housekeeping(0)
        clock.t += 0.25
    beats = [m for m in sent_messages(tr) if m.get_type() == "HEARTBEAT"]
    assert len(beats) == 3  # t = 0, 1, 2 s of wall time
    assert beats[0].type == mavlink.MAV_TYPE_ONBOARD_CONTROLLER
    assert beats[0].get_srcComponent() == 191


def test_streams_requested_on_connect_and_denied_rates_halved() -> None:
    link, tr, _ = make({"attitude": 50.0, "gps_raw_int": 5.0})
    link.poll(0)
    tr.feed(hb())
    link.poll(0)
    requests = [m for m in sent_messages(tr) if m.get_type() == "COMMAND_LONG"]
    assert {(int(m.param1), m.param2) for m in requests} == {(30, 20000.0), (24, 200000.0)}
    tr.feed(ack(mavlink.MAV_RESULT_DENIED))  # answers the first request: ATTITUDE at 50 Hz
    link.poll(0)
    again = [m for m in sent_messages(tr) if m.get_type() == "COMMAND_LONG"][-1]
    assert (int(again.param1), again.param2) == (30, 40000.0)
    assert link.streams.streams[30].asked_hz == 25.0


def test_slow_stream_is_requested_again() -> None:
    link, tr, clock = make()
    link.poll(0)
    tr.feed(hb())
    link.poll(0)
    tr.feed(ack(mavlink.MAV_RESULT_ACCEPTED))
    link.poll(0)
    for i in range(0, 4001, 200):  # 5 Hz arriving for 25 Hz asked: someone clobbered the rate
        tr.feed(att(i))
        link.poll(0)
        link.housekeeping(i * 1000)
        clock.t += 0.05
    s = link.streams.streams[30]
    assert s.measured_hz == pytest.approx(5.0, rel=0.15)
    assert s.requests >= 2


def test_bad_bytes_are_counted_and_nothing_escapes() -> None:
    link, tr, _ = make()
    link.poll(0)
    good = att(1000)
    corrupt = bytearray(good)
    corrupt[12] ^= 0xFF
    tr.feed(b"\x00\xff garbage \xfd\x09" + bytes(corrupt) + good)
    msgs = link.poll(0)
    assert [m.get_type() for m in msgs] == ["ATTITUDE"], "the good frame behind a false start and a bad CRC"
    assert link.counters["bad_frames"] + link.counters["unknown_messages"] >= 2
    unknown = bytearray(good)
    unknown[7] = 0xEE  # a message id this dialect does not know (the CRC then fails too: counted, dropped)
    tr.feed(bytes(unknown) + good)
    assert [m.get_type() for m in link.poll(0)] == ["ATTITUDE"]


def test_a_failed_device_is_reopened_with_back_off() -> None:
    link, tr, clock = make()
    link.poll(0)
    assert tr.open_count == 1
    tr.fail()
    link.poll(0)
    assert link.counters["transport_failures"] == 1
    tr.refuse_open = True
    clock.t += 0.6
    link.poll(0)  # refused: next try after 1 s
    clock.t += 0.5
    link.poll(0)
    assert tr.open_count == 1
    tr.refuse_open = False
    clock.t += 0.6
    link.poll(0)
    assert tr.open_count == 2 and link.is_open


def test_transport_urls() -> None:
    assert transport_from_url("udpin:0.0.0.0:14550").description == "udpin:0.0.0.0:14550"
    assert transport_from_url("tcp:127.0.0.1:5760").description == "tcp:127.0.0.1:5760"
    assert transport_from_url("/dev/ttyACM0,57600").description == "serial:/dev/ttyACM0@57600"
    assert transport_from_url("/dev/serial/by-id/usb-x").description.endswith("@921600")
    for bad in ["udpin:host", "carrier-pigeon:1", "tcp:host:99999", "localhost"]:
        with pytest.raises(LinkError):
            transport_from_url(bad)


class FakeTcpAutopilot(threading.Thread):
    """A TCP server that sends heartbeats to whoever connects, until stopped."""

    def __init__(self, port: int = 0) -> None:
        super().__init__(daemon=True)
        self.listener = socket.socket()
        self.listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.listener.bind(("127.0.0.1", port))
        self.listener.listen(1)
        self.listener.settimeout(0.2)
        self.port = self.listener.getsockname()[1]
        self.stop = threading.Event()

    def run(self) -> None:
        while not self.stop.is_set():
            try:
                conn, _ = self.listener.accept()
            except TimeoutError:
                continue
            with conn:
                while not self.stop.is_set():
                    try:
                        conn.sendall(hb(10))
                    except OSError:
                        break
                    time.sleep(0.05)
        self.listener.close()


def test_tcp_peer_restart_reconnects_in_process() -> None:
    server = FakeTcpAutopilot()
    server.start()
    port = server.port
    link = Link(TcpClientTransport("127.0.0.1", port), time.monotonic, reconnect_min_s=0.05, reconnect_max_s=0.2)

    def run_until(cond: object, timeout: float = 5.0) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            link.poll(0.02)
            link.housekeeping(0)
            if cond():  # type: ignore[operator]
                return True
        return False

    assert run_until(lambda: link.state is LinkState.CONNECTED)
    server.stop.set()
    server.join()
    assert run_until(lambda: link.counters["transport_failures"] >= 1)
    server2 = FakeTcpAutopilot(port)
    server2.start()
    try:
        assert run_until(lambda: link.state is LinkState.CONNECTED and link.counters["opens"] >= 2)
    finally:
        server2.stop.set()
        server2.join()
        link.close()


class RecordingService:
    """A LinkService that writes down what the link tells it."""

    def __init__(self) -> None:
        self.calls: list[tuple[str, object]] = []

    def restart(self, target: tuple[int, int], wall_s: float) -> None:
        self.calls.append(("restart", target))

    def on_message(self, msg: object, wall_s: float) -> None:
        self.calls.append(("message", msg.get_type()))  # type: ignore[attr-defined]

    def tick(self, fc_time_us: int, wall_s: float) -> None:
        self.calls.append(("tick", fc_time_us))

    def summary(self) -> dict[str, object]:
        return {"calls": len(self.calls)}


def test_link_services_side_by_side_restart_see_messages_in_order_and_tick() -> None:
    link, tr, _ = make()
    svc = RecordingService()
    link.services.append(svc)
    link.poll(0)
    tr.feed(hb() + att(1000))
    link.poll(0)
    link.housekeeping(1_000_000)
    link.on_reboot()
    assert svc.calls == [("restart", (1, 1)), ("message", "HEARTBEAT"), ("message", "ATTITUDE"), ("tick", 1_000_000),
                         ("restart", (1, 1))]
    assert link.streams in link.services


def test_timesync_is_answered_with_the_injected_clock_in_nanoseconds() -> None:
    from companion.mavlink.services import TimeSyncResponder

    link, tr, clock = make()
    link.services.append(TimeSyncResponder(link.send, clock))
    link.poll(0)
    tr.feed(hb())
    link.poll(0)
    clock.t = 1234.5
    tr.feed(bytes(mavlink.MAVLink_timesync_message(0, 42).pack(FC))
            + bytes(mavlink.MAVLink_timesync_message(7, 43).pack(FC)))  # an answer, not a request: ignored
    link.poll(0)
    replies = [m for m in sent_messages(tr) if m.get_type() == "TIMESYNC"]
    assert [(m.tc1, m.ts1) for m in replies] == [(1_234_500_000_000, 42)]


def test_stream_states_are_an_enum() -> None:
    from companion.mavlink.streams import StreamState

    link, tr, _ = make()
    link.poll(0)
    assert link.streams.streams[30].state is StreamState.UNREQUESTED
    tr.feed(hb())
    link.poll(0)
    assert link.streams.streams[30].state is StreamState.PENDING
    tr.feed(ack(mavlink.MAV_RESULT_ACCEPTED))
    link.poll(0)
    assert link.streams.streams[30].state is StreamState.ACCEPTED
    assert link.streams.summary()["ATTITUDE"]["state"] == "accepted"


def _hb_from(system: int, seq: int, autopilot: int = mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, mav_type: int = 1) -> bytes:
    codec = mavlink.MAVLink(None, srcSystem=system, srcComponent=1)
    codec.seq = seq
    return bytes(mavlink.MAVLink_heartbeat_message(mav_type, autopilot, 129, 15, 4, 3).pack(codec))


def test_an_unconfigured_fc_is_locked_after_three_consistent_heartbeats_only() -> None:
    link, tr, clock = make(fc_system_id=0)
    link.poll(0)
    tr.feed(_hb_from(4, 17) * 5)  # one captured heartbeat replayed: its sequence does not move on
    link.poll(0)
    assert link.target is None
    tr.feed(_hb_from(4, 18) + _hb_from(4, 19, mav_type=2) + _hb_from(4, 20) + _hb_from(4, 21))  # type changed
    link.poll(0)
    assert link.target is None  # 20 and 21 count as two: the change started the count over
    tr.feed(_hb_from(4, 22))
    link.poll(0)
    assert link.target == (4, 1) and link.state is LinkState.CONNECTED and link.counters["fc_locks"] == 1
    clock.t += 3.5  # silence: the lock is released with the link
    link.housekeeping(0)
    assert link.state is LinkState.DISCONNECTED and link.target is None


def test_allowed_ground_stations_reach_the_services_others_do_not() -> None:
    from companion.mavlink.services import TimeSyncResponder

    link, tr, clock = make(gcs_system_ids=(255,))
    link.services.append(TimeSyncResponder(link.send, clock))
    link.poll(0)
    tr.feed(hb())
    link.poll(0)
    gcs = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    stranger = mavlink.MAVLink(None, srcSystem=200, srcComponent=190)
    tr.feed(bytes(mavlink.MAVLink_timesync_message(0, 1).pack(gcs))
            + bytes(mavlink.MAVLink_timesync_message(0, 2).pack(stranger)))
    link.poll(0)
    replies = [m.ts1 for m in sent_messages(tr) if m.get_type() == "TIMESYNC"]
    assert replies == [1]
    assert link.counters["from_gcs"] == 1 and link.foreign_senders == {(200, 190): 1}


def test_the_udp_peer_is_locked_with_the_fc_and_unlocked_with_the_link() -> None:
    class PeerTransport(MemoryTransport):
        def __init__(self) -> None:
            super().__init__()
            self.locks: list[object] = []

        def read_datagrams(self, timeout_s: float) -> list[tuple[bytes, tuple[str, int]]]:
            return [(data, ("10.0.0.9", 14550)) for data in [self.read(timeout_s)] if data]

        def lock_peer(self, addr: tuple[str, int]) -> None:
            self.locks.append(addr)

        def unlock_peer(self) -> None:
            self.locks.append(None)

    tr, clock = PeerTransport(), FakeClock()
    link = Link(tr, clock, fc_system_id=1)
    link.poll(0)
    tr.feed(att(5) + hb())
    link.poll(0)
    assert tr.locks == [("10.0.0.9", 14550)]
    clock.t += 3.5
    link.housekeeping(0)
    assert tr.locks == [("10.0.0.9", 14550), None]

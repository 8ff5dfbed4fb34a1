"""The setpoint latency as issue 12 defines it: the input on the wire -> the setpoint on the wire. Over UDP both ends
are the kernel's stamps (sitl/run/port.py), not the simulator's wake-ups; the old end-to-end figure stays beside it
as the round trip."""

from __future__ import annotations

import dataclasses
import socket
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from sitl.run import Runner
from sitl.run.lockstep import KEEP_SENT
from sitl.run.metrics import MetricsRecorder
from sitl.run.port import UdpDaemonPort
from sitl.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[3]
HEADING_HOLD = ROOT / "sitl" / "scenarios" / "heading-hold.toml"
linux_only = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="SO_TIMESTAMPING is Linux's")


@pytest.fixture
def peer() -> Iterator[socket.socket]:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.settimeout(2.0)
    yield s
    s.close()


def _port(tmp_path: Path, peer: socket.socket) -> UdpDaemonPort:
    port = UdpDaemonPort(load_scenario(HEADING_HOLD), tmp_path, external=f"127.0.0.1:{peer.getsockname()[1]}")
    port.start()
    return port


@linux_only
def test_a_sent_datagram_carries_the_kernels_transmit_stamp(tmp_path: Path, peer: socket.socket,
                                                            monkeypatch: pytest.MonkeyPatch) -> None:
    port = _port(tmp_path, peer)
    assert port.kernel_timestamps
    try:
        for k in range(3):  # each datagram its own stamp (the error queue drained every send)
            before = time.time_ns()
            monkeypatch.setattr(time, "time_ns", lambda: 0)  # the fallback would read 0
            port.send(b"loop %d" % k)
            monkeypatch.undo()
            after = time.time_ns()
            assert port.last_tx_wall_ns is not None and before <= port.last_tx_wall_ns <= after
            assert peer.recvfrom(100)[0] == b"loop %d" % k
    finally:
        port.stop()


@linux_only
def test_a_received_datagram_is_stamped_when_it_arrived_not_when_it_was_read(tmp_path: Path,
                                                                            peer: socket.socket) -> None:
    port = _port(tmp_path, peer)
    try:
        port.send(b"hello")
        _, addr = peer.recvfrom(100)
        before = time.time_ns()
        peer.sendto(b"setpoint", addr)
        after = time.time_ns()
        time.sleep(0.05)  # the simulator is late to read it
        assert port.receive(1.0) == b"setpoint"
        assert port.last_rx_wall_ns is not None and before <= port.last_rx_wall_ns <= after
    finally:
        port.stop()


def test_without_kernel_stamps_the_times_are_taken_right_after_the_calls(tmp_path: Path, peer: socket.socket,
                                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    port = _port(tmp_path, peer)
    port.kernel_timestamps = False
    try:
        monkeypatch.setattr(time, "time_ns", lambda: 42)  # (a kernel stamp, also before the return, would not be 42)
        port.send(b"hello")
        monkeypatch.undo()
        assert port.last_tx_wall_ns == 42
        _, addr = peer.recvfrom(100)
        peer.sendto(b"setpoint", addr)
        time.sleep(0.05)
        before_read = time.time_ns()
        assert port.receive(1.0) == b"setpoint"
        assert port.last_rx_wall_ns is not None and port.last_rx_wall_ns >= before_read  # after the read
    finally:
        port.stop()


def test_the_round_trip_is_reported_beside_the_latency() -> None:
    rec = MetricsRecorder(settle_s=0.0)
    rec.engaged(0.0)
    for k in range(100):
        rec.setpoint(k * 0.04, 1.0 + 0.01 * k, roundtrip_ms=3.0 + 0.01 * k)
    rec.setpoint(4.0, None, roundtrip_ms=50.0)  # an input whose wire time is unknown: in the round trip only
    rec.sample(4.0, 0.0, 0.0, 0.0, 0.0)
    c = rec.result(scenario="s", seed=0, sim_time_s=4.0, wall_time_s=1.0, thresholds={}, extra_failures=[],
                   extra={})["control"]
    assert c["setpoint_latency_p50_ms"] == pytest.approx(1.495, abs=1e-4)
    assert c["setpoint_latency_max_ms"] == pytest.approx(1.99)
    assert c["setpoint_roundtrip_p50_ms"] == pytest.approx(3.5, abs=1e-4)
    assert c["setpoint_roundtrip_max_ms"] == 50.0


def test_in_process_the_latency_is_the_services_step_within_the_round_trip(tmp_path: Path) -> None:
    sc = load_scenario(HEADING_HOLD)
    sc = dataclasses.replace(sc, scenario=dataclasses.replace(sc.scenario, duration_s=12.0, settle_s=2.0))
    c = Runner(sc, tmp_path, in_process=True).run()["control"]
    assert c["setpoint_latency_p50_ms"] is not None and c["setpoint_roundtrip_p50_ms"] is not None
    assert 0.0 < c["setpoint_latency_p50_ms"] <= c["setpoint_roundtrip_p50_ms"]
    assert c["setpoint_latency_max_ms"] <= c["setpoint_roundtrip_max_ms"]


def _px4_ins_250hz(tmp_path: Path) -> Path:
    """heading-hold-px4 flown on the INS filter: its clock is HIGHRES_IMU at 250 Hz, five samples a loop, each with
    its own time; a setpoint echoes the sample it was computed on, mostly not the loop's last."""
    text = (ROOT / "sitl" / "scenarios" / "heading-hold-px4.toml").read_text(encoding="utf-8")
    text = text.replace("[sensors.gps]", "[sensors.imu]\nrate_hz = 250\n\n[sensors.gps]", 1)
    text = text.replace("[pass]", '[companion]\nestimator = "ins_ekf"\n\n[pass]', 1)
    path = tmp_path / "heading-hold-px4-ins.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_a_setpoint_on_an_imu_sample_within_the_loop_is_matched_to_the_loop_that_carried_it(tmp_path: Path) -> None:
    sc = load_scenario(_px4_ins_250hz(tmp_path))
    sc = dataclasses.replace(sc, scenario=dataclasses.replace(sc.scenario, duration_s=6.0, settle_s=2.0))
    r = Runner(sc, tmp_path / "out", in_process=True)
    c = r.run()["control"]
    assert r.sim.fc.stats.set_attitude_targets > 50
    assert c["setpoints_stale"] == 0  # not misses: each answers the loop just sent
    assert c["setpoint_latency_p50_ms"] is not None and c["setpoint_roundtrip_p50_ms"] is not None
    assert c["setpoint_rate_hz"] > 20.0


def test_after_a_flight_controller_reboot_a_setpoint_answering_the_new_clock_is_not_stale(tmp_path: Path) -> None:
    from pymavlink.dialects.v20 import common as mavlink

    r = Runner(load_scenario(HEADING_HOLD), tmp_path, in_process=True)
    sim = r.sim
    r.metrics.engaged(0.0)
    for _ in range(1550):  # 31 s
        sim.step()
    sim.server.reboot(30.0, "GUIDED")  # its clock counts from 0 again: time_boot_ms 1000 is now
    ms = round((sim.time_s - sim.server.boot_s) * 1000)
    r._att_sent_wall[ms] = time.monotonic()
    r._att_on_wire_ns[ms] = time.time_ns()
    r._rx_ns = r._att_on_wire_ns[ms] + 500_000
    msg = mavlink.MAVLink_set_attitude_target_message(ms, 1, 1, 0b00000111, [1.0, 0.0, 0.0, 0.0], 0, 0, 0, 0.5)
    before = sim.fc.stats.set_attitude_targets
    r._on_message(msg, None)
    assert sim.fc.stats.set_attitude_targets == before + 1
    assert r.stale_setpoints == 0
    assert list(r.metrics.latencies_ms) == [pytest.approx(0.5)]


def test_after_a_flight_controller_reboot_the_new_clocks_send_times_are_kept(tmp_path: Path) -> None:
    from pymavlink.dialects.v20 import common as mavlink

    r = Runner(load_scenario(HEADING_HOLD), tmp_path, in_process=True)
    for k in range(KEEP_SENT):  # a long flight's worth of the first boot's times
        r._remember_sent([mavlink.MAVLink_attitude_message(2000 + k * 20, 0, 0, 0, 0, 0, 0)])
    r.sim.server.reboot(30.0, "CRUISE")
    assert r._remember_sent([mavlink.MAVLink_attitude_message(1000, 0, 0, 0, 0, 0, 0)]) == [1000]
    assert 1000 in r._att_sent_wall  # not pruned as the "oldest"
    assert len(r._att_sent_wall) == 1  # the old boot's times are not the new one's


@linux_only
def test_a_datagram_that_never_left_has_no_wire_time_and_the_next_one_its_own_stamp(tmp_path: Path,
                                                                                    peer: socket.socket) -> None:
    port = _port(tmp_path, peer)
    try:
        port.send(b"first")
        assert peer.recvfrom(100)[0] == b"first"
        port.send(b"x" * 70_000)  # EMSGSIZE: sendto fails, nothing is on the wire
        assert port.last_tx_wall_ns is None
        before = time.time_ns()
        port.send(b"second")
        assert port.last_tx_wall_ns is not None and before <= port.last_tx_wall_ns <= time.time_ns()
        assert peer.recvfrom(100)[0] == b"second"
    finally:
        port.stop()


@linux_only
def test_a_missing_kernel_stamp_is_not_replaced_by_the_time_after_sendto(tmp_path: Path, peer: socket.socket,
                                                                          monkeypatch: pytest.MonkeyPatch) -> None:
    port = _port(tmp_path, peer)
    try:
        port.send(b"stamped")  # the kernel stamps this path
        assert port.last_tx_wall_ns is not None
        monkeypatch.setattr(port, "_tx_stamps", lambda: {})  # this datagram's stamp has not come back
        port.send(b"not stamped")
        assert port.last_tx_wall_ns is None  # unknown; not a user-space time that may follow the answer
    finally:
        port.stop()


@linux_only
def test_a_transmit_stamp_left_on_the_error_queue_is_drained_by_a_wait_and_kept(tmp_path: Path,
                                                                               peer: socket.socket) -> None:
    import select

    port = _port(tmp_path, peer)
    try:
        port.send(b"one")
        port.sock.sendto(b"two", port.addr)  # its stamp comes back after send's drain (a slow device: later)
        port._sent += 1
        assert select.select([port.sock], [], [], 0.0)[0]  # readable without data: a blocking read would spin
        assert port.receive(0.05) is None
        assert not select.select([port.sock], [], [], 0.0)[0]  # drained
        assert 1 in port._late  # datagram 1's stamp kept for the next send
    finally:
        port.stop()


@pytest.mark.parametrize("direct", [False, True])
def test_in_process_the_end_is_the_services_step_not_when_the_simulator_collects_it(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, direct: bool) -> None:
    r = Runner(load_scenario(HEADING_HOLD), tmp_path, in_process=not direct, direct=direct)
    now = [1_000]
    monkeypatch.setattr(time, "time_ns", lambda: now[0])
    r.port.start()
    try:
        r._send([r.sim.server.message("HEARTBEAT", 0.0)])  # the daemon answers within the hand-over
        assert r._sent_ns == 1_000
        now[0] = 21_000_000  # the simulator busy elsewhere before it collects (a ground station's real-time pacing)
        r._receive(0.0)
        assert r.daemon_heard
        assert r._rx_ns == 1_000
    finally:
        monkeypatch.undo()
        r.port.stop()

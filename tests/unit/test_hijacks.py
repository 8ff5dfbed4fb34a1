"""Each way the issue found to steer the daemon from the link, tried against the real daemon in-process.

Every test is named for its attack, and its docstring says which assertion the code before the fix failed (the old
link re-targeted on any autopilot heartbeat and restarted its services for it, the old decoder took one earlier
timestamp for a reboot, the old engagement forgot the pilot's leaving on reset, udpin answered the newest sender,
nothing was signed and unsigned frames were taken).
"""

from __future__ import annotations

import itertools
import socket
import time
from pathlib import Path

import pytest
from _flight import CRUISE, GUIDED, Flight, Sender, config
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from companion.config import CompanionConfig, LinkConfig, PathsConfig, SigningSection
from companion.mavlink.link import Link, LinkState
from companion.mavlink.signing import generate_key
from companion.mavlink.transport import UdpInTransport
from companion.service import CompanionService


def controlling_flight(**link: object) -> Flight:
    f = Flight(config(**link))
    f.fly(4.0)  # locked at the third heartbeat (t = 2 s), its status fresh from the fourth
    assert f.service.core.state.value == "controlling", f.service.summary()["engage_events"]
    return f


def test_heartbeat_from_another_system_does_not_retarget_the_link() -> None:
    """Before: the link took (2, 1) as its target on its first heartbeat, so setpoints and stream requests went to
    system 2 (``link.target == (2, 1)`` and setpoints addressed to 2)."""
    f = controlling_flight()
    requests_before = len(f.stream_requests())
    intruder = Sender(2, 1)
    for _ in range(10):  # ten heartbeats, more than the lock needs: still not the flight controller
        f.step(intruder.heartbeat(GUIDED))
    f.fly(1.0)
    assert f.service.link.target == (1, 1)
    sps = f.setpoints()
    assert sps and {m.target_system for m in sps} == {1}
    assert len(f.stream_requests()) == requests_before
    assert f.service.link.foreign_senders[(2, 1)] == 10


def test_heartbeat_flood_from_many_ids_causes_no_stream_requests() -> None:
    """Before: each new id restarted the services (8 stream requests each): 254 ids cost 2032 requests."""
    f = controlling_flight()
    requests_before = len(f.stream_requests())
    flood = b"".join(Sender(sysid, comp).heartbeat(GUIDED) for sysid in range(2, 256) for comp in (1, 2, 3, 4))
    f.step(flood)
    f.fly(3.0)
    assert len(f.stream_requests()) == requests_before
    assert f.service.link.target == (1, 1)
    link = f.service.link
    assert len(link.foreign_senders) == 64  # the map is bounded; the rest is one counter
    assert sum(link.foreign_senders.values()) + link.counters["foreign_other"] == 254 * 4


def test_heartbeat_flood_before_the_lock_causes_no_lock_and_no_requests() -> None:
    """Before: the first heartbeat of the flood became the flight controller and got the stream requests."""
    f = Flight(config())
    f.step(b"".join(Sender(sysid, 1).heartbeat() for sysid in range(2, 256)), fc=False)
    assert f.service.link.target is None and f.stream_requests() == []
    f.fly(3.0)  # the real flight controller's heartbeats at 1 Hz: locked at the third
    assert f.service.link.target == (1, 1)
    assert {int(m.target_system) for m in f.stream_requests()} == {1}


def test_first_autopilot_heartbeat_is_not_taken_for_good() -> None:
    """Before: whichever autopilot spoke first was the flight controller for good (the decoder kept 7 and dropped
    the real one's messages: no FcStatus, no setpoints). Now a configured id is the only one, and without one a
    stray heartbeat does not lock (N consistent heartbeats do), and a lock ends with the link."""
    f = Flight(config(fc_system_id=1))
    f.step(Sender(7, 1).heartbeat(GUIDED), fc=False)
    f.fly(3.0)
    assert f.service.link.target == (1, 1) and f.service.core.state.value == "controlling"
    assert f.service.decoder.fc_system_id == 1
    f2 = Flight(config())
    stray = Sender(7, 1)
    f2.step(stray.heartbeat(GUIDED), fc=False)
    f2.step(stray.heartbeat(GUIDED), fc=False)  # two < 3: no lock
    f2.fly(3.0)
    assert f2.service.link.target == (1, 1)
    # the lock is released only when the link is lost; then the next flight controller is locked afresh
    f2.clock.t += 3.5
    f2.step(fc=False)
    assert f2.service.link.state is LinkState.DISCONNECTED and f2.service.link.target is None
    f2.fly(3.0)
    assert f2.service.link.target == (1, 1)


def test_forged_earlier_boot_time_is_not_taken_for_a_reboot() -> None:
    """Before: one ATTITUDE claiming boot time 1 s reset the core, re-requested every stream and counted a reboot
    (``fc_reboots == 1``, 8 more stream requests)."""
    f = controlling_flight()
    requests_before = len(f.stream_requests())
    forged = f.fc.attitude(1000)  # the flight controller's own ids and sequence: a replayed or forged frame
    f.step(forged)
    f.fly(1.0)
    s = f.service.summary()
    assert s["fc_reboots"] == 0 and s["link_counters"].get("fc_reboots", 0) == 0
    assert s["reboot_claims_rejected"] == 1
    assert s["rejected"]["ATTITUDE: clock went back, reboot not confirmed"] == 1
    assert len(f.stream_requests()) == requests_before
    assert f.service.core.state.value == "controlling"


def test_pilot_leaving_guided_survives_a_reboot_no_guided_request_after() -> None:
    """Before: a reboot (real or forged) reset the engagement, which forgot that the pilot had left GUIDED, so the
    daemon asked for GUIDED again (one more SET_MODE) and took control back."""
    f = controlling_flight()
    f.mode = CRUISE  # the pilot takes over
    f.fly(2.0)
    asked_before = len(f.mode_requests())
    f.fc_ms = 1000  # the flight controller reboots: its clock restarts, heartbeats go on (in CRUISE)
    f.fly(3.0)
    s = f.service.summary()
    assert s["fc_reboots"] == 1
    assert f.service.core.engage.pilot_left
    assert len(f.mode_requests()) == asked_before
    n = len(f.setpoints())
    f.fly(2.0)
    assert len(f.setpoints()) == n


def _udp_fc(sock: socket.socket, fc: Sender, daemon: tuple[str, int], ms: int) -> None:
    sock.sendto(fc.heartbeat(GUIDED) + fc.attitude(ms) + fc.gps(ms) + fc.vfr_hud(), daemon)


def test_stray_udp_datagram_does_not_divert_setpoints_or_timesync_answers() -> None:
    """Before: udpin wrote to whoever sent the newest datagram, so one datagram from another port made the
    stranger receive the setpoints and the TIMESYNC answers (``stranger got 0 bytes`` failed)."""
    transport = UdpInTransport("127.0.0.1", 0)
    clock_t = [1000.0]
    service = CompanionService(config(), transport, lambda: clock_t[0])
    service.step(0.0)
    daemon = transport.local_address
    fc_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    stranger = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    for s in (fc_sock, stranger):
        s.bind(("127.0.0.1", 0))
        s.setblocking(False)
    fc = Sender(1, 1)
    try:
        for k in range(150):
            ms = 5000 + 40 * k
            fc_sock.sendto(fc.attitude(ms) + fc.gps(ms) + fc.vfr_hud()
                           + (fc.heartbeat(GUIDED) if k % 25 == 0 or k < 3 else b""), daemon)
            if k == 100:  # a stray datagram: a TIMESYNC request and a heartbeat claiming to be the FC
                stranger.sendto(Sender(1, 1).timesync(77) + Sender(1, 1).heartbeat(GUIDED), daemon)
            time.sleep(0.001)
            service.step(0.01)
            clock_t[0] += 0.04
        assert service.link.target == (1, 1)
        assert transport.locked_peer == fc_sock.getsockname()
        assert transport.foreign_datagrams >= 1
        got = b""
        while True:
            try:
                got += stranger.recv(65535)
            except BlockingIOError:
                break
        assert got == b"", "the stranger must hear nothing"
        assert service.stats.setpoints_sent > 0
    finally:
        service.link.close()
        fc_sock.close()
        stranger.close()


def test_unsigned_and_badly_signed_frames_are_dropped_and_ours_are_signed(tmp_path: Path) -> None:
    """Before: signed frames with unknown keys and unsigned frames were accepted and nothing we sent was signed
    (the FC's unsigned stream engaged the daemon; ``incompat_flags & 1`` was 0 on our frames)."""
    generate_key(tmp_path / "signing.key")
    cfg = CompanionConfig(link=LinkConfig(fc_system_id=1),
                          signing=SigningSection(key_file="signing.key", link_id=3),
                          paths=PathsConfig(state_dir=str(tmp_path)))
    f = Flight(cfg)
    f.fly(3.0)  # the FC does not sign: all of it is dropped
    s = f.service.summary()
    assert s["link_counters"]["unsigned_frames"] > 70
    assert f.service.link.target is None and s["setpoints_sent"] == 0
    # a flight controller with the right key gets in; one with another key does not
    from companion.mavlink.signing import load_key
    key = load_key(tmp_path / "signing.key")
    f.fc.codec.signing.secret_key = key
    f.fc.codec.signing.link_id = 0
    signing = f.service.link.signing
    assert signing is not None
    f.fc.codec.signing.timestamp = signing.timestamp
    f.fc.codec.signing.sign_outgoing = True
    f.fly(4.0)
    assert f.service.link.target == (1, 1) and f.service.core.state.value == "controlling"
    wrong = Sender(1, 1)
    wrong.codec.signing.secret_key = bytes(range(32))
    wrong.codec.signing.sign_outgoing = True
    wrong.codec.signing.timestamp = f.fc.codec.signing.timestamp + 100
    before = f.service.link.counters["bad_signatures"]
    f.step(wrong.attitude(1000) + wrong.heartbeat(CRUISE))
    assert f.service.link.counters["bad_signatures"] == before + 2
    f.keep_raw = True
    f.fly(1.2)
    assert len(f.raw_sent) >= 30  # setpoints and a heartbeat
    assert all(frame[0] == 0xFD and frame[2] & 0x01 for frame in f.raw_sent)  # MAVLink 2, signed
    assert (tmp_path / "signing.timestamp").exists()
    f.service.link.close()
    assert int((tmp_path / "signing.timestamp").read_text()) >= signing.timestamp


def test_link_alone_ignores_a_second_autopilot_after_the_lock() -> None:
    """Before: ``Link.observe`` set ``target`` to every new autopilot's ids and restarted the services."""
    clock = [100.0]
    from companion.mavlink.transport import MemoryTransport
    tr = MemoryTransport()
    link = Link(tr, lambda: clock[0], stream_rates_hz={"attitude": 25.0})
    link.poll(0)
    fc, other = Sender(1, 1), Sender(9, 1)
    tr.feed(fc.heartbeat() + fc.heartbeat() + fc.heartbeat())
    link.poll(0)
    assert link.target == (1, 1) and link.counters["fc_locks"] == 1
    tr.feed(other.heartbeat() * 1 + other.heartbeat() + other.heartbeat() + other.heartbeat())
    link.poll(0)
    assert link.target == (1, 1) and link.counters["fc_locks"] == 1
    assert link.streams.streams[mavlink.MAVLINK_MSG_ID_ATTITUDE].requests == 1


def test_one_mb_burst_of_false_starts_does_not_stop_the_loop_or_its_heartbeats(
        capsys: pytest.CaptureFixture[str]) -> None:
    """Before: a 1 MB burst of repeated false starts stopped the loop for about 9 s (no heartbeats, no setpoints);
    then, with a linear framer but no bound per step, the whole burst was framed in one step (about 0.3 s).

    The loop here runs as ``run()`` does, back to back, on a clock that follows real time; the flight controller's
    batches arrive every 40 ms behind the burst. Each step feeds the framer at most INPUT_BYTES_PER_POLL bytes and
    takes less than one setpoint period; our heartbeats keep their 1 Hz; the link is never lost and the setpoints
    resume once the burst is through."""
    from companion.mavlink.link import INPUT_BYTES_PER_POLL

    f = controlling_flight()
    t0 = time.perf_counter()
    clock = f.clock  # the injected clock, from now on following real time
    base = clock.t
    hb_times, step_s, fed_per_step = [], [], []
    setpoints_before = f.service.stats.setpoints_sent
    f.tr.feed(b"\xfe" * (1 << 20))  # the worst pattern for the framer (test_framing's adversarial set)
    next_batch = 0.0
    framer = f.service.link._framer
    while (now := time.perf_counter() - t0) < 3.0:
        clock.t = base + now
        if now >= next_batch:
            f.tr.feed(f.fc_batch())
            f.k += 1
            f.fc_ms += 40
            next_batch += 0.04
        fed = framer.bytes_fed
        a = time.perf_counter()
        f.service.step(0.0)
        step_s.append(time.perf_counter() - a)
        fed_per_step.append(framer.bytes_fed - fed)
        for data in f.tr.sent:
            for m in mavlink.MAVLink(None).parse_buffer(data) or []:
                if m.get_type() == "HEARTBEAT":
                    hb_times.append(clock.t)
        f.tr.sent.clear()
    with capsys.disabled():
        drained = next(i for i, n in enumerate(fed_per_step) if i > 0 and n < INPUT_BYTES_PER_POLL // 2)
        print(f"\nburst: 1 MiB of 0xFE in {drained} steps of at most {max(fed_per_step)} bytes; longest step "
              f"{max(step_s) * 1000:.2f} ms (setpoint period 40 ms); heartbeat gaps max "
              f"{max(b - a for a, b in itertools.pairwise(hb_times)):.3f} s")
    assert framer.bytes_fed > 1 << 20, "the burst went through"
    assert max(fed_per_step) <= INPUT_BYTES_PER_POLL
    # The time a step takes is bounded by the bytes it frames (at most INPUT_BYTES_PER_POLL, asserted above) times
    # the framer's worst cost per byte (linear, tests/unit/test_framing.py; measured by scripts/bench_framer.py):
    # asserted as work, not as wall time, which depends on the machine's load. The time is printed above.
    setpoint_period_s = 1.0 / f.service.config.control.setpoint_rate_hz
    gaps = [b - a for a, b in itertools.pairwise(hb_times)]
    assert len(hb_times) >= 2 and max(gaps) <= 1.0 + setpoint_period_s, gaps
    assert f.service.link.state is not LinkState.DISCONNECTED
    assert f.service.stats.setpoints_sent > setpoints_before + 25  # over a second's worth after the burst


def test_a_reboot_during_a_silence_is_not_the_pilot_leaving() -> None:
    """Not an attack, the rule's other side: a flight controller that rebooted while we did not hear it comes back
    in its boot mode (CRUISE); that must not count as the pilot leaving GUIDED (the daemon asks once more), while the
    pilot's leaving on a live link is final, across a silence too."""
    f = controlling_flight()
    asked = len(f.mode_requests())
    f.fly(4.0, fc=False)  # killed and restarted: silent, link lost
    f.mode, f.fc_ms, f.k = CRUISE, 300, 0  # back in its boot mode, on a new clock
    f.fly(6.0)  # locked at its 3rd heartbeat, the reboot believed at the 4th, its status taken from the 5th
    assert f.service.summary()["fc_reboots"] == 1 and not f.service.core.engage.pilot_left
    assert len(f.mode_requests()) == asked + 1
    g = controlling_flight()
    g.mode = CRUISE  # the pilot leaves on a live link
    g.fly(2.0)
    g.fly(4.0, fc=False)
    g.fly(4.0)  # back after the silence, same clock going on, still in CRUISE
    assert g.service.core.engage.pilot_left and g.service.summary()["fc_reboots"] == 0
    assert g.mode_requests() == []  # the same flight as f but for who left GUIDED: f asked once more

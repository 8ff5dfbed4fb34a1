"""Each [[faults]] kind acts, and ends, at its stated time in the stream the daemon receives: the bytes out of the
fault seam are decoded with pymavlink's parser, as the daemon's link would."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from companion.errors import ConfigError
from sitl.faults import KINDS, split_frames
from sitl.run import LOOP_HZ, Simulation
from sitl.scenario import parse_scenario

FAST = {"GPS_RAW_INT": 10.0, "RAW_IMU": 25.0, "AIRSPEED": 10.0, "SCALED_PRESSURE": 10.0, "ATTITUDE": 25.0,
        "HEARTBEAT": 5.0}


def simulation(*faults: dict[str, Any], mode: str = "CRUISE", **extra: Any) -> Simulation:
    data: dict[str, Any] = {"scenario": {"name": "t", "seed": 3}, "start": {"mode": mode}, "faults": list(faults),
                            "sensors": {"gps": {"rate_hz": 10.0}}, **extra}
    sim = Simulation(parse_scenario(data, Path("t.toml"), frozenset()))
    sim.server.intervals_hz.update(FAST)
    return sim


@dataclass
class Received:
    """What the daemon got, message by message, with the loop's time and the fault-free sensor values then."""

    msgs: list[tuple[float, Any]] = field(default_factory=list)
    sent: list[tuple[float, str]] = field(default_factory=list)
    clean: dict[float, Any] = field(default_factory=dict)

    def of(self, kind: str, lo: float = 0.0, hi: float = math.inf) -> list[tuple[float, Any]]:
        return [(t, m) for t, m in self.msgs if m.get_type() == kind and lo <= t < hi]


def fly(sim: Simulation, seconds: float, before: Any = None) -> Received:
    parser = mavlink.MAVLink(None)
    parser.robust_parsing = True
    out = Received()
    for _ in range(round(seconds * LOOP_HZ)):
        if before is not None:
            before(sim)
        msgs = sim.step()
        t = sim.time_s
        out.clean[t] = sim.sensors.readings()
        out.sent += [(t, m.get_type()) for m in msgs]
        data = sim.faults.on_downlink(b"".join(sim.server.pack(m) for m in msgs))
        for m in parser.parse_buffer(data) or []:
            if m.get_type() != "BAD_DATA":
                out.msgs.append((t, m))
    return out


def test_gps_dropout_reports_no_fix_from_its_start_to_its_end() -> None:
    rx = fly(simulation({"kind": "gps_dropout", "at_s": 2.0, "duration_s": 1.5}), 5.0)
    fixes = [(t, m.fix_type) for t, m in rx.of("GPS_RAW_INT")]
    assert {f for t, f in fixes if t < 2.0} == {3}
    assert {f for t, f in fixes if 2.0 <= t < 3.5} == {1}
    assert {f for t, f in fixes if t >= 3.5} == {3}
    assert sum(1 for t, _ in fixes if 2.0 <= t < 3.5) == 15  # 10 Hz still reported: no fix, not silence


def _north_offset_m(rx: Received, lo: float, hi: float) -> list[float]:
    out = []
    for t, m in rx.of("GPS_RAW_INT", lo, hi):
        g = rx.clean[t].gps
        out.append(math.radians(m.lat / 1e7 - g.lat_deg) * 6_371_000.0)
    return out


def test_gps_jump_displaces_every_fix_by_jump_m_while_active() -> None:
    rx = fly(simulation({"kind": "gps_jump", "at_s": 2.0, "duration_s": 2.0, "jump_m": 30.0}), 6.0)
    during = _north_offset_m(rx, 2.0, 4.0)
    assert len(during) == 20 and max(abs(d - 30.0) for d in during) < 0.02  # 1e-7 deg quantisation
    assert max(abs(d) for d in _north_offset_m(rx, 0.0, 2.0) + _north_offset_m(rx, 4.0, 6.0)) < 0.02


def test_gps_degraded_adds_its_sigma_and_reports_it() -> None:
    rx = fly(simulation({"kind": "gps_degraded", "at_s": 1.0, "duration_s": 30.0, "h_sigma_m": 5.0}), 32.0)
    during = np.array(_north_offset_m(rx, 1.0, 31.0))
    assert len(during) == 300
    assert float(np.std(during)) == pytest.approx(5.0, rel=0.15)
    accs = {m.h_acc for _, m in rx.of("GPS_RAW_INT", 1.0, 31.0)}
    assert accs == {int(math.hypot(rx.clean[1.0].gps.h_acc_m, 5.0) * 1000)}
    assert {m.satellites_visible for _, m in rx.of("GPS_RAW_INT", 1.0, 31.0)} == {6}
    assert {m.h_acc for _, m in rx.of("GPS_RAW_INT", 31.0)} == {500}
    assert max(abs(d) for d in _north_offset_m(rx, 31.0, 32.0)) < 0.02


def test_imu_bias_step_moves_the_raw_imu_by_its_size() -> None:
    rx = fly(simulation({"kind": "imu_bias_step", "at_s": 1.0, "duration_s": 1.0, "gyro_radps": 0.05,
                         "accel_mps2": 0.5}), 3.0)

    def gyro_offsets(lo: float, hi: float) -> list[float]:
        return [m.xgyro / 1000.0 - rx.clean[t].imu.gyro_frd_radps[0] for t, m in rx.of("RAW_IMU", lo, hi)]

    def accel_offsets(lo: float, hi: float) -> list[float]:
        return [m.zacc * 9.80665 / 1000.0 - rx.clean[t].imu.accel_frd_mps2[2] for t, m in rx.of("RAW_IMU", lo, hi)]

    assert max(abs(d - 0.05) for d in gyro_offsets(1.0, 2.0)) < 0.0006
    assert max(abs(d - 0.5) for d in accel_offsets(1.0, 2.0)) < 0.006
    assert max(abs(d) for d in gyro_offsets(0.0, 1.0) + gyro_offsets(2.0, 3.0)) < 0.0006


def test_pitot_blocked_freezes_the_airspeed_while_active() -> None:
    rx = fly(simulation({"kind": "pitot_blocked", "at_s": 1.0, "duration_s": 2.0}), 4.0)
    during = {m.airspeed for _, m in rx.of("AIRSPEED", 1.0, 3.0)}
    assert len(during) == 1
    assert len({m.airspeed for _, m in rx.of("AIRSPEED", 0.0, 1.0)}) >= 8  # noisy before
    assert len({m.airspeed for _, m in rx.of("AIRSPEED", 3.0)}) >= 8  # and after


def test_baro_step_shifts_the_pressure_altitude_by_step_m() -> None:
    rx = fly(simulation({"kind": "baro_step", "at_s": 1.0, "duration_s": 1.0, "step_m": 10.0}), 3.0)

    def steps(lo: float, hi: float) -> list[float]:
        out = []
        for t, m in rx.of("SCALED_PRESSURE", lo, hi):
            r = rx.clean[t]
            out.append(-287.053 * r.baro_temp_k / 9.80665 * math.log(m.press_abs * 100.0 / r.baro_pa))
        return out

    assert max(abs(s - 10.0) for s in steps(1.0, 2.0)) < 0.05
    assert max(abs(s) for s in steps(0.0, 1.0) + steps(2.0, 3.0)) < 0.05


def test_link_loss_down_silences_the_downlink_only_while_active() -> None:
    sim = simulation({"kind": "link_loss", "at_s": 1.0, "duration_s": 1.0, "direction": "down"})
    rx = fly(sim, 3.0)
    assert not [m for t, m in rx.msgs if 1.0 <= t < 2.0]
    assert len([m for t, m in rx.msgs if t < 1.0]) > 50 and len([m for t, m in rx.msgs if t >= 2.0]) > 50
    hb = mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3).pack(mavlink.MAVLink(None, 255, 190))
    assert sim.faults.on_uplink(hb) == hb  # the uplink still passes


def test_link_loss_up_drops_what_the_companion_sends() -> None:
    sim = simulation({"kind": "link_loss", "at_s": 1.0, "duration_s": 1.0, "direction": "up"}, mode="GUIDED")
    q = (1.0, 0.0, 0.0, 0.0)
    sat = mavlink.MAVLink_set_attitude_target_message(0, 1, 1, 7, q, 0, 0, 0, 0.5).pack(mavlink.MAVLink(None))
    heard: list[float] = []

    def companion(s: Simulation) -> None:
        before = s.fc.stats.set_attitude_targets
        for m in s.server.parse(s.faults.on_uplink(sat)):
            s.server.handle(m, s.time_s)
        if s.fc.stats.set_attitude_targets > before:
            heard.append(s.time_s)

    rx = fly(sim, 3.0, before=companion)
    assert heard and not [t for t in heard if 1.0 <= t < 2.0]
    assert len([t for t in heard if t < 1.0]) == 50 and len([t for t in heard if t >= 2.0]) == 50
    assert len([m for t, m in rx.msgs if 1.0 <= t < 2.0]) > 50  # the downlink still flows


def _counts(rx: Received, lo: float, hi: float) -> tuple[int, int]:
    return len([1 for t, _ in rx.sent if lo <= t < hi]), len([1 for t, _ in rx.msgs if lo <= t < hi])


@pytest.mark.parametrize("kind", ["packet_loss", "packet_corruption"])
def test_packet_loss_and_corruption_drop_frames_at_their_rate(kind: str) -> None:
    rx = fly(simulation({"kind": kind, "at_s": 2.0, "duration_s": 20.0, "rate": 0.3}), 24.0)
    sent, got = _counts(rx, 2.0, 22.0)
    assert sent > 1500
    assert 1.0 - got / sent == pytest.approx(0.3, abs=0.03)
    assert _counts(rx, 0.0, 2.0)[0] == _counts(rx, 0.0, 2.0)[1]
    assert _counts(rx, 22.0, 24.0)[0] == _counts(rx, 22.0, 24.0)[1]


def test_packet_duplication_repeats_frames_at_its_rate() -> None:
    rx = fly(simulation({"kind": "packet_duplication", "at_s": 1.0, "duration_s": 10.0, "rate": 0.2}), 12.0)
    sent, got = _counts(rx, 1.0, 11.0)
    assert got / sent - 1.0 == pytest.approx(0.2, abs=0.03)
    assert _counts(rx, 11.0, 12.0)[0] == _counts(rx, 11.0, 12.0)[1]


def test_packet_reordering_swaps_neighbours_at_its_rate() -> None:
    rx = fly(simulation({"kind": "packet_reordering", "at_s": 1.0, "duration_s": 10.0, "rate": 0.2}), 12.0)
    sent = [k for t, k in rx.sent if 1.0 <= t < 11.0]
    got = [m.get_type() for t, m in rx.msgs if 1.0 <= t < 11.0]
    assert sorted(sent) == sorted(got)  # nothing lost
    assert sum(1 for a, b in zip(sent, got, strict=True) if a != b) > 100
    assert [k for t, k in rx.sent if t >= 11.0] == [m.get_type() for t, m in rx.msgs if t >= 11.0]
    assert [k for t, k in rx.sent if t < 1.0] == [m.get_type() for t, m in rx.msgs if t < 1.0]


def test_packet_reordering_rate_in_one_long_chunk() -> None:
    sim = simulation({"kind": "packet_reordering", "at_s": 0.0, "rate": 0.2})
    codec = mavlink.MAVLink(None)
    data = b"".join(mavlink.MAVLink_timesync_message(0, k).pack(codec) for k in range(3000))
    parser = mavlink.MAVLink(None)
    got = [m.ts1 for m in parser.parse_buffer(sim.faults.on_downlink(data)) or []]
    swaps, i = 0, 0
    while i < len(got):
        if got[i] != i:
            assert got[i] == i + 1 and got[i + 1] == i  # neighbours swapped, nothing else
            swaps += 1
            i += 2
        else:
            i += 1
    # each frame starts a swap with probability rate unless it was just swapped: rate / (1 + rate) of the frames
    assert swaps / 3000 == pytest.approx(0.2 / 1.2, rel=0.1)


def test_fc_reboot_silences_then_restarts_clock_streams_and_mode() -> None:
    sim = simulation({"kind": "fc_reboot", "at_s": 2.0, "duration_s": 1.0})
    guided = mavlink.MAVLink_set_mode_message(1, 1, 15)
    sim.server.handle(guided, 0.0)
    assert sim.fc.mode == "GUIDED"
    rx = fly(sim, 6.0)
    assert not [m for t, m in rx.msgs if 2.0 <= t < 3.0]
    att = rx.of("ATTITUDE")
    before, after = [(t, m) for t, m in att if t < 2.0], [(t, m) for t, m in att if t >= 3.0]
    assert abs(before[-1][1].time_boot_ms - before[-1][0] * 1000) < 1
    assert abs(after[0][1].time_boot_ms - (after[0][0] - 3.0) * 1000) < 1  # the clock from 0 at the boot
    assert len(before) == 50 and len(after) == 4  # 25 Hz asked; then the default 1 Hz
    before_modes = {m.custom_mode for _, m in rx.of("HEARTBEAT", 0.0, 2.0)}
    assert (before_modes, {m.custom_mode for _, m in rx.of("HEARTBEAT", 3.0)}) == ({15}, {7})  # GUIDED; CRUISE
    assert sim.faults.counts.reboots == 1


def test_wind_change_acts_on_the_ground_speed_while_active() -> None:
    sim = simulation({"kind": "wind_change", "at_s": 5.0, "duration_s": 20.0, "north_mps": 6.0})
    winds: dict[float, tuple[float, float, float]] = {}
    rx = fly(sim, 35.0, before=lambda s: winds.__setitem__(s.time_s, s.truth.wind_ned_mps))

    def ground_minus_air(lo: float, hi: float) -> float:
        gs = [m.vel / 100.0 for _, m in rx.of("GPS_RAW_INT", lo, hi)]
        air = [rx.clean[t].airspeed_cas_mps for t, _ in rx.of("GPS_RAW_INT", lo, hi)]
        return float(np.mean(gs) - np.mean(air))

    assert winds[4.98] == (0.0, 0.0, 0.0) and winds[5.02] == (6.0, 0.0, 0.0) and winds[25.02] == (0.0, 0.0, 0.0)
    base = ground_minus_air(1.0, 5.0)
    assert ground_minus_air(10.0, 25.0) - base == pytest.approx(6.0, abs=0.6)  # a tailwind on a north heading
    assert ground_minus_air(30.0, 35.0) - base == pytest.approx(0.0, abs=0.6)


def test_faults_are_seeded() -> None:
    def got() -> list[str]:
        rx = fly(simulation({"kind": "packet_loss", "at_s": 0.0, "rate": 0.5}), 2.0)
        return [m.get_type() for _, m in rx.msgs]

    assert got() == got()


def test_every_kind_has_a_test_here() -> None:
    text = Path(__file__).read_text(encoding="utf-8")
    assert [k for k in KINDS if f'"{k}"' not in text] == []


@pytest.mark.parametrize("entry, message", [
    ({"kind": "gps_wobble", "at_s": 1.0}, "unknown fault kind"),
    ({"at_s": 1.0}, "unknown fault kind"),
    ({"kind": "gps_jump", "at_s": 1.0, "jump": 3.0}, "unknown key faults[0] (gps_jump).jump"),
    ({"kind": "gps_jump"}, "at_s (when it starts) is required"),
    ({"kind": "packet_loss", "at_s": 1.0, "rate": 1.5}, "rate"),
    ({"kind": "link_loss", "at_s": 1.0, "direction": "sideways"}, "direction"),
    ({"kind": "fc_reboot", "at_s": 1.0, "boot_mode": "POSCTL"}, "not a arduplane mode"),
])
def test_bad_faults_are_refused_by_name(entry: dict[str, Any], message: str) -> None:
    with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace(")", r"\)").replace("[", r"\[")
                       .replace("]", r"\]")):
        parse_scenario({"scenario": {"name": "t"}, "faults": [entry]}, Path("t.toml"), frozenset())


def test_split_frames_cuts_v1_v2_and_signed_frames() -> None:
    v2 = mavlink.MAVLink(None)
    a = mavlink.MAVLink_heartbeat_message(1, 3, 0, 0, 4, 3).pack(v2)
    b = mavlink.MAVLink_timesync_message(0, 5).pack(v2)
    signed = bytearray(a)
    signed[2] |= 0x01
    signed += bytes(13)
    assert split_frames(a + b + bytes(signed) + b"\x00\x01") == [a, b, bytes(signed), b"\x00\x01"]

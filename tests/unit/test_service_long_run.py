"""The daemon in-process for a long simulated flight: it never dies of input, its containers stop growing, and all it
does with time goes through the injected clock.

40 simulated minutes at 25 Hz of synthetic ArduPlane MAVLink (pymavlink) through a MemoryTransport, on a simulated
clock: mode changes every 10 s, a silence longer than the loss timeout every 45 s, bad messages, TIMESYNC
requests, a flight-controller reboot half-way, and a sink that fails now and then.
"""

from __future__ import annotations

import logging
import math
import time

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from companion.config import CompanionConfig, HoldConfig, LinkConfig
from companion.mavlink.link import STATE_HISTORY
from companion.mavlink.transport import MemoryTransport
from companion.service import ENGAGE_HISTORY, FAULT_LOG_PERIOD_S, MAX_FAULT_TYPES, CompanionService
from companion.types import Sample, StepResult

FC = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
LAT_E7, LON_E7 = -353600000, 1491600000
SIM_S = 40 * 60
BATCH_S = 0.2  # one service step per 0.2 s of simulated time: 5 ATTITUDE, 1 GPS, 2 VFR_HUD


class SimClock:
    def __init__(self) -> None:
        self.t = 1000.0

    def __call__(self) -> float:
        return self.t


class FlakySink:
    """Records, but raises on every 100th record: a failing recorder must not stop the loop."""

    def __init__(self) -> None:
        self.records = 0
        self.closed = False

    def record(self, sample: Sample, result: StepResult) -> None:
        self.records += 1
        if self.records % 100 == 0:
            raise OSError("disk full")

    def close(self) -> None:
        self.closed = True


def sizes(service: CompanionService) -> dict[str, int]:
    return {
        "engage_events": len(service.stats.engage_events),
        "state_changes": len(service.link.state_changes),
        "rejected": len(service.decoder.rejected),
        "decoded": len(service.decoder.decoded),
        "link_counters": len(service.link.counters),
        "faults": len(service.stats.faults),
        "fault_log_times": len(service._fault_logged_s),
        "streams": len(service.link.streams.streams),
        "services": len(service.link.services),
    }


def pack(msg: object) -> bytes:
    return bytes(msg.pack(FC))  # type: ignore[attr-defined]


def test_forty_simulated_minutes_in_process(caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level(logging.INFO)
    clock, tr, sink = SimClock(), MemoryTransport(), FlakySink()
    # the flight controller's id configured: locked on its first heartbeat after each silence
    cfg = CompanionConfig(hold=HoldConfig(heading_rad=math.radians(90.0), alt_msl_m=110.0),
                          link=LinkConfig(fc_system_id=1))
    service = CompanionService(cfg, tr, clock, sink=sink)
    timesync_asked, timesync_answers, snapshots = 0, [], {}
    boot_s = 0.0  # simulated time of the flight controller's (re)boot
    wall0 = time.perf_counter()
    for k in range(round(SIM_S / BATCH_S)):
        sim_s = k * BATCH_S
        if sim_s >= SIM_S / 2 and boot_s == 0.0:
            boot_s = sim_s  # the flight controller reboots half-way: its clock starts again from 0
        fc_ms = round((sim_s - boot_s) * 1000) + 5000
        silent = sim_s % 45 >= 40  # 5 s of silence every 45 s: longer than the 3 s loss timeout
        if not silent:
            data = b""
            if k % 5 == 0:
                guided = (sim_s // 10) % 2 == 0  # the pilot flips GUIDED <-> CRUISE every 10 s
                data += pack(mavlink.MAVLink_heartbeat_message(1, 3, 129, 15 if guided else 7, 4, 3))
                data += pack(mavlink.MAVLink_timesync_message(0, k))
                timesync_asked += 1
            for j in range(5):
                ms = fc_ms + 40 * j
                roll = 10.0 if k % 150 == 0 and j == 0 else 0.02  # an out-of-range roll every 30 s
                data += pack(mavlink.MAVLink_attitude_message(ms, roll, 0.05, 0.3, 0.0, 0.0, 0.0))
                if j % 2 == 0:
                    data += pack(mavlink.MAVLink_vfr_hud_message(12.0, 12.0, 17, 45, 100.0, 0.0))
            north_e7 = round(12.0 * sim_s / 111_320 * 1e7)
            data += pack(mavlink.MAVLink_gps_raw_int_message(fc_ms * 1000, 3, LAT_E7 + north_e7, LON_E7, 100_000,
                                                            80, 120, 1200, 0, 12))
            tr.feed(data)
        service.step(0.0)
        for sent in tr.sent:
            for msg in mavlink.MAVLink(None).parse_buffer(sent) or []:
                if msg.get_type() == "TIMESYNC":
                    timesync_answers.append((msg.tc1, msg.ts1, clock.t))
        tr.sent.clear()  # the test's transport keeps what is sent; the daemon keeps nothing
        clock.t += BATCH_S
        if k in (round(SIM_S / BATCH_S * 2 / 3), round(SIM_S / BATCH_S) - 1):
            snapshots[k] = sizes(service)
    wall_s = time.perf_counter() - wall0

    mid, end = snapshots.values()
    assert end == mid, "the daemon's containers must stop growing"
    assert end["engage_events"] == ENGAGE_HISTORY  # full, and no fuller
    assert end["state_changes"] == STATE_HISTORY
    assert end["faults"] <= MAX_FAULT_TYPES + 1
    s = service.summary()
    # it went on: half the time in GUIDED, less the silences and the 1 s after each, at 25 Hz
    assert s["setpoints_sent"] > 0.4 * SIM_S * 25
    assert s["fc_reboots"] == 1 and s["link_counters"]["fc_reboots"] == 1
    unconfirmed = {k: v for k, v in s["rejected"].items() if k.endswith("clock went back, reboot not confirmed")}
    assert {k: v for k, v in s["rejected"].items() if k not in unconfirmed} == {
        "ATTITUDE: attitude angle out of range": sum(
            1 for k in range(0, round(SIM_S / BATCH_S), 150) if k * BATCH_S % 45 < 40)}
    # the reboot is believed at the first heartbeat on the new clock: up to 1 s of messages before it are refused
    assert 0 < sum(unconfirmed.values()) <= 5 * (5 + 1)
    assert s["faults"] == {"OSError": sink.records // 100}
    # the TIMESYNC answers carry the injected clock, in nanoseconds, and answer every request
    assert s["timesync_replies"] == timesync_asked == len(timesync_answers)
    assert all(tc1 == round(t * 1e9) for tc1, _, t in timesync_answers)
    # faults are logged at most once per type per FAULT_LOG_PERIOD_S of the injected clock
    fault_lines = [r for r in caplog.records if r.getMessage().startswith("dropped one input after OSError")]
    assert 1 <= len(fault_lines) <= SIM_S / FAULT_LOG_PERIOD_S + 1
    assert len(fault_lines) < s["faults"]["OSError"]
    assert wall_s < 60.0, f"{wall_s:.1f} s of wall time for {SIM_S} simulated seconds"

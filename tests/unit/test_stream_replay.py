"""Streams per autopilot against the shared recordings' answers: the daemon (its real service, on a memory
transport and the recording's clock) is fed every message the flight controller sent, and its interval requests are
answered as that autopilot answered them (ArduPlane: the recorded COMMAND_ACKs, all ACCEPTED; PX4: ACCEPTED, and
MAV_RESULT_UNSUPPORTED = 4 for RAW_IMU and AIRSPEED, as the recording's README says PX4 answered the skeleton).
We count our requests: none endless."""

from __future__ import annotations

import collections
import json
from pathlib import Path
from typing import Any

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from companion.config import parse_config
from companion.mavlink.streams import MAX_REASKS, StreamManager, StreamState
from companion.mavlink.tlog import read_tlog
from companion.mavlink.transport import MemoryTransport
from companion.service import CompanionService

PX4_TLOG = "px4-sih-offboard.tlog"
ARDUPLANE_TLOG = "arduplane-sitl-guided-attitude.tlog"
PX4_UNSUPPORTED = {mavlink.MAVLINK_MSG_ID_RAW_IMU, mavlink.MAVLINK_MSG_ID_AIRSPEED}


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def _fc_frames(path: Path) -> list[tuple[float, Any]]:
    return [(t / 1e6, m) for t, m in read_tlog(path) if (m.get_srcSystem(), m.get_srcComponent()) == (1, 1)]


def _replay(path: Path, profile: str, answer: dict[int, int]) -> tuple[CompanionService, list[tuple[float, int]]]:
    """Fly the recording through the daemon; answer its SET_MESSAGE_INTERVAL requests; (time, msg id) of each."""
    fc = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    parser = mavlink.MAVLink(None)
    clock, tr = Clock(), MemoryTransport()
    service = CompanionService(parse_config({"control": {"profile": profile}}), transport=tr, clock=clock)
    requests: list[tuple[float, int]] = []
    frames = _fc_frames(path)
    t0 = frames[0][0]
    batch: list[bytes] = []
    batch_end = t0
    for t, msg in [*frames, (frames[-1][0] + 1.0, None)]:
        if t >= batch_end:  # 20 ms of the recording at a time, then the daemon's answers to it
            clock.t = batch_end - t0
            for data in batch:
                tr.feed(data)
            batch.clear()
            service.step(0.0)
            for sent in tr.sent:
                for m in parser.parse_buffer(sent) or []:
                    if m.get_type() == "COMMAND_LONG" and m.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
                        requests.append((clock.t, int(m.param1)))
                        ack = mavlink.MAVLink_command_ack_message(m.command, answer.get(int(m.param1), 0))
                        batch.append(bytes(ack.pack(fc)))
            tr.sent.clear()
            batch_end = t + 0.02
        if msg is not None:
            batch.append(bytes(msg.get_msgbuf()))
    return service, requests


def _names(requests: list[tuple[float, int]]) -> collections.Counter[str]:
    return collections.Counter(mavlink.mavlink_map[i].msgname for _, i in requests)


def test_px4_recording_answers_no_endless_requests(shared_data: Path) -> None:
    service, requests = _replay(shared_data / PX4_TLOG, "px4", {i: 4 for i in PX4_UNSUPPORTED})
    summary = service.summary()
    assert summary["fc_reboots"] == 0
    names = _names(requests)
    # PX4's plan never asks for what PX4 lacks, nor for what it already sends at par
    assert "RAW_IMU" not in names and "AIRSPEED" not in names
    streams = summary["streams"]
    for name in ("ATTITUDE", "HIGHRES_IMU", "GPS_RAW_INT", "VFR_HUD", "GLOBAL_POSITION_INT", "SYS_STATUS"):
        assert streams[name]["state"] == "default" and streams[name]["requests"] == 0, (name, streams[name])
    # SCALED_PRESSURE: PX4 sends 1 Hz, we want 10: asked, accepted, but the recording (which cannot answer) keeps
    # it at 1 Hz: asked again MAX_REASKS times, then left short. Bounded.
    assert names == {"SCALED_PRESSURE": 1 + MAX_REASKS}, names
    assert streams["SCALED_PRESSURE"]["state"] == "short"
    assert streams["HIGHRES_IMU"]["measured_hz"] == pytest.approx(50.0, rel=0.05)
    assert streams["ATTITUDE"]["measured_hz"] == pytest.approx(100.0, rel=0.05)
    assert summary["stream_refusals"] == {}


def test_skeleton_stream_set_on_px4_asks_each_refused_stream_once(shared_data: Path) -> None:
    """The skeleton's request set (RAW_IMU, AIRSPEED ...) on PX4's answers: refused once, fallback, no more."""
    frames = _fc_frames(shared_data / PX4_TLOG)
    fc = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    parser = mavlink.MAVLink(None)
    sent: list[Any] = []
    streams = StreamManager({"attitude": 25, "raw_imu": 25, "gps_raw_int": 5, "vfr_hud": 10, "airspeed": 10,
                             "global_position_int": 10, "sys_status": 2}, sent.append)
    streams.restart((1, 1), 0.0)
    requests: list[int] = []
    fc_time_us, t0 = 0, frames[0][0]
    for t, msg in frames:
        while sent:
            m = sent.pop(0)
            requests.append(int(m.param1))
            ack = parser.parse_buffer(bytes(mavlink.MAVLink_command_ack_message(
                m.command, 4 if int(m.param1) in PX4_UNSUPPORTED else 0).pack(fc)))[0]
            streams.on_message(ack, t - t0)
        streams.on_message(msg, t - t0)
        fc_time_us = max(fc_time_us, getattr(msg, "time_boot_ms", 0) * 1000)
        streams.tick(fc_time_us, t - t0)
    counts = _names([(0.0, i) for i in requests])
    assert counts["RAW_IMU"] == 1 and counts["AIRSPEED"] == 1
    assert counts["HIGHRES_IMU"] == 1, "RAW_IMU's fallback asked for once"
    assert sum(counts.values()) == 8  # seven streams once, and the fallback
    assert streams.streams[mavlink.MAVLINK_MSG_ID_RAW_IMU].state is StreamState.UNSUPPORTED
    assert streams.refusals() == {"RAW_IMU": {"result": 4, "fallback": "HIGHRES_IMU"},
                                  "AIRSPEED": {"result": 4, "fallback": "VFR_HUD"}}
    # a restart (reconnection, reboot) on the same flight controller does not ask for them again
    streams.restart((1, 1), 100.0)
    again = _names([(0.0, int(m.param1)) for m in sent])
    assert "RAW_IMU" not in again and "AIRSPEED" not in again and again["HIGHRES_IMU"] == 1


def test_arduplane_recording_answers_each_stream_asked_once(shared_data: Path) -> None:
    phases = json.loads((shared_data / "arduplane-sitl-guided-attitude.phases.json").read_text())
    recorded = {r["id"]: r["ack_result"] for r in phases["message_interval_requests"]}
    assert set(recorded.values()) == {0}
    service, requests = _replay(shared_data / ARDUPLANE_TLOG, "arduplane", recorded)
    summary = service.summary()
    assert summary["fc_reboots"] == 0 and summary["stream_refusals"] == {}
    names = _names(requests)
    wanted = {"ATTITUDE", "RAW_IMU", "GPS_RAW_INT", "VFR_HUD", "AIRSPEED", "SCALED_PRESSURE", "GLOBAL_POSITION_INT",
              "SYS_STATUS"}
    assert set(names) == wanted
    # the recording starts before its own companion raised the rates (ArduPlane's ~1 Hz defaults): a stream may be
    # asked again while the recording catches up, never more than MAX_REASKS times, and none in the last 100 s
    assert all(n <= 1 + MAX_REASKS for n in names.values()), names
    last_t = max(t for t, _ in requests)
    assert last_t < 60.0, requests[-5:]
    assert all(s["state"] == "accepted" for s in summary["streams"].values()), summary["streams"]

"""How close the emulator's PX4 profile comes to real PX4, measured the same way on both.

The real side is PX4 (main of 2026-03, its SITL with the SIH airplane) on its onboard link
(../shared/data/px4-sih-offboard.tlog): the streams it sends unasked, GPS_RAW_INT's time, and its answers to a
companion that streams SET_ATTITUDE_TARGET (mask 7) at 20 Hz, asks for OFFBOARD after 1.5 s of it, holds ~30 s, then
asks for AUTO.LOITER. The emulated side replays the very same recorded companion frames, at the same times, into
the emulator (airborne in POSCTL; the recording's take-off is not replayed). What the recording cannot show (its
companion never asked for RAW_IMU or AIRSPEED, nor for OFFBOARD without a stream) is taken from the data's README:
PX4 answered the skeleton daemon's RAW_IMU and AIRSPEED requests with result 4 and its early switch with
"Switching to Offboard is currently not available".
"""

from __future__ import annotations

import collections
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from companion.mavlink.tlog import read_tlog
from sitl.fc.px4 import PX4_MODES
from sitl.run import LOOP_HZ, Simulation
from sitl.scenario import parse_scenario

TLOG = "px4-sih-offboard.tlog"
README_REFUSED_RESULT = 4  # ../shared/data/README.md: "PX4 refuses its RAW_IMU and AIRSPEED requests (MAV_RESULT 4)"
README_OFFBOARD_TEXT = "Switching to Offboard is currently not available"
MODE_NAMES = {v: k for k, v in PX4_MODES.items()}
SET_MODE = mavlink.MAV_CMD_DO_SET_MODE


@dataclass
class Answers:
    rates_hz: dict[str, float]  # every message the autopilot sent unasked, and its rate
    gps_count: int
    gps_time_nonzero: int  # GPS_RAW_INT with time_usec != 0
    offboard_ack: int | None  # the answer to the recorded switch, after the recorded stream
    modes_after: list[str]  # heartbeat modes from the switch on, in order, without repeats
    loiter_ack: int | None  # the answer to the recorded AUTO.LOITER request
    roll_err_max_deg: float | None  # |roll - 0| in OFFBOARD from 5 s after entry until the loiter request
    pitch_err_max_deg: float | None  # |pitch - 5| likewise
    refused_results: dict[str, int | None] = field(default_factory=dict)  # SET_MESSAGE_INTERVAL RAW_IMU, AIRSPEED
    early_switch: tuple[int | None, str | None] = (None, None)  # OFFBOARD with nothing streaming: ack, text


def _rates(times: dict[str, list[float]]) -> dict[str, float]:
    return {name: (len(ts) - 1) / (ts[-1] - ts[0]) for name, ts in times.items() if len(ts) > 2 and ts[-1] > ts[0]}


def _attitude_errors(att: list[tuple[float, float, float]], t_from: float, t_to: float) -> tuple[float, float]:
    window = [(r, p) for t, r, p in att if t_from <= t <= t_to]
    return (max(abs(math.degrees(r)) for r, _ in window), max(abs(math.degrees(p) - 5.0) for _, p in window))


def _modes(heartbeats: list[tuple[float, int]], t_from: float) -> list[str]:
    out: list[str] = []
    for t, mode in heartbeats:
        name = MODE_NAMES.get(mode, hex(mode))
        if t >= t_from and (not out or out[-1] != name):
            out.append(name)
    return out


def recorded(shared_data: Path) -> Answers:
    times: dict[str, list[float]] = collections.defaultdict(list)
    gps, gps_nonzero = 0, 0
    acks: list[tuple[float, int, int]] = []
    heartbeats: list[tuple[float, int]] = []
    att: list[tuple[float, float, float]] = []
    commands: list[tuple[float, Any]] = []
    for unix_us, m in read_tlog(shared_data / TLOG):
        t = unix_us / 1e6
        src = (m.get_srcSystem(), m.get_srcComponent())
        if src == (1, 191) and m.get_type() == "COMMAND_LONG":
            commands.append((t, m))
        if src != (1, 1):
            continue
        kind = m.get_type()
        if kind not in ("COMMAND_ACK", "PARAM_VALUE", "TIMESYNC"):  # answers, not streams
            times[kind].append(t)
        if kind == "GPS_RAW_INT":
            gps += 1
            gps_nonzero += m.time_usec != 0
        elif kind == "COMMAND_ACK":
            acks.append((t, m.command, m.result))
        elif kind == "HEARTBEAT":
            heartbeats.append((t, m.custom_mode))
        elif kind == "ATTITUDE":
            att.append((t, m.roll, m.pitch))
    t_switch = next(t for t, c in commands if c.command == SET_MODE and int(c.param2) == 6)
    t_loiter = next(t for t, c in commands if c.command == SET_MODE and int(c.param2) == 4)
    offboard_ack = next(r for t, c, r in acks if c == SET_MODE and t >= t_switch)
    loiter_ack = next(r for t, c, r in acks if c == SET_MODE and t >= t_loiter)
    roll_err, pitch_err = _attitude_errors(att, t_switch + 5.0, t_loiter)
    return Answers(_rates(times), gps, gps_nonzero, offboard_ack, _modes(heartbeats, t_switch), loiter_ack,
                   roll_err, pitch_err, {"RAW_IMU": README_REFUSED_RESULT, "AIRSPEED": README_REFUSED_RESULT},
                   (mavlink.MAV_RESULT_DENIED, README_OFFBOARD_TEXT))


def _sim() -> Simulation:
    sc = parse_scenario({"scenario": {"name": "px4-check", "seed": 1}, "autopilot": {"profile": "px4"},
                         "start": {"lat_deg": 47.39774, "lon_deg": 8.54559, "alt_m": 550.0, "airspeed_mps": 12.0,
                                   "mode": "POSCTL"}}, Path("px4-check.toml"), frozenset())
    return Simulation(sc)


def emulated(shared_data: Path) -> Answers:
    def replayed(m: Any) -> bool:
        kind = m.get_type()
        return bool(kind == "SET_ATTITUDE_TARGET" or (kind == "COMMAND_LONG" and m.command == SET_MODE))

    frames = [(t / 1e6, m) for t, m in read_tlog(shared_data / TLOG)
              if (m.get_srcSystem(), m.get_srcComponent()) == (1, 191) and replayed(m)]
    t0 = frames[0][0] - 1.0  # the emulator starts a second before the recorded stream
    sim = _sim()
    times: dict[str, list[float]] = collections.defaultdict(list)
    gps, gps_nonzero = 0, 0
    acks: list[tuple[float, int, int]] = []
    heartbeats: list[tuple[float, int]] = []
    att: list[tuple[float, float, float]] = []
    i = 0
    t_end = frames[-1][0] - t0 + 2.0
    while sim.time_s < t_end:
        while i < len(frames) and frames[i][0] - t0 <= sim.time_s:
            sim.server.handle(frames[i][1], sim.time_s)
            i += 1
        for m in sim.step():
            t, kind = sim.time_s, m.get_type()
            if kind not in ("COMMAND_ACK", "STATUSTEXT"):
                times[kind].append(t)
            if kind == "GPS_RAW_INT":
                gps += 1
                gps_nonzero += m.time_usec != 0
            elif kind == "COMMAND_ACK":
                acks.append((t, m.command, m.result))
            elif kind == "HEARTBEAT":
                heartbeats.append((t, m.custom_mode))
            elif kind == "ATTITUDE":
                att.append((t, m.roll, m.pitch))
    cmds = [(t - t0, m) for t, m in frames if m.get_type() == "COMMAND_LONG"]
    t_switch = next(t for t, c in cmds if int(c.param2) == 6)
    t_loiter = next(t for t, c in cmds if int(c.param2) == 4)
    offboard_ack = next(r for t, c, r in acks if c == SET_MODE and t >= t_switch)
    loiter_ack = next(r for t, c, r in acks if c == SET_MODE and t >= t_loiter)
    roll_err, pitch_err = _attitude_errors(att, t_switch + 5.0, t_loiter)
    return Answers(_rates(times), gps, gps_nonzero, offboard_ack, _modes(heartbeats, t_switch), loiter_ack,
                   roll_err, pitch_err, _refusals(), _early_switch())


def _answers(sim: Simulation) -> list[Any]:
    return [m for m in sim.server.due_messages(sim.time_s) if m.get_type() in ("COMMAND_ACK", "STATUSTEXT")]


def _refusals() -> dict[str, int | None]:
    sim = _sim()
    out: dict[str, int | None] = {}
    for name in ("RAW_IMU", "AIRSPEED"):
        msg_id = getattr(mavlink, f"MAVLINK_MSG_ID_{name}")
        sim.server.handle(mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, msg_id,
                                                               40000, 0, 0, 0, 0, 0), sim.time_s)
        out[name] = next((m.result for m in _answers(sim) if m.get_type() == "COMMAND_ACK"), None)
    return out


def _early_switch() -> tuple[int | None, str | None]:
    sim = _sim()
    for _ in range(round(2 * LOOP_HZ)):
        sim.step()
    sim.server.handle(mavlink.MAVLink_command_long_message(1, 1, SET_MODE, 0, 1, 6, 0, 0, 0, 0, 0), sim.time_s)
    out = _answers(sim)
    ack = next((m.result for m in out if m.get_type() == "COMMAND_ACK"), None)
    text = next((m.text for m in out if m.get_type() == "STATUSTEXT"), None)
    return ack, text


def compare(shared_data: Path) -> tuple[Answers, Answers]:
    return recorded(shared_data), emulated(shared_data)


def table(real: Answers, emu: Answers) -> str:
    lines = ["| measure | PX4 SITL (SIH) | emulator |", "| --- | --- | --- |"]
    for name in sorted(set(real.rates_hz) | set(emu.rates_hz)):
        r, e = real.rates_hz.get(name), emu.rates_hz.get(name)
        lines.append(f"| {name} (Hz) | {'-' if r is None else f'{r:.1f}'} | {'-' if e is None else f'{e:.1f}'} |")
    lines += [
        f"| GPS_RAW_INT with time_usec != 0 | {real.gps_time_nonzero} of {real.gps_count} | "
        f"{emu.gps_time_nonzero} of {emu.gps_count} |",
        f"| OFFBOARD after 1.5 s of 20 Hz setpoints: ack | {real.offboard_ack} | {emu.offboard_ack} |",
        f"| modes from the switch on | {' -> '.join(real.modes_after)} | {' -> '.join(emu.modes_after)} |",
        f"| AUTO.LOITER request: ack | {real.loiter_ack} | {emu.loiter_ack} |",
        f"| roll error max in OFFBOARD (deg) | {real.roll_err_max_deg:.2f} | {emu.roll_err_max_deg:.2f} |",
        f"| pitch error max in OFFBOARD (deg) | {real.pitch_err_max_deg:.2f} | {emu.pitch_err_max_deg:.2f} |",
        f"| RAW_IMU / AIRSPEED interval: result | {real.refused_results['RAW_IMU']} / "
        f"{real.refused_results['AIRSPEED']} (README) | {emu.refused_results['RAW_IMU']} / "
        f"{emu.refused_results['AIRSPEED']} |",
        f"| OFFBOARD with nothing streaming | {real.early_switch[0]}, \"{real.early_switch[1]}\" (README) | "
        f"{emu.early_switch[0]}, \"{emu.early_switch[1]}\" |",
    ]
    return "\n".join(lines)

"""How close the emulator's ArduPlane profile comes to real ArduPlane, measured the same way on both.

The real side is ArduPlane 4.7-dev in ArduPilot's SITL answering a companion's SET_ATTITUDE_TARGET
(../shared/data/arduplane-sitl-guided-attitude.tlog and its .phases.json). The emulated side replays the very
same recorded command frames, at the same times after GUIDED was entered, into the emulator and plant, in process.
Each measure is taken by the same function from (time, value) series of both.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from companion.mavlink.tlog import read_tlog
from sitl.run import LOOP_HZ, Simulation
from sitl.scenario import parse_scenario
from studies.estimator_error import ErrorLog, EstimateErrors

Series = list[tuple[float, float]]  # (seconds after GUIDED entry, value)
ATTITUDE_EVERY = 2  # loops: the recording's ATTITUDE stream is 25 Hz
LAST_ESTIMATE_ERRORS: dict[str, EstimateErrors] = {}  # "replay": the FC estimate against the truth, last replay


@dataclass
class Measures:
    roll_rise63_30_s: float | None
    roll_overshoot_30_deg: float | None
    roll_rise63_60_s: float | None
    pitch_rise63_s: float | None
    throttle_pct_at_thrust: dict[str, float]
    throttle_slew_pct_per_s: float | None
    rudder_with_yaw45: float | None  # normalised -1..1
    rudder_with_yaw0: float | None
    lapse_s: float | None  # last command -> attitude departs the commanded roll by > 5 deg
    fbwa_roll_deg: float | None  # roll while FBWA ignores a commanded 30 deg


def _at(series: Series, t: float) -> float | None:
    before = [v for ts, v in series if ts <= t]
    return before[-1] if before else None


def _rise63(series: Series, t0: float, t1: float, target: float) -> float | None:
    start = _at(series, t0)
    if start is None:
        return None
    level = start + 0.63 * (target - start)
    for ts, v in series:
        if t0 <= ts <= t1 and (v - level) * (target - start) >= 0:
            return ts - t0
    return None


def _extreme(series: Series, t0: float, t1: float, sign: float) -> float | None:
    vals = [sign * v for ts, v in series if t0 <= ts <= t1]
    return sign * max(vals) if vals else None


def _departure(series: Series, t0: float, t1: float, commanded: float, margin: float) -> float | None:
    for ts, v in series:
        if t0 <= ts <= t1 and abs(v - commanded) > margin:
            return ts - t0
    return None


def _slew(series: Series, t0: float, t1: float, lo: float, hi: float) -> float | None:
    t_lo = next((ts for ts, v in series if t0 <= ts <= t1 and v >= lo), None)
    t_hi = next((ts for ts, v in series if t0 <= ts <= t1 and v >= hi), None)
    if t_lo is None or t_hi is None or t_hi <= t_lo:
        return None
    return (hi - lo) / (t_hi - t_lo)


def measure(roll: Series, pitch: Series, throttle: Series, rudder: Series, phases: dict[str, Any],
            t_of: Callable[[int], float]) -> Measures:
    ph = {p["sub"]: p for p in phases["phases"]}

    def start(sub: str) -> float:
        return t_of(ph[sub]["start"]["unix_us"])

    def end(sub: str) -> float:
        return t_of(ph[sub]["end"]["unix_us"])

    thr = {}
    for sub in ("d1", "d2", "d3"):
        value = _at(throttle, end(sub) - 0.1)
        if value is not None:
            thr[f"{ph[sub]['thrust']:.2f}"] = value
    last_f = t_of(ph["f"]["last_command_unix_us"])
    overshoot = _extreme(roll, start("b1"), end("b1"), 1.0)
    return Measures(
        roll_rise63_30_s=_rise63(roll, start("b1"), end("b1"), 30.0),
        roll_overshoot_30_deg=None if overshoot is None else overshoot - 30.0,
        roll_rise63_60_s=_rise63(roll, start("b2"), end("b2"), -30.0),
        pitch_rise63_s=_rise63(pitch, start("c1"), end("c1"), 10.0),
        throttle_pct_at_thrust=thr,
        throttle_slew_pct_per_s=_slew(throttle, start("d2"), end("d2"), 40.0, 80.0),
        rudder_with_yaw45=_at(rudder, end("e1") - 0.1),
        rudder_with_yaw0=_at(rudder, end("e2") - 0.1),
        lapse_s=_departure(roll, last_f, end("g"), -20.0, 5.0),
        fbwa_roll_deg=_at(roll, end("h2") - 0.1),
    )


def real_measures(tlog: Path, phases: dict[str, Any]) -> tuple[Measures, list[tuple[int, Any]]]:
    """Measures from the recorded vehicle; also the companion's command frames, for the replay."""
    guided_us = int(phases["guided_entered"]["unix_us"])

    def t_of(unix_us: int) -> float:
        return (unix_us - guided_us) / 1e6

    roll: Series = []
    pitch: Series = []
    throttle: Series = []
    rudder: Series = []
    commands = []
    for unix_us, msg in read_tlog(tlog):
        kind = msg.get_type()
        if msg.get_srcSystem() == 255:
            if kind in ("SET_ATTITUDE_TARGET", "COMMAND_LONG") and unix_us >= guided_us:
                commands.append((unix_us, msg))
            continue
        t = t_of(unix_us)
        if kind == "ATTITUDE":
            roll.append((t, math.degrees(msg.roll)))
            pitch.append((t, math.degrees(msg.pitch)))
        elif kind == "VFR_HUD":
            throttle.append((t, float(msg.throttle)))
        elif kind == "SERVO_OUTPUT_RAW":
            rudder.append((t, (msg.servo4_raw - 1500) / 400.0))
    return measure(roll, pitch, throttle, rudder, phases, t_of), commands


def emulated_measures(commands: list[tuple[int, Any]], phases: dict[str, Any],
                      model: str = "arduplane-sitl-plane") -> Measures:
    """Replay the recorded commands into the emulator (airborne, in GUIDED at the recording's GUIDED entry).

    By default on the 6-DOF model of ArduPilot's own SITL airframe at its cruise speed (22 m/s) and the recording's
    60 m above home, with ArduPilot's SITL GPS (5 Hz, ~85 ms latency, nearly noise-free), flown by the emulator's
    ArduPlane attitude loop on its own estimate; ``model="xb-mia"`` flies
    the point mass with its first-order loop, as before."""
    guided_us = int(phases["guided_entered"]["unix_us"])
    end_us = int(phases["end"]["unix_us"])
    six_dof = model != "xb-mia"
    start = {"mode": "GUIDED", "airspeed_mps": 22.0 if six_dof else 12.0, "alt_m": 644.0}
    sensors = {"gps": {"rate_hz": 5.0, "h_sigma_m": 0.05, "v_sigma_m": 0.05, "vel_sigma_mps": 0.02, "latency_s": 0.085}}
    sc = parse_scenario({"scenario": {"name": "arduplane-check", "duration_s": 200}, "aircraft": {"model": model},
                         "start": start, "sensors": sensors}, Path("<arduplane-check>"), frozenset())
    sim = Simulation(sc)
    server, fc = sim.server, sim.fc
    roll: Series = []
    pitch: Series = []
    throttle: Series = []
    rudder: Series = []
    queue = list(commands)
    errors = ErrorLog()
    n_loops = int((end_us - guided_us) / 1e6 * LOOP_HZ)
    for _ in range(n_loops):
        t = sim.time_s
        while queue and (queue[0][0] - guided_us) / 1e6 <= t:
            server.handle(queue.pop(0)[1], t)
        sim.step()
        errors.sample(sim)
        if sim.loop % ATTITUDE_EVERY == 0:  # what the recording holds: ATTITUDE (the estimate) at 25 Hz
            s = fc.estimate or sim.truth
            roll.append((sim.time_s, math.degrees(s.roll_rad)))
            pitch.append((sim.time_s, math.degrees(s.pitch_rad)))
        throttle.append((sim.time_s, fc.throttle * 100.0))
        rudder.append((sim.time_s, fc.last_surfaces.rudder))
    LAST_ESTIMATE_ERRORS["replay"] = errors.result()
    return measure(roll, pitch, throttle, rudder, phases, lambda us: (us - guided_us) / 1e6)


def compare(data_dir: Path, model: str = "arduplane-sitl-plane") -> tuple[Measures, Measures]:
    tlog = data_dir / "arduplane-sitl-guided-attitude.tlog"
    phases = json.loads((data_dir / "arduplane-sitl-guided-attitude.phases.json").read_text(encoding="utf-8"))
    real, commands = real_measures(tlog, phases)
    return real, emulated_measures(commands, phases, model)


def table(real: Measures, emu: Measures) -> str:
    def fmt(v: Any) -> str:
        if v is None:
            return "n/a"
        if isinstance(v, dict):
            return ", ".join(f"{k}: {x:.1f}" for k, x in v.items())
        return f"{v:.2f}"

    rows = ["| measure | ArduPlane 4.7 SITL | emulator |", "| --- | --- | --- |"]
    for name in real.__dataclass_fields__:
        rows.append(f"| {name} | {fmt(getattr(real, name))} | {fmt(getattr(emu, name))} |")
    return "\n".join(rows)

"""What a run leaves behind: truth.csv (10 Hz), metrics.json, and the summary printed at the end."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any, TextIO

from sitl.fc import Demands
from sitl.plant import Truth

TRUTH_COLUMNS = ["time_s", "north_m", "east_m", "alt_m", "airspeed_mps", "roll_deg", "pitch_deg", "yaw_deg",
                 "throttle", "rudder", "mode"]


class TruthWriter:
    def __init__(self, f: TextIO) -> None:
        self._w = csv.writer(f)
        self._w.writerow(TRUTH_COLUMNS)

    def write(self, t: float, s: Truth, demands: Demands, mode: str) -> None:
        self._w.writerow([f"{t:.2f}", f"{s.north_m:.3f}", f"{s.east_m:.3f}", f"{s.alt_msl_m:.3f}",
                          f"{s.airspeed_tas_mps:.3f}", f"{math.degrees(s.roll_rad):.2f}",
                          f"{math.degrees(s.pitch_rad):.2f}", f"{math.degrees(s.yaw_rad):.2f}",
                          f"{demands.throttle:.3f}", f"{demands.rudder:.3f}", mode])


def write_metrics(out_dir: Path, result: dict[str, Any]) -> None:
    (out_dir / "metrics.json").write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")


def summary_text(m: dict[str, Any]) -> str:
    def f(v: Any, unit: str = "", fmt: str = ".2f") -> str:
        return "n/a" if v is None else f"{v:{fmt}}{unit}"

    g, c, link = m["guidance"], m["control"], m["link"]
    lines = [
        f"scenario {m['scenario']} (seed {m['seed']}): {'PASS' if m['pass'] else 'FAIL'}",
        f"  simulated {m['sim_time_s']:.1f} s in {m['wall_time_s']:.1f} s wall: speed factor "
        f"{f(m['speed_factor'], 'x', '.1f')} (start-up {m['startup_wall_s']:.1f} s)",
        f"  companion engaged at {f(m['engaged_at_s'], ' s', '.1f')}; heading error rms "
        f"{f(g['heading_err_rms_deg'], ' deg')} max {f(g['heading_err_max_deg'], ' deg')}; altitude error rms "
        f"{f(g['alt_err_rms_m'], ' m')} max {f(g['alt_err_max_m'], ' m')}; airspeed error rms "
        f"{f(g['airspeed_err_rms_mps'], ' m/s')}",
        f"  setpoints {f(c['setpoint_rate_hz'], ' Hz', '.1f')}, latency p50 {f(c['setpoint_latency_p50_ms'], ' ms')}"
        f" p99 {f(c['setpoint_latency_p99_ms'], ' ms')}; rudder max {f(c['rudder_max_abs'])}; missed deadlines "
        f"{link['missed_deadlines']}; GPS error rms {f(m['nav']['gps_err_h_rms_m'], ' m')}",
    ]
    lines += [f"  failure: {x}" for x in m["failures"]]
    return "\n".join(lines)

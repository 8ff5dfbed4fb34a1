"""What a run leaves behind: truth.csv (10 Hz), truth.mcap (every loop, in the daemon's log layout), metrics.json,
and the summary printed at the end."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any, TextIO

from companion.geo import LocalFrame
from companion.logs.foxglove import LOG_WARNING, location_fix
from companion.logs.layout import FG_LOG, FG_TRUTH, TRUTH, LogWriter, TruthState, log_line
from sitl.fc import Demands
from sitl.plant import Truth

TRUTH_COLUMNS = ["time_s", "north_m", "east_m", "alt_m", "airspeed_mps", "roll_deg", "pitch_deg", "yaw_deg",
                 "throttle", "rudder", "mode", "lat_deg", "lon_deg"]


class TruthWriter:
    def __init__(self, f: TextIO, frame: LocalFrame) -> None:
        self._frame = frame  # the simulation's earth (sitl/earth.py): the GPS's latitude and longitude come from it
        self._w = csv.writer(f)
        self._w.writerow(TRUTH_COLUMNS)

    def write(self, t: float, s: Truth, demands: Demands, mode: str) -> None:
        lat, lon, _ = self._frame.to_geodetic(s.north_m, s.east_m, s.down_m)
        self._w.writerow([f"{t:.2f}", f"{s.north_m:.3f}", f"{s.east_m:.3f}", f"{s.alt_msl_m:.3f}",
                          f"{s.airspeed_tas_mps:.3f}", f"{math.degrees(s.roll_rad):.2f}",
                          f"{math.degrees(s.pitch_rad):.2f}", f"{math.degrees(s.yaw_rad):.2f}",
                          f"{demands.throttle:.3f}", f"{demands.rudder:.3f}", mode, f"{lat:.8f}", f"{lon:.8f}"])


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
        f" p99 {f(c['setpoint_latency_p99_ms'], ' ms')} max {f(c['setpoint_latency_max_ms'], ' ms')} (wire to wire;"
        f" round trip in the simulator p50 {f(c.get('setpoint_roundtrip_p50_ms'), ' ms')} p99 "
        f"{f(c.get('setpoint_roundtrip_p99_ms'), ' ms')}), longest gap "
        f"{f(c['setpoint_gap_max_s'], ' s')}; rudder max {f(c['rudder_max_abs'])}; missed deadlines "
        f"{link['missed_deadlines']} ({link['stale_setpoints']} stale setpoints); GPS error rms "
        f"{f(m['nav']['gps_err_h_rms_m'], ' m')}",
    ]
    if g.get("waypoints_total") is not None:  # a mission (sitl/run/mission_metrics.py)
        lines.insert(3, f"  mission: waypoints reached {g['waypoints_reached']}/{g['waypoints_total']} (missed "
                     f"{g['waypoints_missed']}), legs captured {g['legs_captured']}; cross-track rms "
                     f"{f(g['xtrack_rms_m'], ' m')} max {f(g['xtrack_max_m'], ' m')}; loiter radius error rms "
                     f"{f(g['loiter_radius_err_rms_m'], ' m')}; progress min {f(g['progress_min_mps'], ' m/s')}; "
                     f"bank max {f(g['bank_max_deg'], ' deg', '.1f')}; infeasible "
                     f"{f(g['infeasible_fraction'], '', '.0%')}; fallback {f(g['fallback_s'], ' s')}")
    lines += [f"  failure: {x}" for x in m["failures"]]
    return "\n".join(lines)


class TruthLog:
    """``truth.mcap``: the simulator's side of the flight in the daemon's layout (companion/logs/layout.py): the
    true state every loop (``/truth/state`` and a ``foxglove.LocationFix`` on ``/foxglove/truth``), every MAVLink
    frame it sent (the measurements: ``/mavlink/out``) and received (``/mavlink/in``), and what the fault seam
    injected (``/log``). Both clocks are the simulation's: the flight controller's time is the simulated time."""

    def __init__(self, path: Path, frame: LocalFrame) -> None:
        self._f = open(path, "wb")  # noqa: SIM115 - closed by close()
        self._lw = LogWriter(self._f, 256 * 1024, {"layout": "1", "source": "sitl truth"})
        self._frame = frame

    def truth(self, s: Truth) -> None:
        t_us = round(s.time_s * 1e6)
        lat, lon, _ = self._frame.to_geodetic(*s.pos_ned_m)
        rec = TruthState(t_us, lat, lon, s.alt_msl_m, s.vel_ned_mps, s.roll_rad, s.pitch_rad, s.yaw_rad,
                         s.airspeed_tas_mps, s.wind_ned_mps)
        self._lw.write(TRUTH, rec, t_us * 1000)
        self._lw.write(FG_TRUTH, location_fix(t_us, "truth", lat, lon, s.alt_msl_m), t_us * 1000)

    def frames(self, topic: str, data: bytes, t_s: float) -> None:
        """Bytes sent (RAW_OUT) or received (RAW_IN): the frames of one datagram, as in the daemon's log."""
        t_us = round(t_s * 1e6)
        self._lw.write_raw(topic, data, t_us * 1000, t_us)

    def note(self, t_s: float, text: str, level: int = LOG_WARNING) -> None:
        t_us = round(t_s * 1e6)
        self._lw.write(FG_LOG, log_line(t_us, level, text, "sitl"), t_us * 1000)

    def close(self) -> None:
        self._lw.finish()
        self._f.close()

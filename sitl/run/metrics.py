"""Truth against what the companion achieved: the metrics.json of the contract (docs/scenarios.md).

Every number is measured over the evaluated window (from ``settle_s`` after the companion first engages, to the
end), in SI units; ``None`` where nothing can be measured yet (the companion's own estimate is not visible to the
simulator until the MCAP recorder lands; there is no path to cross-track while missions are not flown).

``nav.*`` is measured from the files: the daemon's recorded estimate (``/nav/estimate`` in its MCAP log in the run
folder) against the truth the simulator recorded (``truth.mcap``), aligned on the flight controller's clock (the
simulated time), truth interpolated linearly between loops, over the same window. A key stays ``None`` only when the
daemon does not estimate that quantity (wind, for the pass-through estimator).
"""

from __future__ import annotations

import bisect
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from companion.geo import LocalFrame, wrap_pi
from companion.logs.layout import NAV, TRUTH
from companion.logs.mcapio import scan

NAV_KEYS = ("pos_err_h_rms_m", "pos_err_v_rms_m", "vel_err_rms_mps", "roll_err_rms_deg", "pitch_err_rms_deg",
            "yaw_err_rms_deg", "wind_err_rms_mps", "gps_err_h_rms_m")
GUIDANCE_KEYS = ("xtrack_rms_m", "xtrack_max_m", "alt_err_rms_m", "airspeed_err_rms_mps", "waypoints_reached",
                 "waypoints_total", "heading_err_rms_deg", "heading_err_max_deg", "alt_err_max_m")
CONTROL_KEYS = ("setpoint_rate_hz", "setpoint_latency_p50_ms", "setpoint_latency_p99_ms", "rudder_max_abs")
TOP_KEYS = ("sim_time_s", "wall_time_s", "speed_factor")
METRIC_KEYS = frozenset(NAV_KEYS + GUIDANCE_KEYS + CONTROL_KEYS + TOP_KEYS)
AT_LEAST = frozenset({"setpoint_rate_hz", "speed_factor", "waypoints_reached"})  # thresholds that are minimums


def _rms(values: list[float]) -> float | None:
    return float(math.sqrt(np.mean(np.square(values)))) if values else None


def _max_abs(values: list[float]) -> float | None:
    return float(np.max(np.abs(values))) if values else None


@dataclass
class MetricsRecorder:
    settle_s: float
    engaged_at_s: float | None = None
    alt_err: list[float] = field(default_factory=list)
    airspeed_err: list[float] = field(default_factory=list)
    heading_err_deg: list[float] = field(default_factory=list)
    gps_err_h: list[float] = field(default_factory=list)
    rudder: list[float] = field(default_factory=list)
    latencies_ms: list[float] = field(default_factory=list)
    setpoints_in_window: int = 0
    window_start_s: float | None = None
    window_end_s: float | None = None
    nav_measured: dict[str, float | None] = field(default_factory=dict)  # nav.* from the recorded logs

    def engaged(self, t: float) -> None:
        if self.engaged_at_s is None:
            self.engaged_at_s = t

    def in_window(self, t: float) -> bool:
        return self.engaged_at_s is not None and t >= self.engaged_at_s + self.settle_s

    def sample(self, t: float, alt_err: float, airspeed_err: float, heading_err_rad: float, rudder: float) -> None:
        if not self.in_window(t):
            return
        if self.window_start_s is None:
            self.window_start_s = t
        self.window_end_s = t
        self.alt_err.append(alt_err)
        self.airspeed_err.append(airspeed_err)
        self.heading_err_deg.append(math.degrees(heading_err_rad))
        self.rudder.append(rudder)

    def gps(self, t: float, err_h_m: float) -> None:
        if self.in_window(t):
            self.gps_err_h.append(err_h_m)

    def setpoint(self, t: float, latency_ms: float | None) -> None:
        if self.in_window(t):
            self.setpoints_in_window += 1
            if latency_ms is not None:
                self.latencies_ms.append(latency_ms)

    def result(self, *, scenario: str, seed: int, sim_time_s: float, wall_time_s: float,
               thresholds: dict[str, float], extra_failures: list[str], extra: dict[str, Any]) -> dict[str, Any]:
        start, end = self.window_start_s, self.window_end_s
        span = end - start if start is not None and end is not None else 0.0
        nav: dict[str, float | None] = dict.fromkeys(NAV_KEYS)
        nav.update(self.nav_measured)
        nav["gps_err_h_rms_m"] = _rms(self.gps_err_h)
        guidance: dict[str, float | int | None] = dict.fromkeys(GUIDANCE_KEYS)
        guidance.update(
            alt_err_rms_m=_rms(self.alt_err),
            alt_err_max_m=_max_abs(self.alt_err),
            airspeed_err_rms_mps=_rms(self.airspeed_err),
            heading_err_rms_deg=_rms(self.heading_err_deg),
            heading_err_max_deg=_max_abs(self.heading_err_deg),
        )
        lat = self.latencies_ms
        control = {
            "setpoint_rate_hz": self.setpoints_in_window / span if span > 0 else None,
            "setpoint_latency_p50_ms": float(np.percentile(lat, 50)) if lat else None,
            "setpoint_latency_p99_ms": float(np.percentile(lat, 99)) if lat else None,
            "rudder_max_abs": _max_abs(self.rudder),
        }
        out: dict[str, Any] = {
            "scenario": scenario,
            "seed": seed,
            "sim_time_s": sim_time_s,
            "wall_time_s": wall_time_s,
            "speed_factor": sim_time_s / wall_time_s if wall_time_s > 0 else None,
            "nav": nav,
            "guidance": guidance,
            "control": control,
        }
        failures = list(extra_failures)
        if self.engaged_at_s is None:
            failures.append("the companion never took control")
        flat = {**nav, **guidance, **control, **{k: out[k] for k in TOP_KEYS}}
        for key, limit in sorted(thresholds.items()):
            value = flat.get(key)
            if value is None:
                failures.append(f"{key}: not measured (limit {limit:g})")
            elif key in AT_LEAST and value < limit:
                failures.append(f"{key} = {value:.3g} < {limit:g}")
            elif key not in AT_LEAST and value > limit:
                failures.append(f"{key} = {value:.3g} > {limit:g}")
        out["pass"] = not failures
        out["failures"] = failures
        out["window_s"] = [self.window_start_s, self.window_end_s]
        out["engaged_at_s"] = self.engaged_at_s
        out.update(extra)
        return out


def _records(path: Path, topic: str) -> list[dict[str, Any]]:
    return [json.loads(r.data) for r in scan(path, topics=frozenset((topic,)))]


def daemon_logs(out_dir: Path) -> list[Path]:
    """The daemon's flight logs in a run folder (a crashed daemon's ``.part`` included), oldest first."""
    return sorted([*out_dir.glob("companion-*.mcap"), *out_dir.glob("companion-*.mcap.part")])


def nav_errors(estimates: list[dict[str, Any]], truth: list[dict[str, Any]], frame: LocalFrame,
               window: tuple[float, float] | None) -> dict[str, float | None]:
    """RMS errors of recorded estimates against recorded truth (both as JSON records), on the FC clock."""
    out: dict[str, float | None] = {}
    if not estimates or len(truth) < 2:
        return out
    t_truth = [r["time_us"] for r in truth]
    h, v, vel, roll, pitch, yaw = [], [], [], [], [], []
    for e in estimates:
        t = e["time_us"]
        if window is not None and not window[0] * 1e6 <= t <= window[1] * 1e6:
            continue
        k = bisect.bisect_right(t_truth, t)
        if k == 0 or k >= len(truth):
            continue
        a, b = truth[k - 1], truth[k]
        w = (t - a["time_us"]) / (b["time_us"] - a["time_us"])

        def lerp(key: str, a: dict[str, Any] = a, b: dict[str, Any] = b, w: float = w) -> float:
            return float(a[key] + w * (b[key] - a[key]))

        def angle(key: str, a: dict[str, Any] = a, b: dict[str, Any] = b, w: float = w) -> float:
            return float(a[key] + w * wrap_pi(b[key] - a[key]))

        n_t, e_t, _ = frame.to_ned(lerp("lat_deg"), lerp("lon_deg"), lerp("alt_msl_m"))
        n_e, e_e, _ = frame.to_ned(e["lat_deg"], e["lon_deg"], e["alt_msl_m"])
        h.append(math.hypot(n_e - n_t, e_e - e_t))
        v.append(e["alt_msl_m"] - lerp("alt_msl_m"))
        vt = [a["vel_ned_mps"][i] + w * (b["vel_ned_mps"][i] - a["vel_ned_mps"][i]) for i in range(3)]
        vel.append(math.dist(e["vel_ned_mps"], vt))
        roll.append(math.degrees(wrap_pi(e["roll_rad"] - angle("roll_rad"))))
        pitch.append(math.degrees(wrap_pi(e["pitch_rad"] - angle("pitch_rad"))))
        yaw.append(math.degrees(wrap_pi(e["yaw_rad"] - angle("yaw_rad"))))
    if not h:
        return out
    out.update(pos_err_h_rms_m=_rms(h), pos_err_v_rms_m=_rms(v), vel_err_rms_mps=_rms(vel),
               roll_err_rms_deg=_rms(roll), pitch_err_rms_deg=_rms(pitch), yaw_err_rms_deg=_rms(yaw))
    return out


def nav_errors_from_logs(out_dir: Path, frame: LocalFrame, start_s: float | None,
                         end_s: float | None) -> dict[str, float | None]:
    """``nav.*`` from the daemon's MCAP logs and ``truth.mcap`` in a run folder ({} when either is missing)."""
    truth_path = out_dir / "truth.mcap"
    logs = daemon_logs(out_dir)
    if not truth_path.exists() or not logs:
        return {}
    estimates = [e for p in logs for e in _records(p, NAV)]
    window = (start_s, end_s) if start_s is not None and end_s is not None else None
    return nav_errors(estimates, _records(truth_path, TRUTH), frame, window)

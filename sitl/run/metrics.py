"""Truth against what the companion achieved: the metrics.json of the contract (docs/scenarios.md).

Every number is measured over the evaluated window (from ``settle_s`` after the companion first engages, to the
end), in SI units; ``None`` where nothing can be measured yet (the companion's own estimate is not visible to the
simulator until the MCAP recorder lands; there is no path to cross-track while missions are not flown).
"""

from __future__ import annotations

import array
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

NAV_KEYS = ("pos_err_h_rms_m", "pos_err_v_rms_m", "vel_err_rms_mps", "roll_err_rms_deg", "pitch_err_rms_deg",
            "yaw_err_rms_deg", "wind_err_rms_mps", "gps_err_h_rms_m")
GUIDANCE_KEYS = ("xtrack_rms_m", "xtrack_max_m", "alt_err_rms_m", "airspeed_err_rms_mps", "waypoints_reached",
                 "waypoints_total", "heading_err_rms_deg", "heading_err_max_deg", "alt_err_max_m")
CONTROL_KEYS = ("setpoint_rate_hz", "setpoint_latency_p50_ms", "setpoint_latency_p99_ms", "setpoint_latency_max_ms",
                "setpoint_gap_max_s", "setpoints_stale", "rudder_max_abs")
TOP_KEYS = ("sim_time_s", "wall_time_s", "speed_factor")
METRIC_KEYS = frozenset(NAV_KEYS + GUIDANCE_KEYS + CONTROL_KEYS + TOP_KEYS)
AT_LEAST = frozenset({"setpoint_rate_hz", "speed_factor", "waypoints_reached"})  # thresholds that are minimums


@dataclass
class Running:
    """RMS and largest magnitude of a stream of values, in constant memory (a two-hour flight is 360,000 loops)."""

    n: int = 0
    sum_sq: float = 0.0
    max_abs: float = 0.0

    def add(self, value: float) -> None:
        self.n += 1
        self.sum_sq += value * value
        self.max_abs = max(self.max_abs, abs(value))

    def rms(self) -> float | None:
        return math.sqrt(self.sum_sq / self.n) if self.n else None

    def max(self) -> float | None:
        return self.max_abs if self.n else None


@dataclass
class MetricsRecorder:
    settle_s: float
    engaged_at_s: float | None = None
    alt_err: Running = field(default_factory=Running)
    airspeed_err: Running = field(default_factory=Running)
    heading_err_deg: Running = field(default_factory=Running)
    gps_err_h: Running = field(default_factory=Running)
    rudder: Running = field(default_factory=Running)
    # every latency, for exact percentiles: 4 bytes a setpoint (0.7 MB for two hours at 25 Hz)
    latencies_ms: array.array[float] = field(default_factory=lambda: array.array("f"))
    setpoints_in_window: int = 0
    setpoints_stale: int = 0  # in the window: answers to samples older than the deadline (misses, not setpoints)
    last_setpoint_s: float | None = None  # the newest fresh setpoint in the window
    gap_max_s: float = 0.0
    window_start_s: float | None = None
    window_end_s: float | None = None
    latency_max_ms: float | None = None  # exact (the array holds float32)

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
        self.alt_err.add(alt_err)
        self.airspeed_err.add(airspeed_err)
        self.heading_err_deg.add(math.degrees(heading_err_rad))
        self.rudder.add(rudder)

    def gps(self, t: float, err_h_m: float) -> None:
        if self.in_window(t):
            self.gps_err_h.add(err_h_m)

    def setpoint(self, t: float, latency_ms: float | None, *, stale: bool = False) -> None:
        """One accepted setpoint at simulated time ``t``. A stale one (it answers a sample older than the deadline,
        e.g. replayed after the daemon was paused) is a miss: it closes no gap and does not count in the rate; its
        latency, when known, still counts (it is what the aircraft got)."""
        if not self.in_window(t):
            return
        if latency_ms is not None:
            self.latencies_ms.append(latency_ms)
            self.latency_max_ms = latency_ms if self.latency_max_ms is None else max(self.latency_max_ms, latency_ms)
        if stale:
            self.setpoints_stale += 1
            return
        self.setpoints_in_window += 1
        self._gap_to(t)
        self.last_setpoint_s = t

    def _gap_to(self, t: float) -> None:
        since = self.last_setpoint_s if self.last_setpoint_s is not None else self.window_start_s
        if since is not None:
            self.gap_max_s = max(self.gap_max_s, t - since)

    def result(self, *, scenario: str, seed: int, sim_time_s: float, wall_time_s: float,
               thresholds: dict[str, float], extra_failures: list[str], extra: dict[str, Any]) -> dict[str, Any]:
        start, end = self.window_start_s, self.window_end_s
        span = end - start if start is not None and end is not None else 0.0
        nav: dict[str, float | None] = dict.fromkeys(NAV_KEYS)
        nav["gps_err_h_rms_m"] = self.gps_err_h.rms()
        guidance: dict[str, float | int | None] = dict.fromkeys(GUIDANCE_KEYS)
        guidance.update(
            alt_err_rms_m=self.alt_err.rms(),
            alt_err_max_m=self.alt_err.max(),
            airspeed_err_rms_mps=self.airspeed_err.rms(),
            heading_err_rms_deg=self.heading_err_deg.rms(),
            heading_err_max_deg=self.heading_err_deg.max(),
        )
        lat = np.frombuffer(self.latencies_ms, dtype=np.float32).astype(np.float64) if self.latencies_ms else None
        if end is not None:
            self._gap_to(end)  # a daemon that fell silent before the end has a gap up to the end
        control = {
            "setpoint_rate_hz": self.setpoints_in_window / span if span > 0 else None,
            "setpoint_latency_p50_ms": float(np.percentile(lat, 50)) if lat is not None else None,
            "setpoint_latency_p99_ms": float(np.percentile(lat, 99)) if lat is not None else None,
            "setpoint_latency_max_ms": self.latency_max_ms,
            "setpoint_gap_max_s": self.gap_max_s if span > 0 else None,
            "setpoints_stale": self.setpoints_stale if span > 0 else None,
            "rudder_max_abs": self.rudder.max(),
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

"""Truth against what the companion achieved: the metrics.json of the contract (docs/scenarios.md).

Every number is measured over the evaluated window (from ``settle_s`` after the companion first engages, to the
end), in SI units; ``None`` where nothing can be measured (no path to cross-track on a hold; no held heading on a
mission).

On a scenario with a ``[mission]``, ``guidance.*`` is the mission's (sitl/run/mission_metrics.py: legs, capture,
waypoints reached, loiter radius, progress), from the truth; ``guidance.infeasible_fraction`` from the daemon's
recorded diagnostics; ``guidance.fallback_s`` (``[companion] kill_at_s``) from the last setpoint the flight
controller took before the kill to its fallback (ArduPlane: the GUIDED lapse into its own loiter; PX4: the
offboard-loss mode change).

``nav.*`` is measured from the files: the daemon's recorded estimate (``/nav/estimate`` in its MCAP log in the run
folder) against the truth the simulator recorded (``truth.mcap``), aligned on the flight controller's clock (the
simulated time), truth interpolated linearly between loops, over the same window. A key stays ``None`` only when the
daemon does not estimate that quantity (wind, for the pass-through estimator).
"""

from __future__ import annotations

import array
import bisect
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from companion.geo import LocalFrame, wrap_pi
from companion.logs.layout import DIAGNOSTICS, NAV, TRUTH
from companion.logs.mcapio import scan
from sitl.run.mission_metrics import MissionTracker

NAV_KEYS = ("pos_err_h_rms_m", "pos_err_v_rms_m", "vel_err_rms_mps", "roll_err_rms_deg", "pitch_err_rms_deg",
            "yaw_err_rms_deg", "wind_err_rms_mps", "gps_err_h_rms_m")
GUIDANCE_KEYS = ("xtrack_rms_m", "xtrack_max_m", "alt_err_rms_m", "airspeed_err_rms_mps", "waypoints_reached",
                 "waypoints_total", "heading_err_rms_deg", "heading_err_max_deg", "alt_err_max_m",
                 # missions (sitl/run/mission_metrics.py): None on a hold
                 "waypoints_missed", "legs_captured", "loiter_radius_err_rms_m", "loiter_radius_err_max_m",
                 "progress_min_mps", "bank_max_deg", "airspeed_min_mps", "infeasible_fraction", "fallback_s")
CONTROL_KEYS = ("setpoint_rate_hz", "setpoint_latency_p50_ms", "setpoint_latency_p99_ms", "setpoint_latency_max_ms",
                "setpoint_gap_max_s", "setpoints_stale", "rudder_max_abs", "setpoint_rate_err_pct")
TOP_KEYS = ("sim_time_s", "wall_time_s", "speed_factor")
METRIC_KEYS = frozenset(NAV_KEYS + GUIDANCE_KEYS + CONTROL_KEYS + TOP_KEYS)
AT_LEAST = frozenset({"setpoint_rate_hz", "speed_factor", "waypoints_reached", "legs_captured", "progress_min_mps",
                      "airspeed_min_mps", "infeasible_fraction"})  # thresholds that are minimums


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
    nav_measured: dict[str, float | None] = field(default_factory=dict)  # nav.* from the recorded logs
    mission: MissionTracker | None = None  # a mission scenario: guidance.* from the legs
    guidance_measured: dict[str, float | None] = field(default_factory=dict)  # from the logs, the fallback
    setpoint_rate_configured_hz: float | None = None  # the daemon's; setpoint_rate_err_pct against it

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
        nav.update(self.nav_measured)
        nav["gps_err_h_rms_m"] = self.gps_err_h.rms()
        guidance: dict[str, float | int | None] = dict.fromkeys(GUIDANCE_KEYS)
        guidance.update(
            alt_err_rms_m=self.alt_err.rms(),
            alt_err_max_m=self.alt_err.max(),
            airspeed_err_rms_mps=self.airspeed_err.rms(),
            heading_err_rms_deg=self.heading_err_deg.rms(),
            heading_err_max_deg=self.heading_err_deg.max(),
        )
        if self.mission is not None:
            guidance.update(self.mission.result())
        guidance.update(self.guidance_measured)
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
            "setpoint_rate_err_pct": None,
        }
        rate, configured = control["setpoint_rate_hz"], self.setpoint_rate_configured_hz
        if rate is not None and configured:
            control["setpoint_rate_err_pct"] = abs(rate - configured) / configured * 100.0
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
    def rms(values: list[float]) -> float:
        return math.sqrt(math.fsum(x * x for x in values) / len(values))

    out.update(pos_err_h_rms_m=rms(h), pos_err_v_rms_m=rms(v), vel_err_rms_mps=rms(vel),
               roll_err_rms_deg=rms(roll), pitch_err_rms_deg=rms(pitch), yaw_err_rms_deg=rms(yaw))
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


def infeasible_fraction_from_logs(out_dir: Path, start_s: float | None, end_s: float | None) -> float | None:
    """The share of the daemon's recorded diagnostics in the window that carry ``guidance.infeasible`` >= 0.5 (the
    path cannot be flown in this wind); None when no record in the window carries the key."""
    n = flagged = 0
    for p in daemon_logs(out_dir):
        for rec in _records(p, DIAGNOSTICS):
            value = rec.get("values", {}).get("guidance.infeasible")
            t = rec.get("time_us", 0) / 1e6
            if value is None or (start_s is not None and t < start_s) or (end_s is not None and t > end_s):
                continue
            n += 1
            flagged += value >= 0.5
    return flagged / n if n else None

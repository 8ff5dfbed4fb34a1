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
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from companion.geo import LocalFrame, wrap_pi
from companion.logs.layout import DIAGNOSTICS, NAV, SAMPLE_TOPICS, TRUTH
from companion.logs.mcapio import scan
from companion.types import FcAttitude, FcPosition
from sitl.run.mission_metrics import MissionTracker

ERROR_KEYS = ("pos_err_h_rms_m", "pos_err_v_rms_m", "vel_err_rms_mps", "roll_err_rms_deg", "pitch_err_rms_deg",
              "yaw_err_rms_deg")
FC_KEYS = tuple(f"fc_{k}" for k in ERROR_KEYS)  # the flight controller's own estimate, scored the same way
RATIO_TOPICS = ("gps_vel", "gps_pos", "gps_hgt", "tas", "beta", "baro")
RATIO_KEYS = tuple(f"tr_{k}_p95" for k in RATIO_TOPICS)  # innovation test ratios (ins_ekf), 95th percentile
OUTAGE_KEYS = ("outage_drift_h_m", "outage_reconverge_s", "outage_jump_m")  # the first gps_dropout fault
NAV_KEYS = (*ERROR_KEYS, "wind_err_rms_mps", "gps_err_h_rms_m", "pos_err_h_over_gps", "pos_err_h_max_m", *FC_KEYS,
            *RATIO_KEYS, *OUTAGE_KEYS)
GUIDANCE_KEYS = ("xtrack_rms_m", "xtrack_max_m", "alt_err_rms_m", "airspeed_err_rms_mps", "waypoints_reached",
                 "waypoints_total", "heading_err_rms_deg", "heading_err_max_deg", "alt_err_max_m",
                 # missions (sitl/run/mission_metrics.py): None on a hold
                 "waypoints_missed", "legs_captured", "loiter_radius_err_rms_m", "loiter_radius_err_max_m",
                 "progress_min_mps", "bank_max_deg", "airspeed_min_mps", "infeasible_fraction", "fallback_s")
CONTROL_KEYS = ("setpoint_rate_hz", "setpoint_latency_p50_ms", "setpoint_latency_p99_ms", "setpoint_latency_max_ms",
                "setpoint_roundtrip_p50_ms", "setpoint_roundtrip_p99_ms", "setpoint_roundtrip_max_ms",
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
    # every latency, for exact percentiles: 4 bytes a setpoint (0.7 MB for two hours at 25 Hz). The latency: the
    # input on the wire -> the setpoint on the wire (sitl/run/lockstep.py); the round trip: the simulator's
    # end-to-end figure (the input built -> the setpoint parsed back)
    latencies_ms: array.array[float] = field(default_factory=lambda: array.array("f"))
    roundtrips_ms: array.array[float] = field(default_factory=lambda: array.array("f"))
    setpoints_in_window: int = 0
    setpoints_stale: int = 0  # in the window: answers to samples older than the deadline (misses, not setpoints)
    last_setpoint_s: float | None = None  # the newest fresh setpoint in the window
    gap_max_s: float = 0.0
    window_start_s: float | None = None
    window_end_s: float | None = None
    latency_max_ms: float | None = None  # exact (the array holds float32)
    roundtrip_max_ms: float | None = None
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

    def setpoint(self, t: float, latency_ms: float | None, *, stale: bool = False,
                 roundtrip_ms: float | None = None) -> None:
        """One accepted setpoint at simulated time ``t``. A stale one (it answers a sample older than the deadline,
        e.g. replayed after the daemon was paused) is a miss: it closes no gap and does not count in the rate; its
        latency and round trip, when known, still count (it is what the aircraft got)."""
        if not self.in_window(t):
            return
        if latency_ms is not None:
            self.latencies_ms.append(latency_ms)
            self.latency_max_ms = latency_ms if self.latency_max_ms is None else max(self.latency_max_ms, latency_ms)
        if roundtrip_ms is not None:
            self.roundtrips_ms.append(roundtrip_ms)
            self.roundtrip_max_ms = (roundtrip_ms if self.roundtrip_max_ms is None
                                     else max(self.roundtrip_max_ms, roundtrip_ms))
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
        nav["gps_err_h_rms_m"] = gps = self.gps_err_h.rms()
        ours = nav["pos_err_h_rms_m"]
        nav["pos_err_h_over_gps"] = ours / gps if ours is not None and gps else None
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
        rtt = np.frombuffer(self.roundtrips_ms, dtype=np.float32).astype(np.float64) if self.roundtrips_ms else None
        if end is not None:
            self._gap_to(end)  # a daemon that fell silent before the end has a gap up to the end
        control = {
            "setpoint_rate_hz": self.setpoints_in_window / span if span > 0 else None,
            "setpoint_latency_p50_ms": float(np.percentile(lat, 50)) if lat is not None else None,
            "setpoint_latency_p99_ms": float(np.percentile(lat, 99)) if lat is not None else None,
            "setpoint_latency_max_ms": self.latency_max_ms,
            "setpoint_roundtrip_p50_ms": float(np.percentile(rtt, 50)) if rtt is not None else None,
            "setpoint_roundtrip_p99_ms": float(np.percentile(rtt, 99)) if rtt is not None else None,
            "setpoint_roundtrip_max_ms": self.roundtrip_max_ms,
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


NAN = float("nan")


class Columns:
    """One topic's records as columns of floats (``array('d')``, NaN where a record lacks the field or holds null),
    filled as the records are read: held as JSON dicts, a 30-minute mission flight's estimates, diagnostics and FC
    samples took 371 MB and its truth 143 MB. A column's floats are the records' own, so the metrics' arithmetic is
    the same to the bit."""

    def __init__(self, names: tuple[str, ...]) -> None:
        self.names = names
        self._cols = [array.array("d") for _ in names]
        self._by_name = dict(zip(names, self._cols, strict=True))

    def add(self, row: tuple[float, ...]) -> None:
        for col, v in zip(self._cols, row, strict=True):
            col.append(v)

    def __getitem__(self, name: str) -> array.array[float]:
        return self._by_name[name]

    def __len__(self) -> int:
        return len(self._cols[0])


def _f(v: Any) -> float:
    return NAN if v is None else float(v)


def _vec(v: Any, n: int) -> tuple[float, ...]:
    return (NAN,) * n if v is None else tuple(_f(x) for x in v[:n])


# what the metrics read of each topic, and how a JSON record becomes a row of it
EST_COLS = ("time_us", "lat_deg", "lon_deg", "alt_msl_m", "vel_n", "vel_e", "vel_d", "roll_rad", "pitch_rad",
            "yaw_rad", "wind_n", "wind_e")


def _estimate_row(r: dict[str, Any], wind_key: str = "wind_ne_mps") -> tuple[float, ...]:
    return (float(r["time_us"]), r["lat_deg"], r["lon_deg"], r["alt_msl_m"], *_vec(r["vel_ned_mps"], 3),
            r["roll_rad"], r["pitch_rad"], r["yaw_rad"], *_vec(r.get(wind_key), 2))


def _truth_row(r: dict[str, Any]) -> tuple[float, ...]:
    return _estimate_row(r, "wind_ned_mps")


ATT_COLS = ("time_us", "roll_rad", "pitch_rad", "yaw_rad")
POS_COLS = ("time_us", "lat_deg", "lon_deg", "alt_msl_m", "vel_n", "vel_e", "vel_d")
DIAG_COLS = ("time_us", *(f"tr_{name}" for name in RATIO_TOPICS), "infeasible")


def _attitude_row(r: dict[str, Any]) -> tuple[float, ...]:
    return float(r["time_us"]), r["roll_rad"], r["pitch_rad"], r["yaw_rad"]


def _position_row(r: dict[str, Any]) -> tuple[float, ...]:
    return float(r["time_us"]), r["lat_deg"], r["lon_deg"], r["alt_msl_m"], *_vec(r["vel_ned_mps"], 3)


def _diagnostics_row(r: dict[str, Any]) -> tuple[float, ...]:
    values = r.get("values", {})
    return (float(r.get("time_us", 0)), *(_f(values.get(f"nav.tr_{name}")) for name in RATIO_TOPICS),
            _f(values.get("guidance.infeasible")))


def columns(records: Iterable[dict[str, Any]], names: tuple[str, ...],
            row: Callable[[dict[str, Any]], tuple[float, ...]]) -> Columns:
    out = Columns(names)
    for r in records:
        out.add(row(r))
    return out


def truth_columns(path: Path) -> Columns:
    """truth.mcap's states as columns, read as they are scanned."""
    return columns((json.loads(r.data) for r in scan(path, topics=frozenset((TRUTH,)))), EST_COLS, _truth_row)


def daemon_logs(out_dir: Path, earlier: frozenset[str] = frozenset()) -> list[Path]:
    """The daemon's flight logs in a run folder (a crashed daemon's ``.part`` included), oldest first; without those
    named in ``earlier`` (:func:`log_names`: an earlier run's in the same folder, which this run must not read)."""
    logs = [*out_dir.glob("companion-*.mcap"), *out_dir.glob("companion-*.mcap.part")]
    return sorted(p for p in logs if p.name.removesuffix(".part") not in earlier)


def log_names(out_dir: Path) -> frozenset[str]:
    """The names of the daemon's logs in a run folder now, ``.part`` dropped (a leftover the next daemon recovers
    keeps its name)."""
    return frozenset(p.name.removesuffix(".part") for p in daemon_logs(out_dir))


RECONVERGED_FOR_S = 5.0  # re-converged: the error stays below the threshold this long


@dataclass(frozen=True, slots=True)
class ErrorSeries:
    """Per-estimate errors against the interpolated truth, on the FC clock (s, m, m/s, deg)."""

    t_s: np.ndarray
    err_ne_m: np.ndarray  # (n, 2)
    err_v_m: np.ndarray
    err_vel_mps: np.ndarray
    err_att_deg: np.ndarray  # (n, 3) roll, pitch, yaw
    err_wind_mps: np.ndarray | None  # None when the estimates carry no wind


def _as_columns(records: Columns | list[dict[str, Any]], names: tuple[str, ...],
                row: Callable[[dict[str, Any]], tuple[float, ...]]) -> Columns:
    return records if isinstance(records, Columns) else columns(records, names, row)


def error_series(estimates: Columns | list[dict[str, Any]], truth: Columns | list[dict[str, Any]],
                 frame: LocalFrame) -> ErrorSeries:
    """The errors of each estimate (columns of :data:`EST_COLS`, or JSON records: lat_deg, lon_deg, alt_msl_m,
    vel_ned_mps, roll/pitch/yaw_rad, optionally wind_ne_mps) inside the truth's span, truth interpolated linearly
    (angles across the wrap)."""
    est = _as_columns(estimates, EST_COLS, _estimate_row)
    tr = _as_columns(truth, EST_COLS, _truth_row)
    t_truth = tr["time_us"]
    t_lat, t_lon, t_alt = tr["lat_deg"], tr["lon_deg"], tr["alt_msl_m"]
    t_vel = (tr["vel_n"], tr["vel_e"], tr["vel_d"])
    t_att = (tr["roll_rad"], tr["pitch_rad"], tr["yaw_rad"])
    t_wind = (tr["wind_n"], tr["wind_e"])
    e_t, e_lat, e_lon, e_alt = est["time_us"], est["lat_deg"], est["lon_deg"], est["alt_msl_m"]
    e_vel = (est["vel_n"], est["vel_e"], est["vel_d"])
    e_att = (est["roll_rad"], est["pitch_rad"], est["yaw_rad"])
    e_wind = (est["wind_n"], est["wind_e"])
    rows: list[list[float]] = []
    wind: list[float] = []
    n_truth = len(tr)
    has_wind = len(est) > 0 and not any(math.isnan(v) for v in e_wind[0])
    for i in range(len(est)) if n_truth >= 2 else ():
        t = e_t[i]
        k = bisect.bisect_right(t_truth, t)
        if k == 0 or k >= n_truth:
            continue
        a, b = k - 1, k
        w = (t - t_truth[a]) / (t_truth[b] - t_truth[a])

        def lerp(col: array.array[float], a: int = a, b: int = b, w: float = w) -> float:
            return float(col[a] + w * (col[b] - col[a]))

        def angle(col: array.array[float], a: int = a, b: int = b, w: float = w) -> float:
            return float(col[a] + w * wrap_pi(col[b] - col[a]))

        n_t, e_t_m, _ = frame.to_ned(lerp(t_lat), lerp(t_lon), lerp(t_alt))
        n_e, e_e, _ = frame.to_ned(e_lat[i], e_lon[i], e_alt[i])
        vt = [c[a] + w * (c[b] - c[a]) for c in t_vel]
        rows.append([t * 1e-6, n_e - n_t, e_e - e_t_m, e_alt[i] - lerp(t_alt),
                     math.dist([c[i] for c in e_vel], vt),
                     *(math.degrees(wrap_pi(ec[i] - angle(tc))) for ec, tc in zip(e_att, t_att, strict=True))])
        if has_wind:
            if not (math.isnan(t_wind[0][a]) or math.isnan(t_wind[0][b])):
                wt = [c[a] + w * (c[b] - c[a]) for c in t_wind]
                wind.append(math.dist([c[i] for c in e_wind], wt))
            else:
                has_wind = False
    m = np.array(rows, dtype=float).reshape(-1, 8)
    return ErrorSeries(m[:, 0], m[:, 1:3], m[:, 3], m[:, 4], m[:, 5:8],
                       np.array(wind) if has_wind and len(wind) == len(rows) else None)


def _rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(values))))


def nav_errors(estimates: Columns | list[dict[str, Any]] | ErrorSeries, truth: Columns | list[dict[str, Any]],
               frame: LocalFrame, window: tuple[float, float] | None, prefix: str = "") -> dict[str, float | None]:
    """RMS errors of recorded estimates against recorded truth (columns or JSON records, or their
    :func:`error_series` already made), on the FC clock; the wind error and the largest horizontal error too when
    ``prefix`` is empty (our estimate)."""
    s = estimates if isinstance(estimates, ErrorSeries) else error_series(estimates, truth, frame)
    sel = np.ones(s.t_s.shape, dtype=bool) if window is None else (s.t_s >= window[0]) & (s.t_s <= window[1])
    if not sel.any():
        return {}
    h = np.hypot(s.err_ne_m[sel, 0], s.err_ne_m[sel, 1])
    out: dict[str, float | None] = {
        f"{prefix}pos_err_h_rms_m": _rms(h), f"{prefix}pos_err_v_rms_m": _rms(s.err_v_m[sel]),
        f"{prefix}vel_err_rms_mps": _rms(s.err_vel_mps[sel]), f"{prefix}roll_err_rms_deg": _rms(s.err_att_deg[sel, 0]),
        f"{prefix}pitch_err_rms_deg": _rms(s.err_att_deg[sel, 1]),
        f"{prefix}yaw_err_rms_deg": _rms(s.err_att_deg[sel, 2])}
    if not prefix:
        out["pos_err_h_max_m"] = float(np.max(h))
        if s.err_wind_mps is not None:
            out["wind_err_rms_mps"] = _rms(s.err_wind_mps[sel])
    return out


def outage_errors(s: ErrorSeries, start_s: float, end_s: float) -> dict[str, float | None]:
    """A GPS outage from ``start_s`` to ``end_s``: the horizontal error at its end (the drift), the time after the
    GPS's return until the error falls below the threshold and stays there ``RECONVERGED_FOR_S`` (threshold: twice
    the RMS over the 60 s before the outage, at least 1 m; None if never), and the largest change of the error vector
    between two consecutive estimates in the 10 s after the return (a jump)."""
    h = np.hypot(s.err_ne_m[:, 0], s.err_ne_m[:, 1])
    before = (s.t_s >= start_s - 60.0) & (s.t_s < start_s)
    during = (s.t_s >= start_s) & (s.t_s <= end_s)
    after = (s.t_s > end_s) & (s.t_s <= end_s + 60.0)
    if not before.any() or not during.any() or not after.any():
        return {}
    drift = float(h[during][-1])
    threshold = max(1.0, 2.0 * _rms(h[before]))
    t_after, h_after = s.t_s[after], h[after]
    reconverge: float | None = None
    bad = h_after >= threshold
    for i in range(t_after.size):  # the first estimate from which the error stays below for RECONVERGED_FOR_S
        hold = (t_after >= t_after[i]) & (t_after <= t_after[i] + RECONVERGED_FOR_S)
        if not bad[hold].any():
            reconverge = float(t_after[i] - end_s)
            break
    near = (s.t_s >= end_s - 1.0) & (s.t_s <= end_s + 10.0)
    idx = np.nonzero(near)[0]
    jump = float(np.max(np.hypot(*np.diff(s.err_ne_m[idx], axis=0).T))) if idx.size > 1 else None
    return {"outage_drift_h_m": drift, "outage_reconverge_s": reconverge, "outage_jump_m": jump}


def ratio_p95(diagnostics: Columns | list[dict[str, Any]], window: tuple[float, float] | None
              ) -> dict[str, float | None]:
    """95th percentile of each innovation test ratio in the recorded diagnostics (``nav.tr_*``; columns of
    :data:`DIAG_COLS` or JSON records), over the window; ratios are held between fusions, so each distinct value
    counts once."""
    diag = _as_columns(diagnostics, DIAG_COLS, _diagnostics_row)
    times = diag["time_us"]
    inside = range(len(diag)) if window is None else [
        i for i, t in enumerate(times) if window[0] * 1e6 <= t <= window[1] * 1e6]
    out: dict[str, float | None] = {}
    for name in RATIO_TOPICS:
        col = diag[f"tr_{name}"]
        values: list[float] = []
        last: float | None = None
        for i in inside:
            v: float | None = col[i]
            if v is not None and math.isnan(v):
                v = None  # not in the record
            if v is not None and v != last:
                values.append(v)
            last = v
        if values:
            out[f"tr_{name}_p95"] = float(np.percentile(values, 95))
    return out


def fc_estimates(attitudes: Columns, positions: Columns) -> Columns:
    """The flight controller's estimate as estimate columns: each GLOBAL_POSITION_INT with the newest ATTITUDE."""
    t_att = attitudes["time_us"]
    att = (attitudes["roll_rad"], attitudes["pitch_rad"], attitudes["yaw_rad"])
    pos = [positions[name] for name in POS_COLS]
    out = Columns(EST_COLS)
    for i, t in enumerate(positions["time_us"]):
        k = bisect.bisect_right(t_att, t)
        if k == 0:
            continue
        out.add((*(c[i] for c in pos), *(c[k - 1] for c in att), NAN, NAN))
    return out


NAV_TOPICS = frozenset((NAV, DIAGNOSTICS, SAMPLE_TOPICS[FcAttitude], SAMPLE_TOPICS[FcPosition]))
_TOPIC_COLUMNS: dict[str, tuple[tuple[str, ...], Callable[[dict[str, Any]], tuple[float, ...]]]] = {
    NAV: (EST_COLS, _estimate_row), DIAGNOSTICS: (DIAG_COLS, _diagnostics_row),
    SAMPLE_TOPICS[FcAttitude]: (ATT_COLS, _attitude_row), SAMPLE_TOPICS[FcPosition]: (POS_COLS, _position_row)}


def daemon_records(out_dir: Path, topics: frozenset[str] = NAV_TOPICS,
                   earlier: frozenset[str] = frozenset()) -> dict[str, Columns]:
    """What the metrics read of these topics (of :data:`NAV_TOPICS`) in the daemon's logs of a run folder, as columns
    per topic, in log order (one scan; each record is reduced to its row as it is read)."""
    recs = {t: Columns(_TOPIC_COLUMNS[t][0]) for t in topics}
    rows = {t: _TOPIC_COLUMNS[t][1] for t in topics}
    for p in daemon_logs(out_dir, earlier):
        for r in scan(p, topics=topics):
            recs[r.topic].add(rows[r.topic](json.loads(r.data)))
    return recs


def nav_errors_from_logs(out_dir: Path, frame: LocalFrame, start_s: float | None, end_s: float | None,
                         outage_s: tuple[float, float] | None = None,
                         truth: Columns | None = None,
                         recs: dict[str, Columns] | None = None,
                         earlier: frozenset[str] = frozenset()) -> dict[str, float | None]:
    """``nav.*`` from the daemon's MCAP logs and ``truth.mcap`` in a run folder ({} when either is missing): ours,
    the flight controller's (``fc_*``), the test ratios' p95 and, given a GPS outage (start, end), its figures.

    ``truth``: the truth.mcap states if the caller has them already (else read back from the file); ``recs``: the
    daemon's records of :data:`NAV_TOPICS` already scanned; ``earlier``: logs of an earlier run, not read."""
    truth_path = out_dir / "truth.mcap"
    if not truth_path.exists() or not daemon_logs(out_dir, earlier):
        return {}
    if recs is None:
        recs = daemon_records(out_dir, NAV_TOPICS, earlier)
    if truth is None:
        truth = truth_columns(truth_path)
    window = (start_s, end_s) if start_s is not None and end_s is not None else None
    ours = error_series(recs[NAV], truth, frame)
    out = nav_errors(ours, truth, frame, window)
    fc = fc_estimates(recs[SAMPLE_TOPICS[FcAttitude]], recs[SAMPLE_TOPICS[FcPosition]])
    out.update(nav_errors(fc, truth, frame, window, prefix="fc_"))
    out.update(ratio_p95(recs[DIAGNOSTICS], window))
    if outage_s is not None:
        out.update(outage_errors(ours, *outage_s))
    return out


def infeasible_fraction_from_logs(out_dir: Path, start_s: float | None, end_s: float | None,
                                  diagnostics: Columns | None = None) -> float | None:
    """The share of the daemon's recorded diagnostics in the window that carry ``guidance.infeasible`` >= 0.5 (the
    path cannot be flown in this wind); None when no record in the window carries the key. ``diagnostics``: the
    daemon's diagnostics already scanned."""
    n = flagged = 0
    if diagnostics is None:
        diagnostics = daemon_records(out_dir, frozenset((DIAGNOSTICS,)))[DIAGNOSTICS]
    for t_us, value in zip(diagnostics["time_us"], diagnostics["infeasible"], strict=True):
        t = t_us / 1e6
        if math.isnan(value) or (start_s is not None and t < start_s) or (end_s is not None and t > end_s):
            continue
        n += 1
        flagged += value >= 0.5
    return flagged / n if n else None

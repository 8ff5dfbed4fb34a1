"""The skeleton's altitude hold porpoising on real ArduPlane, and the same flight replayed in our SITL.

``../shared/data/arduplane-sitl-skeleton-hold.tlog`` records the walking-skeleton daemon (heading 90, altitude 684 m
AMSL, airspeed 22 m/s, thrust trim 0.5, every other key at its default; SET_ATTITUDE_TARGET mask 132) flying real
ArduPlane 4.7 on ArduPilot's SITL ``plane``: engaged in GUIDED about 60 m above home (584 m), its pitch demand
limit-cycles between its +-15 deg limits. :func:`measure` takes the same figures from (time, value) series of either
side; :func:`recorded` reads them from the recording, :func:`simulated` flies the real daemon (in process, on the
simulated clock, through the normal lockstep runner) against our SITL with the same configuration.
"""

from __future__ import annotations

import bisect
import math
import statistics
from dataclasses import dataclass, field
from itertools import pairwise
from pathlib import Path
from typing import Any

from companion.config import CompanionConfig, parse_config
from companion.geo import LocalFrame, quat_to_euler
from companion.mavlink.tlog import read_tlog
from sitl.run.lockstep import Runner
from sitl.run.port import daemon_config
from sitl.scenario import Scenario, parse_scenario
from studies.estimator_error import ErrorLog

Series = list[tuple[float, float]]  # (seconds after the daemon engaged, value)

TARGET_ALT_M = 684.0  # the daemon's altitude target, AMSL (home 584 m + 100 m)
HOME_ALT_M = 584.0
SKELETON_HOLD = {"heading_deg": 90.0, "alt_msl_m": TARGET_ALT_M, "airspeed_mps": 22.0, "thrust_trim": 0.5}
SETTLE_S = 10.0  # figures are taken from this long after the daemon engaged
# The age of the GPS height the daemon differentiates: the recording's GPS-difference climb rate lags ArduPlane's own
# by 0.32 s (gps_climb_lag_s): ArduPilot's SITL GPS lag plus the wait for the next GPS_RAW_INT of its 5 Hz stream, which
# runs out of phase with the receiver. Our emulator streams GPS_RAW_INT in phase with its receiver, so the replay's
# receiver latency carries both: 0.165 s gives 0.30 s (asserted in the test).
LATENCY_S = 0.165
START_LAT_DEG, START_LON_DEG = -35.363262, 149.165237
# The mission law on the same flight: TECS for height and airspeed, NPFG on a leg due east (the hold's heading 90)
# to a waypoint 20 km away at the hold's altitude; [tecs] defaults but the trim throttle, the airspeed per airframe.
MISSION_EAST_M = 20_000.0
TECS_SETTLE_S = 30.0  # the 40 m climb to the target (at most 5 m/s) is over by then: figures from here


def tecs_guidance(airspeed_mps: float = 22.0, throttle_trim: float = 0.5, **tecs: float) -> dict[str, Any]:
    """The daemon's configuration sections for flying the skeleton's flight with the mission law (TECS + NPFG)."""
    return {"guidance": {"law": "mission", "airspeed_mps": airspeed_mps},
            "tecs": {"throttle_trim": throttle_trim, **tecs}}


def east_waypoint() -> tuple[float, float, float]:
    """One waypoint due east of the start at the skeleton's altitude target: [lat_deg, lon_deg, alt_m AMSL]."""
    frame = LocalFrame(START_LAT_DEG, START_LON_DEG, 0.0)
    lat, lon, _ = frame.to_geodetic(0.0, MISSION_EAST_M, 0.0)
    return (lat, lon, TARGET_ALT_M)


@dataclass(frozen=True, slots=True)
class PorpoiseFigures:
    period_s: float | None  # median time between upward crossings of the pitch demand through its mean
    cycles: int
    pitch_demand_p5_deg: float
    pitch_demand_p95_deg: float
    at_limit_fraction: float  # share of the demands within 0.5 deg of +-limit
    climb_swing_mps: float  # half the 5-95 percentile spread of the climb rate: the "+-" of the swing
    climb_p5_mps: float
    climb_p95_mps: float
    alt_err_rms_m: float
    alt_err_mean_m: float

    def row(self) -> str:
        period = "n/a" if self.period_s is None else f"{self.period_s:.2f}"
        return (f"period {period} s ({self.cycles} cycles), pitch demand p5/p95 {self.pitch_demand_p5_deg:+.1f}/"
                f"{self.pitch_demand_p95_deg:+.1f} deg, at limit {100 * self.at_limit_fraction:.0f} %, climb "
                f"+-{self.climb_swing_mps:.1f} m/s (p5 {self.climb_p5_mps:+.1f}, p95 {self.climb_p95_mps:+.1f}), "
                f"altitude error rms {self.alt_err_rms_m:.1f} m, mean {self.alt_err_mean_m:+.1f} m")


def _window(series: Series, t0: float, t1: float) -> list[float]:
    return [v for t, v in series if t0 <= t <= t1]


def _pct(values: list[float], q: float) -> float:
    s = sorted(values)
    return s[min(len(s) - 1, max(0, round(q * (len(s) - 1))))]


def measure(pitch_demand_deg: Series, climb_mps: Series, alt_err_m: Series, t0: float = SETTLE_S,
            t1: float = math.inf, limit_deg: float = 15.0) -> PorpoiseFigures:
    """The porpoise's figures between t0 and t1 (seconds after engagement); the same function for both sides."""
    demand = [(t, v) for t, v in pitch_demand_deg if t0 <= t <= t1]
    values = [v for _, v in demand]
    mean = statistics.fmean(values)
    ups = [t for (_, a), (t, b) in pairwise(demand) if a < mean <= b]
    gaps = [b - a for a, b in pairwise(ups)]
    climb = _window(climb_mps, t0, t1)
    alt = _window(alt_err_m, t0, t1)
    p5, p95 = _pct(climb, 0.05), _pct(climb, 0.95)
    return PorpoiseFigures(
        period_s=statistics.median(gaps) if gaps else None,
        cycles=len(gaps),
        pitch_demand_p5_deg=_pct(values, 0.05),
        pitch_demand_p95_deg=_pct(values, 0.95),
        at_limit_fraction=sum(abs(abs(v) - limit_deg) < 0.5 for v in values) / len(values),
        climb_swing_mps=(p95 - p5) / 2.0,
        climb_p5_mps=p5,
        climb_p95_mps=p95,
        alt_err_rms_m=math.sqrt(statistics.fmean(a * a for a in alt)),
        alt_err_mean_m=statistics.fmean(alt),
    )


@dataclass
class Flight:
    """What a porpoise is measured from, engagement at t = 0."""

    pitch_demand_deg: Series = field(default_factory=list)
    climb_mps: Series = field(default_factory=list)
    alt_err_m: Series = field(default_factory=list)
    gps_alt_m: Series = field(default_factory=list)  # GPS_RAW_INT heights as the daemon received them
    engage_alt_m: float | None = None
    duration_s: float = 0.0

    def figures(self, t0: float = SETTLE_S) -> PorpoiseFigures:
        return measure(self.pitch_demand_deg, self.climb_mps, self.alt_err_m, t0)


def recorded_flight(tlog: Path) -> Flight:
    """The recording: the daemon's demands (component 191), ArduPlane's GLOBAL_POSITION_INT (component 1)."""
    demands: list[tuple[float, float]] = []
    position: list[tuple[float, float, float]] = []
    gps: list[tuple[float, float]] = []
    for unix_us, msg in read_tlog(tlog):
        kind, comp = msg.get_type(), msg.get_srcComponent()
        if comp == 191 and kind == "SET_ATTITUDE_TARGET":
            demands.append((unix_us / 1e6, math.degrees(quat_to_euler(tuple(msg.q))[1])))
        elif comp == 1 and kind == "GLOBAL_POSITION_INT":
            position.append((unix_us / 1e6, msg.alt / 1000.0, -msg.vz / 100.0))
        elif comp == 1 and kind == "GPS_RAW_INT":
            gps.append((unix_us / 1e6, msg.alt / 1000.0))
    t_engage = demands[0][0]
    f = Flight(duration_s=demands[-1][0] - t_engage)
    f.pitch_demand_deg = [(t - t_engage, v) for t, v in demands]
    f.climb_mps = [(t - t_engage, c) for t, _, c in position if t >= t_engage]
    f.alt_err_m = [(t - t_engage, a - TARGET_ALT_M) for t, a, _ in position if t >= t_engage]
    f.gps_alt_m = [(t - t_engage, a) for t, a in gps if t >= t_engage]
    f.engage_alt_m = next(a for t, a, _ in position if t >= t_engage)
    return f


def gps_climb_lag_s(gps_alt_m: Series, climb_mps: Series, t0: float = SETTLE_S, max_s: float = 0.6) -> float:
    """How far the climb rate from differences of successive GPS heights (what the skeleton's pass-through
    estimate flies on) lags the climb rate itself: the shift, in 10 ms steps, that fits them best."""
    diff = [(t1, (a1 - a0) / (t1 - t0_)) for (t0_, a0), (t1, a1) in pairwise(gps_alt_m) if t1 > t0_ and t1 >= t0]
    times = [t for t, _ in climb_mps]
    best: tuple[float, float] | None = None
    for k in range(round(max_s / 0.01) + 1):
        shift = 0.01 * k
        errs = []
        for t, c in diff:
            i = bisect.bisect(times, t - shift)
            if 0 < i < len(times):  # the climb rate interpolated at t - shift
                (ta, va), (tb, vb) = climb_mps[i - 1], climb_mps[i]
                ref = va + (vb - va) * (t - shift - ta) / (tb - ta) if tb > ta else va
                errs.append((c - ref) ** 2)
        cost = statistics.fmean(errs)
        if best is None or cost < best[1]:
            best = (shift, cost)
    assert best is not None
    return best[0]


def skeleton_scenario(model: str = "arduplane-sitl-plane", duration_s: float = 120.0, seed: int = 1,
                      engage_alt_m: float = HOME_ALT_M + 60.0, airspeed_mps: float = 22.0,
                      mission: bool = False) -> Scenario:
    """The recording's flight as a scenario: ArduPilot's plane at 22 m/s in GUIDED ~60 m above home, ArduPilot's
    SITL GPS (5 Hz, about 85 ms latency, nearly noise-free). ``mission``: the emulated flight controller is loaded
    with the east waypoint (:func:`east_waypoint`), which the daemon's mission client downloads, as in the field."""
    data: dict[str, Any] = {
        "scenario": {"name": "skeleton-porpoise", "duration_s": duration_s, "seed": seed, "settle_s": SETTLE_S},
        "aircraft": {"model": model},
        "start": {"lat_deg": START_LAT_DEG, "lon_deg": START_LON_DEG, "alt_m": engage_alt_m,
                  "airspeed_mps": airspeed_mps, "heading_deg": 90.0, "mode": "GUIDED"},
        "sensors": {"gps": {"rate_hz": 5.0, "h_sigma_m": 0.05, "v_sigma_m": 0.05, "vel_sigma_mps": 0.02,
                            "latency_s": LATENCY_S}},
        "hold": {"heading_deg": SKELETON_HOLD["heading_deg"], "alt_m": TARGET_ALT_M, "airspeed_mps": airspeed_mps},
    }
    if mission:
        data["mission"] = {"waypoints": [list(east_waypoint())]}
        data["companion"] = {"guidance": "mission"}
    return parse_scenario(data, Path("<skeleton-porpoise>"), frozenset())


def skeleton_config(sc: Scenario, hold: dict[str, float], guidance: dict[str, Any] | None = None) -> CompanionConfig:
    """The daemon's configuration for the scenario with the recording's [hold] (thrust trim 0.5 is not a scenario
    key), or with the mission law's sections (it downloads the east mission the scenario loaded into the flight
    controller). No [record]: the study measures the flight, it keeps no flight log."""
    cfg = daemon_config(sc, "udpin:127.0.0.1:0")
    cfg["hold"] = dict(hold)
    cfg.update(guidance or {})
    return parse_config(cfg, "<skeleton-porpoise>")


class _Recorder(Runner):
    def __init__(self, sc: Scenario, out_dir: Path, hold: dict[str, float],
                 guidance: dict[str, Any] | None = None) -> None:
        # the runner's one in-process service flies this configuration (no second, throwaway service beside it)
        super().__init__(sc, out_dir, in_process=True, companion_config=skeleton_config(sc, hold, guidance))
        self.flight = Flight()
        self.errors = ErrorLog()
        self._t_engage: float | None = None

    def _send(self, msgs: list[Any]) -> None:
        if self._t_engage is not None:
            te = self.sim.time_s - self._t_engage
            self.flight.gps_alt_m += [(te, m.alt / 1000.0) for m in msgs if m.get_type() == "GPS_RAW_INT"]
        super()._send(msgs)

    def _record(self, t: float) -> None:
        super()._record(t)
        self.errors.sample(self.sim)
        fc, s = self.sim.fc, self.sim.truth
        pitch = fc.axes.get("pitch")
        if pitch is None:
            return
        if self._t_engage is None:
            self._t_engage = t
            self.flight.engage_alt_m = s.alt_msl_m
        te = t - self._t_engage
        self.flight.pitch_demand_deg.append((te, math.degrees(pitch.value)))
        self.flight.climb_mps.append((te, -s.vel_ned_mps[2]))
        self.flight.alt_err_m.append((te, s.alt_msl_m - TARGET_ALT_M))
        self.flight.duration_s = te


def simulated_flight(out_dir: Path, model: str = "arduplane-sitl-plane", duration_s: float = 120.0,
                     hold: dict[str, float] | None = None, guidance: dict[str, Any] | None = None,
                     airspeed_mps: float = 22.0) -> tuple[Flight, dict[str, Any]]:
    """Fly the real daemon (in process) against our SITL; the flight and the runner's metrics (with the flight
    controller's estimate errors under ``"fc_estimate"``). ``guidance``: the mission law's sections
    (:func:`tecs_guidance`) instead of the hold; ``airspeed_mps``: the start's (the hold's target is the hold's)."""
    sc = skeleton_scenario(model, duration_s, airspeed_mps=airspeed_mps, mission=guidance is not None)
    runner = _Recorder(sc, out_dir, dict(hold or SKELETON_HOLD), guidance)
    result = runner.run()
    result["fc_estimate"] = runner.errors.result()
    return runner.flight, result


PERIOD_BAND = 0.20  # the bands: period within 20 %, climb-rate swing within 30 % of the recording's
SWING_BAND = 0.30
AT_LIMIT_MIN = 0.5  # "slamming between its limits": at least half the demands at +-limit


def same_failure(sim: PorpoiseFigures, rec: PorpoiseFigures) -> list[str]:
    """Why ``sim`` does *not* show the recording's limit cycle (empty: it does)."""
    why = []
    if sim.period_s is None or rec.period_s is None or abs(sim.period_s / rec.period_s - 1.0) > PERIOD_BAND:
        why.append(f"period {sim.period_s} s vs the recording's {rec.period_s} s (band {PERIOD_BAND:.0%})")
    if abs(sim.climb_swing_mps / rec.climb_swing_mps - 1.0) > SWING_BAND:
        why.append(f"climb swing +-{sim.climb_swing_mps:.1f} m/s vs +-{rec.climb_swing_mps:.1f} m/s "
                   f"(band {SWING_BAND:.0%})")
    if sim.at_limit_fraction < AT_LIMIT_MIN:
        why.append(f"pitch demand at its limits {sim.at_limit_fraction:.0%} of the time (< {AT_LIMIT_MIN:.0%})")
    return why

"""Seed 1's GPS walks (chapter 3.4.1, table 3.4) simulated with our GPS error model, and the model fitted to them.

The seed's experiment: a u-blox LEA-5H at 1 Hz; fixes accepted when HDOP < 2 and more than 6 satellites; the
first accepted position, averaged, becomes the origin; the receiver is carried round a closed route for t = 5 min
and back to the start; the modulus of R_e = P_u - P_ref (ECEF, so 3-D) at the end is the position error. Table 3.4
prints 50 values, reported as 2.768 +- 0.549 m (population standard deviation, as the seed defines it).

What the seed does not give, and what we assume (each a parameter of :func:`walk`):
- the route: a square walked at 1.4 m/s, 105 m a side (420 m in 300 s). Our error model does not depend on the
  motion, so the shape and length change nothing but the truth the fixes are compared with;
- the averaging of the origin: the mean of the first 30 accepted fixes with the receiver at rest;
- the receiver had been on long enough for its error to be stationary: the error process is run at rest for
  three correlation times before the origin is taken (the model's state starts at zero, a receiver's does not);
- the site: the seed's own GPGGA sample (25.8647 N, 100.2453 W, 452.6 m), which changes nothing either;
- the error at the end: one fix, the first after 300 s, 3-D, in the local frame.

The fit: the GPS model (sitl.sensors, imported, not copied) has a stationary per-axis sigma and a correlation time
tau. One walk's final error depends on both only through sigma * sqrt(1 - exp(-T / tau)), so the walks alone can
fix one combination, not both. We take the absolute accuracy from the M8's data sheet (2.5 m CEP horizontal, GPS,
open sky: sigma = CEP / 1.1774 = 2.12 m per horizontal axis; the vertical keeps our defaults' ratio 0.8 / 0.5) and
fit tau so that the mean of the 50 simulated walks equals the seed's 2.768 m (bisection, common random numbers).

The spread cannot be fitted by any (sigma, tau): the norm of a zero-mean Gaussian 3-vector has a standard
deviation of at least 0.42 of its mean, the seed's is 0.20. Fifty independent walks cannot be that tight under a
zero-mean error; fifty consecutive 1 Hz samples after one walk can (the caption reads "50 samples of r with
respect to time"), and :func:`walk` also returns those, for the second reading.
"""

from __future__ import annotations

import math
import statistics
from dataclasses import dataclass, replace

import numpy as np

from companion.geo import LocalFrame
from sitl.plant import Truth
from sitl.sensors import AirspeedParams, BaroParams, GpsParams, ImuParams, SensorSuite

# table 3.4 as printed, row by row; the tenth entry is printed "3-13"
TABLE_3_4 = (
    1.27, 3.41, 2.19, 2.81, 2.68,
    2.12, 2.46, 3.75, 2.69, 3.13,
    2.73, 3.54, 2.96, 2.95, 3.45,
    2.06, 2.71, 3.25, 1.73, 2.93,
    2.54, 2.94, 2.48, 2.96, 2.39,
    3.69, 2.18, 2.84, 2.27, 2.68,
    1.52, 2.75, 3.27, 2.54, 2.87,
    2.83, 2.89, 2.93, 3.46, 3.32,
    3.37, 2.13, 3.35, 3.02, 2.36,
    2.95, 2.5, 2.22, 2.9, 2.45,
)  # fmt: skip
SEED_MEAN_M = 2.768
SEED_STD_M = 0.549

SITE = (25.8647270, -100.2452603, 452.6)  # table 3.2's first GPGGA: 2551.88362 N, 10014.71562 W
WALK_S = 300.0
WALK_SPEED_MPS = 1.4
ORIGIN_FIXES = 30
TAIL_SAMPLES = 50
M8_CEP_M = 2.5  # u-blox NEO-M8 data sheet, horizontal position accuracy, GPS, CEP 50 %
CEP_PER_SIGMA = 1.1774  # CEP of a circular Gaussian = sqrt(2 ln 2) sigma


def table_stats(tenth: float = 3.13) -> tuple[float, float]:
    """Mean and population std of table 3.4 with its "3-13" entry read as ``tenth``."""
    vals = list(TABLE_3_4)
    vals[9] = tenth
    return statistics.fmean(vals), statistics.pstdev(vals)


def base_params(tau_s: float, h_sigma_m: float = M8_CEP_M / CEP_PER_SIGMA) -> GpsParams:
    d = GpsParams()
    return replace(d, rate_hz=1.0, tau_s=tau_s, h_sigma_m=h_sigma_m, v_sigma_m=h_sigma_m * d.v_sigma_m / d.h_sigma_m)


def _square(t_s: float, side_m: float, speed: float) -> tuple[float, float, float, float, float]:
    """(north, east, v_north, v_east, heading) on a square walked clockwise from the origin."""
    s = (t_s * speed) % (4.0 * side_m)
    leg, x = int(s // side_m), s % side_m
    speed_legs = ((speed, 0.0), (0.0, speed), (-speed, 0.0), (0.0, -speed))
    corners = ((0.0, 0.0), (side_m, 0.0), (side_m, side_m), (0.0, side_m))
    (cn, ce), (vn, ve) = corners[leg], speed_legs[leg]
    return cn + x * vn / speed, ce + x * ve / speed, vn, ve, math.atan2(ve, vn)


def _truth(t: float, n: float, e: float, vn: float, ve: float, yaw: float) -> Truth:
    return Truth(t, (n, e, 0.0), SITE[2], (vn, ve, 0.0), (0.0, 0.0, 0.0), 0.0, 0.0, yaw, (0.0, 0.0, 0.0), 0.0,
                 None, None, 0.0, yaw, (0.0, 0.0, 0.0))


@dataclass(frozen=True, slots=True)
class Walk:
    final_error_m: float  # |last fix - averaged origin|, 3-D
    final_error_h_m: float  # horizontal only
    tail_errors_m: tuple[float, ...]  # the next TAIL_SAMPLES fixes at the start point, 1 Hz


def walk(gps: GpsParams, seed: int, *, walk_s: float = WALK_S, speed_mps: float = WALK_SPEED_MPS,
         origin_fixes: int = ORIGIN_FIXES, warmup_taus: float = 3.0) -> Walk:
    """One closed walk: warm-up at rest, origin averaged at rest, the square, the error at the start point."""
    frame = LocalFrame(*SITE)
    suite = SensorSuite(gps, ImuParams(), AirspeedParams(), BaroParams(), frame, np.random.default_rng(seed))
    dt = 1.0 / gps.rate_hz
    side = walk_s * speed_mps / 4.0
    t = 0.0

    def fix_at(truth: Truth) -> np.ndarray:
        suite.update(truth)
        g = suite.gps
        assert g is not None
        if not (g.hdop < 2.0 and g.satellites > 6):  # the seed's quality gate (our model always passes it)
            return np.full(3, math.nan)
        return np.array(frame.to_ned(g.lat_deg, g.lon_deg, g.alt_m))

    for _ in range(round(warmup_taus * gps.tau_s / dt)):
        fix_at(_truth(t, 0.0, 0.0, 0.0, 0.0, 0.0))
        t += dt
    origin = np.nanmean([fix_at(_truth(t + k * dt, 0.0, 0.0, 0.0, 0.0, 0.0)) for k in range(origin_fixes)], axis=0)
    t += origin_fixes * dt
    t0 = t
    last = origin
    while t - t0 < walk_s - 1e-9:
        t += dt
        n, e, vn, ve, yaw = _square(t - t0, side, speed_mps) if t - t0 < walk_s - 1e-9 else (0, 0, 0, 0, 0)
        last = fix_at(_truth(t, n, e, vn, ve, yaw))
    d = last - origin
    tail = []
    for k in range(TAIL_SAMPLES):
        p = fix_at(_truth(t + (k + 1) * dt, 0.0, 0.0, 0.0, 0.0, 0.0))
        tail.append(float(np.linalg.norm(p - origin)))
    return Walk(float(np.linalg.norm(d)), float(math.hypot(d[0], d[1])), tuple(tail))


@dataclass(frozen=True, slots=True)
class WalkStats:
    gps: GpsParams
    runs: int
    mean_m: float
    std_m: float  # population, as the seed computes it
    mean_h_m: float
    tail_ratio_median: float  # median over runs of (std / mean) of the 50 consecutive samples after the walk
    tail_mean_median_m: float


def walk_stats(gps: GpsParams, runs: int = 50, first_seed: int = 0) -> WalkStats:
    walks = [walk(gps, first_seed + i) for i in range(runs)]
    finals = [w.final_error_m for w in walks]
    ratios = [statistics.pstdev(w.tail_errors_m) / statistics.fmean(w.tail_errors_m) for w in walks]
    return WalkStats(gps, runs, statistics.fmean(finals), statistics.pstdev(finals),
                     statistics.fmean(w.final_error_h_m for w in walks), statistics.median(ratios),
                     statistics.median(statistics.fmean(w.tail_errors_m) for w in walks))


def fit_tau(target_mean_m: float = SEED_MEAN_M, runs: int = 50, lo_s: float = 60.0, hi_s: float = 20000.0,
            iters: int = 14) -> WalkStats:
    """The tau whose 50 walks' mean final error is the seed's (bisection in log tau, the same seeds each time)."""
    lo_mean = walk_stats(base_params(lo_s), runs).mean_m
    if lo_mean < target_mean_m:
        raise ValueError(f"even tau = {lo_s} s gives only {lo_mean:.2f} m")
    best = walk_stats(base_params(hi_s), runs)
    for _ in range(iters):
        mid = math.sqrt(lo_s * hi_s)
        st = walk_stats(base_params(mid), runs)
        if st.mean_m > target_mean_m:
            lo_s = mid
        else:
            hi_s = mid
        if abs(st.mean_m - target_mean_m) < abs(best.mean_m - target_mean_m):
            best = st
    return best


def fit_tail(target_ratio: float = SEED_STD_M / SEED_MEAN_M, target_mean_m: float = SEED_MEAN_M, runs: int = 50,
             lo_s: float = 20.0, hi_s: float = 600.0, iters: int = 10) -> WalkStats:
    """The second reading (50 consecutive samples after one walk), both parameters fitted: tau so that the median
    std / mean of the samples is the seed's (a ratio, independent of sigma), then sigma scaled to the seed's mean."""
    for _ in range(iters):
        mid = math.sqrt(lo_s * hi_s)
        if walk_stats(base_params(mid), runs).tail_ratio_median > target_ratio:
            lo_s = mid  # more wander within the 50 s: a longer correlation time
        else:
            hi_s = mid
    tau = math.sqrt(lo_s * hi_s)
    first = walk_stats(base_params(tau), runs)
    sigma = base_params(tau).h_sigma_m * target_mean_m / first.tail_mean_median_m
    return walk_stats(base_params(tau, sigma), runs)


def report(runs: int = 50, tail_fit: bool = False) -> str:
    from sitl.gps_profiles import PROFILES

    prof = PROFILES["ublox-m8-open-sky"]
    m313, s313 = table_stats(3.13)
    m413, s413 = table_stats(4.13)
    fitted = walk_stats(replace(prof, rate_hz=1.0), runs)
    default = walk_stats(replace(GpsParams(), rate_hz=1.0), runs)
    lines = [
        "## GPS walks (table 3.4) with our GPS error model",
        "",
        f"{runs} seeded closed walks of {WALK_S:g} s ({WALK_SPEED_MPS * WALK_S:g} m square), origin the mean of "
        f"{ORIGIN_FIXES} fixes at rest, error = |last fix - origin| in 3-D. *Tail*: the {TAIL_SAMPLES} consecutive "
        "1 Hz samples after one walk (the other reading of the table), median over runs.",
        "",
        "| | tau (s) | h sigma (m) | v sigma (m) | mean (m) | std (m) | std / mean | mean, horizontal (m) "
        "| tail std / mean | tail mean (m) |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
        f"| seed, as printed | | | | {SEED_MEAN_M} | {SEED_STD_M} | {SEED_STD_M / SEED_MEAN_M:.3f} | | | |",
        f"| seed table, '3-13' = 3.13 | | | | {m313:.3f} | {s313:.3f} | {s313 / m313:.3f} | | | |",
        f"| seed table, '3-13' = 4.13 | | | | {m413:.3f} | {s413:.3f} | {s413 / m413:.3f} | | | |",
    ]
    rows = [("our defaults (1 Hz)", default), ("u-blox M8 open sky (fitted to the mean, first reading)", fitted)]
    if tail_fit:
        rows.append(("both fitted to the tail (second reading)", fit_tail(runs=runs)))
    for name, st in rows:
        g = st.gps
        lines.append(
            f"| {name} | {g.tau_s:.0f} | {g.h_sigma_m:.2f} | {g.v_sigma_m:.2f} | {st.mean_m:.3f} | {st.std_m:.3f} | "
            f"{st.std_m / st.mean_m:.3f} | {st.mean_h_m:.3f} | {st.tail_ratio_median:.3f} | "
            f"{st.tail_mean_median_m:.3f} |"
        )
    return "\n".join(lines)

#!/usr/bin/env python3
"""Our INS filter vs ArduPilot's EKF2 on ArduPilot's own SITL flight, both against the simulator's truth.

Reads ../shared/data/arduplane-sitl-4.1-flight.log (or the path given), feeds its raw IMU, GPS, airspeed and baro
to our filter (companion.nav.ins_ekf), and prints, over the airborne part, the RMS errors of ours and of EKF2 (the
log's ATT + POS) against SIM, measured by the same function (companion.nav.score), beside the figures quoted in
the issue. ``--gps-delay`` sets our GPS delay (default: 0.2 s, the lag measured on this log: the GPS positions
match the truth 200 ms earlier to 5 cm RMS).

    .venv/bin/python scripts/compare_ekf2.py [LOG] [--gps-delay 0.22] [--compiled]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time
from pathlib import Path

from companion.config import NavConfig
from companion.mavlink.dataflash import DataFlashFlight, read_flight
from companion.nav.ins_ekf import InsEkf
from companion.nav.score import Score, airborne_window, score, track_of
from companion.types import ImuSample

QUOTED_EKF2 = Score(0.94, 2.96, 0.59, 0.52, 1.10, 0)  # the figures for EKF2 on this flight
DEFAULT_LOG = Path(os.environ.get("COMPANION_SHARED_DATA", Path(__file__).resolve().parents[2] / "shared" / "data")
                   ) / "arduplane-sitl-4.1-flight.log"
LOG_GPS_DELAY_S = 0.2


def run_ours(flight: DataFlashFlight, config: NavConfig) -> tuple[InsEkf, list[tuple[int, float, float, float,
                                                                                     float, float, float]]]:
    ekf = InsEkf(config)
    rows = []
    for s in flight.samples:
        ekf.update(s)
        if isinstance(s, ImuSample):
            n = ekf.estimate(s.time_us)
            if n is not None:
                rows.append((s.time_us, n.lat_deg, n.lon_deg, n.alt_msl_m, n.roll_rad, n.pitch_rad, n.yaw_rad))
    return ekf, rows


def compare(flight: DataFlashFlight, config: NavConfig) -> tuple[Score, Score, InsEkf]:
    ekf, rows = run_ours(flight, config)
    start, end = airborne_window(flight.truth)
    return score(flight.truth, track_of(rows), start, end), score(flight.truth, flight.fc, start, end), ekf


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("log", nargs="?", default=str(DEFAULT_LOG))
    ap.add_argument("--gps-delay", type=float, default=LOG_GPS_DELAY_S)
    ap.add_argument("--compiled", action="store_true", help="use the numba kernels (compiles first, ~1 min)")
    args = ap.parse_args()
    t0 = time.perf_counter()
    flight = read_flight(args.log)
    t1 = time.perf_counter()
    cfg = NavConfig(estimator="ins_ekf", compiled=args.compiled, gps_delay_s=args.gps_delay)
    ours, ekf2, ekf = compare(flight, cfg)
    t2 = time.perf_counter()
    start, end = airborne_window(flight.truth)
    print(f"{args.log}: airborne {start * 1e-6:.1f}-{end * 1e-6:.1f} s, {ours.samples} truth samples; "
          f"read {t1 - t0:.1f} s, filter {t2 - t1:.1f} s ({'compiled' if ekf.kernels.compiled else 'plain'}), "
          f"GPS delay {args.gps_delay:.3f} s")
    print("| RMS vs SIM truth | ours | EKF2 (measured here) | EKF2 (quoted) | ours / EKF2 |")
    print("| --- | --- | --- | --- | --- |")
    for f in dataclasses.fields(Score):
        if f.name == "samples":
            continue
        a, b, q = getattr(ours, f.name), getattr(ekf2, f.name), getattr(QUOTED_EKF2, f.name)
        print(f"| {f.name} | {a:.3f} | {b:.3f} | {q:.2f} | {a / b:.2f} |")
    d = ekf.diagnostics()
    print(f"final wind N/E {d['wind_n_mps']:.2f}/{d['wind_e_mps']:.2f} m/s, baro offset {d['baro_offset_m']:.2f} m, "
          f"GPS resets {d['gps_resets']:.0f}, GPS rejections {d['gps_rejected']:.0f}")


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""Print the figures behind the INS filter's unit tests (tests/unit/test_ins_ekf.py): the same seeded scenarios
(coordinated flight at 20 m/s, GPS 5 Hz with 0.5 m / 0.8 m / 0.2 m/s white noise and 0.2 s delay, IMU 50 Hz), the
numbers the tests hold to thresholds.

    .venv/bin/python scripts/ins_figures.py
"""

from __future__ import annotations

import dataclasses
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from tests.unit.ins_sim import Scenario
from tests.unit.test_ins_ekf import BASE, after, fly, rms


def main() -> None:
    run = fly(Scenario(duration_s=90.0, turns=()))
    sel = after(run, 20.0)
    print(f"straight flight, after 20 s: horizontal RMS {rms(np.hypot(*run.pos_err[sel, :2].T)):.3f} m, "
          f"velocity RMS {rms(np.linalg.norm(run.vel_err[sel], axis=1)):.3f} m/s, roll/pitch RMS "
          f"{rms(run.att_err_deg[sel, 0]):.3f}/{rms(run.att_err_deg[sel, 1]):.3f} deg, mean NEES (6 dof) "
          f"{np.mean(run.nees[sel]):.2f}, share above chi2 99.9 % {np.mean(run.nees[sel] > 22.46):.3f}, "
          f"95th percentile of the GPS position test ratio "
          f"{np.percentile([d['tr_gps_pos'] for d in np.array(run.diag)[sel]], 95):.3f}")
    step = (0.0, 0.004, -0.006)
    run = fly(Scenario(duration_s=150.0, turns=((40.0, 30.0, 0.15), (100.0, 30.0, -0.15)),
                       gyro_bias_step=(30.0, step)))
    x = run.ekf.state()
    print(f"gyro bias step {step} rad/s at 30 s: learnt {tuple(round(float(v), 4) for v in x[10:13])} at 150 s, "
          f"yaw RMS after 120 s {rms(run.att_err_deg[after(run, 120.0), 2]):.3f} deg")
    wind = (4.0, -3.0)
    run = fly(Scenario(duration_s=90.0, wind_ne_mps=wind, turns=((30.0, 40.0, 0.15),)))
    b, f = run.diag[int(np.searchsorted(run.t_s, 29.0))], run.diag[-1]
    print(f"wind {wind}: before the turn ({b['wind_n_mps']:.2f}, {b['wind_e_mps']:.2f}), after "
          f"({f['wind_n_mps']:.2f}, {f['wind_e_mps']:.2f}) m/s, sigma {math.sqrt(f['var_wind_n']):.2f} m/s; "
          f"yaw RMS after 75 s {rms(run.att_err_deg[after(run, 75.0), 2]):.3f} deg")
    run = fly(Scenario(duration_s=150.0, wind_ne_mps=(3.0, 2.0), turns=((30.0, 40.0, 0.15), (85.0, 20.0, -0.1)),
                       gps_outage=(80.0, 110.0)))
    i0, i1 = int(np.searchsorted(run.t_s, 80.0)), int(np.searchsorted(run.t_s, 110.0))
    drift = float(np.hypot(*run.pos_err[i1 - 1, :2]))
    steps = np.linalg.norm(np.diff(run.pos_out[i1 - 5:], axis=0), axis=1)
    print(f"30 s GPS outage (in a turn, wind 3.6 m/s): drift {drift:.2f} m, "
          f"sigma_N {math.sqrt(run.var_pn[i1 - 1]):.2f} m "
          f"(from {math.sqrt(run.var_pn[i0]):.2f} m), after return max horizontal error from 10 s "
          f"{np.max(np.hypot(*run.pos_err[after(run, 120.0), :2].T)):.2f} m, largest output step "
          f"{np.max(steps):.2f} m per 0.2 s")
    run = fly(Scenario(duration_s=80.0, gps_jump=(50.0, 55.0, 50.0)))
    f = run.diag[-1]
    print(f"50 m glitch for 5 s: max horizontal error {np.max(np.hypot(*run.pos_err[after(run, 49.0), :2].T)):.2f} m, "
          f"{f['gps_rejected']:.0f} fixes rejected, {f['gps_resets']:.0f} resets")
    run = fly(Scenario(duration_s=90.0, gps_jump=(50.0, 200.0, 50.0)), dataclasses.replace(BASE, gps_retry_s=5.0))
    f = run.diag[-1]
    print(f"lasting 50 m jump (retry 5 s): {f['gps_resets']:.0f} reset, north error after 70 s vs the shifted GPS "
          f"{np.max(np.abs(run.pos_err[after(run, 70.0), 0] - 50.0)):.2f} m max")
    for hz in (25.0, 250.0):
        run = fly(Scenario(duration_s=70.0, imu_hz=hz, turns=((30.0, 30.0, 0.2),)))
        sel = after(run, 20.0)
        print(f"IMU {hz:.0f} Hz: horizontal RMS {rms(np.hypot(*run.pos_err[sel, :2].T)):.3f} m, roll RMS "
              f"{rms(run.att_err_deg[sel, 0]):.3f} deg, yaw RMS {rms(run.att_err_deg[sel, 2]):.3f} deg")


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""The built-in 6-DOF plant's trim, linear modes and step cost, for both airframes, next to seed 1's printed model.

    python scripts/six_dof_modes.py [--alt-m 0] [--repeats 5]

For each airframe: the level trim (speed, alpha, surfaces, throttle) at its cruise speed (XB-MIA: seed 1's 10.36 m/s;
ArduPilot's SITL plane: plane.parm's AIRSPEED_CRUISE 22 m/s), the longitudinal A (u, w, q, theta) and lateral A
(v, p, r, phi) from central differences about trim, and the modes (eigenvalue, natural frequency, damping ratio,
time constant, period). Seed 1's eq. 2.26 matrix and its eigenvalues are printed beside the XB-MIA's. Then the
physics cost: microseconds per RK4 step (5 ms) and per state derivative, medians over repeats.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np

from sitl.atmosphere import density
from sitl.plant.aero import load_six_dof_airframe
from sitl.plant.six_dof import SixDofPlant
from sitl.plant.trim import LinearModel, Mode, lateral_modes, linearise, longitudinal_modes

SEED1_A = np.array(
    [
        [-0.052208, 0.503867, 0.0, -9.81],
        [-1.89476, -9.52485, 8.81156, 0.0],
        [0.0000244488, -11.7177, -3.14465, 0.0],
        [0.0, 0.0, 1.0, 0.0],
    ]
)
AIRFRAMES = (("xb-mia-6dof", 10.36), ("arduplane-sitl-plane", 22.0))


def fmt_mode(m: Mode) -> str:
    lam = m.eigenvalue
    ev = f"{lam.real:+8.3f}" + (f" +-{lam.imag:6.3f}i" if lam.imag > 1e-9 else " " * 10)
    period = f"{m.period_s:6.2f}" if m.period_s is not None else "     -"
    grow = "" if m.stable else "  UNSTABLE (doubles in %.1f s)" % (math.log(2) * m.time_constant_s)
    return (
        f"  {m.name:<20} {ev}  wn {m.natural_freq_radps:7.3f} rad/s  zeta {m.damping_ratio:+6.3f}"
        f"  tau {m.time_constant_s:6.2f} s  period {period} s{grow}"
    )


def fmt_matrix(a: np.ndarray, labels: tuple[str, ...]) -> list[str]:
    return [f"  {lab:>5} [" + " ".join(f"{v:+9.4f}" for v in row) + " ]" for lab, row in zip(labels, a, strict=True)]


def step_cost_us(plant: SixDofPlant, repeats: int, steps: int = 2000) -> tuple[float, float, float, float]:
    """Medians: us per step(0.005) (one RK4 step and a truth record), per bare RK4 step, per state derivative,
    and wall ms per simulated second when stepped at 50 Hz (step(0.02): four RK4 substeps, one truth record)."""
    assert plant.trim_result is not None
    c = plant.trim_result.controls
    per_step, per_rk4, per_deriv, per_sim_s = [], [], [], []
    x, s, thr = list(plant.x), plant.surf_rad, plant.throttle
    calm = (0.0, 0.0, 0.0)
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(steps):
            plant.step(0.005, c)
        per_step.append((time.perf_counter() - t0) / steps * 1e6)
        t0 = time.perf_counter()
        for _ in range(steps):
            plant.model.rk4(x, 0.005, s, thr, calm, 1.225)
        per_rk4.append((time.perf_counter() - t0) / steps * 1e6)
        t0 = time.perf_counter()
        for _ in range(steps):
            plant.model.derivative(x, s, thr, calm, 1.225)
        per_deriv.append((time.perf_counter() - t0) / steps * 1e6)
        t0 = time.perf_counter()
        for _ in range(steps // 4):
            plant.step(0.02, c)
        per_sim_s.append((time.perf_counter() - t0) / (steps // 4 * 0.02) * 1e3)
    return (
        statistics.median(per_step),
        statistics.median(per_rk4),
        statistics.median(per_deriv),
        statistics.median(per_sim_s),
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--alt-m", type=float, default=0.0, help="altitude AMSL of the trim (default sea level)")
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    rho = density(args.alt_m)
    lin_by_name: dict[str, LinearModel] = {}
    for name, speed in AIRFRAMES:
        af = load_six_dof_airframe(name)
        plant = SixDofPlant(af, alt_amsl_m=args.alt_m)
        t = plant.start_at_trim(speed)
        tr = plant.model.travel_rad
        print(f"== {name}: level trim at {speed:g} m/s TAS, {args.alt_m:g} m AMSL (rho {rho:.4f} kg/m^3)")
        print(
            f"  alpha {math.degrees(t.alpha_rad):+.3f} deg  pitch {math.degrees(t.pitch_rad):+.3f} deg  "
            f"elevator {t.elevator:+.4f} ({math.degrees(t.elevator * tr[1]):+.2f} deg)  "
            f"aileron {t.aileron:+.4f}  rudder {t.rudder:+.4f}  throttle {t.throttle:.3f}  "
            f"(residual {t.residual:.1e})"
        )
        lin = linearise(plant.model, t, rho)
        lin_by_name[name] = lin
        print("  longitudinal A (u, w, q, theta):")
        print("\n".join(fmt_matrix(lin.a_lon, ("u", "w", "q", "theta"))))
        print("  longitudinal B (elevator, throttle; per unit command):")
        print("\n".join(fmt_matrix(lin.b_lon, ("u", "w", "q", "theta"))))
        print("  lateral A (v, p, r, phi):")
        print("\n".join(fmt_matrix(lin.a_lat, ("v", "p", "r", "phi"))))
        print("  lateral B (aileron, rudder; per unit command):")
        print("\n".join(fmt_matrix(lin.b_lat, ("v", "p", "r", "phi"))))
        print("  modes:")
        for m in longitudinal_modes(lin.a_lon) + lateral_modes(lin.a_lat):
            print(fmt_mode(m))
        us_step, us_rk4, us_deriv, ms_per_s = step_cost_us(plant, args.repeats)
        print(
            f"  physics cost (medians of {args.repeats}): step(5 ms) {us_step:.1f} us "
            f"({0.005e6 / us_step:.0f}x real time), of which the RK4 step {us_rk4:.1f} us "
            f"(4 state derivatives of {us_deriv:.1f} us); stepped at 50 Hz (4 substeps) {ms_per_s:.2f} ms "
            f"per simulated s ({1e3 / ms_per_s:.0f}x real time)"
        )
        print()

    print(
        "== seed 1 (eq. 2.26, V 10.36 m/s, alpha 1.0726 deg) next to the XB-MIA 6-DOF, longitudinal A (u, w, q, theta)"
    )
    ours = lin_by_name["xb-mia-6dof"].a_lon
    for lab, srow, orow in zip(("u", "w", "q", "theta"), SEED1_A, ours, strict=True):
        print(
            f"  {lab:>5} seed ["
            + " ".join(f"{v:+9.4f}" for v in srow)
            + " ]   6-DOF ["
            + " ".join(f"{v:+9.4f}" for v in orow)
            + " ]"
        )
    print("  seed 1's printed matrix:")
    for m in longitudinal_modes(SEED1_A):
        print(fmt_mode(m))
    print("  seed 1's text claims: short period -10.64 +- 9.87i, phugoid -0.0029 +- 0.99i (not its matrix's roots)")
    print("  XB-MIA 6-DOF:")
    for m in longitudinal_modes(ours):
        print(fmt_mode(m))
    # What the seed's matrix implies, with the seed's m 0.70 kg, Iyy 0.163 kg m^2, S 0.29 m^2, c 0.22 m, V 10.36 m/s
    # and sea-level density (the seed does not say which it used), from the textbook stability-axis forms
    # X_u = -rho V S CD / m (thrust constant with speed), Z_w = -rho V S (CL_a + CD) / (2 m),
    # M_w = rho V S c Cm_a / (2 Iyy), M_q = rho V S c^2 Cm_q / (4 Iyy).
    af = load_six_dof_airframe("xb-mia-6dof")
    k = 1.225 * 10.36 * 0.29
    lo = af.longitudinal
    cl_trim = 0.70 * 9.80665 / (0.5 * k * 10.36)
    cd_ours = lo.cd_p + cl_trim**2 / (math.pi * lo.oswald * af.geometry.aspect_ratio)
    implied = {
        "CD": (-SEED1_A[0, 0] * 0.70 / k, None),
        "CL_alpha + CD": (-SEED1_A[1, 1] * 2 * 0.70 / k, lo.cl_alpha + cd_ours),
        "Cm_alpha": (SEED1_A[2, 1] * 2 * 0.163 / (k * 0.22), af.longitudinal.cm_alpha),
        "Cm_q": (SEED1_A[2, 2] * 4 * 0.163 / (k * 0.22**2), af.longitudinal.cm_q),
    }
    print("  derivatives seed 1's matrix implies (sea-level density) next to the XB-MIA airframe file's:")
    for key, (seed_value, ours_value) in implied.items():
        mine = (
            f"{ours_value:+.3f}"
            if ours_value is not None
            else (f"{cd_ours:+.3f} (CDp {lo.cd_p} + induced), and the propeller's thrust falls with speed")
        )
        print(f"    {key:<14} seed {seed_value:+.3f}   6-DOF {mine}")


if __name__ == "__main__":
    main()

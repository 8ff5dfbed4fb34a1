#!/usr/bin/env python3
"""Reproduce seed 1's pitch compensator and LQR on its own model and on our 6-DOF XB-MIA, and its GPS walks.

Prints markdown tables (the seed's model and its contradictions; the compensator's margins, bandwidth and step
beside the seed's claims; the LQR; the GPS walk experiment of table 3.4 with our GPS error model) and writes
Bode and step plots (PNG) to --out. Needs the plot extra for the plots: pip install -e '.[plot]'.

    python scripts/reproduce_seed1.py --out runs/seed1
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # studies/ is not installed: it lives in the checkout

from studies import seed1_flight, seed1_gps
from studies.lincontrol import CArray, freq_response, series
from studies.seed1 import (
    A_SEED,
    B_SEED,
    CLAIMED_ROOTS,
    CLAIMS,
    COMPENSATOR,
    TF_ELEV_THETA,
    TF_THRUST_U,
    Study,
    run_study,
    scaled,
    seed_tf_from_ab,
)


def fmt_roots(roots: CArray | np.ndarray) -> str:
    seen: list[str] = []
    for r in sorted(roots, key=lambda v: (round(v.real, 6), -v.imag)):
        if r.imag < -1e-9:
            continue
        seen.append(f"{r.real:+.4g} ± {r.imag:.4g}i" if r.imag > 1e-9 else f"{r.real:+.4g}")
    return ", ".join(seen)


def fmt(x: float | None, spec: str = ".3g") -> str:
    if x is None:
        return "none"
    if math.isinf(x):
        return "∞"
    return format(x, spec)


def model_tables(study: Study) -> str:
    lines = ["## The seed's model (eq. 2.26-2.27) and ours at the same trim", ""]
    lines += ["| | eigenvalues of A (u, w, q, theta) |", "| --- | --- |"]
    claimed = np.array([CLAIMED_ROOTS[0], CLAIMED_ROOTS[0].conjugate(), CLAIMED_ROOTS[1], CLAIMED_ROOTS[1].conjugate()])
    lines.append(f"| seed, claimed | {fmt_roots(claimed)} |")
    lines.append(f"| seed, printed A | {fmt_roots(study.seed_eigs)} |")
    tr = study.our.trim
    lines.append(f"| ours (6-DOF, {tr.airspeed_mps:g} m/s, alpha {math.degrees(tr.alpha_rad):.3f} deg) | "
                 f"{fmt_roots(study.our_eigs)} |")
    lines += ["", "| transfer function | denominator roots as printed | from the printed (A, B) |",
              "| --- | --- | --- |"]
    ab_e = seed_tf_from_ab("elevator", "theta")
    ab_t = seed_tf_from_ab("thrust", "u")
    lines.append(f"| elevator -> theta, printed 1/(s²+2.56728s+13.4435) | {fmt_roots(np.roots(TF_ELEV_THETA[1]))} | "
                 f"gain {ab_e[0][0]:.4g}, poles {fmt_roots(np.roots(ab_e[1]))} |")
    lines.append(f"| thrust -> u, printed s/(s²+0.0308045s+1.94388) | {fmt_roots(np.roots(TF_THRUST_U[1]))} | "
                 f"gain {ab_t[0][0]:.4g}, poles {fmt_roots(np.roots(ab_t[1]))} |")
    lines += ["", "Our longitudinal A (u, w, q, theta) and B (elevator in rad, throttle 0..1):", "", "```"]
    for i, name in enumerate(("u", "w", "q", "theta")):
        row = "  ".join(f"{v:+9.4f}" for v in study.our.a_lon[i])
        brow = "  ".join(f"{v:+9.4f}" for v in study.our.b_lon[i])
        srow = "  ".join(f"{v:+9.4f}" for v in A_SEED[i])
        sbrow = "  ".join(f"{v:+9.5f}" for v in B_SEED[i])
        lines.append(f"{name:>5}  ours A [{row}]  B [{brow}]   seed A [{srow}]  B [{sbrow}]")
    lines.append("```")
    return "\n".join(lines)


def loop_table(study: Study) -> str:
    c = CLAIMS
    lines = [
        "## The compensator C(s) = (2661 s² + 7982 s + 5321) / (s² + 30 s) on elevator -> pitch",
        "",
        "| | k (C scaled by) | closed loop | phase margin (deg) | gain margin (dB) | gain crossover (rad/s) "
        "| -3 dB bandwidth (rad/s) | rise 10-90 % (s) | overshoot (%) | settling 2 % (s) | elevator at t=0+ per rad |",
        "| --- | ---: | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
        f"| seed's claim | 1 | stable | {c.phase_margin_deg:g} (51 reached) | {c.gain_margin_db:g} | | "
        f"{c.bandwidth_radps:g} | | | ~{c.step_s:g} | |",
    ]
    for r in study.loops:
        m, s = r.margins, r.step
        state = "stable" if r.stable else f"UNSTABLE ({fmt_roots(r.closed_poles[r.closed_poles.real >= 0])})"
        lines.append(
            f"| {r.name} | {r.gain_scale:.4g} | {state} | {fmt(m.phase_margin_deg, '.1f')} | "
            f"{fmt(m.gain_margin_db, '.1f')} | {fmt(m.gain_crossover_radps)} | {fmt(r.bandwidth_radps)} | "
            f"{fmt(s.rise_s)} | {fmt(s.overshoot_pct, '.1f')} | {fmt(s.settling_s)} | {r.effort_per_rad:.4g} |"
        )
    lines.append("")
    lines.append("Closed-loop poles: " + "; ".join(f"{r.name}: {fmt_roots(r.closed_poles)}" for r in study.loops))
    return "\n".join(lines)


def lqr_table(study: Study) -> str:
    lines = [
        "## LQR with integral action on the pitch error, Bryson's rule",
        "",
        "State maxima (all designs): u 1 m/s, w 1 m/s, q 1 rad/s, theta 10 deg, integral of the pitch error "
        "0.1 rad s. Input maxima: the input that gives 2 m/s² along x (thrust), 2 m/s² along z (flap), and the "
        "pitch acceleration of our elevator at full travel (elevator), each in its model's own unit.",
        "",
        "| model | inputs (max) | closed-loop poles | rise (s) | overshoot (%) | settling 2 % (s) "
        "| peak input per rad of step |",
        "| --- | --- | --- | ---: | ---: | ---: | --- |",
    ]
    for q in study.lqrs:
        ins = ", ".join(f"{n} ({m:.4g})" for n, m in zip(q.inputs, q.input_max, strict=True))
        peaks = ", ".join(f"{n} {p:.4g}" for n, p in zip(q.inputs, q.peak_inputs, strict=True))
        s = q.step
        lines.append(f"| {q.name} | {ins} | {fmt_roots(q.closed_poles)} | {fmt(s.rise_s)} | "
                     f"{fmt(s.overshoot_pct, '.1f')} | {fmt(s.settling_s)} | {peaks} |")
    lines.append("")
    for q in study.lqrs:
        rows = "; ".join(
            f"{n}: [" + ", ".join(f"{v:.4g}" for v in q.gain[j]) + "]" for j, n in enumerate(q.inputs)
        )
        lines.append(f"- K {q.name} (columns u, w, q, theta, ∫θ err): {rows}; closed-loop poles without w's "
                     f"column (no angle of attack measured): {fmt_roots(q.poles_without_w)}")
    return "\n".join(lines)


def flight_table(study: Study) -> str:
    lines = [
        "## The pitch loops on the nonlinear 6-DOF (servo slew 6 rad/s, 50 Hz loop, throttle held)",
        "",
        "A pitch-demand step at t = 1 s from level trim at 10.36 m/s (sitl.fc.pitch_seed1's loops, no flight "
        "controller around them).",
        "",
        "| loop | step (deg) | rise (s) | overshoot (%) | last s (deg) | limit cycle, std last 2 s (deg) "
        "| elevator range (normalised) |",
        "| --- | ---: | ---: | ---: | ---: | ---: | --- |",
    ]
    for f in study.flights:
        lines.append(f"| {f.name} | {f.step_deg:g} | {fmt(f.rise_s)} | {f.overshoot_pct:.1f} | {f.final_deg:.3f} | "
                     f"{f.limit_cycle_deg:.3f} | {f.elevator_min:+.2f} .. {f.elevator_max:+.2f} |")
    return "\n".join(lines)


def plot_flights(flights: list[seed1_flight.Flown], out: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    steps = sorted({f.step_m for f in flights}, reverse=True)
    fig, axes = plt.subplots(3, len(steps), figsize=(6 * len(steps), 9), sharex=True, squeeze=False)
    for col, step in enumerate(steps):
        for f in (f for f in flights if f.step_m == step and f.turbulence == "none"):
            axes[0][col].plot(f.t, f.alt_m, label=f.controller)
            line = axes[1][col].plot(f.t, f.pitch_deg, label=f"{f.controller} pitch")[0]
            axes[1][col].plot(f.t, f.pitch_cmd_deg, "--", color=line.get_color(), lw=0.7,
                              label=f"{f.controller} demand")
            axes[2][col].plot(f.t, f.elevator, lw=0.7, label=f.controller)
        axes[0][col].axhline(seed1_flight.START_ALT_M + step, color="k", lw=0.6)
        axes[0][col].set_title(f"altitude step {step:+g} m (calm air)")
        axes[0][col].set_ylabel("altitude AMSL (m)")
        axes[1][col].set_ylabel("pitch (deg)")
        axes[2][col].set_ylabel("elevator (normalised)")
        axes[2][col].set_xlabel("time (s)")
        for ax in (axes[0][col], axes[1][col], axes[2][col]):
            ax.grid(True, lw=0.3)
            ax.legend(fontsize=6)
    fig.tight_layout()
    path = out / "seed1-flown.png"
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def plot(study: Study, out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    paths: list[Path] = []

    def save(fig: Any, name: str) -> None:
        fig.tight_layout()
        p = out / name
        fig.savefig(p, dpi=90)
        plt.close(fig)
        paths.append(p)

    w = np.logspace(-2, 3, 2000)
    fig, (ax_m, ax_p) = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    for r in study.loops:
        plant = study.plants["ours" if r.name.startswith("ours") else r.name]
        resp = freq_response(series(scaled(COMPENSATOR, r.gain_scale), plant), w)
        ax_m.semilogx(w, 20 * np.log10(np.abs(resp)), label=r.name)
        ax_p.semilogx(w, np.degrees(np.unwrap(np.angle(resp))), label=r.name)
    ax_m.axhline(0.0, color="k", lw=0.6)
    ax_p.axhline(-180.0, color="k", lw=0.6)
    ax_m.set_ylabel("|C G| (dB)")
    ax_p.set_ylabel("phase (deg)")
    ax_p.set_xlabel("frequency (rad/s)")
    ax_m.set_title("Open loop C(s) G(s), elevator -> pitch")
    ax_m.legend()
    ax_m.grid(True, which="both", lw=0.3)
    ax_p.grid(True, which="both", lw=0.3)
    save(fig, "seed1-bode.png")

    fig, ax = plt.subplots(figsize=(8, 4.5))
    for r in study.loops:
        if r.stable:
            keep = r.t <= 3.0
            ax.plot(r.t[keep], r.y[keep], label=f"C, {r.name}")
    for q in study.lqrs:
        keep = q.t <= 3.0
        ax.plot(q.t[keep], q.y[keep], "--", label=f"LQR, {q.name}")
    ax.axhline(1.0, color="k", lw=0.6)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("pitch / pitch demand")
    ax.set_title("Unit pitch step (stable loops)")
    ax.legend(fontsize=8)
    ax.grid(True, lw=0.3)
    save(fig, "seed1-step.png")

    fig, ax = plt.subplots(figsize=(8, 4.5))
    for f in study.flights:
        ax.plot(f.t, f.pitch_deg, label=f.name)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("pitch - trim (deg)")
    ax.set_title("3 deg pitch step on the nonlinear 6-DOF XB-MIA")
    ax.legend()
    ax.grid(True, lw=0.3)
    save(fig, "seed1-6dof-step.png")

    unstable = [r for r in study.loops if not r.stable]
    if unstable:
        fig, ax = plt.subplots(figsize=(8, 4.5))
        for r in unstable:
            ax.plot(r.t, r.y, label=f"C, {r.name}")
        ax.set_xlabel("time (s)")
        ax.set_ylabel("pitch / pitch demand")
        ax.set_title("Unit pitch step: C on the printed (A, B), whose phugoid stays unstable")
        ax.legend()
        ax.grid(True, lw=0.3)
        save(fig, "seed1-step-unstable.png")
    return paths


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=Path("runs/seed1"), help="where the PNG plots go")
    parser.add_argument("--gps-runs", type=int, default=50, help="seeded walks per GPS configuration (default 50)")
    parser.add_argument("--fit-gps", action="store_true",
                        help="also re-fit the GPS model on both readings of table 3.4 (about 8 min)")
    parser.add_argument("--no-flights", action="store_true", help="skip the flown altitude steps (about 15 s)")
    parser.add_argument("--no-plots", action="store_true")
    args = parser.parse_args()
    study = run_study()
    print(model_tables(study))
    print()
    print(loop_table(study))
    print()
    print(lqr_table(study))
    print()
    print(flight_table(study))
    print()
    flights = [] if args.no_flights else seed1_flight.fly_all()
    if flights:
        print(seed1_flight.table(flights))
        print()
        print(seed1_flight.own_hold_table([seed1_flight.own_hold(c) for c in seed1_flight.CONTROLLERS]))
        print()
    print(seed1_gps.report(args.gps_runs, tail_fit=args.fit_gps))
    print()
    if args.fit_gps:
        st = seed1_gps.fit_tau(runs=args.gps_runs, lo_s=300.0, hi_s=5000.0, iters=10)
        print(f"GPS fit: tau {st.gps.tau_s:.0f} s gives a mean of {st.mean_m:.3f} m (std {st.std_m:.3f} m) over "
              f"{st.runs} walks (the seed: {seed1_gps.SEED_MEAN_M} m)")
        print()
    if not args.no_plots:
        try:
            paths = plot(study, args.out)
            if flights:
                paths.append(plot_flights(flights, args.out))
        except ImportError:
            print("matplotlib is not installed: pip install -e '.[plot]' for the plots", file=sys.stderr)
            return 0
        print("plots: " + ", ".join(str(p) for p in paths))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

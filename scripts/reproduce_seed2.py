#!/usr/bin/env python3
"""Reproduce seed 2's comparison of LKF, EKF and UKF trackers, then beat it.

Runs five scenarios x three filters x {the seed's configuration, ours} over N seeds of measurement noise, prints a
markdown table beside the seed's published one (mean absolute position error after the seed's convergence
windows), and writes PNG plots in the style of the seed's figures (real, measured, predicted, corrected).
Exit status 1 if any run diverges. Needs the plot extra: pip install -e '.[plot]'.

    python scripts/reproduce_seed2.py --seeds 20 --out runs/seed2
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # studies/ is not installed: it lives in the checkout

from companion.nav.trackers import KINDS
from studies.seed2 import SCENARIOS, RunResult, run_one, simulate_truth

NAMES = {"lkf": "LKF", "ekf": "EKF", "ukf": "UKF"}
THESIS_OVERALL = (12.25, 2.34, 1.11)  # seed 2, table 8-2


def mean_std(values: list[float]) -> str:
    if not values:
        return "diverged"
    if len(values) == 1:
        return f"{values[0]:.2f}"
    return f"{statistics.fmean(values):.2f} ± {statistics.stdev(values):.2f}"


def ranking(values: dict[str, float]) -> str:
    return " < ".join(NAMES[k] for k in sorted(values, key=values.__getitem__))


def table(results: list[RunResult], seeds: int) -> tuple[str, bool]:
    by: dict[tuple[str, str, str], list[RunResult]] = defaultdict(list)
    for r in results:
        by[(r.scenario, r.config, r.kind)].append(r)

    def maes(name: str, config: str, kind: str) -> list[float]:
        return [r.mae_m for r in by[(name, config, kind)] if r.mae_m is not None]

    lines = [
        f"Mean absolute position error (m) after the seed's windows, averaged over {seeds} seeds (± one standard "
        "deviation across seeds). *Thesis*: the seed's chapter 7. *Seed config*: the seed's filters built "
        "faithfully here. *Ours*: our configuration; *RTS*: ours smoothed offline.",
        "",
        "| phase | thesis LKF | thesis EKF | thesis UKF | seed config LKF | seed config EKF | seed config UKF "
        "| ours LKF | ours EKF | ours UKF | ours RTS | measured | best ours / best thesis |",
        "| --- | " + " | ".join(["---:"] * 12) + " |",
    ]
    all_met = True
    overall: dict[str, list[float]] = defaultdict(list)
    rank_rows = []
    for name, sc in SCENARIOS.items():
        seed_cfg = {k: maes(name, "seed", k) for k in KINDS}
        ours = {k: maes(name, "ours", k) for k in KINDS}
        rts = [r.mae_smoothed_m for r in by[(name, "ours", "ekf")] if r.mae_smoothed_m is not None]
        measured = [r.mae_measured_m for r in by[(name, "seed", "lkf")]]
        best_ours = min(statistics.fmean(v) for v in ours.values() if v)
        ratio = best_ours / sc.seed_best_m
        met = ratio <= 0.5
        all_met &= met
        for k in KINDS:
            overall[f"thesis {k}"].append(sc.seed_table[KINDS.index(k)])
            overall[f"seed {k}"].append(statistics.fmean(seed_cfg[k]) if seed_cfg[k] else float("nan"))
            overall[f"ours {k}"].append(statistics.fmean(ours[k]) if ours[k] else float("nan"))
        overall["rts"].append(statistics.fmean(rts) if rts else float("nan"))
        overall["measured"].append(statistics.fmean(measured))
        overall["best"].append(best_ours)
        cells = [f"{x:g}" for x in sc.seed_table] + [mean_std(seed_cfg[k]) for k in KINDS] + \
                [mean_std(ours[k]) for k in KINDS] + [mean_std(rts), mean_std(measured),
                                                      f"{best_ours:.2f} / {sc.seed_best_m:g} = {ratio:.2f} "
                                                      f"{'(met)' if met else '(NOT met)'}"]
        lines.append(f"| {sc.title} | " + " | ".join(cells) + " |")
        thesis_rank = ranking(dict(zip(KINDS, sc.seed_table, strict=True)))
        ours_rank = ranking({k: statistics.fmean(v) if v else float("inf") for k, v in seed_cfg.items()})
        rank_rows.append(f"| {sc.title} | {thesis_rank} | {ours_rank} | "
                         f"{'same' if thesis_rank == ours_rank else 'differs'} |")
    mean = {k: statistics.fmean(v) for k, v in overall.items()}
    # The thesis publishes 12.25 / 2.34 / 1.11 as its mean of all phases (table 8-2); the mean of its own per-phase
    # table is 16.76 / 2.35 / 1.16. We show the published figures and say so under the table.
    lines.append("| mean of all phases | " + " | ".join(
        [f"{x:.2f}" for x in THESIS_OVERALL] + [f"{mean[f'seed {k}']:.2f}" for k in KINDS]
        + [f"{mean[f'ours {k}']:.2f}" for k in KINDS]
        + [f"{mean['rts']:.2f}", f"{mean['measured']:.2f}", f"{mean['best']:.2f} / 1.11 = {mean['best'] / 1.11:.2f}"]
    ) + " |")
    own_mean = " / ".join(f"{mean['thesis ' + k]:.2f}" for k in KINDS)
    lines += ["", "The thesis's means of all phases are its published table 8-2; the mean of its per-phase figures "
              f"above is {own_mean}.", "",
              "Ranking (best first) of the seed's filters: the thesis against our faithful build of them.", "",
              "| phase | thesis | seed config here | |", "| --- | --- | --- | --- |", *rank_rows]
    return "\n".join(lines), all_met


def plot(results: list[RunResult], out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    def save(fig: Any, path: Path) -> Path:
        fig.tight_layout()
        fig.savefig(path, dpi=90)
        plt.close(fig)
        return path

    written = []
    first = {(r.scenario, r.config, r.kind): r for r in results if r.seed == 0}
    for name, sc in SCENARIOS.items():
        fig, axes = plt.subplots(3, 2, figsize=(13, 10), sharex=True)
        for row, kind in enumerate(KINDS):
            for col, config in enumerate(("seed", "ours")):
                r = first.get((name, config, kind))
                ax = axes[row][col]
                if r is None or r.diverged:
                    ax.set_title(f"{NAMES[kind]}, {config} configuration: diverged")
                    continue
                ax.plot(r.t, r.z[:, 0] - r.truth[:, 0], ".", ms=3, color="0.6", label="measured")
                ax.plot(r.t, r.prior[:, 0] - r.truth[:, 0], "-", lw=0.8, color="tab:orange", label="predicted")
                ax.plot(r.t, r.post[:, 0] - r.truth[:, 0], "-", lw=1.2, color="tab:blue", label="corrected")
                ax.axhline(0.0, color="k", lw=0.8, label="real")
                ax.axvspan(0, sc.window_s, color="0.92")
                lim = max(3.0, 1.2 * float(abs(r.post[r.t >= sc.window_s, 0] - r.truth[r.t >= sc.window_s, 0]).max()))
                ax.set_ylim(-lim, lim)
                ax.set_title(f"{NAMES[kind]}, {config} configuration: mean |error| {r.mae_m:.2f} m")
                ax.set_ylabel("x - real x (m)")
                if row == 0 and col == 0:
                    ax.legend(loc="upper right", fontsize=8, ncols=4)
        for ax in axes[-1]:
            ax.set_xlabel("time (s)")
        fig.suptitle(f"Seed 2, {sc.title}: position relative to the truth (seed 0; grey: before the seed's window)")
        written.append(save(fig, out / f"seed2-{name}.png"))
        # the trajectory itself, as the seed's figures show it
        r = first[(name, "seed", "ukf")]
        fig, ax = plt.subplots(figsize=(7, 5))
        other = 1 if sc.layout != "cruise" else None
        if other is None:
            ax.plot(r.t, r.truth[:, 0], "k-", label="real")
            ax.plot(r.t, r.z[:, 0], ".", ms=3, color="0.6", label="measured")
            ax.set_xlabel("time (s)")
            ax.set_ylabel("x (m)")
        else:
            ax.plot(r.truth[:, 0], r.truth[:, other], "k-", label="real")
            ax.plot(r.z[:, 0], r.z[:, other], ".", ms=2, color="0.6", label="measured")
            ax.set_xlabel("x (m)")
            ax.set_ylabel("h (m)" if sc.layout == "climb" else "y (m)")
            ax.axis("equal")
        ax.legend()
        ax.set_title(f"Seed 2, {sc.title}: trajectory")
        written.append(save(fig, out / f"seed2-{name}-trajectory.png"))
    return written


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, default=20, help="measurement-noise seeds per run (default 20)")
    parser.add_argument("--rate-hz", type=float, default=1.0,
                        help="measurement rate (the seed's is 1 Hz; its configuration keeps its Q per step as printed)")
    parser.add_argument("--out", type=Path, default=Path("runs/seed2"), help="where the PNG plots go")
    parser.add_argument("--scenarios", nargs="*", choices=list(SCENARIOS), help="a subset (default: all five)")
    parser.add_argument("--no-plots", action="store_true")
    args = parser.parse_args()
    if args.seeds < 1 or args.rate_hz <= 0:
        parser.error("--seeds must be >= 1 and --rate-hz > 0")
    dt = 1.0 / args.rate_hz
    names = args.scenarios or list(SCENARIOS)
    results: list[RunResult] = []
    start = time.monotonic()
    for i, name in enumerate(names, 1):
        sc = SCENARIOS[name]
        truth = simulate_truth(sc, dt)
        for config in ("seed", "ours"):
            for kind in KINDS:
                for seed in range(args.seeds):
                    results.append(run_one(sc, truth, config, kind, seed, dt))
        print(f"[{i}/{len(names)}] {sc.title}: done ({time.monotonic() - start:.0f} s)", file=sys.stderr, flush=True)
    if set(names) == set(SCENARIOS):
        text, met = table(results, args.seeds)
        print(text)
        print(f"\nTarget (best of ours <= half the thesis's best in every phase): {'met' if met else 'NOT met'}.")
    diverged = [r for r in results if r.diverged]
    for r in diverged:
        print(f"diverged: {r.scenario} {r.config} {r.kind} seed {r.seed}: {r.diverged}", file=sys.stderr)
    if not args.no_plots:
        args.out.mkdir(parents=True, exist_ok=True)
        for path in plot(results, args.out):
            print(f"wrote {path}", file=sys.stderr)
    return 1 if diverged else 0


if __name__ == "__main__":
    sys.exit(main())

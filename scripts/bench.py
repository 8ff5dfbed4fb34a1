#!/usr/bin/env python3
"""Benchmarks, side by side in one run on this machine (medians over repeats):

1. the SITL lockstep: speed factor (simulated s per wall s) of the heading-hold scenario, with the real daemon over
   UDP and with the companion in process (``sitl run --in-process``);
2. one predict + update of each seed-2 tracker (LKF, EKF, UKF) in both configurations, on the turn model.

    python scripts/bench.py [--runs 5]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # studies/ is not installed: it lives in the checkout

from companion.nav.trackers import KINDS, make_tracker  # noqa: E402
from studies import seed2  # noqa: E402


def sitl_speed(runs: int, in_process: bool = False) -> list[float]:
    factors = []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(runs):
            out = Path(tmp) / f"r{i}"
            subprocess.run([sys.executable, "-m", "sitl", "run", str(ROOT / "sitl/scenarios/heading-hold.toml"),
                            "--out", str(out), *(["--in-process"] if in_process else [])], check=True,
                           capture_output=True)
            factors.append(json.loads((out / "metrics.json").read_text())["speed_factor"])
    return factors


def tracker_step_us(config: str, kind: str, steps: int = 150) -> float:
    sc = seed2.SCENARIOS["turn"]
    truth = seed2.simulate_truth(sc)
    x0 = seed2.true_layout_state(sc, truth.state[0])
    model = seed2.seed_model(sc, truth) if config == "seed" else seed2.our_model(sc, truth, x0)
    opts = seed2.ukf_options(config, 4) if kind == "ukf" else {}
    z = seed2.measurements(sc, truth, np.random.default_rng(0))
    tracker = make_tracker(kind, model, x0, np.eye(4), **opts)
    times = []
    for k in range(1, steps):
        u = truth.inputs(k - 0.5) if config == "ours" else truth.inputs(k - 1.0)
        t0 = time.perf_counter()
        tracker.step(z[k], u, 1.0)
        times.append(time.perf_counter() - t0)
    return statistics.median(times) * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=5)
    args = parser.parse_args()
    for in_process, how in ((False, "real daemon over UDP"), (True, "companion in process")):
        factors = sitl_speed(args.runs, in_process)
        print(f"SITL heading-hold (120 s simulated, 50 Hz loop, {how}), {args.runs} runs: speed factor "
              f"median {statistics.median(factors):.1f}x (min {min(factors):.1f}, max {max(factors):.1f})")
    print("\n| tracker, turn model (4 states, 4 measurements) | seed config (us/step) | ours (us/step) | ours/seed |")
    print("| --- | ---: | ---: | ---: |")
    for kind in KINDS:
        s, o = tracker_step_us("seed", kind), tracker_step_us("ours", kind)
        print(f"| {kind.upper()} | {s:.0f} | {o:.0f} | {o / s:.1f} |")


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""One predict + update of each of seed 2's trackers (LKF, EKF, UKF), in seed 2's configuration and ours, on the
turn model (4 states, 4 measurements): median microseconds per step.

    python scripts/bench_trackers.py [--steps 150] [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # studies/ is not installed: it lives in the checkout

from companion.nav.trackers import KINDS, Kind, make_tracker  # noqa: E402
from studies import seed2  # noqa: E402


def tracker_step_us(config: str, kind: Kind, steps: int) -> float:
    sc = seed2.SCENARIOS["turn"]
    truth = seed2.simulate_truth(sc)
    x0 = seed2.true_layout_state(sc, truth.state[0])
    model = seed2.seed_model(sc, truth) if config == "seed" else seed2.our_model(sc, truth, x0)
    opts = seed2.ukf_options(config, 4) if kind == "ukf" else {}
    z = seed2.measurements(sc, truth, np.random.default_rng(0))
    tracker = make_tracker(kind, model, x0, np.eye(4), **opts)
    times = []
    for k in range(1, min(steps, len(z))):
        u = truth.inputs(k - 0.5) if config == "ours" else truth.inputs(k - 1.0)
        t0 = time.perf_counter()
        tracker.step(z[k], u, 1.0)
        times.append(time.perf_counter() - t0)
    return statistics.median(times) * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=150)
    ap.add_argument("--json", help="also write the figures here")
    args = ap.parse_args()
    results = {kind: {"seed_us": tracker_step_us("seed", kind, args.steps),
                      "ours_us": tracker_step_us("ours", kind, args.steps)} for kind in KINDS}
    print("| tracker, turn model (4 states, 4 measurements) | seed config (us/step) | ours (us/step) | ours/seed |")
    print("| --- | ---: | ---: | ---: |")
    for kind, v in results.items():
        print(f"| {kind.upper()} | {v['seed_us']:.0f} | {v['ours_us']:.0f} | {v['ours_us'] / v['seed_us']:.1f} |")
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2) + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()

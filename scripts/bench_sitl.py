#!/usr/bin/env python3
"""The SITL's speed per plant, side by side in one run on this machine (medians over repeats; not a test).

1. speed factor (simulated s per wall s of flight) of the heading hold, per plant: the point mass (``xb-mia``), the
   built-in 6-DOF (``xb-mia-6dof``) on sitl/scenarios/heading-hold.toml, JSBSim's C172 (``jsbsim:c172p``) on
   sitl/scenarios/jsbsim-c172.toml; with the real daemon over UDP in lockstep and with the companion in process;
   and with the in-process driver that hands the MAVLink messages over without bytes (``direct``: the campaigns'
   driver); "/CPU" figures are simulated seconds per CPU second of this process and the daemon child (what an idle
   core would give; the wall figures count the other users of a shared machine);
2. the physics step cost per plant: CPU microseconds per 20 ms loop of flight (``plant.step``, which builds the
   truth record) and per internal integration step;
3. a cProfile (CPU time) of one 6-DOF direct in-process run: the top functions by own time.

    python scripts/bench_sitl.py [--runs 3] [--duration 120] [--no-profile] [--plants "6-DOF,JSBSim c172p"]

Goals (issue "physics", Speed): 6-DOF over UDP >= 20x, JSBSim over UDP >= 10x, in process >= 200x on the built-in
plant. The machine is shared: compare figures from one run only.
"""

from __future__ import annotations

import argparse
import cProfile
import dataclasses
import io
import json
import os
import pstats
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sitl.plant.factory import build_plant, read_airframe  # noqa: E402
from sitl.plant.jsbsim import jsbsim_available  # noqa: E402
from sitl.run import Runner  # noqa: E402
from sitl.scenario import Scenario, load_scenario  # noqa: E402

PLANTS = {  # label: (airframe, scenario)
    "point mass": ("xb-mia", "heading-hold.toml"),
    "6-DOF": ("xb-mia-6dof", "heading-hold.toml"),
    "JSBSim c172p": ("jsbsim:c172p", "jsbsim-c172.toml"),
}


def scenario(model: str, file: str, duration_s: float) -> Scenario:
    sc = load_scenario(ROOT / "sitl" / "scenarios" / file)
    settle = min(sc.scenario.settle_s, duration_s / 2)
    return dataclasses.replace(sc, aircraft=dataclasses.replace(sc.aircraft, model=model),
                               scenario=dataclasses.replace(sc.scenario, duration_s=duration_s, settle_s=settle))


MODES = ("UDP", "in process", "direct")


def _cpu_s() -> float:
    """CPU time of this process and of its waited-for children (the UDP daemon)."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def speed_factor(sc: Scenario, mode: str) -> tuple[float, bool, float]:
    """(simulated s per wall s of flight, passed, simulated s per CPU s, simulator and daemon, for the whole run)."""
    with tempfile.TemporaryDirectory() as tmp:
        runner = Runner(sc, Path(tmp), in_process=mode != "UDP", direct=mode == "direct")
        cpu0 = _cpu_s()
        m = runner.run()
        cpu = _cpu_s() - cpu0
    return float(m["speed_factor"]), bool(m["pass"]), float(m["sim_time_s"]) / cpu


def step_cost_us(model: str, alt_m: float, airspeed_mps: float, loops: int = 1000) -> tuple[float, float]:
    """(CPU us per 20 ms loop, per internal step) of ``plant.step`` at trim (the truth record included)."""
    plant = build_plant(read_airframe(model), alt_m, airspeed_mps, 0.0, (0.0, 0.0, 0.0))
    from sitl.plant import Surfaces

    surfaces = getattr(plant, "trim_surfaces", None)
    tr = getattr(plant, "trim_result", None)
    if surfaces is None:
        surfaces = tr.controls if tr is not None else Surfaces(0.0, 0.0, 0.0, 0.5)
    per_loop, dt = (2, 0.01) if model == "xb-mia" else (1, 0.02)  # the point mass: SUBSTEPS steps per loop
    plant.step(dt, surfaces, (0.0, 0.0, 0.0))  # warm-up: the 6-DOF's kernel compiled (or loaded) outside the timing
    base = getattr(plant, "substeps", None) or getattr(plant, "fdm_steps", None) or 0
    t0 = time.process_time()  # CPU time: the machine is shared, wall time counts the other users too
    for _ in range(loops):
        for _ in range(per_loop):
            plant.step(dt, surfaces, (0.0, 0.0, 0.0))
    wall = time.process_time() - t0
    internal = (getattr(plant, "substeps", None) or getattr(plant, "fdm_steps", None) or 0) - base or loops * per_loop
    return wall / loops * 1e6, wall / internal * 1e6


def profile_six_dof(duration_s: float, top: int = 15) -> str:
    sc = scenario("xb-mia-6dof", "heading-hold.toml", duration_s)
    prof = cProfile.Profile(time.process_time)  # CPU time: on a shared machine wall time counts the others
    with tempfile.TemporaryDirectory() as tmp:
        runner = Runner(sc, Path(tmp), direct=True)
        prof.enable()
        runner.run()
        prof.disable()
    out = io.StringIO()
    stats = pstats.Stats(prof, stream=out).strip_dirs().sort_stats("tottime")
    stats.print_stats(top)
    return out.getvalue()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--duration", type=float, default=120.0, help="simulated seconds per flight")
    ap.add_argument("--no-profile", action="store_true")
    ap.add_argument("--plants", default=",".join(PLANTS), help="comma-separated labels of the plants to run")
    ap.add_argument("--json", help="also write the figures here (for scripts/bench.py)")
    args = ap.parse_args()
    figures: dict[str, Any] = {"speed": {}, "step_us": {}, "loop_us": {}}
    wanted = set(args.plants.split(","))
    plants = {k: v for k, v in PLANTS.items() if k in wanted and (not v[0].startswith("jsbsim:") or jsbsim_available())}
    if any(k in wanted and v[0].startswith("jsbsim:") for k, v in PLANTS.items()) and not jsbsim_available():
        print("(jsbsim is not installed: no JSBSim row; pip install '.[jsbsim]')")
    print(f"heading hold, {args.duration:.0f} s simulated, median of {args.runs} (min..max); pass = scenario passed")
    print("x real time: wall (min..max) / per CPU second")
    print(f"{'plant':<14}" + "".join(f" {m:>30}" for m in MODES) + f" {'us / 20 ms loop':>16} {'us / step':>10}")
    for label, (model, file) in plants.items():
        sc = scenario(model, file, args.duration)
        cells = []
        for mode in MODES:
            results = [speed_factor(sc, mode) for _ in range(args.runs)]
            f = [r[0] for r in results]
            ok = all(r[1] for r in results)
            cpu_factor = statistics.median(r[2] for r in results)
            cells.append(f"{statistics.median(f):6.1f} ({min(f):.0f}..{max(f):.0f}) / {cpu_factor:5.1f} "
                         f"{'pass' if ok else 'FAIL'}")
            figures["speed"].setdefault(label, {})[mode] = {
                "median": statistics.median(f), "min": min(f), "max": max(f), "per_cpu_s": cpu_factor, "pass": ok}
        costs = [step_cost_us(model, sc.start.alt_m, sc.start.airspeed_mps) for _ in range(args.runs)]
        loop_us = statistics.median(c[0] for c in costs)
        step_us = statistics.median(c[1] for c in costs)
        print(f"{label:<14}" + "".join(f" {c:>30}" for c in cells) + f" {loop_us:16.0f} {step_us:10.1f}", flush=True)
        figures["step_us"][label], figures["loop_us"][label] = step_us, loop_us
    if args.json:
        Path(args.json).write_text(json.dumps(figures, indent=2) + "\n", encoding="utf-8")
    if not args.no_profile:
        print(f"\ncProfile of one 6-DOF direct in-process run ({args.duration:.0f} s simulated), top 15 by own time:")
        print(profile_six_dof(args.duration))


if __name__ == "__main__":
    main()

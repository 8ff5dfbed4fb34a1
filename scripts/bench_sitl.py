#!/usr/bin/env python3
"""The SITL's speed per plant, side by side in one run on this machine (medians over repeats; not a test).

1. speed factor (simulated s per wall s of flight) of the heading hold, per plant: the point mass (``xb-mia``), the
   built-in 6-DOF (``xb-mia-6dof``) on sitl/scenarios/heading-hold.toml, JSBSim's C172 (``jsbsim:c172p``) on
   sitl/scenarios/jsbsim-c172.toml; with the real daemon over UDP in lockstep and with the companion in process;
   "in process/CPU" is the in-process run's simulated seconds per CPU second of this process (what an idle core
   would give; the wall figures count the other users of a shared machine);
2. the physics step cost per plant: CPU microseconds per 20 ms loop of flight (``plant.step``, which builds the
   truth record) and per internal integration step;
3. a cProfile of one 6-DOF in-process run: the top functions by own time.

    python scripts/bench_sitl.py [--runs 3] [--duration 120] [--no-profile]

Goals (issue "physics", Speed): 6-DOF over UDP >= 20x, JSBSim over UDP >= 10x, in process >= 200x on the built-in
plant. The machine is shared: compare figures from one run only.
"""

from __future__ import annotations

import argparse
import cProfile
import dataclasses
import io
import pstats
import statistics
import sys
import tempfile
import time
from pathlib import Path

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


def speed_factor(sc: Scenario, in_process: bool) -> tuple[float, bool, float]:
    """(simulated s per wall s of flight, passed, simulated s per CPU s of this process for the whole run)."""
    with tempfile.TemporaryDirectory() as tmp:
        runner = Runner(sc, Path(tmp), in_process=in_process)
        cpu0 = time.process_time()
        m = runner.run()
        cpu = time.process_time() - cpu0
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
    t0 = time.process_time()  # CPU time: the machine is shared, wall time counts the other users too
    for _ in range(loops):
        for _ in range(per_loop):
            plant.step(dt, surfaces, (0.0, 0.0, 0.0))
    wall = time.process_time() - t0
    internal = getattr(plant, "substeps", None) or getattr(plant, "fdm_steps", None) or loops * per_loop
    return wall / loops * 1e6, wall / internal * 1e6


def profile_six_dof(duration_s: float, top: int = 15) -> str:
    sc = scenario("xb-mia-6dof", "heading-hold.toml", duration_s)
    prof = cProfile.Profile()
    with tempfile.TemporaryDirectory() as tmp:
        runner = Runner(sc, Path(tmp), in_process=True)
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
    args = ap.parse_args()
    plants = {k: v for k, v in PLANTS.items() if not v[0].startswith("jsbsim:") or jsbsim_available()}
    if len(plants) < len(PLANTS):
        print("(jsbsim is not installed: no JSBSim row; pip install '.[jsbsim]')")
    print(f"heading hold, {args.duration:.0f} s simulated, median of {args.runs} (min..max); pass = scenario passed")
    print(f"{'plant':<14} {'UDP (x real time)':>24} {'in process (x real time)':>28} {'in process/CPU':>15} "
          f"{'us / 20 ms loop':>16} {'us / step':>10}")
    for label, (model, file) in plants.items():
        sc = scenario(model, file, args.duration)
        cells = []
        cpu_factor = 0.0
        for in_process in (False, True):
            results = [speed_factor(sc, in_process) for _ in range(args.runs)]
            f = [r[0] for r in results]
            ok = all(r[1] for r in results)
            cells.append(f"{statistics.median(f):7.1f} ({min(f):.0f}..{max(f):.0f}) {'pass' if ok else 'FAIL'}")
            cpu_factor = statistics.median(r[2] for r in results)
        costs = [step_cost_us(model, sc.start.alt_m, sc.start.airspeed_mps) for _ in range(args.runs)]
        loop_us = statistics.median(c[0] for c in costs)
        step_us = statistics.median(c[1] for c in costs)
        print(f"{label:<14} {cells[0]:>24} {cells[1]:>28} {cpu_factor:14.1f}x {loop_us:16.0f} {step_us:10.1f}",
              flush=True)
    if not args.no_profile:
        print(f"\ncProfile of one 6-DOF in-process run ({args.duration:.0f} s simulated), top 15 by own time:")
        print(profile_six_dof(args.duration))


if __name__ == "__main__":
    main()

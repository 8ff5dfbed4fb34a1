#!/usr/bin/env python3
"""Print the skeleton's porpoise on real ArduPlane next to the same flight in our SITL (the 6-DOF ArduPilot plane
flown by the emulator's ArduPlane loops, the real daemon in process), measured by one function.

    scripts/porpoise.py [DATA_DIR] [--model AIRFRAME] [--tecs --airspeed M_S --trim THROTTLE]

--tecs flies the same flight with the mission law (TECS + NPFG, [guidance] law = "mission") and measures it after
the climb (from TECS_SETTLE_S).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # studies/ is not installed: it lives in the checkout

from studies.porpoise import (  # noqa: E402
    SETTLE_S,
    SKELETON_HOLD,
    TECS_SETTLE_S,
    gps_climb_lag_s,
    recorded_flight,
    same_failure,
    simulated_flight,
    tecs_guidance,
)

DATA = Path(os.environ.get("COMPANION_SHARED_DATA", ROOT.parent / "shared" / "data"))

if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("data", nargs="?", type=Path, default=DATA)
    ap.add_argument("--model", default="arduplane-sitl-plane")
    ap.add_argument("--tecs", action="store_true", help="fly the mission law (TECS + NPFG) instead of the hold")
    ap.add_argument("--airspeed", type=float, default=22.0, help="with --tecs: airspeed target and start (m/s)")
    ap.add_argument("--trim", type=float, default=0.5, help="with --tecs: the airframe's trim throttle")
    ap.add_argument("--climb-max", type=float, default=15.0, help="with --tecs: climb at full throttle (m/s)")
    args = ap.parse_args()
    rec = recorded_flight(args.data / "arduplane-sitl-skeleton-hold.tlog")
    with tempfile.TemporaryDirectory() as tmp:
        if args.tecs:
            guidance = tecs_guidance(args.airspeed, args.trim, climb_max_mps=args.climb_max)
            sim, result = simulated_flight(Path(tmp), model=args.model, airspeed_mps=args.airspeed, guidance=guidance,
                                           hold={**SKELETON_HOLD, "airspeed_mps": args.airspeed})
        else:
            sim, result = simulated_flight(Path(tmp), model=args.model)
    r, s = rec.figures(), sim.figures(TECS_SETTLE_S if args.tecs else SETTLE_S)
    print(f"recording (real ArduPlane): {r.row()}; GPS climb lag {gps_climb_lag_s(rec.gps_alt_m, rec.climb_mps):.2f} s")
    print(f"our SITL ({args.model}): {s.row()}; GPS climb lag {gps_climb_lag_s(sim.gps_alt_m, sim.climb_mps):.2f} s")
    why = same_failure(s, r)
    print("same failure as the recording" if not why else "not the recording's failure: " + "; ".join(why))
    print(f"FC estimate against the truth: {result['fc_estimate'].row()}")
    print(f"speed factor {result['speed_factor']:.1f}x (daemon in process)")

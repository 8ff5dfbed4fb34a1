#!/usr/bin/env python3
"""The closing table of the missions issue: every sitl/scenarios/mission-*.toml flown by the flight controller's
own AUTO (``sitl run --autopilot-only``) and by the companion, one row each, as Markdown.

    .venv/bin/python scripts/mission_table.py [--out runs/missions] [--in-process] [--udp] [NAME ...]

The companion rows fly the real daemon over loopback UDP by default; ``--in-process`` flies them in process instead
(the same truth for a seed when no deadline is missed, faster, but the latency is then this process's and not shown);
both ``--in-process --udp`` give each scenario a companion row of each, the UDP one carrying the setpoint latency
p50 / p99 over UDP (the scenarios' goal: p99 <= 2 ms). Each row names the command that produced it; the runs stay in
``--out`` (metrics.json, truth.csv, logs).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
SCENARIOS = REPO / "sitl" / "scenarios"


def fmt(v: Any, spec: str = ".2f") -> str:
    return "-" if v is None else f"{v:{spec}}"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("names", nargs="*", help="scenario names (default: every mission-*.toml)")
    ap.add_argument("--out", default="runs/missions", help="where the runs go")
    ap.add_argument("--in-process", action="store_true", help="fly the companion in process (no UDP)")
    ap.add_argument("--udp", action="store_true", help="with --in-process: a companion row over UDP too (the default "
                    "without --in-process)")
    args = ap.parse_args()
    transports = (["in-process", "udp"] if args.udp else ["in-process"]) if args.in_process else ["udp"]
    names = args.names or sorted(p.stem for p in SCENARIOS.glob("mission-*.toml"))
    print("| scenario | flown by | xtrack rms / max (m) | alt rms (m) | airspeed rms (m/s) | waypoints | "
          "latency p50 / p99 (ms) | other | command |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for name in names:
        for who in ("FC AUTO", *(f"companion ({t})" for t in transports)):
            if who == "FC AUTO" and "killed" in name:
                continue  # nothing to kill: the companion is passive
            tag = "auto" if who == "FC AUTO" else "companion-" + who.split("(")[1].rstrip(")")
            out = Path(args.out) / f"{name}-{tag}"
            cmd = [sys.executable, "-m", "sitl", "run", str(SCENARIOS.relative_to(REPO) / f"{name}.toml"),
                   "--out", str(out), "--no-truth-mcap", "--no-report"]
            if who == "FC AUTO":
                cmd.append("--autopilot-only")
            elif "in-process" in who:
                cmd.append("--in-process")
            subprocess.run(cmd, cwd=REPO, capture_output=True, check=False)
            m = json.loads((REPO / out / "metrics.json").read_text()) if (REPO / out / "metrics.json").exists() \
                else None
            shown = " ".join(c if c != sys.executable else "python" for c in cmd[1:])
            if m is None:
                print(f"| {name} | {who} | (no metrics) | | | | | | `{shown}` |")
                continue
            g, c = m["guidance"], m["control"]
            other = []
            if g.get("loiter_radius_err_rms_m") is not None:
                other.append(f"loiter radius rms {g['loiter_radius_err_rms_m']:.2f} m")
            if "wind" in name:
                other.append(f"progress min {fmt(g['progress_min_mps'])} m/s, bank max {fmt(g['bank_max_deg'], '.0f')}"
                             f" deg, infeasible {fmt(g['infeasible_fraction'], '.0%')}")
            if g.get("fallback_s") is not None:
                other.append(f"fallback {g['fallback_s']:.2f} s ({m['fallback_mode']})")
            other.append("PASS" if m["pass"] else "FAIL: " + "; ".join(m["failures"]))
            latency = (f"{fmt(c['setpoint_latency_p50_ms'])} / {fmt(c['setpoint_latency_p99_ms'])}" if "udp" in who
                       else "-")
            print(f"| {name} | {who} | {fmt(g['xtrack_rms_m'])} / {fmt(g['xtrack_max_m'])} | "
                  f"{fmt(g['alt_err_rms_m'])} | {fmt(g['airspeed_err_rms_mps'])} | "
                  f"{g['waypoints_reached']}/{g['waypoints_total']} (missed {g['waypoints_missed']}) | "
                  f"{latency} | {'; '.join(other)} | `{shown}` |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/env python3
"""The daemon's footprint on this machine (issue "benchmarks", item 2; not a test): medians of a few runs.

Per configuration (the default pass-through; the INS filter with numba's kernels; the INS filter on the plain numpy
path, ``nav.compiled = false``):

- start-up: wall time from spawning ``python -m companion run`` (interpreter, imports, configuration, service) to
  its first HEARTBEAT on the wire (a ``udpout`` link to a socket of ours), and the daemon's CPU time by then (what
  an idle core would take: the wall time counts the other users of a shared machine);
- resident memory (VmRSS) idle: 3 s after that heartbeat, nobody answering;
- resident memory in flight: the peak VmRSS (VmHWM) of the same daemon flying the 6-DOF heading hold over UDP in
  lockstep for ``--duration`` simulated seconds (the sitl's ``--companion HOST:PORT``), and the modules it loaded.

    python scripts/footprint.py [--runs 3] [--duration 60] [--no-flight]

Goals: resident memory <= 60 MB idle with the INS filter and mission guidance configured; import + start to first
heartbeat <= 0.5 s. The machine is shared: compare figures from one run only.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import tomli_w

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sitl.run import Runner  # noqa: E402
from sitl.run.port import daemon_config  # noqa: E402
from sitl.scenario import Scenario, load_scenario  # noqa: E402

MISSION = {"guidance": {"law": "mission"}}
CONFIGS: dict[str, dict[str, Any]] = {  # label: the sections that differ from the scenario's daemon configuration
    "default (pass-through)": {},
    "INS filter (numba) + mission guidance": {"nav": {"estimator": "ins_ekf", "compiled": True}, **MISSION},
    "INS filter (plain numpy) + mission guidance": {"nav": {"estimator": "ins_ekf", "compiled": False}, **MISSION},
}
GOAL_CASES = {"INS filter (numba) + mission guidance", "INS filter (plain numpy) + mission guidance"}
HEAVY = ("scipy", "filterpy", "matplotlib", "jsbsim", "numba", "mavsdk")


def proc_status_kb(pid: int, key: str) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith(key + ":"):
            return int(line.split()[1])
    raise RuntimeError(f"no {key} for {pid}")


def proc_cpu_s(pid: int) -> float:
    """utime + stime of a process so far (s): what start-up costs an idle core, whatever the others are doing."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def write_config(tmp: Path, sc: Scenario, url: str, sections: dict[str, Any]) -> Path:
    data = daemon_config(sc, url)
    data.update(sections)
    path = tmp / "companion.toml"
    path.write_text(tomli_w.dumps(data), encoding="utf-8")
    return path


def spawn(cfg: Path, log: Path) -> subprocess.Popen[bytes]:
    with open(log, "wb") as logf:
        return subprocess.Popen([sys.executable, "-m", "companion", "run", "--config", str(cfg)], cwd=ROOT,
                                stdout=logf, stderr=subprocess.STDOUT)


def startup_and_idle(sc: Scenario, sections: dict[str, Any]) -> tuple[float, float, float]:
    """(wall s from spawn to the first HEARTBEAT, the daemon's CPU s by then, idle VmRSS in MB 3 s later)."""
    with tempfile.TemporaryDirectory() as tmp_s, socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        tmp = Path(tmp_s)
        sock.bind(("127.0.0.1", 0))
        # the compiled filter compiles its kernels before the link opens (11-15 s here, longer under load)
        sock.settimeout(180.0)
        cfg = write_config(tmp, sc, f"udpout:127.0.0.1:{sock.getsockname()[1]}", sections)
        t0 = time.perf_counter()
        proc = spawn(cfg, tmp / "companion.log")
        try:
            while True:
                data = sock.recv(65535)
                # MAVLink 2: magic 0xFD, msgid (3 bytes at offset 7) 0 = HEARTBEAT
                if len(data) >= 10 and data[0] == 0xFD and data[7:10] == b"\0\0\0":
                    break
            startup_s = time.perf_counter() - t0
            startup_cpu_s = proc_cpu_s(proc.pid)
            time.sleep(3.0)
            rss_mb = proc_status_kb(proc.pid, "VmRSS") / 1024
        finally:
            proc.terminate()
            proc.wait(10)
    return startup_s, startup_cpu_s, rss_mb


def in_flight(sc: Scenario, sections: dict[str, Any]) -> float:
    """The daemon's peak VmRSS (MB) over a lockstep flight against it."""
    with tempfile.TemporaryDirectory() as tmp_s:
        tmp = Path(tmp_s)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.bind(("127.0.0.1", 0))
            port = int(s.getsockname()[1])
        proc = spawn(write_config(tmp, sc, f"udpin:127.0.0.1:{port}", sections), tmp / "companion.log")
        try:
            Runner(sc, tmp / "run", companion=f"127.0.0.1:{port}", truth_mcap=False).run()
            return proc_status_kb(proc.pid, "VmHWM") / 1024
        finally:
            proc.terminate()
            proc.wait(10)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--duration", type=float, default=60.0, help="simulated seconds of the flight")
    ap.add_argument("--no-flight", action="store_true")
    ap.add_argument("--json", help="also write the figures here (for scripts/bench.py)")
    args = ap.parse_args()
    cases: list[dict[str, Any]] = []
    sc = load_scenario(ROOT / "sitl" / "scenarios" / "heading-hold.toml")
    sc = dataclasses.replace(sc, aircraft=dataclasses.replace(sc.aircraft, model="xb-mia-6dof"),
                             scenario=dataclasses.replace(sc.scenario, duration_s=args.duration,
                                                          settle_s=min(sc.scenario.settle_s, args.duration / 2)))
    print(f"companion daemon footprint, median of {args.runs} (min..max); {os.cpu_count()} CPUs, shared")
    print(f"{'configuration':<26} {'start to heartbeat (s)':>24} {'its CPU (s)':>20} {'RSS idle (MB)':>20} "
          f"{'RSS in flight peak (MB)':>26}")
    for label, sections in CONFIGS.items():
        su = [startup_and_idle(sc, sections) for _ in range(args.runs)]
        t = [x[0] for x in su]
        cpu = [x[1] for x in su]
        r = [x[2] for x in su]
        flight = "-"
        case: dict[str, Any] = {"name": label, "goal": label in GOAL_CASES, "start_to_heartbeat_s":
                                statistics.median(t), "start_cpu_s": statistics.median(cpu),
                                "rss_idle_mb": statistics.median(r), "rss_flight_mb": None}
        if not args.no_flight:
            f = [in_flight(sc, sections) for _ in range(args.runs)]
            flight = f"{statistics.median(f):.1f} ({min(f):.1f}..{max(f):.1f})"
            case["rss_flight_mb"] = statistics.median(f)
        cases.append(case)
        print(f"{label:<26} {statistics.median(t):>10.3f} ({min(t):.2f}..{max(t):.2f}) "
              f"{statistics.median(cpu):>8.3f} ({min(cpu):.2f}..{max(cpu):.2f}) "
              f"{statistics.median(r):>8.1f} ({min(r):.1f}..{max(r):.1f}) {flight:>26}", flush=True)
    print("goals: start to heartbeat <= 0.5 s; RSS idle <= 60 MB with the INS filter and mission guidance")
    if args.json:
        Path(args.json).write_text(json.dumps({"cases": cases}, indent=2) + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""Every performance figure the project claims, measured side by side in one run on this machine.

One row a figure: ours, the reference measured in the same run where there is one (filterpy, seed 2's
configuration, pymavlink's decoder, the old framer, the pipeline without recording), the ratio, and the goal. Each
section runs its own benchmark script (``scripts/bench_*.py``, ``scripts/footprint.py``) in a fresh process, so one
section's imports and caches cannot flatter another's, and reads back the figures it writes as JSON.

    python scripts/bench.py [--quick] [--only ins,trackers,...] [--json OUT] [--markdown OUT]

``--quick`` runs every section with short flights and few repeats (under a minute or two on an idle machine): CI
runs it and fails on a crash, never on a timing. Without it the full run takes 15-30 minutes. Figures are medians
over repeats (the spread is given where a section has one); the machine's load shows in them, so compare the
ratios of one run, not figures of different runs. docs/performance.md holds the table of the last full run.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = ROOT / "scripts"


@dataclass(frozen=True)
class Row:
    section: str
    figure: str
    ours: float | None
    unit: str
    reference: float | None = None
    reference_name: str = ""
    goal: str = ""
    met: bool | None = None  # None: no goal, or nothing to judge it by
    spread: str = ""  # e.g. "min..max" over the repeats
    higher_is_better: bool = False  # rates and speed factors; times, sizes and shares are better lower

    @property
    def ratio(self) -> float | None:
        """How many times better ours is than the reference (> 1: better; < 1: worse)."""
        if self.ours is None or self.reference is None or self.ours == 0 or self.reference == 0:
            return None
        return self.ours / self.reference if self.higher_is_better else self.reference / self.ours


def run_json(script: str, args: list[str], timeout_s: float) -> dict[str, Any]:
    """Run one benchmark script in its own process with ``--json FILE`` and return what it wrote."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "out.json"
        cmd = [sys.executable, str(SCRIPTS / script), *args, "--json", str(out)]
        proc = subprocess.run(cmd, check=False, capture_output=True, text=True, timeout=timeout_s, cwd=ROOT)
        if proc.returncode != 0 or not out.exists():
            raise RuntimeError(f"{' '.join(cmd)} failed (exit {proc.returncode}):\n{proc.stderr[-3000:]}")
        data: dict[str, Any] = json.loads(out.read_text(encoding="utf-8"))
        return data


def _le(value: float | None, goal: float) -> bool | None:
    return None if value is None else value <= goal


def _ge(value: float | None, goal: float) -> bool | None:
    return None if value is None else value >= goal


# -- sections ------------------------------------------------------------------------------------------------------
def ins_rows(quick: bool) -> list[Row]:
    d = run_json("bench_ins.py", ["--steps", "300" if quick else "3000"], 900)
    fast = d.get("numba") or d["plain numpy"]
    path = "numba" if d.get("numba") else "plain numpy"
    ref = d["filterpy"]
    rows = []
    for name, key, goal_us in (("IMU predict", "IMU predict", 10.0), ("GPS update", "GPS update", 20.0),
                               ("airspeed update", "airspeed update", None)):
        ours, fp = fast.get(key), ref.get(key)
        goal = f"<= {goal_us:.0f} us, >= 10x filterpy" if goal_us else ""
        met = None
        if goal_us is not None and ours is not None:
            met = ours <= goal_us and (fp is None or fp / ours >= 10.0)
        rows.append(Row("INS filter", f"{name} ({path}, 18 error states)", ours, "us", fp, "filterpy EKF", goal,
                        met))
    share = d.get("core_share_250hz", {}).get(path)
    if share is not None:
        rows.append(Row("INS filter", f"share of one core at 250 Hz IMU ({path})", 100.0 * share, "%"))
    return rows


def tracker_rows(quick: bool) -> list[Row]:
    d = run_json("bench_trackers.py", ["--steps", "60" if quick else "150"], 600)
    return [Row("seed 2 trackers", f"{kind.upper()} step, turn model", v["ours_us"], "us", v["seed_us"],
                "seed 2's configuration") for kind, v in d.items()]


def framer_rows(quick: bool) -> list[Row]:
    old_kb = 64 if quick else 256
    d = run_json("bench_framer.py", ["--repeats", "1" if quick else "3", "--old-max-kb", str(old_kb)], 900)
    rows = [Row("MAVLink in", "framer: valid frames per second (real stream, 997-byte chunks)",
                d["frames_per_s_new"], "frames/s", d["frames_per_s_old"], "the old framer", higher_is_better=True),
            Row("MAVLink in", "framer: worst case per byte over adversarial bursts of 64 KB to 1 MB",
                d["worst_us_per_byte_new"], "us/B", d.get("worst_us_per_byte_old"),
                f"the old framer, bursts <= {old_kb} KB", "linear: the same per byte at any burst size")]
    if "decode_frames_per_s" in d:
        rows.append(Row("MAVLink in", "decoder: frames to typed samples per second", d["decode_frames_per_s"],
                        "frames/s", higher_is_better=True))
    return rows


def latency_rows(quick: bool) -> list[Row]:
    """The daemon (INS filter + mission guidance) flying the rectangle, then loitering, over UDP: from the input
    message that caused a setpoint on the wire to the setpoint on the wire."""
    import tomllib

    import tomli_w

    duration = 60.0 if quick else 600.0
    sc = tomllib.loads((ROOT / "sitl/scenarios/mission-rectangle.toml").read_text(encoding="utf-8"))
    sc["scenario"]["duration_s"] = duration
    sc["companion"]["estimator"] = "ins_ekf"
    with tempfile.TemporaryDirectory() as tmp:
        scenario = Path(tmp) / "latency.toml"
        scenario.write_text(tomli_w.dumps(sc), encoding="utf-8")
        out = Path(tmp) / "run"
        cmd = [sys.executable, "-m", "sitl", "run", str(scenario), "--out", str(out), "--no-report"]
        proc = subprocess.run(cmd, check=False, capture_output=True, text=True, timeout=3600, cwd=ROOT)
        metrics_file = out / "metrics.json"
        if not metrics_file.exists():
            raise RuntimeError(f"{' '.join(cmd)} wrote no metrics (exit {proc.returncode}):\n{proc.stderr[-3000:]}")
        m = json.loads(metrics_file.read_text(encoding="utf-8"))
    c = m["control"]
    what = f"setpoint latency, INS filter + mission guidance, {duration / 60:.0f} min flight over UDP"
    rate = c.get("setpoint_rate_hz")
    return [Row("closed loop", f"{what}: p50", c.get("setpoint_latency_p50_ms"), "ms"),
            Row("closed loop", f"{what}: p99", c.get("setpoint_latency_p99_ms"), "ms", goal="<= 2 ms",
                met=_le(c.get("setpoint_latency_p99_ms"), 2.0)),
            Row("closed loop", f"{what}: max", c.get("setpoint_latency_max_ms"), "ms"),
            # the simulator's end-to-end figure beside it (its own packing, logging, wake-up and parsing included)
            Row("closed loop", "setpoint round trip in the simulator, same flight: p99",
                c.get("setpoint_roundtrip_p99_ms"), "ms"),
            Row("closed loop", "setpoint rate (configured 25 Hz)", rate, "Hz", higher_is_better=True,
                goal="within 5 % of configured", met=None if rate is None else abs(rate - 25.0) <= 1.25)]


def sitl_rows(quick: bool) -> list[Row]:
    plants = "6-DOF" if quick else "point mass,6-DOF,JSBSim c172p"
    d = run_json("bench_sitl.py", ["--runs", "1" if quick else "3", "--duration", "20" if quick else "120",
                                   "--no-profile", "--plants", plants], 3600)
    rows = []
    goals = {("6-DOF", "UDP"): 20.0, ("JSBSim c172p", "UDP"): 10.0, ("6-DOF", "direct"): 200.0}
    for plant, by_mode in d["speed"].items():
        for mode, v in by_mode.items():
            goal = goals.get((plant, mode))
            how = {"UDP": "the real daemon over UDP", "in process": "the daemon in process, MAVLink bytes",
                   "direct": "the daemon in process, MAVLink messages handed over"}.get(mode, mode)
            rows.append(Row("SITL speed", f"heading hold, {plant}, {how} (per CPU second: {v['per_cpu_s']:.0f}x)",
                            v["median"], "x real time", goal=f">= {goal:.0f}x" if goal else "",
                            met=_ge(v["median"], goal) if goal else None,
                            spread=f"{v['min']:.0f}..{v['max']:.0f}", higher_is_better=True))
        if plant in d["step_us"]:
            rows.append(Row("SITL speed", f"{plant}: physics per 20 ms loop", d["loop_us"][plant], "us"))
    return rows


def recorder_rows(quick: bool) -> list[Row]:
    args = ["--seconds", "20", "--runs", "1", "--daemon-seconds", "5"] if quick else \
        ["--seconds", "120", "--runs", "3", "--daemon-seconds", "30"]
    d = run_json("bench_recorder.py", args, 3600)
    rows = [Row("recorder", "cost to the caller per record", d["caller_us_per_record"], "us")]
    for prof in ("arduplane", "px4"):
        p = d[prof]
        label = "PX4 rates (250 Hz IMU)" if prof == "px4" else "ArduPlane rates"
        rows += [
            Row("recorder", f"{label}: recorder CPU per record", p["recorder_cpu_us_per_record"], "us"),
            Row("recorder", f"{label}: pipeline's share of a core with recording", 100 * p["pipeline_core_share_with"],
                "%", 100 * p["pipeline_core_share_without"], "without recording", "recording adds <= 30 %",
                _le(p["recording_adds_pct"], 30.0) if prof == "px4" else None),
            Row("recorder", f"{label}: file size per flight hour", p["mb_per_flight_hour"], "MB/h",
                goal="<= 60 MB/h" if prof == "px4" else "",
                met=_le(p["mb_per_flight_hour"], 60.0) if prof == "px4" else None),
            Row("recorder", f"{label}: file size per flight hour, views at 5 Hz ([record] sample_max_hz and "
                "foxglove_hz)", p["mb_per_flight_hour_views_5hz"], "MB/h"),
            Row("recorder", f"{label}: replay speed", p["replay_x_realtime"], "x real time",
                goal=">= 100x" if prof == "px4" else "", met=_ge(p["replay_x_realtime"], 100.0) if prof == "px4"
                else None, higher_is_better=True),
        ]
        if "daemon_process_core_share_with" in p:
            rows.append(Row("recorder", f"{label}: the daemon process's share of a core with recording",
                            100 * p["daemon_process_core_share_with"], "%",
                            100 * p["daemon_process_core_share_without"], "without recording"))
        if p.get("daemon_process_mb_per_flight_hour") is not None:
            rows.append(Row("recorder", f"{label}: the daemon process's file size per flight hour (wall-clock log "
                            "times)", p["daemon_process_mb_per_flight_hour"], "MB/h"))
    return rows


def footprint_rows(quick: bool) -> list[Row]:
    d = run_json("footprint.py", ["--runs", "1" if quick else "3", "--duration", "10" if quick else "60"], 1200)
    rows = []
    for case in d["cases"]:
        name, goal = case["name"], bool(case["goal"])
        rows.append(Row("footprint", f"daemon resident memory idle: {name}", case["rss_idle_mb"], "MB",
                        goal="<= 60 MB" if goal else "", met=_le(case["rss_idle_mb"], 60.0) if goal else None))
        if case.get("rss_flight_mb") is not None:
            rows.append(Row("footprint", f"daemon peak resident memory in flight: {name}", case["rss_flight_mb"],
                            "MB"))
        rows.append(Row("footprint", f"start to first heartbeat, wall: {name}", case["start_to_heartbeat_s"], "s",
                        goal="<= 0.5 s" if goal else "",
                        met=_le(case["start_to_heartbeat_s"], 0.5) if goal else None))
        rows.append(Row("footprint", f"start to first heartbeat, the daemon's CPU: {name}", case["start_cpu_s"], "s"))
    return rows


SECTIONS: dict[str, Callable[[bool], list[Row]]] = {
    "ins": ins_rows,
    "trackers": tracker_rows,
    "framer": framer_rows,
    "latency": latency_rows,
    "sitl": sitl_rows,
    "recorder": recorder_rows,
    "footprint": footprint_rows,
}


# -- output --------------------------------------------------------------------------------------------------------
def _num(v: float | None) -> str:
    if v is None:
        return "-"
    if abs(v) >= 1000:
        return f"{v:,.0f}"
    if abs(v) >= 100:
        return f"{v:.0f}"
    return f"{v:.3g}" if abs(v) < 1 else f"{v:.1f}"


def markdown(rows: list[Row], failures: dict[str, str]) -> str:
    lines = ["| section | figure | ours | unit | reference (same run) | ours better by | goal | met |",
             "| --- | --- | ---: | --- | --- | ---: | --- | --- |"]
    for r in rows:
        ref = f"{_num(r.reference)} ({r.reference_name})" if r.reference is not None else ""
        ours = _num(r.ours) + (f" ({r.spread})" if r.spread else "")
        ratio = f"{r.ratio:.2f}x" if r.ratio is not None else ""
        met = {True: "yes", False: "**no**", None: ""}[r.met]
        lines.append(f"| {r.section} | {r.figure} | {ours} | {r.unit} | {ref} | {ratio} | {r.goal} | {met} |")
    for name, err in failures.items():
        lines.append(f"| {name} | (failed: {err.splitlines()[0][:120]}) | | | | | | |")
    return "\n".join(lines)


def machine() -> dict[str, Any]:
    return {"python": platform.python_version(), "platform": platform.platform(), "cpus": os.cpu_count(),
            "load_avg_1m": os.getloadavg()[0], "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="short runs: checks that every benchmark runs")
    ap.add_argument("--only", help=f"comma-separated sections of {', '.join(SECTIONS)}")
    ap.add_argument("--json", help="also write the rows here")
    ap.add_argument("--markdown", help="also write the table here")
    args = ap.parse_args()
    names = list(SECTIONS) if not args.only else [s.strip() for s in args.only.split(",")]
    unknown = [n for n in names if n not in SECTIONS]
    if unknown:
        ap.error(f"unknown section(s) {', '.join(unknown)}; known: {', '.join(SECTIONS)}")
    rows: list[Row] = []
    failures: dict[str, str] = {}
    for i, name in enumerate(names, 1):
        t0 = time.monotonic()
        print(f"[{i}/{len(names)}] {name} ...", file=sys.stderr, flush=True)
        try:
            got = SECTIONS[name](args.quick)
        except Exception as exc:  # one broken section must not hide the others' figures
            failures[name] = f"{type(exc).__name__}: {exc}"
            print(f"[{i}/{len(names)}] {name} FAILED: {failures[name]}", file=sys.stderr, flush=True)
            continue
        rows += got
        print(f"[{i}/{len(names)}] {name}: {len(got)} figures in {time.monotonic() - t0:.0f} s", file=sys.stderr,
              flush=True)
    m = machine()
    table = markdown(rows, failures)
    header = (f"Measured {m['date']} on {m['platform']}, Python {m['python']}, {m['cpus']} CPUs, load average "
              f"{m['load_avg_1m']:.1f}{' (--quick)' if args.quick else ''}.\n")
    print(header)
    print(table)
    if args.markdown:
        Path(args.markdown).write_text(header + "\n" + table + "\n", encoding="utf-8")
    if args.json:
        Path(args.json).write_text(json.dumps({"machine": m, "quick": args.quick, "failures": failures,
                                               "rows": [asdict(r) | {"ratio": r.ratio} for r in rows]}, indent=2)
                                   + "\n", encoding="utf-8")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())

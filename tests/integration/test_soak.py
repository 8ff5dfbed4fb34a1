"""Soak: two simulated hours over UDP, the real `sitl run` and its `companion run` child as separate processes.
Resident memory (VmRSS) of both, after a 10-minute warm-up and at the end, grows by less than 5 MB; no deadline is
missed. The figures are printed (pytest -s) and written to the run's directory (soak.json)."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader

REPO = Path(__file__).resolve().parents[2]
HEADING_HOLD = REPO / "sitl" / "scenarios" / "heading-hold.toml"
pytestmark = pytest.mark.integration

DURATION_S = 7200.0
WARM_UP_S = 600.0
MAX_GROWTH_KB = 5 * 1024
PROGRESS = re.compile(r"^\s*t=\s*([0-9.]+) s")


def rss_kb(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    raise AssertionError(f"no VmRSS for {pid}")


def child_of(pid: int) -> int:
    children = Path(f"/proc/{pid}/task/{pid}/children").read_text().split()
    assert len(children) == 1, children
    return int(children[0])


@pytest.mark.timeout(1200)
def test_two_simulated_hours_over_udp_memory_stays_flat_and_no_deadline_is_missed(tmp_path: Path) -> None:
    scenario = tmp_path / "soak.toml"
    scenario.write_text(HEADING_HOLD.read_text().replace("duration_s = 120", f"duration_s = {DURATION_S:.0f}"))
    out = tmp_path / "run"
    # Both record: the daemon its log, the simulator its truth.mcap (whose zstd context once swung the SITL's RSS by
    # 5-6 MB between chunks: companion/logs/mcapwrite.py fixes its parameters now).
    proc = subprocess.Popen([sys.executable, "-m", "sitl", "run", str(scenario), "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env={**os.environ, "PYTHONPATH": str(REPO)})
    samples: dict[str, dict[str, int]] = {}
    lines: list[str] = []
    start = time.monotonic()
    assert proc.stdout is not None
    with proc.stdout:
        for line in proc.stdout:
            lines.append(line)
            m = PROGRESS.match(line)
            if m is None:
                continue
            t = float(m.group(1))
            if (t >= WARM_UP_S and "warm" not in samples) or (t >= DURATION_S - 10.0 and "end" not in samples):
                daemon = child_of(proc.pid)
                samples["warm" if "warm" not in samples else "end"] = {
                    "sim_time_s": int(t), "sitl_kb": rss_kb(proc.pid), "daemon_kb": rss_kb(daemon)}
    code = proc.wait(60.0)
    wall_s = time.monotonic() - start
    metrics = json.loads((out / "metrics.json").read_text())
    report = {"samples": samples, "wall_s": round(wall_s, 1), "speed_factor": metrics["speed_factor"],
              "growth_kb": {k: samples["end"][k] - samples["warm"][k] for k in ("sitl_kb", "daemon_kb")}
              if "end" in samples and "warm" in samples else None}
    (tmp_path / "soak.json").write_text(json.dumps(report, indent=2))
    print("soak:", json.dumps(report))
    assert code == 0, "".join(lines[-30:])
    assert metrics["pass"], metrics["failures"]
    assert metrics["sim_time_s"] == DURATION_S
    link, control = metrics["link"], metrics["control"]
    assert link["missed_deadlines"] == 0 and link["stale_setpoints"] == 0 and control["setpoints_stale"] == 0
    assert control["setpoint_gap_max_s"] < 0.1
    with open(out / "truth.mcap", "rb") as f:  # the simulator's log is whole: every loop's truth, with its summary
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics is not None
    truth_ids = [c.id for c in summary.channels.values() if c.topic == "/truth/state"]
    assert [summary.statistics.channel_message_counts[i] for i in truth_ids] == [round(DURATION_S * 50)]
    assert report["growth_kb"] is not None, samples
    assert report["growth_kb"]["daemon_kb"] < MAX_GROWTH_KB
    assert report["growth_kb"]["sitl_kb"] < MAX_GROWTH_KB

"""A recorded in-process SITL flight reads cleanly in the official TypeScript MCAP implementation
(scripts/check_mcap_ts: @mcap/core + @mcap/support from npm): every record with CRCs validated, the indexed reader
Foxglove uses, and the summary's statistics checked against the records."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest
from _sitl_flight import REPO, flight_config, start_flight


def test_the_typescript_reader_reads_our_log(tmp_path: Path) -> None:
    if shutil.which("node") is None or shutil.which("npm") is None:
        pytest.skip("node/npm are not installed: the TypeScript reader cannot run here")
    flight = start_flight(flight_config(tmp_path, chunk_bytes=32 * 1024))
    flight.fly(30.0)
    flight.service.sink.close()
    (path,) = tmp_path.glob("*.mcap")
    proc = subprocess.run([str(REPO / "scripts" / "check_mcap_ts"), str(path)], capture_output=True, text=True,
                          check=False, timeout=240)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    report = json.loads(proc.stdout.strip().splitlines()[-1])
    assert report["problems"] == []
    assert report["chunks"] >= 5 and report["topics"]["/guidance/setpoint"] > 500
    assert report["topics"]["/mavlink/in"] >= 28  # a block of reads per second of (simulated) local time
    # and it refuses a damaged file: one flipped byte inside a chunk fails its CRC
    data = bytearray(path.read_bytes())
    data[len(data) // 3] ^= 0xFF
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    proc = subprocess.run([str(REPO / "scripts" / "check_mcap_ts"), str(bad)], capture_output=True, text=True,
                          check=False, timeout=240)
    assert proc.returncode != 0

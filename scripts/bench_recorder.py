#!/usr/bin/env python3
"""The flight recorder's costs, measured in process on this machine (medians over repeats):

1. the daemon pipeline (read, frame, decode, core, encode, send) without and with recording, as CPU seconds per
   flight second (the daemon's share of one core; process CPU time, the recorder's thread included), and the
   recorder's cost per record: on the caller's side (the control loop) and in all;
2. the log's size in MB per flight hour, with chunks closed every ``[record] chunk_s`` of flight time, as the
   recorder does at real time;
3. replay speed: flight seconds replayed per wall second and per CPU second (``companion log replay``);
4. the real daemon process (``companion run``) fed the same stream over loopback UDP at real time: its share of one
   core (utime + stime from /proc) without and with recording, and what its log grew by per flight hour while it
   was fed (chunks, their message indexes and their records in the summary; not the file's fixed parts, which a
   30 s file would spread over too few seconds; each end within one chunk, ``chunk_s``): its log times are the
   wall clock's, as in flight.

Two input streams, both fed to a CompanionService on a MemoryTransport and a simulated clock in 20 ms batches:
- ``arduplane``: what the simulator's ArduPlane emulator sends the daemon in the heading-hold scenario (captured
  from a closed-loop in-process flight): ATTITUDE, RAW_IMU 25 Hz, GPS 5 Hz, VFR_HUD, AIRSPEED, SCALED_PRESSURE,
  GLOBAL_POSITION_INT 10 Hz, SYS_STATUS, HEARTBEAT;
- ``px4``: a synthetic PX4-rate stream (the emulator has no PX4 profile yet): HIGHRES_IMU 250 Hz, ATTITUDE 100 Hz,
  GLOBAL_POSITION_INT 50 Hz, VFR_HUD 10 Hz, GPS_RAW_INT 8 Hz, SCALED_PRESSURE 1 Hz, HEARTBEAT (OFFBOARD, armed)
  and SYS_STATUS 1 Hz, with sensor noise so that it compresses like real data.

    python scripts/bench_recorder.py [--seconds 120] [--runs 3] [--daemon-seconds 30] [--json OUT]
    python scripts/bench_recorder.py --close-cost [--runs 5]

``--close-cost`` measures only the recording's own CPU cost, more closely: the in-process pipeline over 60 s of each
stream, without and with recording alternately, ``--runs`` times each, the least CPU of each.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from companion.config import CompanionConfig, ControlConfig, HoldConfig, RecordConfig, StreamConfig  # noqa: E402
from companion.logs.layout import LogWriter, Thinning, metadata_for, result_records, sample_records  # noqa: E402
from companion.logs.replay import replay  # noqa: E402
from companion.mavlink.transport import MemoryTransport  # noqa: E402
from companion.recorder import Recorder  # noqa: E402
from companion.service import CompanionService  # noqa: E402
from companion.types import Profile, Sample, StepResult  # noqa: E402
from sitl.run.simulation import Simulation  # noqa: E402
from sitl.scenario import load_scenario  # noqa: E402

BATCH_S = 0.02
SCENARIO = ROOT / "sitl" / "scenarios" / "heading-hold.toml"


class Clock:
    def __init__(self) -> None:
        self.t = 1000.0

    def __call__(self) -> float:
        return self.t


def arduplane_stream(seconds: float) -> tuple[CompanionConfig, list[bytes]]:
    sc = load_scenario(SCENARIO)
    cfg = CompanionConfig(control=ControlConfig(request_guided=True),
                          hold=HoldConfig(heading_rad=math.radians(sc.hold.heading_deg), alt_msl_m=sc.hold_alt_m,
                                          airspeed_mps=sc.hold_airspeed_mps))
    sim, tr, clock = Simulation(sc), MemoryTransport(), Clock()
    service = CompanionService(cfg, tr, clock)
    batches = []
    for _ in range(round(seconds / BATCH_S)):
        data = b"".join(sim.server.pack(m) for m in sim.step())
        batches.append(data)
        tr.feed(data)
        service.step(0.0)
        for sent in tr.sent:
            for m in sim.server.parse(sent):
                sim.server.handle(m, sim.time_s)
        tr.sent.clear()
        clock.t += BATCH_S
    return cfg, batches


def px4_stream(seconds: float) -> tuple[CompanionConfig, list[bytes]]:
    fc = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    rng = np.random.default_rng(0)
    cfg = CompanionConfig(control=ControlConfig(profile=Profile.PX4),
                          hold=HoldConfig(heading_rad=math.radians(90.0), alt_msl_m=500.0, airspeed_mps=15.0),
                          streams=StreamConfig(highres_imu=250.0, attitude=100.0, raw_imu=0.0, airspeed=0.0,
                                               global_position_int=50.0, gps_raw_int=8.0))
    lat0, lon0 = 47.397742, 8.545594
    batches = []
    for k in range(round(seconds / BATCH_S)):
        data = bytearray()
        t0_us = 5_000_000 + k * 20_000
        for j in range(5):  # 250 Hz
            t_us = t0_us + j * 4000
            a = rng.normal(0.0, 0.3, 3)
            a[2] -= 9.81
            g = rng.normal(0.0, 0.01, 3)
            data += fc.highres_imu_encode(t_us, *a, *g, 0.2, 0.0, 0.4, 955.0, 0.3, 480.0, 25.0, 0x3F).pack(fc)
            if j % 2 == 0 or j == 4:  # ~100 Hz
                r, p, y = rng.normal(0.0, 0.01, 3)
                p, y = p + 0.05, y + math.pi / 2
                data += fc.attitude_encode(t_us // 1000, r, p, y, *rng.normal(0.0, 0.01, 3)).pack(fc)
        t = k * BATCH_S
        east = 15.0 * t
        lat, lon = lat0, lon0 + east / (111_320.0 * math.cos(math.radians(lat0)))
        data += fc.global_position_int_encode(t0_us // 1000, round(lat * 1e7), round(lon * 1e7), 500_000,
                                              10_000, 0, 1500, 0, 9000).pack(fc)
        if k % 5 == 0:  # 10 Hz
            data += fc.vfr_hud_encode(15.0 + rng.normal(0, 0.2), 15.0, 90, 55, 500.0, 0.0).pack(fc)
        if k % 6 == 0:  # ~8 Hz
            data += fc.gps_raw_int_encode(t0_us, 3, round(lat * 1e7 + rng.normal(0, 5)),
                                          round(lon * 1e7 + rng.normal(0, 5)), 500_000, 80, 120, 1500, 9000,
                                          14).pack(fc)
        if k % 50 == 0:  # 1 Hz
            data += fc.heartbeat_encode(1, 12, 1 | 128, 6 << 16, 4).pack(fc)
            data += fc.sys_status_encode(0, 0, 0, 500, 12000, -1, 80, 0, 0, 0, 0, 0, 0).pack(fc)
            data += fc.scaled_pressure_encode(t0_us // 1000, 955.0, 1.3, 2500).pack(fc)
        batches.append(bytes(data))
    return cfg, batches


def run_pipeline(cfg: CompanionConfig, batches: list[bytes], record_dir: Path | None) -> dict[str, Any]:
    """CPU and wall time of the daemon over the batches (recording included up to the file's footer)."""
    if record_dir is not None:
        cfg = dataclasses.replace(cfg, record=RecordConfig(dir=str(record_dir), fsync=False,
                                                           queue_size=1_000_000))
    tr, clock = MemoryTransport(), Clock()
    service = CompanionService(cfg, tr, clock)
    rec = service.sink if isinstance(service.sink, Recorder) else None
    caller = 0.0
    cpu0, wall0 = time.process_time(), time.perf_counter()
    for data in batches:
        tr.feed(data)
        c0 = time.perf_counter()
        service.step(0.0)
        caller += time.perf_counter() - c0
        tr.sent.clear()
        clock.t += BATCH_S
    loop_cpu = time.process_time() - cpu0
    service.sink.close()
    cpu, wall = time.process_time() - cpu0, time.perf_counter() - wall0
    out = {"cpu_s": cpu, "loop_cpu_s": loop_cpu, "wall_s": wall, "loop_wall_s": caller,
           "setpoints": service.summary()["setpoints_sent"]}
    if rec is not None:
        s = rec.summary()
        out.update(records=s["records"], dropped=s["dropped"], files=s["files"])
    return out


def _cpu_ticks(pid: int) -> int:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return int(fields[11]) + int(fields[12])  # utime + stime


def daemon_share(cfg: CompanionConfig, batches: list[bytes], seconds: float, record_dir: Path | None
                 ) -> tuple[float, float | None]:
    """The real ``companion run`` process fed the stream over loopback UDP at real time: its CPU share of one core
    over ``seconds`` of flight (from /proc), with or without recording; and with recording, what its log grew by
    in MB per flight hour while it was fed (see item 4 of the module's docstring)."""
    import os
    import signal
    import socket
    import subprocess

    import tomli_w

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    doc: dict[str, Any] = {
        "link": {"url": f"udpin:127.0.0.1:{port}"},
        "control": {"profile": cfg.control.profile.value},
        "hold": {"heading_deg": math.degrees(cfg.hold.heading_rad), "alt_msl_m": cfg.hold.alt_msl_m,
                 "airspeed_mps": cfg.hold.airspeed_mps},
        "streams": {f.name: getattr(cfg.streams, f.name) for f in dataclasses.fields(cfg.streams)},
    }
    if record_dir is not None:
        doc["record"] = {"dir": str(record_dir)}
    conf = (record_dir or Path(tempfile.mkdtemp())).parent / f"bench-{port}.toml"
    conf.write_text(tomli_w.dumps(doc), encoding="utf-8")
    proc = subprocess.Popen([sys.executable, "-m", "companion", "run", "--config", str(conf)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            env={**os.environ, "PYTHONPATH": str(ROOT)})
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.settimeout(0.2)
    try:
        for _ in range(300):  # until the daemon answers
            sock.sendto(batches[0], ("127.0.0.1", port))
            try:
                sock.recv(65535)
                break
            except TimeoutError:
                continue
        n = min(len(batches), round(seconds / BATCH_S))
        part0 = _part_bytes(record_dir)
        ticks0, wall0 = _cpu_ticks(proc.pid), time.monotonic()
        for k in range(n):
            sock.sendto(batches[k], ("127.0.0.1", port))
            time.sleep(max(0.0, wall0 + (k + 1) * BATCH_S - time.monotonic()))
        share = (_cpu_ticks(proc.pid) - ticks0) / os.sysconf("SC_CLK_TCK") / (time.monotonic() - wall0)
        part1 = _part_bytes(record_dir)
    finally:
        sock.close()
        proc.send_signal(signal.SIGTERM)
        proc.wait(20)
    if record_dir is None or part0 is None or part1 is None:
        return share, None
    return share, (part1[1] - part0[1] + _chunk_index_bytes(record_dir / part1[0], part0[1], part1[1])
                   ) / 1e6 * 3600.0 / (n * BATCH_S)


def _part_bytes(record_dir: Path | None) -> tuple[str, int] | None:
    """The file being written (its final name) and its size, or None (not recording, or not one file)."""
    parts = list(record_dir.glob("*.mcap.part")) if record_dir is not None else []
    return (parts[0].name.removesuffix(".part"), parts[0].stat().st_size) if len(parts) == 1 else None


def _chunk_index_bytes(path: Path, start: int, end: int) -> int:
    """The summary's chunk index records of the chunks that begin between file offsets ``start`` and ``end``: what
    those chunks add to the file besides themselves and their message indexes."""
    from mcap.data_stream import RecordBuilder
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    b = RecordBuilder()
    for ci in summary.chunk_indexes:
        if start <= ci.chunk_start_offset < end:
            ci.write(b)
    return int(b.count)


def caller_cost_us(n: int = 200_000) -> float:
    """The control loop's cost of one record() call (clock read, length check, append)."""
    with tempfile.TemporaryDirectory() as tmp:
        rec = Recorder(RecordConfig(dir=tmp, fsync=False, queue_size=10_000_000))
        from companion.types import ImuSample

        s, r = ImuSample(1, (0.0, 0.0, -9.8), (0.0, 0.0, 0.0)), StepResult(1)
        t0 = time.perf_counter()
        for _ in range(n):
            rec.record(s, r)
        dt = time.perf_counter() - t0
        rec.close()
    return dt / n * 1e6


def size_per_hour(cfg: CompanionConfig, batches: list[bytes], seconds: float, tmp: Path) -> float:
    """MB per flight hour with chunks closed every chunk_s of flight (what the recorder does at real time)."""
    from companion.factory import build_core
    from companion.mavlink.decode import Decoder
    from companion.mavlink.dialect import new_codec
    from companion.mavlink.framing import Framer

    core, dec, framer = build_core(cfg), Decoder(), Framer(new_codec(255, 0))
    thin = Thinning(cfg.record.sample_max_hz, cfg.record.foxglove_hz)
    path = tmp / "size.mcap"
    with open(path, "wb") as f:
        lw = LogWriter(f, cfg.record.chunk_bytes, metadata_for(cfg), cfg.record.zstd_level)
        next_close = chunk_s = cfg.record.chunk_s
        for k, data in enumerate(batches):
            log_ns = round((1000 + k * BATCH_S) * 1e9)
            fc_us = 0
            msgs = framer.feed(data)
            lw.write_raw("/mavlink/in", b"".join(m.get_msgbuf() for m in msgs), log_ns, fc_us)
            for msg in msgs:
                samples: list[Sample] = dec.decode(msg)
                for sample in samples:
                    fc_us = sample.time_us
                    if thin.sample_due(sample):
                        lw.write_many(sample_records(sample), log_ns)
                    res = core.step(sample)
                    lw.write_many(result_records(res, thin.nav_due(res)), log_ns)
                    if res.setpoint is not None:  # what goes out: a SET_ATTITUDE_TARGET of 51 bytes
                        lw.write_raw("/mavlink/out", b"\xfd" + bytes(50), log_ns, fc_us)
            if (k + 1) * BATCH_S >= next_close:
                lw.close_chunk()
                next_close += chunk_s
        lw.finish()
    return path.stat().st_size / 1e6 * 3600.0 / seconds


def close_cost(runs: int) -> dict[str, Any]:
    """The least CPU over ``runs`` of the pipeline without and with recording, alternately, over 60 s a stream."""
    out: dict[str, Any] = {}
    for name, make in (("arduplane", arduplane_stream), ("px4", px4_stream)):
        cfg, batches = make(60.0)
        off, on = [], []
        with tempfile.TemporaryDirectory() as tmp:
            for i in range(runs):
                off.append(run_pipeline(cfg, batches, None)["cpu_s"])
                on.append(run_pipeline(cfg, batches, Path(tmp) / f"r{i}")["cpu_s"])
        out[name] = {"without_min_cpu_s": min(off), "with_min_cpu_s": min(on), "adds_cpu_s": min(on) - min(off),
                     "adds_pct": 100.0 * (min(on) - min(off)) / min(off)}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=120.0, help="flight seconds per stream")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--json", help="also write the figures here")
    ap.add_argument("--daemon-seconds", type=float, default=30.0,
                    help="real-time seconds of the real daemon process per profile and case (0 = skip)")
    ap.add_argument("--close-cost", action="store_true", help="only the recording's own CPU cost (see above)")
    args = ap.parse_args()
    if args.close_cost:
        print(json.dumps(close_cost(args.runs), indent=2))
        return
    results: dict[str, Any] = {"caller_us_per_record": caller_cost_us()}
    for name, make in (("arduplane", arduplane_stream), ("px4", px4_stream)):
        cfg, batches = make(args.seconds)
        with tempfile.TemporaryDirectory() as tmpd:
            tmp = Path(tmpd)
            without, with_rec, rep, rep_cpu = [], [], [], []
            last: dict[str, Any] = {}
            for i in range(args.runs):
                without.append(run_pipeline(cfg, batches, None)["cpu_s"])
                d = tmp / f"rec{i}"
                last = run_pipeline(cfg, batches, d)
                with_rec.append(last["cpu_s"])
                (log,) = d.glob("*.mcap")
                t0, c0 = time.perf_counter(), time.process_time()
                replay(log, tmp / f"replayed{i}.mcap")
                rep.append(args.seconds / (time.perf_counter() - t0))
                rep_cpu.append(args.seconds / (time.process_time() - c0))
            base, rec = statistics.median(without), statistics.median(with_rec)
            frames = sum(1 for _ in Framer_count(batches))
            results[name] = {
                "flight_s": args.seconds,
                "frames_in_per_s": frames / args.seconds,
                "records": last["records"],
                "dropped": last["dropped"],
                "pipeline_core_share_without": base / args.seconds,
                "pipeline_core_share_with": rec / args.seconds,
                "recording_adds_pct": 100.0 * (rec - base) / base,
                "recorder_cpu_us_per_record": (rec - base) / last["records"] * 1e6,
                "mb_per_flight_hour": size_per_hour(cfg, batches, args.seconds, tmp),
                # the same flight with the typed views thinned further (every frame stays in /mavlink/in)
                "mb_per_flight_hour_views_5hz": size_per_hour(dataclasses.replace(cfg, record=dataclasses.replace(
                    cfg.record, sample_max_hz=5.0, foxglove_hz=5.0)), batches, args.seconds, tmp),
                "replay_x_realtime": statistics.median(rep),
                "replay_x_per_cpu_second": statistics.median(rep_cpu),  # the same, per CPU second (a loaded machine)
            }
            if args.daemon_seconds > 0:
                off, _ = daemon_share(cfg, batches, args.daemon_seconds, None)
                on, mb_h = daemon_share(cfg, batches, args.daemon_seconds, tmp / "daemon-logs")
                results[name].update(daemon_process_core_share_without=off, daemon_process_core_share_with=on,
                                     daemon_process_recording_adds_pct=100.0 * (on - off) / off,
                                     daemon_process_mb_per_flight_hour=mb_h)
    print(json.dumps(results, indent=2))
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2) + "\n", encoding="utf-8")


def Framer_count(batches: list[bytes]) -> list[Any]:
    from companion.mavlink.dialect import new_codec
    from companion.mavlink.framing import Framer

    fr = Framer(new_codec(255, 0))
    return [m for data in batches for m in fr.feed(data)]


if __name__ == "__main__":
    main()

"""Where the setpoint latency's tail comes from: fly a scenario over UDP with probes on both sides and split each
setpoint's two figures into segments.

The latency (``sitl run``'s ``setpoint_latency_*``, issue 12's definition: the input on the wire -> the setpoint on
the wire), on CLOCK_REALTIME, from the kernel's transmit stamp of the loop's datagram to the kernel's receive stamp
of the setpoint's (sitl/run/port.py):

- ``wake``: the input on the wire until the daemon's ``recvfrom`` returned it (the daemon's wake-up);
- ``work``: the daemon's decode, core and encode until the setpoint was on the wire (the kernel's receive stamp, taken
  inside the daemon's ``sendto``).

The round trip (``setpoint_roundtrip_*``: the loop's ATTITUDE stamped before packing -> the setpoint parsed back),
on the one clock both processes share (CLOCK_MONOTONIC):

- ``sim_send``: the simulator packing and sending the loop's chunk (stamp -> after ``sendto``);
- ``to_daemon``: the datagram until the daemon's ``recvfrom`` returned it;
- ``daemon``: the daemon's decode, core and encode until the setpoint's ``sendto`` returned;
- ``to_sim``: until the simulator's ``recvfrom`` returned the setpoint;
- ``sim_recv``: the simulator parsing until it stamps the arrival.

For the slowest 1% it lists what ran in between: garbage collections in either process (generation, duration) and
the daemon's recorder thread draining its queue. Diagnostic only (numbers on this machine under its load).

A/B knobs for the daemon (``--env``): ``PROBE_NO_IDLE_POINTS=1`` runs the recorder without the loop's idle points
(companion/recorder.py); ``PROBE_GC_FREEZE=1`` collects and freezes the heap before the loop starts
(``gc.freeze()``); ``PROBE_NO_RECORDING=1`` has the recorder queue nothing (diagnostic: no drains);
``PROBE_SWITCH_INTERVAL_S=S`` sets the GIL's switch interval the daemon's loop runs with
(companion/service.py); ``PROBE_SLICE_US=US`` has the loop thread ask the scheduler for a shorter time slice
(``sched_setattr``'s ``sched_runtime``, EEVDF, Linux 6.12; x86_64 syscall numbers; nice kept);
``PROBE_RECORDER_NICE=N`` runs the recorder's writer thread at nice N (Linux threads have their own).
Alternate runs and compare medians: on a shared machine one run says little.

``--daemon-prefix 'chrt -f 10'`` runs the daemon at a real-time priority (run the script itself under ``chrt`` for
the simulator too): what is left is then the processes' own work.

Usage: python scripts/latency_tail.py [SCENARIO.toml] [--out DIR] [--show N] [--env NAME=VALUE ...]
       [--daemon-prefix CMD]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

PROBE = r"""
import atexit, gc, json, sys, time
from companion.mavlink import transport
from companion import recorder
events = {"recv": [], "recv_wall": [], "sp": [], "gc": [], "drain": []}
OUT = sys.argv.pop(1)
_rd = transport.UdpInTransport.read_datagrams
def read_datagrams(self, timeout_s):
    out = _rd(self, timeout_s)
    if out:
        events["recv"].append(time.monotonic())
        events["recv_wall"].append(time.time_ns())
    return out
_wr = transport.UdpInTransport.write
def write(self, data):
    _wr(self, data)
    if len(data) > 14 and data[0] == 0xFD and int.from_bytes(data[7:10], "little") == 82:
        events["sp"].append((int.from_bytes(data[10:14], "little"), time.monotonic()))
transport.UdpInTransport.read_datagrams = read_datagrams
transport.UdpInTransport.write = write
_gc_t = [0.0]
def on_gc(phase, info):
    if phase == "start":
        _gc_t[0] = time.monotonic()
    else:
        events["gc"].append((_gc_t[0], time.monotonic(), info["generation"]))
gc.callbacks.append(on_gc)
_dr = recorder.Recorder._drain
def drain(self):
    t0 = time.monotonic()
    n = len(self._queue)
    _dr(self)
    if n:
        events["drain"].append((t0, time.monotonic(), n))
recorder.Recorder._drain = drain
import os
if os.environ.get("PROBE_NO_IDLE_POINTS"):  # A/B: the recorder without the loop's idle points
    recorder.Recorder.loop_idle = recorder.Recorder.loop_busy = lambda self: None
if os.environ.get("PROBE_NO_RECORDING"):  # diagnostic: the recorder queues nothing (an empty log, no drains)
    recorder.Recorder.record = recorder.Recorder.on_frame = lambda self, *a: None
if os.environ.get("PROBE_RECORDER_NICE"):
    import threading
    _rr = recorder.Recorder._run
    def rrun(self):
        os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), int(os.environ["PROBE_RECORDER_NICE"]))
        _rr(self)
    recorder.Recorder._run = rrun
if os.environ.get("PROBE_SWITCH_INTERVAL_S"):  # A/B: the GIL's switch interval the daemon's loop sets
    import companion.service as _svc_si
    _svc_si.GIL_SWITCH_INTERVAL_S = float(os.environ["PROBE_SWITCH_INTERVAL_S"])
if os.environ.get("PROBE_SLICE_US"):  # A/B: the loop thread asks the scheduler for a shorter slice (EEVDF)
    import ctypes, struct  # sched_getattr 315 / sched_setattr 314 (x86_64); struct sched_attr, runtime = slice
    import companion.service as _svc_sl
    _run_sl = _svc_sl.CompanionService.run
    def run_sl(self, *a, **k):
        libc = ctypes.CDLL(None, use_errno=True)
        buf = ctypes.create_string_buffer(56)
        libc.syscall(315, 0, buf, 56, 0)
        f = list(struct.unpack("=IIQiIQQQII", buf.raw))
        f[5] = int(float(os.environ["PROBE_SLICE_US"]) * 1000)
        libc.syscall(314, 0, ctypes.create_string_buffer(struct.pack("=IIQiIQQQII", *f), 56), 0)
        return _run_sl(self, *a, **k)
    _svc_sl.CompanionService.run = run_sl
if os.environ.get("PROBE_GC_FREEZE"):
    import companion.service as _svc
    _run = _svc.CompanionService.run
    def run(self, *a, **k):
        gc.collect(); gc.freeze()
        return _run(self, *a, **k)
    _svc.CompanionService.run = run
def dump():
    with open(OUT, "w") as f:
        json.dump(events, f)
atexit.register(dump)
from companion.cli import main
sys.argv = ["companion", *sys.argv[1:]]
sys.exit(main())
"""


def fly(scenario: Path, out: Path, env: dict[str, str], prefix: list[str] | None = None) -> dict[str, Any]:
    import gc
    import socket

    from sitl.run import lockstep, port
    from sitl.scenario import load_scenario

    sc = load_scenario(scenario)
    out.mkdir(parents=True, exist_ok=True)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        udp_port = s.getsockname()[1]
    cfg = out / "companion.toml"
    cfg.write_text(port.daemon_config_text(sc, f"udpin:127.0.0.1:{udp_port}", out), encoding="utf-8")
    probe_out = out / "daemon-probe.json"
    child_env = {**os.environ, **env}
    with open(out / "companion.log", "wb") as logf:
        daemon = subprocess.Popen([*(prefix or []), sys.executable, "-c", PROBE, str(probe_out), "run", "--config",
                                   str(cfg), "--summary", str(out / "companion-summary.json")],
                                  stdout=logf, stderr=subprocess.STDOUT, env=child_env)
        try:
            # "wire": (time_boot_ms, the input's kernel transmit stamp, the setpoint's kernel receive stamp)
            sim: dict[str, list[Any]] = {"send": [], "recv": [], "sp": [], "gc": [], "wire": []}
            gc_t = [0.0]

            def on_gc(phase: str, info: dict[str, Any]) -> None:
                if phase == "start":
                    gc_t[0] = time.monotonic()
                else:
                    sim["gc"].append((gc_t[0], time.monotonic(), info["generation"]))

            gc.callbacks.append(on_gc)
            send, receive = port.UdpDaemonPort.send, port.UdpDaemonPort.receive
            on_message = lockstep.Runner._on_message

            def p_send(self: Any, data: bytes) -> None:
                send(self, data)
                sim["send"].append(time.monotonic())

            def p_receive(self: Any, timeout_s: float) -> bytes | None:
                data = receive(self, timeout_s)
                if data is not None:
                    sim["recv"].append(time.monotonic())
                return data

            def p_on_message(self: Any, msg: Any, until: int | None) -> bool:
                if msg.get_type() == "SET_ATTITUDE_TARGET":
                    sent = self._att_sent_wall.get(int(msg.time_boot_ms))
                    sim["sp"].append((int(msg.time_boot_ms), sent, time.monotonic()))
                    sim["wire"].append((int(msg.time_boot_ms), self._att_on_wire_ns.get(int(msg.time_boot_ms)),
                                        self._rx_ns))
                return bool(on_message(self, msg, until))

            port.UdpDaemonPort.send, port.UdpDaemonPort.receive = p_send, p_receive  # type: ignore[method-assign]
            lockstep.Runner._on_message = p_on_message  # type: ignore[method-assign,assignment]
            time.sleep(1.0)  # the daemon's start-up
            try:
                result = lockstep.Runner(sc, out, companion=f"127.0.0.1:{udp_port}").run()
            finally:
                port.UdpDaemonPort.send, port.UdpDaemonPort.receive = send, receive  # type: ignore[method-assign]
                lockstep.Runner._on_message = on_message  # type: ignore[method-assign]
                gc.callbacks.remove(on_gc)
        finally:
            daemon.terminate()
            daemon.wait(10.0)
    return {"sim": sim, "daemon": json.loads(probe_out.read_text()), "result": result}


def _after(times: list[float], t: float) -> float | None:
    import bisect

    k = bisect.bisect_left(times, t)
    return times[k] if k < len(times) else None


def _before(times: list[float], t: float) -> float | None:
    import bisect

    k = bisect.bisect_right(times, t)
    return times[k - 1] if k > 0 else None


def _quantiles(v: list[float]) -> tuple[float, float, float]:
    v = sorted(v)
    return 1e3 * v[len(v) // 2], 1e3 * v[int(0.99 * (len(v) - 1))], 1e3 * v[-1]


def analyse_latency(data: dict[str, Any]) -> dict[str, float]:
    """The latency as ``sitl run`` reports it, split at the daemon's read (CLOCK_REALTIME, ns)."""
    sim, dmn = data["sim"], data["daemon"]
    recv_wall = dmn["recv_wall"]
    rows = []
    for _tbm, tx, rx in sim["wire"]:
        if tx is None or rx is None:
            continue
        got = _after(recv_wall, tx)  # the daemon's read that returned the loop's datagram
        if got is None or got > rx:
            got = rx  # (a read the probe missed: all of it counts as work)
        rows.append({"total": (rx - tx) / 1e9, "wake": (got - tx) / 1e9, "work": (rx - got) / 1e9})
    if not rows:
        print("latency: no setpoint with both wire stamps")
        return {}
    p50, p99, mx = _quantiles([r["total"] for r in rows])
    print(f"latency (input on the wire -> setpoint on the wire) {len(rows)}: p50 {p50:.2f} p99 {p99:.2f} "
          f"max {mx:.2f} ms")
    for k in ("wake", "work"):
        a, b, c = _quantiles([r[k] for r in rows])
        print(f"  {k:<10} p50 {a:6.3f}  p99 {b:6.3f}  max {c:6.3f} ms")
    worst = sorted(rows, key=lambda r: r["total"], reverse=True)[:max(1, len(rows) // 100)]
    wake_share = sum(r["wake"] > r["work"] for r in worst) / len(worst) * 100
    print(f"  slowest 1% ({len(worst)}): the daemon's wake-up the larger part in {wake_share:.0f}%")
    return {"latency_n": len(rows), "latency_p50_ms": p50, "latency_p99_ms": p99, "latency_max_ms": mx}


def analyse(data: dict[str, Any], show: int = 15) -> dict[str, float]:
    latency = analyse_latency(data)
    sim, dmn = data["sim"], data["daemon"]
    d_sp = {tbm: t for tbm, t in dmn["sp"]}
    rows = []
    for tbm, stamp, arrived in sim["sp"]:
        if stamp is None or tbm not in d_sp:
            continue
        d_out = d_sp[tbm]
        got = _before(dmn["recv"], d_out)  # the read that brought the loop's chunk
        sent = _after(sim["send"], stamp)
        if sent is not None and got is not None:
            sent = min(sent, got)  # the sim may be descheduled after sendto, before it looks at the clock
        back = _after(sim["recv"], d_out)
        if sent is None or got is None or back is None:
            continue
        rows.append({"t": stamp, "total": arrived - stamp, "sim_send": sent - stamp, "to_daemon": got - sent,
                     "daemon": d_out - got, "to_sim": back - d_out, "sim_recv": arrived - back})
    lat = sorted(r["total"] for r in rows)
    p = {"n": len(rows), "p50_ms": 1e3 * lat[len(lat) // 2], "p99_ms": 1e3 * lat[int(0.99 * (len(lat) - 1))],
         "max_ms": 1e3 * lat[-1]}
    keys = ("sim_send", "to_daemon", "daemon", "to_sim", "sim_recv")
    print(f"round trip (ATTITUDE built -> setpoint parsed) {p['n']}: p50 {p['p50_ms']:.2f} p99 {p['p99_ms']:.2f} "
          f"max {p['max_ms']:.2f} ms")
    for k in keys:
        v = sorted(r[k] for r in rows)
        print(f"  {k:<10} p50 {1e3 * v[len(v) // 2]:6.3f}  p99 {1e3 * v[int(0.99 * (len(v) - 1))]:6.3f}  "
              f"max {1e3 * v[-1]:6.3f} ms")
    worst = sorted(rows, key=lambda r: r["total"], reverse=True)[:max(show, len(rows) // 100)]
    print(f"slowest {len(worst)}: segments (ms), then what overlapped")
    for r in worst[:show]:
        t0, t1 = r["t"], r["t"] + r["total"]
        what = []
        for a, b, g in dmn["gc"]:
            if b >= t0 and a <= t1:
                what.append(f"daemon gc{g} {1e3 * (b - a):.2f}")
        for a, b, g in sim["gc"]:
            if b >= t0 and a <= t1:
                what.append(f"sim gc{g} {1e3 * (b - a):.2f}")
        for a, b, n in dmn["drain"]:
            if b >= t0 and a <= t1:
                what.append(f"recorder drain {n} items {1e3 * (b - a):.2f}")
        seg = " ".join(f"{k} {1e3 * r[k]:.2f}" for k in keys)
        print(f"  {1e3 * r['total']:6.2f}: {seg} | {'; '.join(what) or '-'}")
    # what share of the slowest 1% overlaps each kind of event
    def share(pred: Any) -> float:
        return sum(1 for r in worst if pred(r["t"], r["t"] + r["total"])) / len(worst)
    d_gc = 100 * share(lambda a, b: any(y >= a and x <= b for x, y, _ in dmn["gc"]))
    s_gc = 100 * share(lambda a, b: any(y >= a and x <= b for x, y, _ in sim["gc"]))
    drain = 100 * share(lambda a, b: any(y >= a and x <= b for x, y, _ in dmn["drain"]))
    print(f"slowest 1% overlapping: daemon gc {d_gc:.0f}%, sim gc {s_gc:.0f}%, recorder drain {drain:.0f}%")
    return {**latency, **{f"roundtrip_{k}" if k != "n" else "roundtrip_n": v for k, v in p.items()}}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario", nargs="?", default="sitl/scenarios/mission-rectangle.toml", type=Path)
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--env", action="append", default=[], help="NAME=VALUE for the daemon's environment")
    ap.add_argument("--show", type=int, default=15)
    ap.add_argument("--daemon-prefix", default="", help="a command the daemon runs under, e.g. 'chrt -f 10' (a "
                    "real-time priority) or 'taskset -c 1'")
    args = ap.parse_args()
    env = dict(e.split("=", 1) for e in args.env)
    out = args.out or Path(tempfile.mkdtemp(prefix="latency-tail-"))
    data = fly(args.scenario, out, env, args.daemon_prefix.split())
    (out / "latency-tail.json").write_text(json.dumps(data, default=str))
    p = analyse(data, args.show)
    print(json.dumps(p))
    return 0


if __name__ == "__main__":
    sys.exit(main())

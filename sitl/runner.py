"""Fly one scenario: plant, sensors and the flight-controller emulator against the real companion daemon.

Lockstep over real sockets: the simulator steps its 50 Hz loop, sends that loop's due messages in one datagram
ending with a TIMESYNC request, and waits for the daemon's TIMESYNC answer. The daemon answers requests in message
order, so by then every setpoint computed from that loop's samples has arrived; the setpoints are applied before
the next loop. No special mode in the daemon: it is driven by message timestamps as in flight. If the daemon does
not answer within ``DEADLINE_S`` the loop counts a missed deadline and runs on at real-time pace until answers
return. ``--realtime`` paces to the wall clock and never waits.
"""

from __future__ import annotations

import contextlib
import csv
import ctypes
import json
import logging
import math
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from companion.errors import CompanionError
from companion.geo import LocalFrame, wrap_pi
from sitl.atmosphere import SteadyWind, calibrated_airspeed
from sitl.autopilot import GUIDED, MODE_NAMES, ArduPlaneEmulator, ArduPlaneProfile
from sitl.dynamics import AttitudeResponse, initial_state, load_airframe
from sitl.metrics import MetricsRecorder
from sitl.scenario import Scenario
from sitl.sensors import SensorSuite

log = logging.getLogger(__name__)

LOOP_HZ = 50.0
SUBSTEPS = 2
DEADLINE_S = 1.0
STARTUP_TIMEOUT_S = 60.0
TRUTH_EVERY = 5  # loops: 10 Hz
PROGRESS_EVERY_S = 10.0


class SitlError(CompanionError):
    """The simulation could not run (the daemon did not start, a port was taken)."""


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _die_with_parent() -> None:
    """In the child: get SIGTERM when the simulator dies, so no daemon is left behind."""
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG


def companion_config_text(sc: Scenario, port: int) -> str:
    """The daemon configuration the simulator writes for the companion it starts."""
    return (
        "# written by `sitl run` for this scenario\n"
        f"[link]\nurl = \"udpin:127.0.0.1:{port}\"\n\n"
        "[control]\nprofile = \"arduplane\"\nrequest_guided = true\n\n"
        f"[hold]\nheading_deg = {sc.hold.heading_deg}\nalt_msl_m = {sc.hold_alt_m}\n"
        f"airspeed_mps = {sc.hold_airspeed_mps}\n"
    )


class Simulation:
    """Plant + sensors + emulator, stepped in fixed loops; sockets live in :class:`Runner`."""

    def __init__(self, sc: Scenario) -> None:
        self.sc = sc
        st = sc.start
        self.frame = LocalFrame(st.lat_deg, st.lon_deg, st.alt_m)
        self.wind = SteadyWind(sc.wind.north_mps, sc.wind.east_mps, sc.wind.down_mps)
        airframe = load_airframe(sc.aircraft.model)
        self.plane = initial_state(airframe, AttitudeResponse(), st.alt_m, st.airspeed_mps,
                                   math.radians(st.heading_deg), self.wind.at(0.0, st.alt_m))
        rng = np.random.default_rng(sc.scenario.seed)
        s = sc.sensors
        self.sensors = SensorSuite(s.gps, s.imu, s.airspeed, s.baro, self.frame, rng)
        self.emulator = ArduPlaneEmulator(self.plane, self.sensors, self.frame,
                                          ArduPlaneProfile(cruise_airspeed_mps=st.airspeed_mps), mode=st.mode,
                                          armed=st.armed, system_id=sc.autopilot.system_id)
        self.loop = 0
        self.fresh = self.sensors.update(self.plane.s)  # the sensors that produced at the current loop

    @property
    def time_s(self) -> float:
        return self.loop / LOOP_HZ

    def step(self) -> list[Any]:
        """Advance one loop; return the messages due at the new time."""
        dt = 1.0 / LOOP_HZ
        u = self.emulator.control(self.time_s, dt)
        wind = self.wind.at(self.time_s, self.plane.s.alt_m)
        for _ in range(SUBSTEPS):
            self.plane.step(dt / SUBSTEPS, u, wind)
        self.loop += 1
        self.plane.s.time_s = self.time_s  # no drift from summing floats
        self.fresh = self.sensors.update(self.plane.s)
        return self.emulator.due_messages(self.time_s)


class Runner:
    def __init__(self, sc: Scenario, out_dir: Path, *, realtime: bool = False, companion: str | None = None,
                 progress: TextIO | None = None) -> None:
        self.sc = sc
        self.out = out_dir
        self.realtime = realtime
        self.external = companion
        self.progress = progress
        self.sim = Simulation(sc)
        self.metrics = MetricsRecorder(settle_s=sc.scenario.settle_s)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        self.daemon: subprocess.Popen[bytes] | None = None
        self.daemon_addr: tuple[str, int] = ("127.0.0.1", 0)
        self._att_sent_wall: dict[int, float] = {}
        self._timesync_answered = 0
        self.missed_deadlines = 0
        self.daemon_heard = False
        self._stop = False

    # -- the companion process ----------------------------------------------------------------------------------
    def _start_daemon(self) -> None:
        if self.external:
            host, _, port = self.external.rpartition(":")
            if not port.isdigit():
                raise SitlError(f"--companion {self.external!r}: expected HOST:PORT of a daemon listening on udpin")
            self.daemon_addr = (host or "127.0.0.1", int(port))
            return
        free_port = _free_udp_port()
        self.daemon_addr = ("127.0.0.1", free_port)
        cfg = self.out / "companion.toml"
        cfg.write_text(companion_config_text(self.sc, free_port), encoding="utf-8")
        logf = open(self.out / "companion.log", "wb")  # noqa: SIM115 - lives as long as the child
        cmd = [sys.executable, "-m", "companion", "run", "--config", str(cfg),
               "--summary", str(self.out / "companion-summary.json")]
        self.daemon = subprocess.Popen(cmd, stdout=logf, stderr=subprocess.STDOUT,
                                       preexec_fn=_die_with_parent)  # noqa: PLW1509 - no threads yet

    def _stop_daemon(self) -> int | None:
        if self.daemon is None:
            return None
        self.daemon.send_signal(signal.SIGTERM)
        try:
            return self.daemon.wait(10.0)
        except subprocess.TimeoutExpired:
            self.daemon.kill()
            return self.daemon.wait(5.0)

    def _daemon_log_tail(self) -> str:
        path = self.out / "companion.log"
        return path.read_text(errors="replace")[-2000:] if path.exists() else ""

    # -- sockets ------------------------------------------------------------------------------------------------
    def _send(self, msgs: list[Any]) -> None:
        if msgs:
            data = b"".join(self.sim.emulator.pack(m) for m in msgs)
            with contextlib.suppress(OSError):  # nobody listening yet: UDP drops it
                self.sock.sendto(data, self.daemon_addr)

    def _receive(self, timeout_s: float, until_ts1: int | None = None) -> bool:
        """Handle what arrives within the timeout; True as soon as the TIMESYNC answer ``until_ts1`` is in."""
        deadline = time.monotonic() + timeout_s
        while True:
            remaining = deadline - time.monotonic()
            self.sock.settimeout(max(remaining, 0.0) if remaining > 0 else 0.0)
            try:
                data, _ = self.sock.recvfrom(65535)
            except (BlockingIOError, TimeoutError):
                return False
            except OSError:
                return False
            done = False
            for msg in self.sim.emulator.parse(data):
                done = self._on_message(msg, until_ts1) or done
            if done:
                return True
            if remaining <= 0:
                return False

    def _on_message(self, msg: Any, until_ts1: int | None) -> bool:
        kind = msg.get_type()
        t = self.sim.time_s
        if kind == "HEARTBEAT":
            self.daemon_heard = True
        elif kind == "TIMESYNC":
            if msg.tc1 != 0:
                self._timesync_answered += 1
                return until_ts1 is not None and msg.ts1 == until_ts1
        elif kind == "SET_ATTITUDE_TARGET":
            emu = self.sim.emulator
            accepted_before = emu.stats.set_attitude_targets
            emu.handle(msg, t)
            if emu.stats.set_attitude_targets > accepted_before:
                self.metrics.engaged(t)
                sent = self._att_sent_wall.get(int(msg.time_boot_ms))
                latency = (time.monotonic() - sent) * 1000.0 if sent is not None else None
                self.metrics.setpoint(t, latency)
        else:
            self.sim.emulator.handle(msg, t)
        return False

    def _wait_for_daemon(self) -> None:
        """Heartbeats only, until the daemon answers; then a TIMESYNC barrier, so that everything the daemon says
        in reaction to our first heartbeat (its stream requests) is handled at t = 0 in every run. Sensor data
        starts with the first loop: this is what makes a seed reproduce the same flight."""
        start = time.monotonic()
        emu = self.sim.emulator
        barrier = -1
        while True:
            if self.daemon is not None and self.daemon.poll() is not None:
                raise SitlError(f"the companion daemon exited with {self.daemon.returncode}:\n"
                                f"{self._daemon_log_tail()}")
            if time.monotonic() - start > STARTUP_TIMEOUT_S:
                raise SitlError(f"no answer from the companion at {self.daemon_addr} within "
                                f"{STARTUP_TIMEOUT_S:.0f} s")
            if not self.daemon_heard:
                self._send([emu.message("HEARTBEAT", 0.0)])
                self._receive(0.2)
                continue
            barrier -= 1  # negative ids never clash with the loop's
            self._send([emu.timesync_request(barrier)])
            if self._receive(1.0, until_ts1=barrier):
                return

    # -- the loop -----------------------------------------------------------------------------------------------
    def run(self) -> dict[str, Any]:
        self.out.mkdir(parents=True, exist_ok=True)
        old_handlers = {sig: signal.signal(sig, self._on_signal) for sig in (signal.SIGTERM, signal.SIGINT)}
        wall0 = time.monotonic()
        self._start_daemon()
        try:
            self._wait_for_daemon()
            startup_s = time.monotonic() - wall0
            flight_wall0 = time.monotonic()
            self._fly(flight_wall0)
            flight_wall_s = time.monotonic() - flight_wall0
        finally:
            code = self._stop_daemon()
            for sig, handler in old_handlers.items():
                signal.signal(sig, handler)
            self.sock.close()
        return self._write_results(flight_wall_s, startup_s, code)

    def _on_signal(self, signum: int, _frame: object) -> None:
        self._stop = True

    def _fly(self, wall0: float) -> None:
        sim, emu = self.sim, self.sim.emulator
        truth_path = self.out / "truth.csv"
        lockstep = not self.realtime
        next_progress = 0.0
        n_loops = round(self.sc.scenario.duration_s * LOOP_HZ)
        with open(truth_path, "w", newline="", encoding="utf-8") as tf:
            truth = csv.writer(tf)
            truth.writerow(["time_s", "north_m", "east_m", "alt_m", "airspeed_mps", "roll_deg", "pitch_deg",
                            "yaw_deg", "throttle", "rudder", "mode"])
            while sim.loop < n_loops and not self._stop:
                msgs = sim.step()
                t = sim.time_s
                for m in msgs:
                    if m.get_type() == "ATTITUDE":
                        self._att_sent_wall[m.time_boot_ms] = time.monotonic()
                if len(self._att_sent_wall) > 500:
                    for key in sorted(self._att_sent_wall)[:250]:
                        del self._att_sent_wall[key]
                ts1 = sim.loop
                self._send([*msgs, emu.timesync_request(ts1)])
                if lockstep:
                    if not self._receive(DEADLINE_S, until_ts1=ts1):
                        self.missed_deadlines += 1
                        lockstep = False
                        log.warning("t=%.2f s: no answer from the companion within %.1f s; running on at real-time "
                                    "pace until it answers", t, DEADLINE_S)
                        wall0 = time.monotonic() - t
                else:
                    answered = self._receive(max(0.0, wall0 + t - time.monotonic()), until_ts1=ts1)
                    if answered and not self.realtime:
                        lockstep = True
                self._record(t)
                if sim.loop % TRUTH_EVERY == 0:
                    s, c = sim.plane.s, emu.controls
                    truth.writerow([f"{t:.2f}", f"{s.north_m:.3f}", f"{s.east_m:.3f}", f"{s.alt_m:.3f}",
                                    f"{s.airspeed_mps:.3f}", f"{math.degrees(s.roll_rad):.2f}",
                                    f"{math.degrees(s.pitch_rad):.2f}", f"{math.degrees(s.yaw_rad):.2f}",
                                    f"{emu.throttle:.3f}", f"{c.rudder:.3f}", MODE_NAMES[emu.mode]])
                if self.progress is not None and t >= next_progress:
                    next_progress += PROGRESS_EVERY_S
                    self._print_progress(t, time.monotonic() - wall0)

    def _record(self, t: float) -> None:
        s = self.sim.plane.s
        emu = self.sim.emulator
        heading_err = wrap_pi(math.radians(self.sc.hold.heading_deg) - s.yaw_rad)
        cas = calibrated_airspeed(s.airspeed_mps, s.alt_m)
        self.metrics.sample(t, s.alt_m - self.sc.hold_alt_m, cas - self.sc.hold_airspeed_mps, heading_err,
                            emu.controls.rudder)
        gps = self.sim.sensors.gps
        if "gps" in self.sim.fresh and gps is not None:
            self.metrics.gps(t, gps.err_h_m)

    def _print_progress(self, t: float, wall: float) -> None:
        s, emu = self.sim.plane.s, self.sim.emulator
        controlled = "companion" if emu.mode == GUIDED and emu.axes else "autopilot"
        speed = t / wall if wall > 0 else 0.0
        assert self.progress is not None
        print(f"  t={t:6.1f} s  {MODE_NAMES[emu.mode]:<7} flown by {controlled:<9}  alt {s.alt_m:7.1f} m  "
              f"heading {math.degrees(s.yaw_rad) % 360:5.1f} deg  airspeed {s.airspeed_mps:4.1f} m/s  "
              f"x{speed:.1f}", file=self.progress, flush=True)

    def _write_results(self, flight_wall_s: float, startup_s: float, daemon_code: int | None) -> dict[str, Any]:
        emu = self.sim.emulator
        failures = []
        if daemon_code not in (None, 0, -signal.SIGTERM):
            failures.append(f"the companion daemon exited with {daemon_code}")
        if self._stop:
            failures.append("interrupted")
        extra = {
            "startup_wall_s": startup_s,
            "link": {
                "missed_deadlines": self.missed_deadlines,
                "timesync_answers": self._timesync_answered,
                "interval_requests": emu.stats.interval_requests,
                "intervals_denied": emu.stats.intervals_denied,
                "set_attitude_targets": emu.stats.set_attitude_targets,
                "set_attitude_targets_ignored": emu.stats.set_attitude_targets_ignored,
                "guided_lapses": emu.stats.guided_lapses,
                "mode_changes": [[round(t, 2), m] for t, m in emu.stats.mode_changes],
            },
            "daemon_exit_code": daemon_code,
        }
        result = self.metrics.result(
            scenario=self.sc.scenario.name, seed=self.sc.scenario.seed, sim_time_s=self.sim.time_s,
            wall_time_s=flight_wall_s, thresholds=self.sc.thresholds, extra_failures=failures, extra=extra,
        )
        (self.out / "metrics.json").write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
        return result


def summary_text(m: dict[str, Any]) -> str:
    def f(v: Any, unit: str = "", fmt: str = ".2f") -> str:
        return "n/a" if v is None else f"{v:{fmt}}{unit}"

    g, c, link = m["guidance"], m["control"], m["link"]
    lines = [
        f"scenario {m['scenario']} (seed {m['seed']}): {'PASS' if m['pass'] else 'FAIL'}",
        f"  simulated {m['sim_time_s']:.1f} s in {m['wall_time_s']:.1f} s wall: speed factor "
        f"{f(m['speed_factor'], 'x', '.1f')} (start-up {m['startup_wall_s']:.1f} s)",
        f"  companion engaged at {f(m['engaged_at_s'], ' s', '.1f')}; heading error rms "
        f"{f(g['heading_err_rms_deg'], ' deg')} max {f(g['heading_err_max_deg'], ' deg')}; altitude error rms "
        f"{f(g['alt_err_rms_m'], ' m')} max {f(g['alt_err_max_m'], ' m')}; airspeed error rms "
        f"{f(g['airspeed_err_rms_mps'], ' m/s')}",
        f"  setpoints {f(c['setpoint_rate_hz'], ' Hz', '.1f')}, latency p50 {f(c['setpoint_latency_p50_ms'], ' ms')}"
        f" p99 {f(c['setpoint_latency_p99_ms'], ' ms')}; rudder max {f(c['rudder_max_abs'])}; missed deadlines "
        f"{link['missed_deadlines']}; GPS error rms {f(m['nav']['gps_err_h_rms_m'], ' m')}",
    ]
    lines += [f"  failure: {x}" for x in m["failures"]]
    return "\n".join(lines)


def default_out_dir() -> Path:
    return Path(os.environ.get("SITL_OUT", "runs")) / time.strftime("%Y%m%d-%H%M%S")

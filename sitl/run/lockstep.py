"""Fly one scenario: the simulation against the companion, in lockstep, through a :class:`DaemonPort`.

Each 50 Hz loop the simulator sends that loop's due messages in one chunk ending with a TIMESYNC request, and waits
for the daemon's TIMESYNC answer. The daemon answers requests in message order, so by then every setpoint computed
from that loop's samples has arrived; the setpoints are applied before the next loop. No special mode in the daemon:
it is driven by message timestamps as in flight. If the daemon does not answer within ``DEADLINE_S`` the loop counts
a missed deadline and runs on at real-time pace until answers return. ``realtime`` paces to the wall clock and never
waits. All bytes pass the fault seam (``sitl/faults.py``) both ways.

The setpoint latency is measured as issue 12 defines it: from the last input message that caused the setpoint on the
wire to the setpoint on the wire. A setpoint echoes its clock sample's time (``time_boot_ms``: the ATTITUDE, or the
IMU sample the INS filter steps on: with a 250 Hz IMU one of the loop's five, each with its own time, so every clock
sample's time is mapped to its loop), and the loop's messages leave in one datagram, so
over UDP the start is the kernel's transmit stamp of that loop's datagram and the end the kernel's receive stamp of
the setpoint's datagram (``SO_TIMESTAMPING``, CLOCK_REALTIME, sitl/run/port.py; without kernel stamps, right after
``sendto`` returned and right after the read returned): the simulator's own packing and logging before the send and
its wake-up, logging and parsing after the setpoint arrived are outside it. (``time.time_ns()`` right after
``sendto`` is not a start: the woken daemon may preempt the simulator inside ``sendto``, and the figure came out
negative.) In process (``--in-process``, ``--direct``) sending steps the daemon: the start is taken before the
hand-over and the end when the step that wrote the daemon's output returned (the service's step, in this
process). The old end-to-end figure (the loop's ATTITUDE built -> the setpoint parsed and handled here) stays as
``setpoint_roundtrip_*``; it also decides staleness, and bounds the latency: the wire stamps are on the real-time
clock, which NTP or an operator may step mid-flight, so a latency outside 0 .. its round trip is not counted
(``link.latency_clock_steps``). The packet faults act within the loop's datagram (none holds
bytes back to a later loop): a clock sample they drop has no setpoint to measure.
"""

from __future__ import annotations

import contextlib
import logging
import math
import signal
import time
from pathlib import Path
from typing import Any, TextIO

from companion.config import CompanionConfig, ControlConfig
from companion.geo import wrap_pi
from companion.logs.layout import DIAGNOSTICS, RAW_IN, RAW_OUT
from companion.mavlink.dialect import stamp_header
from sitl.faults import GpsDropout
from sitl.run.gcs import GCS_LINK, GcsPort
from sitl.run.metrics import (
    NAV_TOPICS,
    MetricsRecorder,
    daemon_records,
    infeasible_fraction_from_logs,
    log_names,
    nav_errors_from_logs,
)
from sitl.run.mission_metrics import MissionTracker, legs_from_items
from sitl.run.outputs import TruthLog, TruthWriter, write_metrics
from sitl.run.port import DaemonPort, DirectDaemonPort, InProcessDaemonPort, SitlError, UdpDaemonPort
from sitl.run.simulation import LOOP_HZ, Simulation
from sitl.scenario import Scenario, mission_items

log = logging.getLogger(__name__)

DEADLINE_S = 1.0
STARTUP_TIMEOUT_S = 60.0
TRUTH_EVERY = 5  # loops: 10 Hz
PROGRESS_EVERY_S = 10.0
CLOCK_SLACK_MS = 0.5  # the real-time and monotonic clocks' disagreement allowed over one round trip (granularity)
SETPOINTS_SEEN = 256  # the newest setpoints' identities kept, to tell a copy the link made (within a datagram)
KEEP_SENT = 12000  # clock samples' send times kept (40 s at 50 Hz with 5 IMU samples a loop); older: stale

__all__ = ["DEADLINE_S", "Runner", "SitlError"]


def _clock_ms(msg: Any) -> int | None:
    """The time a setpoint computed on this message echoes (``time_boot_ms``: the daemon's sample time in ms), for
    the messages the daemon's clock can be: ATTITUDE, or an IMU sample (with a 250 Hz IMU several a loop, each with
    its own time, and the setpoint echoes the one it was due on, not the loop's last)."""
    kind = msg.get_type()
    if kind in ("ATTITUDE", "SCALED_IMU2"):
        return int(msg.time_boot_ms)
    if kind in ("HIGHRES_IMU", "RAW_IMU"):
        return int(msg.time_usec) // 1000
    return None


class Runner:
    def __init__(self, sc: Scenario, out_dir: Path, *, realtime: bool = False, companion: str | None = None,
                 in_process: bool = False, progress: TextIO | None = None, gcs_port: int | None = None,
                 truth_mcap: bool = True, direct: bool = False,
                 companion_config: CompanionConfig | None = None) -> None:
        """``companion_config``: in process, the daemon's configuration, for a caller that flies its own (default:
        the scenario's, recording into ``out_dir``); the run's one service is built with it."""
        in_process = in_process or direct
        if in_process and (companion or realtime):
            raise SitlError("--in-process runs the companion in this process, in lockstep: "
                            "it takes neither --companion nor --realtime")
        if companion_config is not None and not in_process:
            raise SitlError("a companion configuration is for the daemon in process (in_process or direct)")
        self.sc = sc
        self.out = out_dir
        # the daemon logs an earlier run left in the folder: left alone, and never read as this run's
        self.earlier_logs = log_names(out_dir) if out_dir.is_dir() else frozenset()
        self.truth_mcap = truth_mcap  # False: no truth.mcap (and no nav.* from the logs), truth.csv only
        self.realtime = realtime
        self.progress = progress
        self.sim = Simulation(sc)
        self.metrics = MetricsRecorder(settle_s=sc.scenario.settle_s,
                                       setpoint_rate_configured_hz=ControlConfig().setpoint_rate_hz)
        self.metrics.mission = self._mission_tracker()
        if not sc.companion.engage:
            self.metrics.engaged(0.0)  # passive: the window is the flight's, from settle_s after the start
        if direct and self.sim.faults.acts_on_bytes:
            raise SitlError("--direct hands MAVLink messages over without bytes: a packet fault needs them "
                            "(use --in-process)")
        self._direct: DirectDaemonPort | None = (DirectDaemonPort(sc, out_dir, lambda: self.sim.time_s,
                                                                  companion_config) if direct else None)
        self.port: DaemonPort = (self._direct if self._direct is not None
                                 else InProcessDaemonPort(sc, out_dir, lambda: self.sim.time_s, companion_config)
                                 if in_process else UdpDaemonPort(sc, out_dir, companion))
        # a ground station's port: it is sent the streams and answered; the flight is then paced to the wall clock
        self.gcs = GcsPort(gcs_port, system_id=sc.autopilot.system_id) if gcs_port is not None else None
        # monotonic s, by clock sample time (ms): the loop's messages built (the round trip's start)
        self._att_sent_wall: dict[int, float] = {}
        self._att_on_wire_ns: dict[int, int] = {}  # CLOCK_REALTIME ns: the datagram carrying it sent (the latency's)
        self._sent_ns: int | None = None  # the last send's "on the wire" time
        self._boot_s = self.sim.server.boot_s  # the FC boot the keys above are on
        self._rx_ns: int | None = None  # the datagram being handled: when the daemon's bytes were on the wire
        self._timesync_answered = 0
        self.missed_deadlines = 0
        self.stale_setpoints = 0
        self.clock_steps = 0  # setpoints whose latency a step of the real-time clock spoilt (not counted)
        self.duplicate_setpoints = 0  # copies of setpoints the link made (packet_duplication): taken, not counted
        self._setpoints_seen: dict[tuple[float, int, int, int, int], None] = {}  # the newest, oldest first
        self.daemon_died_at_s: float | None = None
        self.daemon_heard = False
        self.killed_at_s: float | None = None  # [companion] kill_at_s: when the daemon was killed
        self.fallback_at_s: float | None = None  # then: when the flight controller fell back
        self.fallback_mode: str | None = None
        self._in_control_at_kill = False  # the FC was flying the companion's setpoints when it was killed
        self._last_taken_s: float | None = None  # the newest setpoint the flight controller took
        self._stop = False
        self._truth_log: TruthLog | None = None

    # -- bytes ----------------------------------------------------------------------------------------------------
    def _send(self, msgs: list[Any]) -> None:
        if self._direct is not None:  # no bytes: the messages themselves, stamped as packing would
            mav = self.sim.server.mav
            for m in msgs:
                stamp_header(m, mav.seq, mav.srcSystem, mav.srcComponent)
            self._direct.send_messages(msgs if self.sim.faults.link_passes(down=True) else [])
            self._sent_ns = self._direct.last_tx_wall_ns
            return
        if msgs:
            server = self.sim.server
            data = self.sim.faults.on_downlink(b"".join(server.pack(m) for m in msgs))
            if self._truth_log is not None:
                self._truth_log.frames(RAW_OUT, data, self.sim.time_s)
            self.port.send(data)
            self._sent_ns = self.port.last_tx_wall_ns

    def _receive(self, timeout_s: float, until_ts1: int | None = None) -> bool:
        """Handle what arrives within the timeout; True as soon as the TIMESYNC answer ``until_ts1`` is in."""
        if self._direct is not None:  # everything the daemon said is in already
            msgs = self._direct.receive_messages()
            self._rx_ns = self._direct.last_rx_wall_ns
            done = False
            if self.sim.faults.link_passes(down=False):
                for msg in msgs:
                    done = self._on_message(msg, until_ts1) or done
            return done
        deadline = time.monotonic() + timeout_s
        while True:
            remaining = deadline - time.monotonic()
            data = self.port.receive(max(remaining, 0.0))
            if data is None:
                return False
            self._rx_ns = self.port.last_rx_wall_ns  # before our own logging and parsing
            if self._truth_log is not None:
                self._truth_log.frames(RAW_IN, data, self.sim.time_s)
            done = False
            for msg in self.sim.server.parse(self.sim.faults.on_uplink(data)):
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
            stats = self.sim.fc.stats
            accepted_before = stats.set_attitude_targets
            self.sim.server.handle(msg, t)  # a copy the link made (packet_duplication) is taken again, as by an FC
            if self._copy_of_taken(msg):
                self.duplicate_setpoints += 1  # but it is not a setpoint the companion sent: not counted again
            elif stats.set_attitude_targets > accepted_before:
                self._last_taken_s = t
                self.metrics.engaged(t)
                key = int(msg.time_boot_ms)
                sent = self._att_sent_wall.get(key)
                roundtrip_s = time.monotonic() - sent if sent is not None else None
                on_wire_ns = self._att_on_wire_ns.get(key)
                latency_ms = ((self._rx_ns - on_wire_ns) / 1e6 if on_wire_ns is not None and self._rx_ns is not None
                              else None)
                if latency_ms is not None and roundtrip_s is not None and not (
                        -CLOCK_SLACK_MS <= latency_ms <= roundtrip_s * 1000.0 + CLOCK_SLACK_MS):
                    # the wire stamps are CLOCK_REALTIME, the round trip (which holds the wire-to-wire span) is
                    # monotonic: outside it, the real-time clock was stepped (NTP, an operator) in between
                    self.clock_steps += 1
                    latency_ms = None
                # stale: it answers a sample older than the deadline (in wall or simulated time), or one so old
                # that we no longer hold it; such a setpoint is a miss, not a setpoint with a fine latency
                # (time_boot_ms is on the FC's clock, which a reboot restarts from 0)
                stale = (roundtrip_s is None or roundtrip_s > DEADLINE_S
                         or t - (self.sim.server.boot_s + msg.time_boot_ms / 1000.0) > DEADLINE_S)
                if stale:
                    self.stale_setpoints += 1
                self.metrics.setpoint(t, latency_ms, stale=stale,
                                      roundtrip_ms=None if roundtrip_s is None else roundtrip_s * 1000.0)
        else:
            self.sim.server.handle(msg, t)
        return False

    def _copy_of_taken(self, msg: Any) -> bool:
        """Whether this setpoint is a second copy of one already taken (the same sender, clock sample and sequence
        number: the daemon numbers every message it sends, so only the link repeats one)."""
        key = (self._boot_s, int(msg.time_boot_ms), msg.get_srcSystem(), msg.get_srcComponent(), msg.get_seq())
        if key in self._setpoints_seen:
            return True
        self._setpoints_seen[key] = None
        if len(self._setpoints_seen) > SETPOINTS_SEEN:
            del self._setpoints_seen[next(iter(self._setpoints_seen))]  # the oldest: the copies come right after
        return False

    def _wait_for_daemon(self) -> None:
        """Heartbeats only, until the daemon answers; then a TIMESYNC barrier, so that everything the daemon says
        in reaction to our first heartbeat (its stream requests) is handled at t = 0 in every run. Sensor data
        starts with the first loop: this is what makes a seed reproduce the same flight."""
        start = time.monotonic()
        server = self.sim.server
        barrier = -1
        while True:
            if not self.port.alive():
                raise SitlError(f"the companion daemon exited with {self.port.exit_code()}:\n{self.port.log_tail()}")
            if time.monotonic() - start > STARTUP_TIMEOUT_S:
                raise SitlError(f"no answer from the {self.port.description} within {STARTUP_TIMEOUT_S:.0f} s")
            if not self.daemon_heard:
                self._send([server.message("HEARTBEAT", 0.0)])
                self._receive(0.2)
                continue
            barrier -= 1  # negative ids never clash with the loop's
            self._send([server.timesync_request(barrier)])
            if self._receive(1.0, until_ts1=barrier):
                return

    # -- the loop -----------------------------------------------------------------------------------------------
    def run(self) -> dict[str, Any]:
        self.out.mkdir(parents=True, exist_ok=True)
        old_handlers = {sig: signal.signal(sig, self._on_signal) for sig in (signal.SIGTERM, signal.SIGINT)}
        wall0 = time.monotonic()
        self.port.start()
        try:
            self._wait_for_daemon()
            startup_s = time.monotonic() - wall0
            flight_wall0 = time.monotonic()
            self._fly(flight_wall0)
            flight_wall_s = time.monotonic() - flight_wall0
        finally:
            code = self.port.stop()
            if self.gcs is not None:
                self.gcs.close()
            for sig, handler in old_handlers.items():
                signal.signal(sig, handler)
        return self._write_results(flight_wall_s, startup_s, code)

    def _on_signal(self, signum: int, _frame: object) -> None:
        self._stop = True

    def _fly(self, wall0: float) -> None:
        sim = self.sim
        lockstep = not self.realtime
        next_progress = 0.0
        n_loops = round(self.sc.scenario.duration_s * LOOP_HZ)
        self._truth_log = truth_log = TruthLog(self.out / "truth.mcap", sim.frame) if self.truth_mcap else None
        kill_at = self.sc.companion.kill_at_s
        with open(self.out / "truth.csv", "w", newline="", encoding="utf-8") as tf, \
                contextlib.closing(truth_log) if truth_log is not None else contextlib.nullcontext():
            truth = TruthWriter(tf, sim.frame)
            while sim.loop < n_loops and not self._stop:
                if kill_at is not None and self.killed_at_s is None and sim.time_s >= kill_at:
                    self.port.kill()
                    self.killed_at_s = sim.time_s
                    self._in_control_at_kill = sim.fc.in_guided and bool(sim.fc.axes)
                    if self.metrics.mission is not None:  # the mission metrics judge the companion's flight only
                        self.metrics.mission.finish(sim.time_s, sim.truth)
                    log.warning("t=%.2f s: the %s killed (companion.kill_at_s); the FC flies on alone", sim.time_s,
                                self.port.description)
                if self.killed_at_s is not None:  # no daemon: the flight controller alone, as fast as it goes
                    sim.step()
                    self._after_kill(sim.time_s)
                    self._record(sim.time_s)
                    if truth_log is not None:
                        truth_log.truth(sim.truth)
                    if sim.loop % TRUTH_EVERY == 0:
                        truth.write(sim.time_s, sim.truth, sim.fc.demands, sim.fc.mode)
                    continue
                if not self.port.alive():  # noticed within one loop; the flight ends here, as a failure
                    self.daemon_died_at_s = sim.time_s
                    log.error("t=%.2f s: the %s died (exit code %s); the flight ends here", sim.time_s,
                              self.port.description, self.port.exit_code())
                    break
                msgs = sim.step()
                t = sim.time_s
                clock_ms_sent = self._remember_sent(msgs)
                ts1 = sim.loop
                self._send([*msgs, sim.server.timesync_request(ts1)])
                for ms in clock_ms_sent:  # the loop's one datagram carried them all: it is on the wire
                    if self._sent_ns is not None:
                        self._att_on_wire_ns[ms] = self._sent_ns
                if truth_log is not None:  # the loop's state, written while the daemon works on its messages
                    truth_log.truth(sim.truth)
                if self.gcs is not None:
                    self.gcs.serve(sim.server, t)
                    self.gcs.send([*sim.server.last_streams, *sim.server.answers(GCS_LINK)])
                    time.sleep(max(0.0, wall0 + t - time.monotonic()))  # a ground station lives in real time
                if lockstep:
                    if not self._receive(DEADLINE_S, until_ts1=ts1):
                        self.missed_deadlines += 1
                        lockstep = False
                        log.warning("t=%.2f s: no answer from the companion within %.1f s; running on at real-time "
                                    "pace until it answers", t, DEADLINE_S)
                        wall0 = time.monotonic() - t
                else:  # real-time pace: what arrives until this loop's wall time (in --realtime, all of it)
                    answered = self._receive(max(0.0, wall0 + t - time.monotonic()),
                                             until_ts1=None if self.realtime else ts1)
                    if answered and not self.realtime:
                        lockstep = True
                self._record(t)
                if sim.loop % TRUTH_EVERY == 0:
                    truth.write(t, sim.truth, sim.fc.demands, sim.fc.mode)
                if self.progress is not None and t >= next_progress:
                    next_progress += PROGRESS_EVERY_S
                    self._print_progress(t, time.monotonic() - wall0)

    def _remember_sent(self, msgs: list[Any]) -> list[int]:
        """The loop's clock sample times (ms on the flight controller's clock), their round trip's start noted. The
        times are the FC's since its boot: after a reboot they count from 0 again, so what the previous boot's
        clock left is dropped (it would collide with the new times, and the pruning by age, oldest = smallest,
        would drop the new ones)."""
        boot_s = self.sim.server.boot_s
        if boot_s != self._boot_s:
            self._boot_s = boot_s
            self._att_sent_wall.clear()
            self._att_on_wire_ns.clear()
        clock_ms_sent = [ms for ms in map(_clock_ms, msgs) if ms is not None]
        for ms in clock_ms_sent:
            self._att_sent_wall[ms] = time.monotonic()
        if len(self._att_sent_wall) > KEEP_SENT:  # the oldest half: far older than the deadline
            for key in sorted(self._att_sent_wall)[:KEEP_SENT // 2]:
                del self._att_sent_wall[key]
                self._att_on_wire_ns.pop(key, None)
        return clock_ms_sent

    def _after_kill(self, t: float) -> None:
        """The first loop the flight controller no longer flies the companion's setpoints: its fallback."""
        fc = self.sim.fc
        if self._in_control_at_kill and self.fallback_at_s is None and (not fc.in_guided or not fc.axes):
            self.fallback_at_s = t
            self.fallback_mode = fc.mode if not fc.in_guided else f"{fc.mode} (own loiter)"

    def _mission_tracker(self) -> MissionTracker | None:
        items = mission_items(self.sc.mission, self.sc.path)
        if not items:
            return None
        server = self.sim.server
        accept = self.sc.mission.acceptance_radius_m
        if accept is None:
            accept = next(server.params.get(n) for n in ("WP_RADIUS", "NAV_ACC_RAD") if n in server.params)
        legs = legs_from_items(items, self.sim.frame, server.mission.home.z, accept, server.p.nav.loiter_radius_m)
        return MissionTracker(legs, self.sc.hold_airspeed_mps, loop=self.sc.mission.loop,
                              home_alt_msl_m=server.mission.home.z)

    def _record(self, t: float) -> None:
        s = self.sim.truth
        if self.metrics.mission is not None and self.killed_at_s is None:
            self.metrics.mission.sample(t, s, self.metrics.in_window(t))
        heading_err = wrap_pi(math.radians(self.sc.hold.heading_deg) - s.yaw_rad)
        self.metrics.sample(t, s.alt_msl_m - self.sc.hold_alt_m, s.airspeed_cas_mps - self.sc.hold_airspeed_mps,
                            heading_err, self.sim.fc.demands.rudder)
        gps = self.sim.sensors.gps
        if "gps" in self.sim.fresh and gps is not None:
            self.metrics.gps(t, gps.err_h_m)

    def _print_progress(self, t: float, wall: float) -> None:
        s, fc = self.sim.truth, self.sim.fc
        controlled = "companion" if fc.in_guided and fc.axes else "autopilot"
        speed = t / wall if wall > 0 else 0.0
        assert self.progress is not None
        print(f"  t={t:6.1f} s  {fc.mode:<7} flown by {controlled:<9}  alt {s.alt_msl_m:7.1f} m  "
              f"heading {math.degrees(s.yaw_rad) % 360:5.1f} deg  airspeed {s.airspeed_tas_mps:4.1f} m/s  "
              f"x{speed:.1f}", file=self.progress, flush=True)

    def _write_results(self, flight_wall_s: float, startup_s: float, daemon_code: int | None) -> dict[str, Any]:
        stats = self.sim.fc.stats
        failures = []
        if self.daemon_died_at_s is not None:
            last_words = (self.port.log_tail().strip().splitlines() or ["(no log)"])[-1]
            failures.append(f"the companion daemon died at t = {self.daemon_died_at_s:.2f} s "
                            f"(exit code {daemon_code}): {last_words}")
        elif self.killed_at_s is not None:
            if not self._in_control_at_kill:
                failures.append(f"the daemon was killed at t = {self.killed_at_s:.2f} s while the flight controller "
                                "was not flying its setpoints: no fallback to measure")
            elif self.fallback_at_s is None:
                failures.append(f"the daemon was killed at t = {self.killed_at_s:.2f} s and the flight controller "
                                "never fell back")
        elif daemon_code not in (None, 0, -signal.SIGTERM):
            failures.append(f"the companion daemon exited with {daemon_code}")
        if self._stop:
            failures.append("interrupted")
        extra = {
            "startup_wall_s": startup_s,
            "companion": self.port.description,
            "link": {
                "missed_deadlines": self.missed_deadlines + self.stale_setpoints,
                "unanswered_loops": self.missed_deadlines,
                "stale_setpoints": self.stale_setpoints,
                "duplicate_setpoints": self.duplicate_setpoints,
                "latency_clock_steps": self.clock_steps,
                "timesync_answers": self._timesync_answered,
                "interval_requests": stats.interval_requests,
                "intervals_denied": stats.intervals_denied,
                "set_attitude_targets": stats.set_attitude_targets,
                "set_attitude_targets_ignored": stats.set_attitude_targets_ignored,
                "guided_lapses": stats.guided_lapses,
                "guided_refusals": stats.guided_refusals,
                "setpoint_losses": stats.setpoint_losses,
                "mode_changes": [[round(t, 2), m] for t, m in stats.mode_changes],
            },
            "daemon_exit_code": daemon_code,
            "daemon_died_at_s": self.daemon_died_at_s,
            "daemon_killed_at_s": self.killed_at_s,
            "fallback_at_s": self.fallback_at_s,
            "fallback_mode": self.fallback_mode,
        }
        if self.metrics.mission is not None:
            self.metrics.mission.finish(self.sim.time_s, self.sim.truth)
        # the daemon's logs scanned once; the truth read back from truth.mcap after the flight (kept in memory, a
        # two-hour flight's 360,000 truth records grew the simulator by 195 MB: tests/integration/test_soak.py)
        recs = daemon_records(self.out, NAV_TOPICS, self.earlier_logs)
        measured: dict[str, float | None] = {
            "infeasible_fraction": infeasible_fraction_from_logs(self.out, self.metrics.window_start_s,
                                                                 self.metrics.window_end_s, recs[DIAGNOSTICS])}
        if self.fallback_at_s is not None and self._last_taken_s is not None:
            measured["fallback_s"] = self.fallback_at_s - self._last_taken_s
        self.metrics.guidance_measured = measured
        dropout = next((f for f in self.sc.faults if isinstance(f, GpsDropout) and f.duration_s is not None), None)
        outage = (dropout.at_s, dropout.at_s + (dropout.duration_s or 0.0)) if dropout is not None else None
        self.metrics.nav_measured = nav_errors_from_logs(self.out, self.sim.frame, self.metrics.window_start_s,
                                                         self.metrics.window_end_s, outage, None, recs,
                                                         self.earlier_logs)
        result = self.metrics.result(
            scenario=self.sc.scenario.name, seed=self.sc.scenario.seed, sim_time_s=self.sim.time_s,
            wall_time_s=flight_wall_s, thresholds=self.sc.thresholds, extra_failures=failures, extra=extra,
        )
        write_metrics(self.out, result)
        return result

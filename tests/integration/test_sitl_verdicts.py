"""Honest verdicts over UDP with the real child process: a daemon that dies ends the flight at once; a paused daemon
that replays its queued samples shows misses, its latency and its gap, not a perfect rate."""

from __future__ import annotations

import dataclasses
import os
import signal
import threading
import time
from pathlib import Path
from typing import Any

import pytest

from sitl.run import Runner, UdpDaemonPort
from sitl.scenario import load_scenario

REPO = Path(__file__).resolve().parents[2]
HEADING_HOLD = REPO / "sitl" / "scenarios" / "heading-hold.toml"
pytestmark = pytest.mark.integration


def short(duration_s: float, settle_s: float = 5.0) -> Any:
    sc = load_scenario(HEADING_HOLD)
    return dataclasses.replace(sc, scenario=dataclasses.replace(sc.scenario, duration_s=duration_s,
                                                                 settle_s=settle_s))


def at_sim_time(runner: Runner, t_s: float, action: Any) -> threading.Thread:
    def wait_then_act() -> None:
        while runner.sim.time_s < t_s:
            time.sleep(0.005)
        action()

    thread = threading.Thread(target=wait_then_act, daemon=True)
    thread.start()
    return thread


def child_pid(runner: Runner) -> int:
    port = runner.port
    assert isinstance(port, UdpDaemonPort)
    while port.daemon is None:
        time.sleep(0.01)
    return port.daemon.pid


def test_a_child_daemon_killed_mid_flight_ends_the_flight_within_a_loop(tmp_path: Path) -> None:
    runner = Runner(short(600.0), tmp_path)
    killed_at: list[float] = []

    def kill() -> None:
        killed_at.append(runner.sim.time_s)
        os.kill(child_pid(runner), signal.SIGKILL)

    at_sim_time(runner, 10.0, kill)
    start = time.monotonic()
    m = runner.run()
    wall_s = time.monotonic() - start
    assert not m["pass"]
    assert m["daemon_exit_code"] == -signal.SIGKILL
    # noticed at the next loop's check: one loop waits out its deadline (1 s), the next one ends the flight
    assert m["daemon_died_at_s"] - killed_at[0] <= 0.06
    assert m["sim_time_s"] == m["daemon_died_at_s"]
    assert m["link"]["unanswered_loops"] <= 1
    assert wall_s < 30.0  # not the 600 s of the scenario at real-time pace
    assert any("died at t = " in f and f"exit code {-signal.SIGKILL}" in f for f in m["failures"]), m["failures"]


def test_a_paused_daemon_replaying_queued_samples_shows_misses_not_a_perfect_rate(tmp_path: Path) -> None:
    runner = Runner(short(30.0), tmp_path)

    def pause_for_3_s() -> None:
        pid = child_pid(runner)
        os.kill(pid, signal.SIGSTOP)
        time.sleep(3.0)
        os.kill(pid, signal.SIGCONT)

    at_sim_time(runner, 15.0, pause_for_3_s)
    m = runner.run()
    c, link = m["control"], m["link"]
    assert m["daemon_died_at_s"] is None and m["daemon_exit_code"] == 0
    assert link["unanswered_loops"] >= 1
    # the runner ran on at real-time pace for the 3 s: the daemon's answers to those samples come late
    # How many of the queued samples are answered after the deadline depends on how the 3 s fall against the runner's
    # pacing (4 to ~25 seen: CI, and under load): at least one is, and every one counts as a miss
    assert c["setpoints_stale"] >= 1 and link["stale_setpoints"] >= c["setpoints_stale"]
    assert link["missed_deadlines"] == link["unanswered_loops"] + link["stale_setpoints"]
    # the oldest queued sample still matched to its send time waited at least the runner's 1 s deadline (2-3 s when
    # the pause falls just after a send; 1.1 s seen in CI when it fell just before the runner's wait)
    assert c["setpoint_latency_max_ms"] > 1000.0
    assert c["setpoint_gap_max_s"] > 1.5  # ~2 s: 3 s of wall, 1 s waiting out the deadline, 2 s at real-time pace
    # the stale ones are not counted as fresh: the ~24 s window at 25 Hz holds about 600 ticks, and at most that many
    # fresh and stale setpoints together (one more at the window's edges: the daemon may answer every queued sample,
    # 575 fresh + 26 stale seen in CI over a 24.02 s window); those answering the pause's last second are fresh
    assert c["setpoint_rate_hz"] < 25.0 - (c["setpoints_stale"] - 1) / 24.0 + 1e-9


def test_realtime_paces_the_flight_to_the_wall_clock(tmp_path: Path) -> None:
    # GIVEN --realtime (for a daemon that cannot be in lockstep: the real thing on its own clock)
    m = Runner(short(4.0, settle_s=1.0), tmp_path, realtime=True).run()
    # THEN 4 simulated seconds take 4 wall seconds (before, each loop went on as soon as the daemon answered)
    assert 0.9 < m["speed_factor"] < 1.02
    assert m["control"]["setpoint_rate_hz"] == pytest.approx(25.0, abs=1.5)

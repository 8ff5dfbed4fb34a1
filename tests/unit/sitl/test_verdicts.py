"""Honest verdicts: a dead daemon ends the flight as a failure; stale setpoints are misses; gaps and latency maxima."""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import Any

import pytest

from sitl.faults import PacketDuplication
from sitl.run import InProcessDaemonPort, Runner
from sitl.run.metrics import MetricsRecorder
from sitl.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[3]
HEADING_HOLD = ROOT / "sitl" / "scenarios" / "heading-hold.toml"


def short(duration_s: float = 20.0, settle_s: float = 5.0) -> Any:
    sc = load_scenario(HEADING_HOLD)
    return dataclasses.replace(sc, scenario=dataclasses.replace(sc.scenario, duration_s=duration_s,
                                                                 settle_s=settle_s))


def test_an_in_process_daemon_that_raises_ends_the_flight_at_once_as_a_failure(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    runner = Runner(short(), tmp_path, in_process=True)
    assert isinstance(runner.port, InProcessDaemonPort)
    service = runner.port.service
    real_step = service.step
    sim = runner.sim

    def dying_step(timeout_s: float = 0.0) -> None:
        if sim.time_s >= 8.0:
            raise RuntimeError("the loop broke")
        real_step(timeout_s)

    monkeypatch.setattr(service, "step", dying_step)
    m = runner.run()
    assert not m["pass"]
    assert m["daemon_died_at_s"] == pytest.approx(8.02, abs=0.021)  # the loop after the one that raised
    assert m["sim_time_s"] == pytest.approx(8.02, abs=0.021)  # not the scenario's 20 s
    assert m["daemon_exit_code"] == 1
    assert any("died at t = 8.0" in f and "RuntimeError: the loop broke" in f for f in m["failures"]), m["failures"]


def test_metrics_count_stale_setpoints_as_misses_and_measure_the_longest_gap() -> None:
    rec = MetricsRecorder(settle_s=0.0)
    rec.engaged(0.0)
    for k in range(101):  # 0..2 s at 50 Hz: window samples
        t = k * 0.02
        if k <= 50:
            rec.setpoint(t, 10.0)  # fresh, every loop, up to 1.0 s
        elif k > 75:  # 1.0 .. 1.52 s: nothing; then replayed answers to old samples
            rec.setpoint(t, 1500.0, stale=True)
        rec.sample(t, 0.0, 0.0, 0.0, 0.0)
    r = rec.result(scenario="s", seed=0, sim_time_s=2.0, wall_time_s=1.0, thresholds={"setpoint_gap_max_s": 0.5},
                   extra_failures=[], extra={})
    c = r["control"]
    assert c["setpoints_stale"] == 25
    assert c["setpoint_rate_hz"] == pytest.approx(51 / 2.0)  # the fresh ones only, over the 2 s window
    assert c["setpoint_gap_max_s"] == pytest.approx(1.0)  # from the last fresh one at 1.0 s to the end at 2.0 s
    assert c["setpoint_latency_max_ms"] == 1500.0
    assert c["setpoint_latency_p50_ms"] == 10.0
    assert r["failures"] == ["setpoint_gap_max_s = 1 > 0.5"]


def test_in_process_flight_has_no_gap_and_no_stale_setpoint(tmp_path: Path) -> None:
    m = Runner(short(duration_s=40.0, settle_s=25.0), tmp_path, in_process=True).run()  # the turn to east done
    c = m["control"]
    assert m["pass"], m["failures"]
    assert c["setpoints_stale"] == 0 and m["link"]["stale_setpoints"] == 0 and m["link"]["missed_deadlines"] == 0
    assert c["setpoint_gap_max_s"] == pytest.approx(0.04, abs=0.001)  # 25 Hz on a 50 Hz loop
    assert 0.0 < c["setpoint_latency_max_ms"] < 1000.0


def test_a_setpoint_the_link_copied_is_taken_again_but_not_counted_again(tmp_path: Path) -> None:
    # GIVEN half the frames sent twice (both ways) through the whole flight: the flight controller takes every copy
    sc = short(duration_s=12.0, settle_s=2.0)
    sc = dataclasses.replace(sc, faults=(*sc.faults, PacketDuplication(at_s=0.0, duration_s=60.0, rate=0.5)))
    m = Runner(sc, tmp_path, in_process=True).run()
    link, c = m["link"], m["control"]
    assert link["duplicate_setpoints"] > 100
    # THEN the setpoint rate is what the companion sent (25 Hz), not what the copies make of it (about 37.5 Hz)
    assert c["setpoint_rate_hz"] == pytest.approx(25.0, abs=0.3)
    assert link["set_attitude_targets"] >= link["duplicate_setpoints"] + 25 * 10


def test_a_step_of_the_real_time_clock_spoils_no_latency(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # GIVEN the real-time clock (the wire stamps') stepped 5 s ahead and back, again and again, for a while
    # mid-flight (NTP, an operator): between some setpoints' two stamps it went ahead, between others back
    runner = Runner(short(duration_s=12.0, settle_s=2.0), tmp_path, in_process=True)
    real_ns, sim, calls = time.time_ns, runner.sim, [0]

    def stepped_ns() -> int:
        calls[0] += 1
        ahead = 6.0 <= sim.time_s < 6.5 and calls[0] % 3 == 0
        return real_ns() + (5_000_000_000 if ahead else 0)

    monkeypatch.setattr(time, "time_ns", stepped_ns)
    m = runner.run()
    c = m["control"]
    # THEN the setpoints the steps fell into are not counted with 5 s latencies; every other one is
    assert 0.0 < c["setpoint_latency_max_ms"] < 1000.0
    assert m["link"]["latency_clock_steps"] >= 2
    assert c["setpoint_rate_hz"] == pytest.approx(25.0, abs=0.3)  # each still a setpoint, only its latency unknown


def test_a_run_into_a_used_folder_reads_only_its_own_logs(tmp_path: Path) -> None:
    # GIVEN a folder holding an earlier flight's logs (and a crash leftover of it), and a different flight
    first = short(duration_s=12.0, settle_s=2.0)
    Runner(first, tmp_path / "used", in_process=True).run()
    (leftover,) = (tmp_path / "used").glob("companion-*.mcap")
    (tmp_path / "used" / ("companion-19990101T000000Z-001.mcap.part")).write_bytes(leftover.read_bytes()[:50_000])
    second = dataclasses.replace(first, start=dataclasses.replace(first.start, heading_deg=180.0))
    # WHEN it is flown there and in a fresh folder
    used = Runner(second, tmp_path / "used", in_process=True)
    assert len(used.earlier_logs) == 2
    again, fresh = used.run(), Runner(second, tmp_path / "fresh", in_process=True).run()
    # THEN its figures are its own (the earlier flight's estimates were 180 deg off its truth)
    assert again["nav"] == fresh["nav"] and again["nav"]["yaw_err_rms_deg"] is not None
    assert len(list((tmp_path / "used").glob("companion-*.mcap"))) == 3  # the earlier ones are left alone

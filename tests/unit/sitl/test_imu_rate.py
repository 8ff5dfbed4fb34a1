"""The IMU at its own rate above the simulator's 50 Hz loop (PX4's HIGHRES_IMU at 250 Hz): each sample is taken
from the plant's state at its own time within the loop, carries that time, and reaches the daemon in order."""

from __future__ import annotations

import dataclasses
import itertools
from pathlib import Path
from typing import Any

import pytest

from companion.errors import ConfigError
from sitl.plant import Truth
from sitl.run import LOOP_HZ, Simulation
from sitl.run.port import daemon_config
from sitl.scenario import parse_scenario

EXACT_IMU = {"gyro_sigma_radps": 0.0, "accel_sigma_mps2": 0.0, "gyro_bias_on_sigma_radps": 0.0,
             "accel_bias_on_sigma_mps2": 0.0, "gyro_bias_walk_radps_rts": 0.0, "accel_bias_walk_mps2_rts": 0.0,
             "gyro_scale_sigma": 0.0, "accel_scale_sigma": 0.0, "misalignment_sigma_rad": 0.0}


def simulation(imu: dict[str, Any], profile: str = "px4", faults: tuple[dict[str, Any], ...] = ()) -> Simulation:
    mode = "AUTO.LOITER" if profile == "px4" else "CRUISE"
    data: dict[str, Any] = {"scenario": {"name": "t", "seed": 5}, "aircraft": {"model": "xb-mia-6dof"},
                            "autopilot": {"profile": profile}, "start": {"mode": mode, "airspeed_mps": 12.0},
                            "wind": {"turbulence": "light"}, "sensors": {"imu": imu}, "faults": list(faults)}
    return Simulation(parse_scenario(data, Path("t.toml"), frozenset()))


def imu_messages(msgs: list[Any], kind: str = "HIGHRES_IMU") -> list[Any]:
    return [m for m in msgs if m.get_type() == kind]


def test_250_hz_imu_sends_five_samples_a_loop_each_at_its_own_time() -> None:
    sim = simulation({"rate_hz": 250.0})
    sim.server.intervals_hz["HIGHRES_IMU"] = 250.0
    stamps: list[int] = []
    for _ in range(50):
        msgs = sim.step()
        imu = imu_messages(msgs)
        assert len(imu) == 5
        stamps += [m.time_usec for m in imu]
        assert imu[-1].time_usec == round(sim.time_s * 1e6)  # the last one is the loop's own time
    assert stamps == [4000 * (k + 1) for k in range(250)]  # 4 ms apart, in order, none twice


def test_each_sample_is_the_plants_state_at_its_time() -> None:
    """Noise-free IMU: every HIGHRES_IMU's gyro and accel is the truth of the plant's sub-step at its time_usec."""
    sim = simulation({"rate_hz": 250.0, **EXACT_IMU})
    sim.server.intervals_hz["HIGHRES_IMU"] = 250.0
    truths: list[Truth] = []
    step = sim.plant.step

    def recording_step(*args: Any, **kwargs: Any) -> Truth:
        t = step(*args, **kwargs)
        truths.append(t)
        return t

    sim.plant.step = recording_step  # type: ignore[method-assign]
    for _ in range(25):
        truths.clear()
        imu = imu_messages(sim.step())
        assert len(truths) == 5  # one plant step per IMU period (4 ms; the 6-DOF's RK4 takes it in one)
        for m, s in zip(imu, truths, strict=True):
            p, q, r = s.body_rates_frd_radps
            fx, fy, fz = s.specific_force_frd_mps2
            assert (m.xgyro, m.ygyro, m.zgyro) == pytest.approx((p, q, r), abs=1e-6)
            assert (m.xacc, m.yacc, m.zacc) == pytest.approx((fx, fy, fz), abs=1e-5)
        rates = [m.xgyro for m in imu]
        assert len(set(rates)) == 5  # in turbulence the rates move within a loop: not one sample repeated


def test_an_imu_bias_step_acts_on_every_sample_from_its_time_to_its_end() -> None:
    step = {"kind": "imu_bias_step", "at_s": 1.0, "duration_s": 0.5, "gyro_radps": 0.05, "accel_mps2": 0.5}
    sim = simulation({"rate_hz": 250.0, **EXACT_IMU}, faults=(step,))  # no biases: the message is the sample
    sim.server.intervals_hz["HIGHRES_IMU"] = 250.0
    clean: dict[int, Any] = {}
    sample = sim.sensors._imu

    def recording_imu(s: Truth) -> Any:
        r = sample(s)
        clean[round(r.time_s * 1e6)] = r
        return r

    sim.sensors._imu = recording_imu  # type: ignore[method-assign]
    offsets: list[tuple[int, float, float]] = []
    for _ in range(round(2.0 * LOOP_HZ)):
        for m in imu_messages(sim.step()):
            c = clean[m.time_usec]
            offsets.append((m.time_usec, m.xgyro - c.gyro_frd_radps[0], m.zacc - c.accel_frd_mps2[2]))
    assert len(offsets) == 500
    during = [(g, f) for t, g, f in offsets if 1_000_000 <= t < 1_500_000]
    outside = [(g, f) for t, g, f in offsets if not 1_000_000 <= t < 1_500_000]
    assert len(during) == 125  # 1.000, 1.004, ..., 1.496 s: every sample, the ones within a loop too
    assert all(g == pytest.approx(0.05, abs=1e-6) and f == pytest.approx(0.5, abs=1e-5) for g, f in during)
    assert all(abs(g) < 1e-6 and abs(f) < 1e-5 for g, f in outside)


def test_the_arduplane_profile_keeps_one_instantaneous_sample_per_loop_at_25_hz() -> None:
    sim = simulation({"rate_hz": 25.0}, profile="arduplane")
    assert sim.imu_substeps == 1
    sim.server.intervals_hz["RAW_IMU"] = 25.0
    stamps = [m.time_usec for _ in range(50) for m in imu_messages(sim.step(), "RAW_IMU")]
    assert len(stamps) == 25 and {b - a for a, b in itertools.pairwise(stamps)} == {40000}  # every other loop


def test_a_rate_above_the_loop_must_be_a_multiple_of_it() -> None:
    with pytest.raises(ConfigError, match="multiple"):
        simulation({"rate_hz": 120.0})


def test_the_companion_asks_px4_for_highres_imu_at_the_imu_rate() -> None:
    sc = simulation({"rate_hz": 250.0}).sc
    assert daemon_config(sc, "udpin:x")["streams"] == {"highres_imu": 250.0}
    assert "streams" not in daemon_config(simulation({"rate_hz": 50.0}).sc, "udpin:x")


def test_highres_imu_after_an_fc_reboot_starts_from_the_boots_first_sample() -> None:
    """The samples taken while the flight controller was still down (before the reboot's loop tick) are not sent
    after it comes up, stamped 0: the first message after the reboot is the sample at the reboot's time, then on
    strictly in time (at PX4's default 50 Hz, and at 250 Hz)."""
    for default_hz in (50.0, 250.0):
        reboot = {"kind": "fc_reboot", "at_s": 0.5, "duration_s": 0.5}
        sim = simulation({"rate_hz": 250.0, **EXACT_IMU}, faults=(reboot,))  # the message is the sample
        defaults = {**sim.server.p.default_intervals_hz, "HIGHRES_IMU": default_hz}
        sim.server.p = dataclasses.replace(sim.server.p, default_intervals_hz=defaults)
        sim.server.intervals_hz["HIGHRES_IMU"] = 250.0
        sample = sim.sensors._imu
        gyro_at: dict[float, float] = {}

        def recording_imu(s: Truth, sample: Any = sample, gyro_at: dict[float, float] = gyro_at) -> Any:
            r = sample(s)
            gyro_at[round(r.time_s, 6)] = r.gyro_frd_radps[0]
            return r

        sim.sensors._imu = recording_imu  # type: ignore[method-assign]
        sent: list[Any] = []
        for _ in range(round(1.5 * LOOP_HZ)):
            msgs = sim.step()
            if not sim.faults.fc_down():
                sent += imu_messages(msgs)
        stamps = [m.time_usec for m in sent]
        k = stamps.index(0)
        after = stamps[k:]
        assert all(b > a for a, b in itertools.pairwise(after)), default_hz  # none repeated, none back in time
        assert after[-1] == 500_000  # on to the end (1.5 s), on its clock from the reboot at 1.0 s
        assert sent[k].xgyro == pytest.approx(gyro_at[1.0], abs=1e-6)  # the sample at the reboot, not one before


def test_a_250_hz_imu_stream_drops_no_sample_in_a_long_flight() -> None:
    """The stream's schedule is kept in whole microseconds: summing 4 ms in floats drifted 1 ns past a sample's
    time after 514.42 s (within nav-standard-px4's 10 minutes) and that HIGHRES_IMU was not sent (an 8 ms gap)."""
    sim = simulation({"rate_hz": 250.0})
    server = sim.server
    server.intervals_hz = {"HIGHRES_IMU": 250.0}  # the IMU stream alone: the schedule is what is under test
    imu = sim.fc.readings.imu
    assert imu is not None
    stamps: list[int] = []
    for loop in range(round(515.0 * LOOP_HZ)):
        samples = [dataclasses.replace(imu, time_s=(loop * 5 + i) / (LOOP_HZ * 5)) for i in range(1, 6)]
        stamps += [m.time_usec for m in imu_messages(server.due_messages((loop + 1) / LOOP_HZ, samples))]
    assert len(stamps) == round(515.0 * 250)
    assert {b - a for a, b in itertools.pairwise(stamps)} == {4000}


def test_a_loop_rate_stream_keeps_its_rate_for_hours() -> None:
    """Every stream's schedule is kept in whole microseconds: a 10 Hz stream's next time summed in floats drifted past
    the loop's time after 5093.8 s and from there the stream sent every other period (5 Hz)."""
    sim = simulation({"rate_hz": 50.0})
    server = sim.server
    server.intervals_hz = {"ATTITUDE": 10.0}
    loops = round(5100.0 * LOOP_HZ)
    stamps = [m.time_boot_ms for k in range(1, loops + 1) for m in server.due_messages(k / LOOP_HZ)
              if m.get_type() == "ATTITUDE"]
    assert {b - a for a, b in itertools.pairwise(stamps)} == {100}
    assert len(stamps) == loops // 5


def test_a_sensor_keeps_its_rate_for_hours() -> None:
    """The sensors' schedule is kept in whole microseconds: a 20 Hz baro's next time summed in floats drifted past
    the loop's time after 2684.5 s (a 45 min flight) and from there it sampled every other period (10 Hz)."""
    sim = simulation({"rate_hz": 50.0})
    sensors = sim.sensors
    loops = round(2700.0 * LOOP_HZ)
    due = [k for k in range(1, loops + 1) if sensors._due("baro", k / LOOP_HZ, 20.0)]
    assert {b - a for a, b in itertools.pairwise(due)} == {2, 3}  # 50 ms on the 20 ms loop: 40 or 60 ms apart
    assert len(due) == loops * 20 // 50 - 1  # every 50 ms from 0.1 s (sampled at 0 s at its own 10 Hz)

"""The pure core: engagement rules, the setpoint schedule, the step result, reboots as samples, determinism."""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Mapping
from typing import Any

import pytest

from companion.config import CompanionConfig, ControlConfig, HoldConfig, TrackerConfig
from companion.core import CompanionCore
from companion.engage import Engagement
from companion.factory import build_core
from companion.guidance.hold import HeadingAltitudeHold
from companion.nav.passthrough import PassThroughEstimator
from companion.schedule import SetpointSchedule
from companion.types import (
    AttitudeSetpoint,
    Autopilot,
    EngageEvent,
    EngageState,
    FcAttitude,
    FcReboot,
    FcStatus,
    GpsFix,
    HeightDatum,
    ImuSample,
    ModeRequest,
    NavOrigin,
    Sample,
    StepResult,
    TrackerKind,
    TrackEstimate,
)

LAT, LON = -35.36, 149.16


def status(t_us: int, mode: str = "GUIDED", armed: bool = True) -> FcStatus:
    return FcStatus(t_us, Autopilot.ARDUPILOT, mode, 15 if mode == "GUIDED" else 7, armed, mode == "GUIDED", 4)


def gps(t_us: int, alt: float = 100.0, course: float = 0.0) -> GpsFix:
    return GpsFix(t_us, 3, LAT, LON, alt, 12.0, course, 12, 0.8, 1.2)


def attitude(t_us: int, yaw: float = 0.0) -> FcAttitude:
    return FcAttitude(t_us, 0.0, 0.05, yaw, (0.0, 0.0, 0.0))


def flight(seconds: float, mode: str = "GUIDED", armed: bool = True, yaw: float = 0.0, alt: float = 100.0,
           gps_until_s: float = 1e9) -> list[Sample]:
    """A sample stream: heartbeat 1 Hz, GPS 5 Hz, attitude 25 Hz, on the FC clock."""
    out: list[Sample] = []
    for k in range(int(seconds * 25)):
        t = k * 40_000
        if k % 25 == 0:
            out.append(status(t, mode, armed))
        if k % 5 == 0 and t < gps_until_s * 1e6:
            out.append(gps(t, alt))
        out.append(attitude(t, yaw))
    return out


def outputs(result: StepResult) -> list[object]:
    """A step result's commanding fields and events, flattened (for counting)."""
    out: list[object] = list(result.events)
    out += [o for o in (result.mode_request, result.setpoint, result.track) if o is not None]
    return out


def run(core: CompanionCore, samples: list[Sample]) -> list[object]:
    return [o for s in samples for o in outputs(core.step(s))]


def core(**control: Any) -> CompanionCore:
    return build_core(CompanionConfig(control=ControlConfig(**control),
                                      hold=HoldConfig(heading_rad=math.radians(90.0), alt_msl_m=110.0,
                                                      airspeed_mps=12.0)))


def test_controls_at_25_hz_in_guided_armed_with_a_healthy_estimate() -> None:
    out = run(core(), flight(10.0))
    setpoints = [o for o in out if isinstance(o, AttitudeSetpoint)]
    assert len(setpoints) == pytest.approx(250, abs=2)
    events = [o for o in out if isinstance(o, EngageEvent)]
    assert events[-1].state is EngageState.CONTROLLING


def test_setpoint_rate_follows_its_own_clock_not_the_attitude_rate() -> None:
    c = core(setpoint_rate_hz=10.0)
    samples: list[Sample] = []
    for k in range(1000):  # 100 Hz attitude for 10 s, GPS at 5 Hz, heartbeat at 1 Hz
        t = k * 10_000
        if k % 100 == 0:
            samples.append(status(t))
        if k % 20 == 0:
            samples.append(gps(t))
        samples.append(attitude(t))
    sps = [o for o in run(c, samples) if isinstance(o, AttitudeSetpoint)]
    gaps = [b.time_us - a.time_us for a, b in itertools.pairwise(sps)]
    assert all(g == 100_000 for g in gaps[1:50]), gaps[:50]  # the first one is early by the jitter tolerance


@pytest.mark.parametrize(("mode", "armed", "reason"), [("CRUISE", True, "flight controller in CRUISE"),
                                                        ("GUIDED", False, "disarmed")])
def test_nothing_is_sent_outside_guided_or_disarmed(mode: str, armed: bool, reason: str) -> None:
    out = run(core(), flight(5.0, mode=mode, armed=armed))
    assert not any(isinstance(o, AttitudeSetpoint) for o in out)
    assert any(isinstance(o, EngageEvent) and o.reason == reason for o in out)


def test_stale_gps_stops_setpoints() -> None:
    out = run(core(), flight(10.0, gps_until_s=3.0))
    sps = [o for o in out if isinstance(o, AttitudeSetpoint)]
    assert sps and max(s.time_us for s in sps) <= 5_100_000  # max_gps_age_s = 2
    assert any(isinstance(o, EngageEvent) and o.state is EngageState.WAITING for o in out)


def test_stale_heartbeat_stops_setpoints() -> None:
    samples = [s for s in flight(10.0) if not (isinstance(s, FcStatus) and s.time_us > 2_000_000)]
    sps = [o for o in run(core(), samples) if isinstance(o, AttitudeSetpoint)]
    assert max(s.time_us for s in sps) <= 5_100_000


def test_mode_request_once_and_never_after_the_pilot_leaves() -> None:
    c = core(request_guided=True)
    first = run(c, flight(3.0, mode="CRUISE"))
    assert sum(isinstance(o, ModeRequest) for o in first) == 1
    run(c, [s for s in flight(6.0) if s.time_us >= 3_000_000])  # GUIDED, controlling
    back = run(c, [s for s in flight(12.0, mode="CRUISE") if s.time_us >= 6_000_000])
    assert not any(isinstance(o, ModeRequest) for o in back)
    assert c.step(FcReboot(0, 12_000_000)) == StepResult(0)  # the flight controller rebooted: state is forgotten
    assert c.state is EngageState.STANDBY and c.nav_state is None
    # ... but not that the pilot left GUIDED: no mode request after the reboot (before the fix: one)
    assert sum(isinstance(o, ModeRequest) for o in run(c, flight(3.0, mode="CRUISE"))) == 0
    assert c.engage.pilot_left


def test_same_samples_same_setpoints_bit_for_bit() -> None:
    samples = flight(20.0, yaw=0.3, alt=95.0)
    a = run(core(), samples)
    b = run(core(), samples)
    assert a == b


@pytest.mark.parametrize("kind", [TrackerKind.LKF, TrackerKind.EKF, TrackerKind.UKF])
def test_a_selected_tracker_runs_beside_the_estimate(kind: TrackerKind) -> None:
    c = build_core(CompanionConfig(control=ControlConfig(), hold=HoldConfig(), tracker=TrackerConfig(kind=kind)))
    outs: list[object] = []
    for k in range(50):  # 10 m/s north at 5 Hz, with the attitude that makes the estimate (and so its origin)
        t = k * 200_000
        outs += outputs(c.step(attitude(t)))
        fix = GpsFix(t, 3, LAT + 10.0 * k * 0.2 / 111_000.0, LON, 100.0, 10.0, 0.0, 12, 0.8, 1.2)
        outs += outputs(c.step(fix))
    tracks = [o for o in outs if isinstance(o, TrackEstimate)]
    # the first fix comes before the first estimate, so before the origin: 49 tracks
    assert len(tracks) == 49 and tracks[-1].kind == kind.value
    assert tracks[-1].vel_ne_mps[0] == pytest.approx(10.0, abs=0.2)
    assert tracks[-1].pos_ne_m[0] == pytest.approx(98.0 * 1.0, rel=0.02)
    assert not any(isinstance(o, AttitudeSetpoint) for o in outs)


def test_a_step_result_holds_the_estimate_with_its_origin_and_frozen_empty_diagnostics() -> None:
    c = core()
    results = [c.step(s) for s in flight(2.0)]
    ticks = [r for r in results if r.nav is not None]
    assert len(ticks) == 50  # one per setpoint tick at 25 Hz
    nav = ticks[-1].nav
    assert nav is not None
    assert nav.origin == NavOrigin(LAT, LON, 100.0, HeightDatum.AMSL)
    assert nav.pos_ned_m == pytest.approx((0.0, 0.0, 0.0), abs=1e-6)
    assert ticks[-1].setpoint is not None and ticks[-1].setpoint.time_us == ticks[-1].time_us == 1_960_000
    assert dict(ticks[-1].diagnostics) == {}
    with pytest.raises(TypeError):
        ticks[-1].diagnostics["x"] = 1.0  # type: ignore[index]
    with pytest.raises(dataclasses.FrozenInstanceError):
        ticks[-1].time_us = 0  # type: ignore[misc]


def test_the_estimators_clock_sample_drives_the_schedule() -> None:
    c = core()
    assert c.nav.clock_sample is FcAttitude
    samples = [s for s in flight(2.0) if not isinstance(s, FcAttitude)]
    assert all(c.step(s).nav is None for s in samples)  # no attitude, no tick


@pytest.mark.parametrize(("times_ms", "due"), [
    ([0, 40, 80, 120], [True, True, True, True]),  # on time
    ([0, 29, 30, 70], [True, False, True, True]),  # 29 ms is more than a quarter-period (10 ms) early: not due
    ([0, 40, 300, 340, 380], [True, True, True, True, True]),  # after a gap the schedule re-phases on 300
])
def test_setpoint_schedule_tolerates_a_quarter_period_and_rephases_after_a_gap(times_ms: list[int],
                                                                              due: list[bool]) -> None:
    sched = SetpointSchedule(25.0)
    assert sched.period_us == 40_000
    assert [sched.due(t * 1000) for t in times_ms] == due


def test_schedule_rephase_keeps_the_new_phase() -> None:
    sched = SetpointSchedule(25.0)
    assert [sched.due(t) for t in (0, 40_000, 300_000, 330_000, 335_000, 380_000)] == [
        True, True, True, True, False, True]  # 330 is within 10 ms of 340, 335 then early for 380


class ImuClockedEstimator(PassThroughEstimator):
    """The pass-through, but clocked by IMU samples, as the INS filter will be, with a diagnostic."""

    clock_sample = ImuSample  # type: ignore[assignment]

    def update(self, sample: Sample) -> None:
        super().update(sample)
        if isinstance(sample, ImuSample):
            super().update(FcAttitude(sample.time_us, 0.0, 0.05, 0.0, (0.0, 0.0, 0.0)))

    def diagnostics(self) -> Mapping[str, float]:
        return {"innovation": 0.5}


def test_the_core_takes_its_parts_and_the_estimators_clock() -> None:
    cfg = CompanionConfig()
    c = CompanionCore(ImuClockedEstimator(), HeadingAltitudeHold(cfg.hold), Engagement(), SetpointSchedule(25.0))
    results = []
    for k in range(100):  # 4 s of IMU at 25 Hz, GPS at 5 Hz, heartbeat at 1 Hz; no ATTITUDE at all
        t = k * 40_000
        if k % 25 == 0:
            c.step(status(t))
        if k % 5 == 0:
            c.step(gps(t))
        results.append(c.step(ImuSample(t, (0.0, 0.0, -9.8), (0.0, 0.0, 0.0))))
    assert sum(r.setpoint is not None for r in results) == 100
    assert dict(results[-1].diagnostics) == {"nav.innovation": 0.5}


def test_a_sample_of_a_subclass_is_stepped_as_its_base_type() -> None:
    """The core's dispatch on a sample's type treats a subclass of a sample type as its base (engagement hooks, the
    clock sample, GPS and its track): a dispatch keyed on the exact type would fail this."""
    subclasses: dict[type, type] = {}

    def subclassed(s: Sample) -> Sample:
        base = type(s)
        sub = subclasses.setdefault(base, type(f"Sub{base.__name__}", (base,), {}))
        return sub(*(getattr(s, f.name) for f in dataclasses.fields(s)))  # type: ignore[no-any-return]

    samples = flight(10.0)
    base_out = run(core(), samples)
    sub_out = run(core(), [subclassed(s) for s in samples])
    assert any(isinstance(o, AttitudeSetpoint) for o in base_out)
    assert sub_out == base_out and len(subclasses) >= 3

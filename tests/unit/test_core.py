"""The pure core: engagement rules, the setpoint schedule, guidance directions, determinism."""

from __future__ import annotations

import itertools
import math

import pytest

from companion.config import ControlConfig, HoldConfig
from companion.core import CompanionCore
from companion.types import (
    AttitudeSetpoint,
    Autopilot,
    EngageEvent,
    EngageState,
    FcAttitude,
    FcStatus,
    GpsFix,
    ModeRequest,
    Sample,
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


def run(core: CompanionCore, samples: list[Sample]) -> list[object]:
    return [o for s in samples for o in core.step(s)]


def core(**control: object) -> CompanionCore:
    return CompanionCore(ControlConfig(**control), HoldConfig(heading_deg=90.0, alt_msl_m=110.0, airspeed_mps=12.0))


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
    c.reset()  # a reboot of the flight controller
    assert sum(isinstance(o, ModeRequest) for o in run(c, flight(3.0, mode="CRUISE"))) == 1


def test_guidance_turns_towards_the_heading_and_climbs_to_the_altitude() -> None:
    sps = [o for o in run(core(), flight(3.0, yaw=0.0, alt=100.0)) if isinstance(o, AttitudeSetpoint)]
    last = sps[-1]
    assert last.roll_rad > math.radians(5)  # east is to the right: bank right
    assert last.pitch_rad > 0  # 10 m low: climb
    assert 0 < last.thrust <= 1
    left = [o for o in run(core(), flight(3.0, yaw=math.radians(170), alt=120.0)) if isinstance(o, AttitudeSetpoint)]
    assert left[-1].roll_rad < 0 and left[-1].pitch_rad < 0.05


def test_same_samples_same_setpoints_bit_for_bit() -> None:
    samples = flight(20.0, yaw=0.3, alt=95.0)
    a = run(core(), samples)
    b = run(core(), samples)
    assert a == b


@pytest.mark.parametrize("kind", ["lkf", "ekf", "ukf"])
def test_a_selected_tracker_runs_beside_the_estimate(kind: str) -> None:
    from companion.config import TrackerConfig

    c = CompanionCore(ControlConfig(), HoldConfig(), TrackerConfig(kind=kind))
    lat0 = LAT
    outs = []
    for k in range(50):  # 10 m/s north at 5 Hz
        t = k * 200_000
        fix = GpsFix(t, 3, lat0 + 10.0 * k * 0.2 / 111_000.0, LON, 100.0, 10.0, 0.0, 12, 0.8, 1.2)
        outs += c.step(fix)
    from companion.types import TrackEstimate

    tracks = [o for o in outs if isinstance(o, TrackEstimate)]
    assert len(tracks) == 50 and tracks[-1].kind == kind
    assert tracks[-1].vel_ne_mps[0] == pytest.approx(10.0, abs=0.2)
    assert tracks[-1].pos_ne_m[0] == pytest.approx(98.0 * 1.0, rel=0.02)
    assert not any(isinstance(o, AttitudeSetpoint) for o in outs)

"""Offboard entry over random event sequences, for both profiles (hypothesis): the pilot and the daemon can hand
PX4 control because hold setpoints stream first; nothing steers outside the external mode; no mode request after
the pilot left it; hold setpoints only while armed and healthy; on ArduPlane nothing is sent before GUIDED."""

from __future__ import annotations

import math
from dataclasses import dataclass

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.config import CompanionConfig, ControlConfig, HoldConfig
from companion.engage import PROOF_OF_LIFE_S
from companion.factory import build_core
from companion.types import AirData, Autopilot, EngageState, FcAttitude, FcStatus, GpsFix, Profile, Sample

LAT, LON = 47.39774, 8.54559
PX4_MODES = {"OFFBOARD": 6 << 16, "POSCTL": 3 << 16, "AUTO.LOITER": 4 << 16 | 3 << 24, "STABILIZED": 7 << 16}
AP_MODES = {"GUIDED": 15, "CRUISE": 7, "LOITER": 12, "FBWA": 5}


@dataclass(frozen=True)
class Segment:
    """One stretch of flight: what the flight controller reports, for how long."""

    seconds: float
    external: bool
    other_mode: int  # which non-external mode, an index
    armed: bool
    gps: bool  # GPS fixes arrive (else the estimate goes unhealthy after 2 s)
    heartbeat: bool  # heartbeats arrive (else stale after 3 s)


segments = st.lists(st.builds(Segment, st.floats(0.2, 6.0), st.booleans(), st.integers(0, 2), st.booleans(),
                              st.booleans(), st.booleans()), min_size=1, max_size=8)


def _status(profile: Profile, t: int, seg: Segment) -> FcStatus:
    if profile is Profile.PX4:
        name = "OFFBOARD" if seg.external else ("POSCTL", "AUTO.LOITER", "STABILIZED")[seg.other_mode]
        return FcStatus(t, Autopilot.PX4, name, PX4_MODES[name], seg.armed, seg.external, 4)
    name = "GUIDED" if seg.external else ("CRUISE", "LOITER", "FBWA")[seg.other_mode]
    return FcStatus(t, Autopilot.ARDUPILOT, name, AP_MODES[name], seg.armed, seg.external, 4)


def _fly(profile: Profile, plan: list[Segment], request: bool) -> None:
    config = CompanionConfig(control=ControlConfig(profile=profile, request_guided=request),
                             hold=HoldConfig(heading_rad=1.0, alt_msl_m=500.0, airspeed_mps=15.0))
    core = build_core(config)
    t = 0
    k = 0
    last_status: FcStatus | None = None
    last_gps_t = -10**9
    last_hb_t = -10**9
    was_external = False
    pilot_left = False
    throttle = 0.6
    stream_start: int | None = None
    requests = 0
    for seg in plan:
        end = t + int(seg.seconds * 1e6)
        while t < end:
            samples: list[Sample] = []
            if k % 25 == 0 and seg.heartbeat:
                samples.append(_status(profile, t, seg))
            if k % 5 == 0 and seg.gps:
                samples.append(GpsFix(t, 3, LAT, LON, 500.0, 15.0, 1.0, 12, 0.8, 1.2))
            if k % 3 == 0:
                throttle = 0.4 + 0.3 * math.sin(t / 3e6)
                samples.append(AirData(t, 15.0, True, False, "VFR_HUD", throttle_frac=throttle))
            roll, pitch, yaw = 0.2 * math.sin(t / 2e6), 0.05, 1.0 + 0.1 * math.cos(t / 5e6)
            samples.append(FcAttitude(t, roll, pitch, yaw, (0.0, 0.0, 0.0)))
            for s in samples:
                if isinstance(s, FcStatus):
                    if was_external and not s.external_control:
                        pilot_left = True
                    was_external = s.external_control
                    last_status, last_hb_t = s, t
                if isinstance(s, GpsFix):
                    last_gps_t = t
                r = core.step(s)
                fresh = last_status is not None and t - last_hb_t <= 3_000_000
                armed = fresh and last_status is not None and last_status.armed
                external = fresh and last_status is not None and last_status.external_control
                healthy = t - last_gps_t <= 2_000_000
                if r.mode_request is not None:
                    requests += 1
                    assert not pilot_left, "a mode request after the pilot left the external mode"
                    assert armed and healthy and not external
                    if profile is Profile.PX4:
                        assert stream_start is not None and t - stream_start >= PROOF_OF_LIFE_S * 1e6 - 1
                if r.setpoint is None:
                    if not isinstance(s, FcAttitude) or core.state is not EngageState.HOLDING:
                        stream_start = None if core.state is not EngageState.HOLDING else stream_start
                    continue
                sp = r.setpoint
                assert armed and healthy, "a setpoint while disarmed, stale or unhealthy"
                if profile is Profile.ARDUPLANE:
                    assert external, "ArduPlane: nothing is sent before GUIDED"
                elif not external:
                    # outside OFFBOARD only the hold: the current attitude and throttle, no steering
                    assert core.state is EngageState.HOLDING
                    assert (sp.roll_rad, sp.pitch_rad, sp.yaw_rad) == (roll, pitch, yaw)
                    assert abs(sp.thrust - throttle) < 0.05
                    if stream_start is None:
                        stream_start = t
                else:
                    assert core.state is EngageState.CONTROLLING
            k += 1
            t += 40_000
            if core.state is not EngageState.HOLDING:
                stream_start = None
    assert requests <= 1


@settings(max_examples=60, deadline=None)
@given(segments, st.booleans())
def test_px4_offboard_entry_rules(plan: list[Segment], request: bool) -> None:
    _fly(Profile.PX4, plan, request)


@settings(max_examples=40, deadline=None)
@given(segments, st.booleans())
def test_arduplane_guided_entry_rules(plan: list[Segment], request: bool) -> None:
    _fly(Profile.ARDUPLANE, plan, request)


def test_px4_streams_hold_for_a_second_then_asks_then_steers() -> None:
    """The sequence the PX4 recording shows, from the daemon's side: hold stream, request after >= 1 s, steering
    once OFFBOARD is reported."""
    config = CompanionConfig(control=ControlConfig(profile=Profile.PX4, request_guided=True),
                             hold=HoldConfig(heading_rad=1.0, alt_msl_m=500.0, airspeed_mps=15.0))
    core = build_core(config)
    hold_times, request_t, steer_t = [], None, None
    for k in range(250):
        t = k * 40_000
        mode = "OFFBOARD" if request_t is not None and t >= request_t + 200_000 else "POSCTL"
        samples: list[Sample] = [FcAttitude(t, 0.1, 0.05, 0.5, (0.0, 0.0, 0.0))]
        if k % 25 == 0 or (mode == "OFFBOARD" and steer_t is None):
            samples.insert(0, FcStatus(t, Autopilot.PX4, mode, PX4_MODES[mode], True, mode == "OFFBOARD", 4))
        if k % 5 == 0:
            samples.insert(0, GpsFix(t, 3, LAT, LON, 500.0, 15.0, 1.0, 12, 0.8, 1.2))
            samples.insert(0, AirData(t, 15.0, True, False, "VFR_HUD", throttle_frac=0.55))
        for s in samples:
            r = core.step(s)
            if r.mode_request is not None:
                request_t = t
            if r.setpoint is not None and core.state is EngageState.HOLDING:
                hold_times.append(t)
                assert (r.setpoint.roll_rad, r.setpoint.pitch_rad, r.setpoint.thrust) == (0.1, 0.05, 0.55)
            if r.setpoint is not None and core.state is EngageState.CONTROLLING and steer_t is None:
                steer_t = t
    assert hold_times and request_t is not None and steer_t is not None
    assert request_t - hold_times[0] == 1_000_000  # exactly PROOF_OF_LIFE_S after the first hold setpoint
    rate_hz = (len(hold_times) - 1) / ((hold_times[-1] - hold_times[0]) / 1e6)
    assert rate_hz == pytest.approx(25.0, rel=0.05)  # the setpoint rate, far above PX4's 2 Hz
    assert steer_t >= request_t + 200_000  # steering only once OFFBOARD is reported

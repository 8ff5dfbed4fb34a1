"""Engagement over random event sequences (hypothesis): status, arming, mode, stale inputs, the guidance blocker,
reboots, our fallback requests applied or not. No setpoint in a forbidden state; never a mode request after the pilot
left our mode; at most one request for our mode, ever. Then the named cases: stale inputs, on_stop, the FC taking
over (mode change, ArduPlane's silent fallback), and the core stopping between clock samples."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.config import CompanionConfig, ControlConfig, HoldConfig
from companion.engage import MAX_INPUT_AGE_US, STATUS_MAX_AGE_US, TAKEOVER_S, Engagement
from companion.factory import build_core
from companion.types import (
    AttitudeSetpoint,
    Autopilot,
    EngageEvent,
    EngageState,
    FcAttitude,
    FcStatus,
    GpsFix,
    HeightDatum,
    ModeRequest,
    NavOrigin,
    NavState,
    RequestedMode,
)

ORIGIN = NavOrigin(0.0, 0.0, 0.0, HeightDatum.AMSL)


def nav(t_us: int, healthy: bool = True, roll: float = 0.0) -> NavState:
    return NavState(t_us, 0.0, 0.0, 100.0, (0.0, 0.0, -100.0), (12.0, 0.0, 0.0), roll, 0.0, 0.0, 12.0, 12.0,
                    "test", healthy, ORIGIN)


def status(t_us: int, external: bool, armed: bool = True, mode: str | None = None) -> FcStatus:
    return FcStatus(t_us, Autopilot.ARDUPILOT, mode or ("GUIDED" if external else "FBWA"), 15 if external else 5,
                    armed, external, 4)


# -- the model ---------------------------------------------------------------------------------------------------
Event = tuple[str, Any]
MOSTLY = st.sampled_from([True, True, True, False])
events = st.lists(st.one_of(  # weighted towards engaging, so that the ways out of it are explored
    st.tuples(st.just("status"), st.tuples(MOSTLY, MOSTLY)),  # (external, armed)
    *[st.tuples(st.just("tick"), st.tuples(st.sampled_from(["healthy", "healthy", "unhealthy", "none"]),
                                           st.sampled_from([0, 0, 100_000, 700_000]),  # the estimate's age
                                           st.sampled_from([None, None, "no mission"])))] * 3,
    st.tuples(st.just("gap"), st.sampled_from([40_000, 400_000, 600_000, 3_500_000])),  # other samples only
    st.tuples(st.just("apply_fallback"), st.booleans()),
    st.tuples(st.just("attitude"), st.booleans()),  # on or off our setpoint
    st.tuples(st.just("reboot"), st.none()),
), min_size=4, max_size=80)


@settings(max_examples=600, deadline=None)
@given(seq=events, hold_stream=st.booleans(), request=st.booleans(),
       on_stop=st.sampled_from([None, RequestedMode.LOITER, RequestedMode.RTL]))
def test_no_setpoint_in_a_forbidden_state_and_no_request_after_the_pilot_left(
        seq: list[Event], hold_stream: bool, request: bool, on_stop: RequestedMode | None) -> None:
    e = Engagement(request, hold_stream, on_stop=on_stop)
    e.proof_of_life.throttle, e.proof_of_life.throttle_time_us = 0.5, 10**12  # throttle known throughout
    t = 1_000_000
    fc_status: FcStatus | None = None  # what the FC last said
    clock_us: int | None = None
    pilot_left = False
    fallback_pending = False
    asked_external = 0
    last_sp: AttitudeSetpoint | None = None

    def judge(outs: list[EngageEvent | ModeRequest], n: NavState | None, blocker: str | None, tick: bool) -> None:
        nonlocal asked_external, fallback_pending, last_sp
        for o in outs:
            if isinstance(o, ModeRequest):
                assert not pilot_left, "a mode request after the pilot left our mode"
                if o.mode is RequestedMode.EXTERNAL:
                    asked_external += 1
                    assert asked_external == 1
                else:
                    assert o.mode is on_stop and fc_status is not None and fc_status.external_control
                    fallback_pending = True
        state = e.state
        fresh_status = fc_status is not None and t - fc_status.time_us <= STATUS_MAX_AGE_US
        fresh_clock = clock_us is not None and t - clock_us <= MAX_INPUT_AGE_US
        if not tick:  # between clock samples nothing is sent; the state must not stay sending on stale inputs
            assert fresh_clock or state not in (EngageState.CONTROLLING, EngageState.HOLDING)
            return
        if state is EngageState.CONTROLLING:  # guidance setpoints leave
            assert fresh_status and fc_status is not None and fc_status.armed and fc_status.external_control
            assert n is not None and n.healthy and t - n.time_us <= MAX_INPUT_AGE_US and blocker is None
            assert fresh_clock and not e.took_over
        elif state is EngageState.HOLDING:  # hold setpoints leave (PX4's proof of life)
            assert hold_stream and fresh_status and fc_status is not None and fc_status.armed
            assert not fc_status.external_control and n is not None and n.healthy and fresh_clock
        last_sp = AttitudeSetpoint(t, 0.3, 0.0, 0.0, 0.5) if state is EngageState.CONTROLLING else None
        e.on_setpoint(last_sp)

    for kind, arg in seq:
        if kind == "status":
            external, armed = arg
            if fc_status is not None and fc_status.external_control and not external:
                if fallback_pending:
                    fallback_pending = False
                else:
                    pilot_left = True
            fc_status = status(t, external, armed)
            e.on_status(fc_status)
        elif kind == "apply_fallback" and fallback_pending and arg and fc_status is not None:
            fallback_pending = False
            fc_status = status(t, False, fc_status.armed, "LOITER")
            e.on_status(fc_status)
        elif kind == "tick":
            health, age, blocker = arg
            t += 40_000
            clock_us = t
            n = None if health == "none" else nav(t - age, health == "healthy")
            judge(e.evaluate(t, n, blocker), n, blocker, True)
        elif kind == "gap":
            t += arg
            judge(e.check(t), None, None, False)
        elif kind == "attitude" and last_sp is not None:
            e.on_attitude(FcAttitude(t, last_sp.roll_rad if arg else -0.3, 0.0, 0.0, (0.0, 0.0, 0.0)))
        elif kind == "reboot":
            e.reset()  # the core does on FcReboot: forgets all but the pilot's having left
            fc_status, clock_us, fallback_pending = None, None, False
    assert e.pilot_left == pilot_left


# -- the named cases ---------------------------------------------------------------------------------------------
def engaged(on_stop: RequestedMode | None = None) -> tuple[Engagement, int]:
    e = Engagement(on_stop=on_stop)
    e.on_status(status(0, True))
    for t in range(40_000, 1_000_001, 40_000):
        e.evaluate(t, nav(t))
        e.on_setpoint(AttitudeSetpoint(t, 0.2, 0.05, 0.0, 0.5))
    assert e.state is EngageState.CONTROLLING
    return e, 1_000_000


def test_a_stale_estimate_stops_setpoints_and_on_stop_asks_loiter_once() -> None:
    e, t = engaged(RequestedMode.LOITER)
    outs = e.evaluate(t + 40_000, nav(t + 40_000 - 600_000))
    assert [type(o) for o in outs] == [ModeRequest, EngageEvent]
    req, ev = outs
    assert isinstance(req, ModeRequest) and req.mode is RequestedMode.LOITER
    assert isinstance(ev, EngageEvent) and ev.state is EngageState.WAITING
    assert ev.reason == "inputs stale: the estimate is 0.60 s old"
    assert e.evaluate(t + 80_000, nav(t + 80_000)) [0].state is EngageState.CONTROLLING  # type: ignore[union-attr]
    outs = e.evaluate(t + 120_000, nav(t, healthy=False))
    assert [type(o) for o in outs] == [EngageEvent]  # asked once per entry into our mode
    e.on_status(status(t + 150_000, False, mode="LOITER"))  # our request took effect: not the pilot's doing
    assert not e.pilot_left


def test_clock_samples_stopping_are_noticed_between_them() -> None:
    e, t = engaged()
    assert e.check(t + MAX_INPUT_AGE_US) == []
    outs = e.check(t + MAX_INPUT_AGE_US + 40_000)
    assert len(outs) == 1 and isinstance(outs[0], EngageEvent) and outs[0].state is EngageState.WAITING
    assert outs[0].reason == "inputs stale: the estimate's clock sample is 0.54 s old"


def test_the_pilot_leaving_is_reported_as_a_takeover_and_never_fought() -> None:
    e, t = engaged(RequestedMode.RTL)
    e.on_status(status(t + 10_000, False, mode="FBWA"))
    outs = e.evaluate(t + 40_000, nav(t + 40_000))
    assert outs == [EngageEvent(t + 40_000, EngageState.STANDBY, "the flight controller took over: now in FBWA")]
    assert e.pilot_left
    e.on_status(status(t + 50_000, True))  # the pilot gives it back: we fly, but never ask for any mode again
    e.evaluate(t + 80_000, nav(t + 80_000))
    assert e.state is EngageState.CONTROLLING
    outs = e.evaluate(t + 120_000, nav(t, healthy=False))
    assert not any(isinstance(o, ModeRequest) for o in outs)


def test_arduplane_silent_fallback_is_noticed_from_attitude_no_longer_tracking() -> None:
    e, t = engaged(RequestedMode.LOITER)
    sp = AttitudeSetpoint(t, 0.2, 0.05, 0.0, 0.5)
    for k in range(30):  # 1.2 s following us
        e.on_setpoint(dataclasses.replace(sp, time_us=t + k * 40_000))
        e.on_attitude(FcAttitude(t + k * 40_000, 0.19, 0.05, 0.0, (0.0, 0.0, 0.0)))
    t += 30 * 40_000
    off_since = t
    while t - off_since < round(TAKEOVER_S * 1e6):  # then flying its own loiter, 25 deg the other way
        e.on_status(status(t, True))  # still GUIDED, as ArduPlane stays
        e.on_setpoint(dataclasses.replace(sp, time_us=t))
        e.on_attitude(FcAttitude(t, math.radians(-25.0), 0.0, 0.0, (0.0, 0.0, 0.0)))
        assert not e.took_over
        e.evaluate(t, nav(t))
        t += 40_000
    e.on_attitude(FcAttitude(t, math.radians(-25.0), 0.0, 0.0, (0.0, 0.0, 0.0)))
    assert e.took_over
    outs = e.evaluate(t, nav(t))
    assert outs == [EngageEvent(t, EngageState.WAITING, "the flight controller stopped following our setpoints "
                                                        "(attitude off them for 3.0 s)")]  # no LOITER: it flies
    e.on_status(status(t + 10_000, False, mode="LOITER"))
    e.on_status(status(t + 20_000, True))  # back into GUIDED: a fresh start
    assert not e.took_over and e.evaluate(t + 40_000, nav(t + 40_000))[0].state is EngageState.CONTROLLING  # type: ignore[union-attr]


def test_a_flight_controller_that_never_followed_is_not_declared_taken_over() -> None:
    e, t = engaged()
    for k in range(200):
        e.on_attitude(FcAttitude(t + k * 40_000, -0.5, 0.0, 0.0, (0.0, 0.0, 0.0)))
    assert not e.took_over


def test_the_core_stops_sending_when_attitude_stops_and_resumes_when_it_comes_back() -> None:
    core = build_core(CompanionConfig(control=ControlConfig(on_stop="loiter"),
                                      hold=HoldConfig(alt_msl_m=100.0, airspeed_mps=12.0)))
    results = []
    for k in range(200):  # 8 s; attitude missing from 4.0 to 5.0 s, heartbeat and GPS go on
        t = k * 40_000
        if k % 25 == 0:
            results.append(core.step(status(t, True)))
        if k % 5 == 0:
            results.append(core.step(GpsFix(t, 3, 0.0, 0.0, 100.0, 12.0, 0.0, 12, 0.8, 1.2)))
        if not 100 <= k < 125:
            results.append(core.step(FcAttitude(t, 0.0, 0.05, 0.0, (0.0, 0.0, 0.0))))
    sent = [r.time_us for r in results if r.setpoint is not None]
    assert sent and all(not 3_960_000 < ts < 5_000_000 for ts in sent)
    stops = [ev for r in results for ev in r.events if ev.state is EngageState.WAITING]
    assert len(stops) == 1 and stops[0].time_us == 4_600_000  # the first GPS fix 0.64 s after the last attitude
    requests = [r.mode_request for r in results if r.mode_request is not None]
    assert [q.mode for q in requests] == [RequestedMode.LOITER]
    assert len([ts for ts in sent if ts >= 5_000_000]) == pytest.approx(75, abs=2)  # 25 Hz again


core_events = st.lists(st.one_of(
    st.tuples(st.just("status"), st.tuples(MOSTLY, MOSTLY)),
    st.tuples(st.just("gps"), st.none()),
    *[st.tuples(st.just("attitude"), st.none())] * 4,
    st.tuples(st.just("silence"), st.sampled_from([100_000, 600_000, 2_500_000])),  # nothing at all, the clock moves
    st.tuples(st.just("reboot"), st.none()),
), min_size=4, max_size=120)


@settings(max_examples=150, deadline=None)
@given(seq=core_events, profile=st.sampled_from(["arduplane", "px4"]),
       on_stop=st.sampled_from(["none", "loiter", "rtl"]))
def test_the_core_never_sends_a_setpoint_in_a_forbidden_state(seq: list[Event], profile: str, on_stop: str) -> None:
    from companion.types import FcReboot, Profile

    px4 = profile == "px4"
    core = build_core(CompanionConfig(control=ControlConfig(profile=Profile(profile), on_stop=on_stop,
                                                            request_guided=True)))
    t = 1_000_000
    last_status: FcStatus | None = None
    last_gps = last_att = -(10**9)
    pilot_left = was_external = False
    fallback_asked = False
    for kind, arg in seq:
        t += 40_000
        if kind == "status":
            external, armed = arg
            if was_external and not external:
                pilot_left = pilot_left or not fallback_asked
                fallback_asked = False
            was_external = external
            last_status = FcStatus(t, Autopilot.PX4 if px4 else Autopilot.ARDUPILOT, "X", 0, armed, external, 4)
            r = core.step(last_status)
        elif kind == "gps":
            last_gps = t
            r = core.step(GpsFix(t, 3, 0.0, 0.0, 100.0, 12.0, 0.0, 12, 0.8, 1.2))
        elif kind == "attitude":
            last_att = t
            r = core.step(FcAttitude(t, 0.0, 0.05, 0.0, (0.0, 0.0, 0.0)))
        elif kind == "silence":
            t += arg
            continue
        else:
            r = core.step(FcReboot(t, t + 10_000_000))
            last_status, last_gps, last_att = None, -(10**9), -(10**9)
            # a rebooted flight controller comes back in its boot mode: that is not the pilot leaving ours, and
            # the core starts afresh (companion/mavlink/decode.py, Decoder.lock_fc)
            pilot_left = was_external = fallback_asked = False
            continue
        if r.mode_request is not None:
            assert not pilot_left, "a mode request after the pilot left"
            if r.mode_request.mode is not RequestedMode.EXTERNAL:
                fallback_asked = True
        if r.setpoint is None:
            continue
        assert last_status is not None and last_status.armed and t - last_status.time_us <= STATUS_MAX_AGE_US
        assert t - last_att <= MAX_INPUT_AGE_US and t - last_gps <= 2_000_000  # attitude and GPS fresh
        if not last_status.external_control:
            assert px4 and core.state is EngageState.HOLDING

"""A profile as a scenario's [autopilot] section configures it (failsafe timings, loiter radius, stream rates)."""

from __future__ import annotations

import dataclasses

from sitl.fc.profile import FcProfile
from sitl.scenario import AutopilotSection

LOSS_ACTIONS = {"hold": ("AUTO.LOITER",), "return": ("AUTO.RTL",)}


def configured_profile(p: FcProfile, a: AutopilotSection) -> FcProfile:
    if a.guided_timeout_s is not None:
        p = dataclasses.replace(p, guided_timeout_s=a.guided_timeout_s)
    if p.setpoint_loss_mode is not None:  # PX4: COM_OBL_RC_ACT
        mode = next((m for m in LOSS_ACTIONS[a.offboard_loss_action] if m in p.modes), p.setpoint_loss_mode)
        p = dataclasses.replace(p, setpoint_loss_mode=mode)
    if a.loiter_radius_m is not None:
        nav = dataclasses.replace(p.nav, loiter_radius_m=max(abs(a.loiter_radius_m), 1.0),
                                  loiter_clockwise=a.loiter_radius_m >= 0)
        p = dataclasses.replace(p, nav=nav)
    if a.stream_rate_hz is not None:
        rate = min(a.stream_rate_hz, p.max_stream_hz())
        rates = {k: (v if k == "HEARTBEAT" else rate) for k, v in p.default_intervals_hz.items()}
        p = dataclasses.replace(p, default_intervals_hz=rates)
    return p

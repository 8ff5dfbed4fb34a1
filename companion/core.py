"""The functional core: samples in, setpoints and events out. No clock, no sockets, no files.

The daemon, the log replayer and the SITL's in-process mode all drive this same object, so a replay of recorded
samples reproduces the daemon's outputs bit for bit. Setpoints are scheduled on the flight controller's clock:
each FcAttitude sample at or past the next due time (with a quarter-period of tolerance for jitter) triggers one.
"""

from __future__ import annotations

import math

from companion.config import ControlConfig, HoldConfig, TrackerConfig
from companion.engage import Engagement
from companion.guidance.hold import HeadingAltitudeHold, HoldGains
from companion.nav.gps_tracker import GpsTracker
from companion.nav.passthrough import PassThroughEstimator
from companion.types import (
    AttitudeSetpoint,
    CoreOutput,
    EngageState,
    FcAttitude,
    FcStatus,
    GpsFix,
    HoldTarget,
    NavState,
    Sample,
)


def hold_gains(cfg: HoldConfig) -> HoldGains:
    return HoldGains(
        heading_tau_s=cfg.heading_tau_s,
        max_bank_rad=math.radians(cfg.max_bank_deg),
        alt_tau_s=cfg.alt_tau_s,
        max_climb_mps=cfg.max_climb_mps,
        pitch_min_rad=math.radians(cfg.pitch_min_deg),
        pitch_max_rad=math.radians(cfg.pitch_max_deg),
        pitch_per_climb=math.radians(cfg.pitch_per_climb_deg),
        pitch_integral_per_m=math.radians(cfg.pitch_integral_deg_per_m),
        thrust_trim=cfg.thrust_trim,
        thrust_per_mps=cfg.thrust_per_mps,
        thrust_per_climb=cfg.thrust_per_climb,
        thrust_integral_per_ms=cfg.thrust_integral_per_ms,
    )


class CompanionCore:
    def __init__(self, control: ControlConfig, hold: HoldConfig, tracker: TrackerConfig | None = None) -> None:
        self.nav = PassThroughEstimator(control.max_gps_age_s, control.max_input_age_s)
        tc = tracker or TrackerConfig()
        self.tracker = (
            None if tc.kind == "none"
            else GpsTracker(tc.kind, tc.accel_sigma_mps2, tc.pos_sigma_m, tc.vel_sigma_mps)  # type: ignore[arg-type]
        )
        self.guidance = HeadingAltitudeHold(hold_gains(hold))
        self.engage = Engagement(control.request_guided)
        self.target = HoldTarget(math.radians(hold.heading_deg), hold.alt_msl_m, hold.airspeed_mps)
        self._period_us = round(1e6 / control.setpoint_rate_hz)
        self.nav_state: NavState | None = None
        self.last_setpoint: AttitudeSetpoint | None = None
        self.reset()

    def reset(self) -> None:
        """Forget everything learnt from the flight controller (after it reboots)."""
        self.nav.reset()
        if self.tracker is not None:
            self.tracker.reset()
        self.guidance.reset()
        self.engage.reset()
        self._next_due_us: int | None = None
        self.nav_state = None
        self.last_setpoint = None

    @property
    def state(self) -> EngageState:
        return self.engage.state

    def step(self, sample: Sample) -> list[CoreOutput]:
        self.nav.update(sample)
        if isinstance(sample, GpsFix):
            return self._track(sample)
        if isinstance(sample, FcStatus):
            self.engage.on_status(sample)
            return []
        if not isinstance(sample, FcAttitude):
            return []
        t = sample.time_us
        if self._next_due_us is not None and t < self._next_due_us - self._period_us // 4:
            return []
        if self._next_due_us is None or t - self._next_due_us > self._period_us:
            self._next_due_us = t + self._period_us
        else:
            self._next_due_us += self._period_us
        self.nav_state = self.nav.estimate(t)
        outputs: list[CoreOutput] = list(self.engage.evaluate(t, self.nav_state))
        if self.engage.state is EngageState.CONTROLLING and self.nav_state is not None:
            if self.last_setpoint is None:
                self.guidance.reset()  # start the integrators from rest on every engagement
            sp = self.guidance.update(self.nav_state, self.target)
            self.last_setpoint = sp
            outputs.append(sp)
        else:
            self.last_setpoint = None
        return outputs

    def _track(self, fix: GpsFix) -> list[CoreOutput]:
        origin = self.nav.origin
        if self.tracker is None or origin is None or fix.instance != 0:
            return []
        estimate = self.tracker.update(fix, origin)
        return [estimate] if estimate is not None else []

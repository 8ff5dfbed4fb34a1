"""``build_core(config)``: the one place that picks the core's parts from the configuration.

Used by the daemon (:class:`companion.service.CompanionService`), and meant for the log replayer and the SITL's
in-process driver, so all of them fly the same core. Pure, like the core.
"""

from __future__ import annotations

from companion.config import CompanionConfig
from companion.core import CompanionCore
from companion.engage import Engagement
from companion.guidance import Guidance
from companion.guidance.follow import MissionGuidance
from companion.guidance.hold import HeadingAltitudeHold
from companion.nav import Estimator
from companion.nav.gps_tracker import GpsTracker
from companion.nav.ins_ekf import InsEkf
from companion.nav.passthrough import PassThroughEstimator
from companion.schedule import SetpointSchedule
from companion.types import Profile, RequestedMode, TrackerKind


def build_core(config: CompanionConfig) -> CompanionCore:
    control, tracker = config.control, config.tracker
    estimator: Estimator = PassThroughEstimator(
        max_gps_age_s=control.max_gps_age_s,
        max_attitude_age_s=control.max_attitude_age_s,
        max_airspeed_age_s=control.max_airspeed_age_s,
    )
    if config.nav.estimator == "ins_ekf":
        estimator = InsEkf(config.nav, max_airspeed_age_s=control.max_airspeed_age_s)
    guidance: Guidance = HeadingAltitudeHold(config.hold)
    if config.guidance.law == "mission":
        guidance = MissionGuidance(config.guidance, config.npfg, config.tecs)
    return CompanionCore(
        estimator=estimator,
        guidance=guidance,
        engagement=Engagement(control.request_guided,
                              hold_stream=control.profile is Profile.PX4 and control.offboard_hold,
                              max_input_age_us=round(control.engage_max_input_age_s * 1e6),
                              on_stop=None if control.on_stop == "none" else RequestedMode(control.on_stop)),
        schedule=SetpointSchedule(control.setpoint_rate_hz),
        tracker=None if tracker.kind is TrackerKind.NONE else GpsTracker(
            tracker.kind, tracker.accel_sigma_mps2, tracker.pos_sigma_m, tracker.vel_sigma_mps),
    )

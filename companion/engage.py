"""When setpoints may leave the daemon, and what is said when they may not.

Setpoints are sent only while all of these hold: the flight controller is armed, in its external-control mode
(ArduPlane GUIDED, PX4 OFFBOARD), its heartbeat is fresh, the navigation estimate is healthy, the inputs are fresh
(the estimate and its clock sample no older than ``[control] engage_max_input_age_s``, 0.5 s; GPS and air data
count as the estimator uses them, in its health), and guidance is ready (``guidance_blocker``: a valid mission).
Otherwise nothing is sent and the flight controller keeps (or takes back) control: ArduPlane falls back to its own
loiter 3 s after our last setpoint, PX4 to its offboard-loss action. Stale clock samples are noticed between them
too (:meth:`Engagement.check`, on every other sample), so the state says so as soon as they stop.

On stopping for a reason of our own while still in our mode (CONTROLLING -> WAITING), ``[control] on_stop`` can
also ask for LOITER or RTL, once per entry into our mode, never after the pilot has left our mode; the exit from our
mode that follows is ours, not the pilot's.

The flight controller taking over is noticed and said (the event's reason; the service logs it and sends a
STATUSTEXT): a mode change out of ours ("the flight controller took over: now in RTL"), or ArduPlane's silent
fallback, where it stays in GUIDED but flies its own loiter: its ATTITUDE, having followed our setpoints (roll within
``TAKEOVER_ROLL_RAD`` and pitch within ``TAKEOVER_PITCH_RAD`` for ``TRACKED_US``), stays off our newest setpoint by
more than that for ``TAKEOVER_S`` (3 s). Then we stop (WAITING) until the flight controller re-enters our mode.

Optionally the daemon asks once for the external-control mode when it is ready. It never asks again after the
pilot has left that mode: a pilot's mode change is final for the life of the daemon. :meth:`Engagement.reset` (on a
flight-controller reboot, believed or forged) forgets everything else but not that; only a restart of the daemon
does.

Proof of life (PX4, :class:`ProofOfLife`): PX4 accepts OFFBOARD only while setpoints already stream (> 2 Hz for
1 s). With ``hold_stream`` (the PX4 profile and ``[control] offboard_hold``), when the flight controller is armed,
its heartbeat fresh and the estimate healthy, but it is not in OFFBOARD, the state is ``HOLDING``: the core streams
a "hold what you have" setpoint (the current attitude and the throttle the flight controller reports) at the
setpoint rate, so the pilot or the daemon can switch to OFFBOARD and nothing moves when it does. The daemon's own
request (``request_guided``) goes out only after ``PROOF_OF_LIFE_S`` of streaming. Steering starts only once
OFFBOARD is reported. Streaming stops when disarmed, unhealthy, or the heartbeat is stale. After the pilot leaves
OFFBOARD the hold streaming continues under the same conditions (so the pilot can hand control back), and no mode
request is ever sent again: a setpoint stream cannot change PX4's mode by itself, so the daemon cannot re-enter
OFFBOARD on its own. On ArduPlane (no ``hold_stream``) nothing is sent before GUIDED.
"""

from __future__ import annotations

import math

from companion.geo import wrap_pi
from companion.types import (
    AirData,
    AttitudeSetpoint,
    EngageEvent,
    EngageState,
    FcAttitude,
    FcStatus,
    ModeRequest,
    NavState,
    RequestedMode,
)

STATUS_MAX_AGE_US = 3_000_000
MAX_INPUT_AGE_US = 500_000  # [control] engage_max_input_age_s
# The FC has taken over (ArduPlane's silent fallback: still GUIDED, but flying its own loiter after a gap in our
# setpoints) when its attitude (ATTITUDE), having followed our setpoints (within these for TRACKED_US), stays off our
# newest setpoint by more than these for TAKEOVER_S; a setpoint older than TRACK_MAX_LAG_US is not compared.
TAKEOVER_ROLL_RAD = math.radians(20.0)
TAKEOVER_PITCH_RAD = math.radians(12.0)
TAKEOVER_S = 3.0
TRACK_MAX_LAG_US = 500_000
TRACKED_US = 1_000_000
PROOF_OF_LIFE_S = 1.0  # hold setpoints streamed this long before the daemon asks for OFFBOARD (PX4 needs 1 s)
HOLD_THROTTLE_MAX_AGE_US = 2_000_000  # the reported throttle must be this fresh to hold it
# read for every sample: an enum member read from its class costs ~0.2 us in Python 3.11 (EnumType has a
# __getattr__), a module global a tenth of that
_CONTROLLING = EngageState.CONTROLLING
_SENDING = (EngageState.CONTROLLING, EngageState.HOLDING)


class ProofOfLife:
    """PX4's offboard entry: when to stream hold setpoints, what they are, and when the stream is long enough."""

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self.since_us: int | None = None  # start of the current uninterrupted hold stream
        self.throttle: float | None = None
        self.throttle_time_us = 0

    def on_air_data(self, sample: AirData) -> None:
        if sample.throttle_frac is not None:
            self.throttle = sample.throttle_frac
            self.throttle_time_us = sample.time_us

    def _throttle_fresh(self, time_us: int) -> bool:
        return self.throttle is not None and time_us - self.throttle_time_us <= HOLD_THROTTLE_MAX_AGE_US

    def evaluate(self, time_us: int, status: FcStatus, nav: NavState | None) -> tuple[EngageState, str, bool]:
        """Armed, fresh, not in OFFBOARD: (state, reason, long enough to ask for OFFBOARD)."""
        if nav is None or not nav.healthy:
            self.stop()
            return EngageState.STANDBY, f"flight controller in {status.mode}; estimate not healthy", False
        if not self._throttle_fresh(time_us):
            self.stop()
            return EngageState.STANDBY, f"flight controller in {status.mode}; its throttle is unknown", False
        if self.since_us is None:
            self.since_us = time_us
        streamed_s = (time_us - self.since_us) / 1e6
        reason = f"flight controller in {status.mode}: streaming hold setpoints (proof of life)"
        return EngageState.HOLDING, reason, streamed_s >= PROOF_OF_LIFE_S

    def stop(self) -> None:
        self.since_us = None

    def setpoint(self, time_us: int, nav: NavState) -> AttitudeSetpoint:
        """Hold what you have: the current attitude and throttle."""
        return AttitudeSetpoint(time_us, nav.roll_rad, nav.pitch_rad, nav.yaw_rad, self.throttle or 0.0)


class Engagement:
    def __init__(self, request_external_mode: bool = False, hold_stream: bool = False, *,
                 max_input_age_us: int = MAX_INPUT_AGE_US, on_stop: RequestedMode | None = None,
                 takeover_s: float = TAKEOVER_S) -> None:
        self._request_external_mode = request_external_mode
        self._pilot_left = False  # survives reset(): a reboot (or a forged one) never gives control back to us
        self._hold_stream = hold_stream
        self._max_input_age_us = max_input_age_us
        self._on_stop = on_stop
        self._takeover_us = round(takeover_s * 1e6)
        self.proof_of_life = ProofOfLife()
        self.reset()

    def reset(self) -> None:
        """Start over after a flight-controller reboot; keeps the pilot's having left our mode."""
        self.state = EngageState.STANDBY
        self._announced = False  # the first evaluation always says why we are (not) controlling
        self.status: FcStatus | None = None
        self._asked = False
        self._was_external = False
        self._we_left = False  # we asked for a fallback mode: the next exit from our mode is ours, not the pilot's
        self._stop_asked = False  # the fallback is asked at most once per entry into our mode
        self._clock_us: int | None = None  # the newest clock sample the estimate was made from
        self._last_setpoint: AttitudeSetpoint | None = None
        self._off_track_since_us: int | None = None
        self._on_track_since_us: int | None = None
        self._tracked = False  # the FC has followed our setpoints for TRACKED_US in this engagement
        self.took_over = False  # the FC stopped following our setpoints in our mode (ArduPlane's silent fallback)
        self.proof_of_life.reset()

    @property
    def pilot_left(self) -> bool:
        """The pilot has taken the flight controller out of its external-control mode (final)."""
        return self._pilot_left

    def on_status(self, status: FcStatus) -> None:
        if self._was_external and not status.external_control:
            if self._we_left:
                self._we_left = False  # our own fallback request took effect
            else:
                self._pilot_left = True
        if status.external_control and not self._was_external:
            self._stop_asked = False
            self.took_over = self._tracked = False
            self._off_track_since_us = self._on_track_since_us = None
        self._was_external = status.external_control
        self.status = status

    def on_setpoint(self, setpoint: AttitudeSetpoint | None) -> None:
        """The setpoint the core sent (None: none), for the tracking check."""
        self._last_setpoint = setpoint

    def on_attitude(self, att: FcAttitude) -> None:
        """The FC's attitude: while we steer, does it follow our setpoints? (See :data:`TAKEOVER_ROLL_RAD`.)"""
        sp = self._last_setpoint
        if self.state is not _CONTROLLING or sp is None or att.time_us - sp.time_us > TRACK_MAX_LAG_US:
            self._off_track_since_us = None
            return
        off = (abs(wrap_pi(att.roll_rad - sp.roll_rad)) > TAKEOVER_ROLL_RAD
               or abs(att.pitch_rad - sp.pitch_rad) > TAKEOVER_PITCH_RAD)
        if not off:
            self._off_track_since_us = None
            if self._on_track_since_us is None:
                self._on_track_since_us = att.time_us
            elif att.time_us - self._on_track_since_us >= TRACKED_US:
                self._tracked = True
            return
        self._on_track_since_us = None
        if not self._tracked:
            return  # it has never followed us: nothing to lose (a flight controller that ignores attitude targets)
        if self._off_track_since_us is None:
            self._off_track_since_us = att.time_us
        elif att.time_us - self._off_track_since_us >= self._takeover_us:
            self.took_over = True

    def stale(self, time_us: int) -> str | None:
        """Why the inputs are too old at ``time_us`` (the newest FC time), or None."""
        if self._clock_us is not None and time_us - self._clock_us > self._max_input_age_us:
            return f"inputs stale: the estimate's clock sample is {(time_us - self._clock_us) / 1e6:.2f} s old"
        return None

    def check(self, time_us: int) -> list[EngageEvent | ModeRequest]:
        """Between clock samples (any other sample's time): stop at once if the clock samples have stopped."""
        if self.state in _SENDING and self.stale(time_us) is not None:
            return self.evaluate(time_us, None, None, clock_sample=False)
        return []

    def evaluate(self, time_us: int, nav: NavState | None,
                 guidance_blocker: str | None = None, *, clock_sample: bool = True) -> list[EngageEvent | ModeRequest]:
        """The new state for this instant; events on change, at most one request for our mode ever, and at most one
        fallback request (``on_stop``) per entry into our mode.

        ``time_us`` is the clock sample's (``clock_sample``) or the newest sample's (from :meth:`check`).
        ``guidance_blocker``: why the guidance law cannot steer (:meth:`companion.guidance.Guidance.not_ready`);
        while set, the state is WAITING in the external-control mode, as for an unhealthy estimate."""
        if clock_sample:
            self._clock_us = time_us
        status = self.status
        out: list[EngageEvent | ModeRequest] = []
        stale = self.stale(time_us)
        if stale is None and nav is not None and time_us - nav.time_us > self._max_input_age_us:
            stale = f"inputs stale: the estimate is {(time_us - nav.time_us) / 1e6:.2f} s old"
        if status is None or time_us - status.time_us > STATUS_MAX_AGE_US:
            state, reason = EngageState.STANDBY, "no recent heartbeat from the flight controller"
        elif not status.armed:
            state, reason = EngageState.STANDBY, "disarmed"
        elif not status.external_control:
            state, reason = EngageState.STANDBY, f"flight controller in {status.mode}"
            if self.state is EngageState.CONTROLLING:
                reason = f"the flight controller took over: now in {status.mode}"
            ready = nav is not None and nav.healthy and stale is None
            if self._hold_stream:
                if stale is not None:
                    self.proof_of_life.stop()
                    state, reason, ready = EngageState.STANDBY, f"flight controller in {status.mode}; {stale}", False
                else:
                    state, reason, ready = self.proof_of_life.evaluate(time_us, status, nav)
            if self._request_external_mode and ready and not self._asked and not self._pilot_left:
                self._asked = True
                why = "1 s of hold setpoints streamed" if self._hold_stream else "estimate healthy and armed"
                out.append(ModeRequest(time_us, why))
        elif self.took_over:
            state, reason = EngageState.WAITING, ("the flight controller stopped following our setpoints "
                                                  f"(attitude off them for {self._takeover_us / 1e6:.1f} s)")
        elif stale is not None:
            state, reason = EngageState.WAITING, stale
        elif nav is None or not nav.healthy:
            state, reason = EngageState.WAITING, "navigation estimate not healthy"
        elif guidance_blocker is not None:
            state, reason = EngageState.WAITING, guidance_blocker
        else:
            state, reason = EngageState.CONTROLLING, f"{status.mode}, armed, estimate healthy"
        if state is not EngageState.HOLDING:
            self.proof_of_life.stop()
        if (state is EngageState.WAITING and self.state is EngageState.CONTROLLING and self._on_stop is not None
                and not self._stop_asked and not self._pilot_left and not self.took_over):
            self._stop_asked = self._we_left = True
            out.append(ModeRequest(time_us, f"stopped: {reason}", self._on_stop))
        if state is not self.state or not self._announced:
            self._announced = True
            self.state = state
            out.append(EngageEvent(time_us, state, reason))
        return out

    def on_air_data(self, sample: AirData) -> None:
        self.proof_of_life.on_air_data(sample)

    def hold_setpoint(self, time_us: int, nav: NavState) -> AttitudeSetpoint:
        return self.proof_of_life.setpoint(time_us, nav)

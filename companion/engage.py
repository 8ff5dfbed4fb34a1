"""When setpoints may leave the daemon, and what is said when they may not.

Setpoints are sent only while all of these hold: the flight controller is armed, in its external-control mode
(ArduPlane GUIDED, PX4 OFFBOARD), its heartbeat is fresh, and the navigation estimate is healthy. Otherwise
nothing is sent and the flight controller keeps (or takes back) control: ArduPlane falls back to its own loiter
3 s after our last setpoint, PX4 to its offboard-loss action.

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

from companion.types import AirData, AttitudeSetpoint, EngageEvent, EngageState, FcStatus, ModeRequest, NavState

STATUS_MAX_AGE_US = 3_000_000
PROOF_OF_LIFE_S = 1.0  # hold setpoints streamed this long before the daemon asks for OFFBOARD (PX4 needs 1 s)
HOLD_THROTTLE_MAX_AGE_US = 2_000_000  # the reported throttle must be this fresh to hold it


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
    def __init__(self, request_external_mode: bool = False, hold_stream: bool = False) -> None:
        self._request_external_mode = request_external_mode
        self._pilot_left = False  # survives reset(): a reboot (or a forged one) never gives control back to us
        self._hold_stream = hold_stream
        self.proof_of_life = ProofOfLife()
        self.reset()

    def reset(self) -> None:
        """Start over after a flight-controller reboot; keeps the pilot's having left our mode."""
        self.state = EngageState.STANDBY
        self._announced = False  # the first evaluation always says why we are (not) controlling
        self.status: FcStatus | None = None
        self._asked = False
        self._was_external = False
        self.proof_of_life.reset()

    @property
    def pilot_left(self) -> bool:
        """The pilot has taken the flight controller out of its external-control mode (final)."""
        return self._pilot_left

    def on_status(self, status: FcStatus) -> None:
        if self._was_external and not status.external_control:
            self._pilot_left = True
        self._was_external = status.external_control
        self.status = status

    def evaluate(self, time_us: int, nav: NavState | None,
                 guidance_blocker: str | None = None) -> list[EngageEvent | ModeRequest]:
        """The new state for this instant; events on change, and at most one mode request ever.

        ``guidance_blocker``: why the guidance law cannot steer (:meth:`companion.guidance.Guidance.not_ready`);
        while set, the state is WAITING in the external-control mode, as for an unhealthy estimate."""
        status = self.status
        out: list[EngageEvent | ModeRequest] = []
        if status is None or time_us - status.time_us > STATUS_MAX_AGE_US:
            state, reason = EngageState.STANDBY, "no recent heartbeat from the flight controller"
        elif not status.armed:
            state, reason = EngageState.STANDBY, "disarmed"
        elif not status.external_control:
            state, reason = EngageState.STANDBY, f"flight controller in {status.mode}"
            ready = nav is not None and nav.healthy
            if self._hold_stream:
                state, reason, ready = self.proof_of_life.evaluate(time_us, status, nav)
            if self._request_external_mode and ready and not self._asked and not self._pilot_left:
                self._asked = True
                why = "1 s of hold setpoints streamed" if self._hold_stream else "estimate healthy and armed"
                out.append(ModeRequest(time_us, why))
        elif nav is None or not nav.healthy:
            state, reason = EngageState.WAITING, "navigation estimate not healthy"
        elif guidance_blocker is not None:
            state, reason = EngageState.WAITING, guidance_blocker
        else:
            state, reason = EngageState.CONTROLLING, f"{status.mode}, armed, estimate healthy"
        if state is not EngageState.HOLDING:
            self.proof_of_life.stop()
        if state is not self.state or not self._announced:
            self._announced = True
            self.state = state
            out.append(EngageEvent(time_us, state, reason))
        return out

    def on_air_data(self, sample: AirData) -> None:
        self.proof_of_life.on_air_data(sample)

    def hold_setpoint(self, time_us: int, nav: NavState) -> AttitudeSetpoint:
        return self.proof_of_life.setpoint(time_us, nav)

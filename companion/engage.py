"""When setpoints may leave the daemon, and what is said when they may not.

Setpoints are sent only while all of these hold: the flight controller is armed, in its external-control mode
(ArduPlane GUIDED, PX4 OFFBOARD), its heartbeat is fresh, and the navigation estimate is healthy. Otherwise
nothing is sent and the flight controller keeps (or takes back) control: ArduPlane falls back to its own loiter
3 s after our last setpoint, PX4 to its offboard-loss action.

Optionally the daemon asks once for the external-control mode when it is ready. It never asks again after the
pilot has left that mode: a pilot's mode change is final for the life of the daemon. :meth:`Engagement.reset` (on a
flight-controller reboot, believed or forged) forgets everything else but not that; only a restart of the daemon
does.
"""

from __future__ import annotations

from companion.types import EngageEvent, EngageState, FcStatus, ModeRequest, NavState

STATUS_MAX_AGE_US = 3_000_000


class Engagement:
    def __init__(self, request_external_mode: bool = False) -> None:
        self._request_external_mode = request_external_mode
        self._pilot_left = False  # survives reset(): a reboot (or a forged one) never gives control back to us
        self.reset()

    def reset(self) -> None:
        """Start over after a flight-controller reboot; keeps the pilot's having left our mode."""
        self.state = EngageState.STANDBY
        self._announced = False  # the first evaluation always says why we are (not) controlling
        self.status: FcStatus | None = None
        self._asked = False
        self._was_external = False

    @property
    def pilot_left(self) -> bool:
        """The pilot has taken the flight controller out of its external-control mode (final)."""
        return self._pilot_left

    def on_status(self, status: FcStatus) -> None:
        if self._was_external and not status.external_control:
            self._pilot_left = True
        self._was_external = status.external_control
        self.status = status

    def evaluate(self, time_us: int, nav: NavState | None) -> list[EngageEvent | ModeRequest]:
        """The new state for this instant; events on change, and at most one mode request ever."""
        status = self.status
        out: list[EngageEvent | ModeRequest] = []
        if status is None or time_us - status.time_us > STATUS_MAX_AGE_US:
            state, reason = EngageState.STANDBY, "no recent heartbeat from the flight controller"
        elif not status.armed:
            state, reason = EngageState.STANDBY, "disarmed"
        elif not status.external_control:
            state, reason = EngageState.STANDBY, f"flight controller in {status.mode}"
            ready = nav is not None and nav.healthy
            if self._request_external_mode and ready and not self._asked and not self._pilot_left:
                self._asked = True
                out.append(ModeRequest(time_us, "estimate healthy and armed"))
        elif nav is None or not nav.healthy:
            state, reason = EngageState.WAITING, "navigation estimate not healthy"
        else:
            state, reason = EngageState.CONTROLLING, f"{status.mode}, armed, estimate healthy"
        if state is not self.state or not self._announced:
            self._announced = True
            self.state = state
            out.append(EngageEvent(time_us, state, reason))
        return out

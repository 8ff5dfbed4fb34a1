"""The functional core: samples in, one :class:`~companion.types.StepResult` per sample out. No clock, no sockets,
no files.

The daemon, the log replayer and the SITL's in-process mode all drive this same object (built by
:func:`companion.factory.build_core`), so a replay of recorded samples reproduces the daemon's outputs bit for bit.
Its parts are plugged in: an :class:`~companion.nav.Estimator`, a :class:`~companion.guidance.Guidance`, the
engagement rules, a :class:`~companion.schedule.SetpointSchedule` (driven by the estimator's clock sample), and
optionally a tracker beside the estimate. A :class:`~companion.types.FcReboot` sample resets them all.
"""

from __future__ import annotations

from types import MappingProxyType

from companion.engage import Engagement
from companion.guidance import Guidance
from companion.nav import Estimator
from companion.nav.gps_tracker import GpsTracker
from companion.schedule import SetpointSchedule
from companion.types import (
    EMPTY_DIAGNOSTICS,
    AirData,
    AttitudeSetpoint,
    EngageEvent,
    EngageState,
    FcAttitude,
    FcReboot,
    FcStatus,
    GpsFix,
    ModeRequest,
    NavOrigin,
    NavState,
    Sample,
    StepResult,
    TrackEstimate,
)


class CompanionCore:
    def __init__(
        self,
        estimator: Estimator,
        guidance: Guidance,
        engagement: Engagement,
        schedule: SetpointSchedule,
        tracker: GpsTracker | None = None,
    ) -> None:
        self.nav = estimator
        self.guidance = guidance
        self.engage = engagement
        self.schedule = schedule
        self.tracker = tracker
        self.nav_state: NavState | None = None
        self.last_setpoint: AttitudeSetpoint | None = None
        self._origin: NavOrigin | None = None
        self.reset()

    def reset(self) -> None:
        """Forget everything learnt from the flight controller (after it reboots)."""
        self.nav.reset()
        if self.tracker is not None:
            self.tracker.reset()
        self.guidance.reset()
        self.engage.reset()
        self.schedule.reset()
        self.nav_state = None
        self.last_setpoint = None
        self._steering = False
        self._origin = None
        self._mission_seq: int | None = None  # the last mission item announced in a StepResult

    @property
    def state(self) -> EngageState:
        return self.engage.state

    def step(self, sample: Sample) -> StepResult:
        if isinstance(sample, FcReboot):
            self.reset()
            return StepResult(sample.time_us)
        self.nav.update(sample)
        self.guidance.observe(sample)
        if isinstance(sample, AirData):
            self.engage.on_air_data(sample)
        if isinstance(sample, FcAttitude):
            self.engage.on_attitude(sample)
        if isinstance(sample, FcStatus):
            self.engage.on_status(sample)
        if isinstance(sample, GpsFix) or not isinstance(sample, self.nav.clock_sample):
            # between clock samples: stop at once if they have stopped coming (nothing is sent until they resume)
            stopped = self.engage.check(sample.time_us) if sample.time_us > 0 else []
            if stopped:
                self._stop_steering()
            track = self._track(sample) if isinstance(sample, GpsFix) else None
            return self._result(sample.time_us, stopped, track=track)
        t = sample.time_us
        if not self.schedule.due(t):
            return StepResult(t)
        nav = self.nav_state = self.nav.estimate(t)
        if nav is not None:
            self._origin = nav.origin
        mode_request: ModeRequest | None = None
        events: list[EngageEvent] = []
        for out in self.engage.evaluate(t, nav, self.guidance.not_ready()):
            if isinstance(out, ModeRequest):
                mode_request = out
            else:
                events.append(out)
        setpoint: AttitudeSetpoint | None = None
        mission_seq: int | None = None
        diagnostics = {f"nav.{k}": v for k, v in self.nav.diagnostics().items()}
        if self.engage.state is EngageState.CONTROLLING and nav is not None:
            if not self._steering:
                self.guidance.reset()  # start the integrators from rest on every engagement
            guided = self.guidance.update(nav)
            setpoint = guided.setpoint
            seq = self.guidance.mission_seq()
            if seq is not None and seq != self._mission_seq:
                mission_seq = self._mission_seq = seq
            diagnostics.update({f"guidance.{k}": v for k, v in guided.diagnostics.items()})
        elif self.engage.state is EngageState.HOLDING and nav is not None:
            setpoint = self.engage.hold_setpoint(t, nav)  # PX4's proof of life: hold what you have, no steering
        self._steering = self.engage.state is EngageState.CONTROLLING and setpoint is not None
        self.last_setpoint = setpoint
        self.engage.on_setpoint(setpoint)
        return StepResult(t, nav=nav, setpoint=setpoint, mode_request=mode_request, events=tuple(events),
                          diagnostics=MappingProxyType(diagnostics) if diagnostics else EMPTY_DIAGNOSTICS,
                          mission_seq=mission_seq)

    def settle(self) -> None:
        """The estimator's deferred work (:meth:`companion.nav.Estimator.settle`): call it once the step's setpoint is
        on the wire. Optional: the next step does it otherwise, with the same result."""
        self.nav.settle()

    def _stop_steering(self) -> None:
        self._steering = False
        self.last_setpoint = None
        self.engage.on_setpoint(None)

    @staticmethod
    def _result(time_us: int, outs: list[EngageEvent | ModeRequest], track: TrackEstimate | None = None
                ) -> StepResult:
        if not outs:
            return StepResult(time_us, track=track)
        mode_request = next((o for o in outs if isinstance(o, ModeRequest)), None)
        events = tuple(o for o in outs if isinstance(o, EngageEvent))
        return StepResult(time_us, mode_request=mode_request, events=events, track=track)

    def _track(self, fix: GpsFix) -> TrackEstimate | None:
        origin = self._origin
        if self.tracker is None or origin is None or fix.instance != 0:
            return None
        return self.tracker.update(fix, origin)

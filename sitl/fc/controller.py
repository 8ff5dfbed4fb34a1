"""The flight controller proper: mode, arming, the companion's GUIDED setpoints and their lapse, the demands.

:meth:`FlightController.control` runs once per loop (the demands: commanded axes while fresh, its own navigation
otherwise; throttle slewed); :meth:`FlightController.surfaces` runs the attitude loop (once per plant step, or once
per loop for a loop with its own rate). With an estimator (``estimator.py``) it flies and reports its own estimate,
made from the sensor readings handed to :meth:`observe`; without one, the :class:`Truth` it is handed. Navigation
still reads the truth (its own L1/TECS-like navigation is the next item).
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass

from sitl.atmosphere import RHO0_KGPM3, density
from sitl.fc.attitude import AttitudeController, AttitudeInput, AttitudeLoop, SurfaceAuthority, slew
from sitl.fc.estimator import FcEstimate, FcEstimator
from sitl.fc.navigation import NavTarget, own_demands
from sitl.fc.profile import FcProfile
from sitl.plant import Surfaces, Truth
from sitl.sensors import SensorReadings

log = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True)
class FcTrim:
    """Level-flight trim at the cruise airspeed, found at set-up (ArduPlane: TRIM_THROTTLE and the trim pitch)."""

    pitch_rad: float
    throttle: float


@dataclass(frozen=True, slots=True)
class Demands:
    """What the flight controller asks of its inner loop this loop."""

    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    throttle: float = 0.5  # 0..1, slewed
    rudder: float = 0.0  # -1..1


@dataclass(slots=True)
class AxisCommand:
    value: float
    time_s: float


@dataclass(slots=True)
class FcStats:
    set_attitude_targets: int = 0
    set_attitude_targets_ignored: int = 0  # outside GUIDED
    interval_requests: int = 0
    intervals_denied: int = 0
    mode_changes: list[tuple[float, str]] = dataclasses.field(default_factory=list)
    guided_lapses: int = 0  # times the timeout handed an axis back to the autopilot
    guided_refusals: int = 0  # requests for the guided mode refused for want of a setpoint stream (PX4)
    setpoint_losses: int = 0  # times the guided mode was left for the loss failsafe (PX4's COM_OF_LOSS_T)


class FlightController:
    def __init__(self, profile: FcProfile, truth: Truth, trim: FcTrim, authority: SurfaceAuthority, *,
                 mode: str = "CRUISE", armed: bool = True, attitude: AttitudeLoop | None = None,
                 estimator: FcEstimator | None = None) -> None:
        self.p = profile
        self.trim = trim
        self.truth = truth
        self.readings = SensorReadings()
        self.attitude: AttitudeLoop = attitude or AttitudeController(profile.attitude, authority)
        self.estimator = estimator  # None: the attitude loop and the telemetry read the truth
        self.estimate: FcEstimate | None = estimator.estimate if estimator is not None else None
        self.last_surfaces = Surfaces(0.0, 0.0, 0.0, trim.throttle)
        self._rudder_cmd: float | None = None
        self._last_surfaces_t: float | None = None
        self.mode = mode
        self.armed = armed
        self.stats = FcStats()
        self.axes: dict[str, AxisCommand] = {}
        self._was_commanded = False
        self.throttle = trim.throttle
        self.demands = Demands(0.0, truth.pitch_rad, self.throttle, 0.0)
        self.own_target = self._here_target()
        self.orbit_center: tuple[float, float] | None = None
        self.imu_bias_est: tuple[tuple[float, float, float], tuple[float, float, float]] = ((0.0,) * 3, (0.0,) * 3)
        self._stream_since_s: float | None = None  # start of the current setpoint stream (any mode)
        self._last_setpoint_s: float | None = None
        if mode in profile.orbit_entry_modes:
            self.orbit_center = (truth.north_m, truth.east_m)

    @property
    def mode_number(self) -> int:
        return self.p.modes[self.mode]

    @property
    def in_guided(self) -> bool:
        return self.mode == self.p.guided_mode

    def observe(self, truth: Truth, readings: SensorReadings | None = None) -> None:
        self.truth = truth
        if readings is not None:
            self.readings = readings
            if self.estimator is not None:
                self.estimate = self.estimator.update(readings, truth.time_s)

    # -- what the companion (through the server) asks -----------------------------------------------------------
    def set_mode(self, mode: str, t: float) -> None:
        if mode != self.mode:
            self.stats.mode_changes.append((t, mode))
            log.info("t=%.2f mode %s -> %s", t, self.mode, mode)
        self.mode = mode
        self.axes.clear()
        self.own_target = self._here_target()
        if mode in self.p.orbit_entry_modes:
            self.orbit_center = (self.truth.north_m, self.truth.east_m)

    def setpoint_stream_ok(self, t: float) -> bool:
        """PX4's proof of life: setpoints faster than proof_of_life_hz, without a gap, for proof_of_life_s."""
        p = self.p
        if p.proof_of_life_hz <= 0.0:
            return True
        if self._stream_since_s is None or self._last_setpoint_s is None:
            return False
        fresh = t - self._last_setpoint_s <= 1.0 / p.proof_of_life_hz
        return fresh and self._last_setpoint_s - self._stream_since_s >= p.proof_of_life_s - 1e-9

    def request_mode(self, mode: str, t: float) -> bool:
        """A mode change asked over MAVLink; the guided mode is refused without a setpoint stream (PX4)."""
        if mode == self.p.guided_mode and mode != self.mode and not self.setpoint_stream_ok(t):
            self.stats.guided_refusals += 1
            log.info("t=%.2f %s refused: no setpoint stream", t, mode)
            return False
        self.set_mode(mode, t)
        return True

    def set_armed(self, armed: bool) -> None:
        self.armed = armed

    def attitude_target(self, axes: dict[str, float], t: float) -> bool:
        """Take these commanded axes; False (and counted) outside GUIDED, where the firmware drops setpoints.

        Every setpoint, taken or not, counts towards the proof of life (PX4)."""
        gap = None if self._last_setpoint_s is None else t - self._last_setpoint_s
        if self.p.proof_of_life_hz > 0 and (gap is None or gap > 1.0 / self.p.proof_of_life_hz):
            self._stream_since_s = t
        self._last_setpoint_s = t
        if not self.in_guided:
            self.stats.set_attitude_targets_ignored += 1
            return False
        self.stats.set_attitude_targets += 1
        for name, value in axes.items():
            self.axes[name] = AxisCommand(value, t)
        return True

    def _here_target(self) -> NavTarget:
        return NavTarget(self.truth.yaw_rad, self.truth.alt_msl_m, self.p.cruise_airspeed_mps)

    # -- the loops ----------------------------------------------------------------------------------------------
    def control(self, t: float, dt: float) -> Demands:
        """The demands this loop: commanded axes while fresh, the autopilot's own otherwise."""
        loss = self.p.setpoint_loss_mode
        if loss is not None and self.in_guided and (self._last_setpoint_s is None
                                                     or t - self._last_setpoint_s > self.p.guided_timeout_s):
            self.stats.setpoint_losses += 1
            log.info("t=%.2f no setpoint for %.1f s: %s failsafe -> %s", t, self.p.guided_timeout_s, self.mode, loss)
            self.set_mode(loss, t)
        live = {k: a for k, a in self.axes.items() if t - a.time_s <= self.p.guided_timeout_s}
        if self._was_commanded and not live and self.axes:
            self.stats.guided_lapses += 1
            log.info("t=%.2f no setpoint for %.1f s: GUIDED falls back to its own loiter", t, self.p.guided_timeout_s)
            self.own_target = self._here_target()
            self.axes.clear()
        self._was_commanded = bool(live)
        roll, pitch, thr_own = own_demands(self.p, self.mode, self.truth, self.own_target, self.orbit_center,
                                           self.trim.pitch_rad, self.trim.throttle)
        roll = live["roll"].value if "roll" in live else roll
        pitch = live["pitch"].value if "pitch" in live else pitch
        thr_target = live["throttle"].value if "throttle" in live else thr_own
        rudder = live["rudder"].value if "rudder" in live else 0.0
        self._rudder_cmd = live["rudder"].value if "rudder" in live else None
        self.throttle = slew(self.throttle, thr_target, self.p.throttle_slew_per_s, dt)
        if not self.armed:
            self.throttle = 0.0
        self.demands = Demands(roll, pitch, self.throttle, rudder)
        return self.demands

    def attitude_input(self) -> AttitudeInput:
        """What the attitude loop reads: the estimate and the bias-corrected gyro, else (no estimator) the truth."""
        e, s = self.estimate, self.truth
        if e is not None:
            return AttitudeInput(e.roll_rad, e.pitch_rad, e.rates_frd_radps, e.airspeed_cas_mps, e.eas2tas)
        eas2tas = (RHO0_KGPM3 / density(s.alt_msl_m)) ** 0.5
        return AttitudeInput(s.roll_rad, s.pitch_rad, s.body_rates_frd_radps, s.airspeed_cas_mps, eas2tas)

    def surfaces(self) -> Surfaces:
        """The attitude loop on the latest estimate (or truth): this step's surfaces."""
        d = self.demands
        t = self.truth.time_s
        dt = 0.0 if self._last_surfaces_t is None else max(0.0, t - self._last_surfaces_t)
        self._last_surfaces_t = t
        self.last_surfaces = self.attitude.surfaces(d.roll_rad, d.pitch_rad, self._rudder_cmd, d.throttle,
                                                    self.attitude_input(), dt)
        return self.last_surfaces

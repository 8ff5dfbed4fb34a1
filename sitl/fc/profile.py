"""What makes one autopilot firmware differ from another, as data plus a few strategy methods.

A profile is a frozen :class:`FcProfile`: its modes and their numbers, loop rate, limits, tuning, the streams it
sends unasked, and how it reads a SET_ATTITUDE_TARGET (:meth:`FcProfile.attitude_target_axes`). ArduPlane's is in
``arduplane.py``; a PX4 profile is another file with another instance (and, where PX4 reads a message differently,
an override), registered in ``sitl.fc.PROFILES``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

AXES = ("roll", "pitch", "rudder", "throttle")


@dataclass(frozen=True, slots=True)
class AttitudeTuning:
    """The flight controller's attitude loop: each axis follows its demand as a first-order lag of time constant
    ``tau``, the surface saturating at the rate a full deflection gives (the rate itself is airframe data, handed to
    the flight controller at set-up, as an autotune would have found it)."""

    roll_tau_s: float = 0.40
    pitch_tau_s: float = 0.37


@dataclass(frozen=True, slots=True)
class NavTuning:
    """The autopilot's own navigation (its loiter, heading hold and altitude/speed holds)."""

    loiter_radius_m: float = 60.0
    bank_max_rad: float = math.radians(30.0)
    heading_gain: float = 1.2  # rad of bank per rad of heading error
    course_gain: float = 1.5  # rad of bank per rad of course error (orbit following)
    alt_to_pitch: float = 0.03  # rad per m
    climb_to_pitch: float = 0.08  # rad per m/s
    speed_to_throttle: float = 0.15  # per m/s
    alt_to_throttle: float = 0.05  # per m


@dataclass(frozen=True, slots=True)
class FcProfile:
    name: str
    autopilot_type: int  # MAV_AUTOPILOT_*
    vehicle_type: int  # MAV_TYPE_*
    modes: dict[str, int]
    guided_mode: str  # the mode that takes the companion's setpoints
    orbit_modes: frozenset[str]  # modes whose own navigation is a loiter round the orbit centre
    orbit_entry_modes: frozenset[str]  # entering one of these puts the orbit centre where the aircraft is
    default_intervals_hz: dict[str, float]  # what it streams before anyone asks
    available: tuple[str, ...]  # what it can stream, in the order due messages go out in a tick
    loop_rate_hz: float = 50.0
    guided_timeout_s: float = 3.0
    roll_limit_rad: float = math.radians(45.0)
    pitch_max_rad: float = math.radians(25.0)
    pitch_min_rad: float = math.radians(-20.0)
    throttle_slew_per_s: float = 1.0
    cruise_airspeed_mps: float = 12.0
    attitude: AttitudeTuning = field(default_factory=AttitudeTuning)
    nav: NavTuning = field(default_factory=NavTuning)
    # After guided_timeout_s without setpoints in the guided mode: None = take the axes back quietly, no mode change
    # (ArduPlane); a mode name = switch to it (PX4's offboard-loss failsafe, COM_OF_LOSS_T then COM_OBL_RC_ACT).
    setpoint_loss_mode: str | None = None
    # > 0: the guided mode is refused unless setpoints have arrived faster than this for proof_of_life_s (PX4)
    proof_of_life_hz: float = 0.0
    proof_of_life_s: float = 1.0
    guided_refusal_text: str = ""  # the STATUSTEXT that comes with the refusal
    encoders: Mapping[str, Callable[[Any, float], Any]] = field(default_factory=dict)  # per-message overrides
    refused_result: int = 3  # the COMMAND_ACK result for a stream it cannot send (MAV_RESULT_UNSUPPORTED)

    @property
    def mode_names(self) -> dict[int, str]:
        return {v: k for k, v in self.modes.items()}

    def max_stream_hz(self) -> float:
        """Faster SET_MESSAGE_INTERVAL requests are denied."""
        return self.loop_rate_hz / 2

    def mode_from_command(self, param2: float, param3: float) -> int:
        """The custom mode a MAV_CMD_DO_SET_MODE asks for (ArduPilot: param2 is the mode number)."""
        return int(param2)

    def attitude_target_axes(self, msg: Any, roll: float, pitch: float, yaw: float) -> dict[str, float]:
        """The axes a SET_ATTITUDE_TARGET commands (names from ``AXES``), limited; the profile's reading of the
        mask. Subclasses say how their firmware reads it."""
        raise NotImplementedError

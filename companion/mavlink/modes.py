"""Flight-mode numbers of the autopilots we speak to, and which mode takes a companion's setpoints."""

from __future__ import annotations

from companion.types import Autopilot, Profile, RequestedMode

# ArduPlane's Mode::Number (ArduPlane/mode.h).
ARDUPLANE_MODES = {
    0: "MANUAL", 1: "CIRCLE", 2: "STABILIZE", 3: "TRAINING", 4: "ACRO", 5: "FBWA", 6: "FBWB", 7: "CRUISE",
    8: "AUTOTUNE", 10: "AUTO", 11: "RTL", 12: "LOITER", 13: "TAKEOFF", 14: "AVOID_ADSB", 15: "GUIDED",
    17: "QSTABILIZE", 18: "QHOVER", 19: "QLOITER", 20: "QLAND", 21: "QRTL", 22: "QAUTOTUNE", 23: "QACRO",
    24: "THERMAL", 25: "LOITER_ALT_QLAND",
}
ARDUPLANE_GUIDED = 15

# PX4's custom mode: main mode in bits 16-23, sub mode in bits 24-31 (px4_custom_mode.h).
PX4_MAIN_MODES = {1: "MANUAL", 2: "ALTCTL", 3: "POSCTL", 4: "AUTO", 5: "ACRO", 6: "OFFBOARD", 7: "STABILIZED",
                  8: "RATTITUDE"}
PX4_OFFBOARD = 6 << 16


def mode_name(autopilot: Autopilot, custom_mode: int) -> str:
    if autopilot is Autopilot.ARDUPILOT:
        return ARDUPLANE_MODES.get(custom_mode, f"MODE_{custom_mode}")
    if autopilot is Autopilot.PX4:
        return PX4_MAIN_MODES.get((custom_mode >> 16) & 0xFF, f"MODE_{custom_mode:#x}")
    return f"MODE_{custom_mode}"


def is_external_control(autopilot: Autopilot, custom_mode: int) -> bool:
    """True in the mode that flies a companion's attitude setpoints (ArduPlane GUIDED, PX4 OFFBOARD)."""
    if autopilot is Autopilot.ARDUPILOT:
        return custom_mode == ARDUPLANE_GUIDED
    if autopilot is Autopilot.PX4:
        return (custom_mode >> 16) & 0xFF == 6
    return False


EXTERNAL_CONTROL_MODES = {Profile.ARDUPLANE: ARDUPLANE_GUIDED, Profile.PX4: PX4_OFFBOARD}


def external_control_mode(profile: Profile) -> int:
    """The custom_mode to request with MAV_CMD_DO_SET_MODE for a profile."""
    return EXTERNAL_CONTROL_MODES[profile]


# The fallbacks the daemon may ask for when it stops ([control] on_stop): ArduPlane LOITER / RTL, PX4 AUTO.LOITER /
# AUTO.RTL (main mode 4, sub modes 3 and 5).
FALLBACK_MODES = {
    Profile.ARDUPLANE: {RequestedMode.LOITER: 12, RequestedMode.RTL: 11},
    Profile.PX4: {RequestedMode.LOITER: 4 << 16 | 3 << 24, RequestedMode.RTL: 4 << 16 | 5 << 24},
}


def requested_mode(profile: Profile, mode: RequestedMode) -> int:
    """The custom_mode to request for a :class:`~companion.types.ModeRequest`'s mode."""
    if mode is RequestedMode.EXTERNAL:
        return external_control_mode(profile)
    return FALLBACK_MODES[profile][mode]

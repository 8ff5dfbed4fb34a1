"""The daemon's configuration types: a mapping (a parsed TOML document) -> validated frozen dataclasses.

Pure: no file or TOML reading here (that is :mod:`companion.config_file`), so the core can import its parameter
types. Errors name the file, the key and the value. Every field is in SI units; keys that users write in degrees
(``heading_deg``, ``max_bank_deg`` ...) are converted once, at load (see :func:`companion.params.param`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from companion.errors import ConfigError
from companion.params import DEG_TO_RAD, load_section, overlay, param
from companion.types import LogLevel, Profile, TrackerKind


@dataclass(frozen=True, slots=True)
class LinkConfig:
    url: str = param("udpin:127.0.0.1:14551", doc="udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, "
                     "tcpin:HOST:PORT, or a serial device path (/dev/ttyAMA0, /dev/serial/by-id/...,"
                     " optionally ,BAUD); an empty HOST listens on 127.0.0.1 (udpin, tcpin; write 0.0.0.0 for every "
                     "interface) and is an error for udpout and tcp; IPv4 only")
    baud: int = param(921600, lo=1200, hi=12_000_000, unit="bit/s", doc="serial only")
    system_id: int = param(1, lo=1, hi=255, doc="our MAVLink system id (usually the vehicle's own)")
    component_id: int = param(191, lo=1, hi=255, doc="our component id (191 = MAV_COMP_ID_ONBOARD_COMPUTER)")
    heartbeat_hz: float = param(1.0, lo=0.2, hi=10.0, unit="Hz", doc="our heartbeat rate")
    loss_timeout_s: float = param(3.0, lo=0.5, hi=60.0, unit="s", doc="silence after which the link is lost")
    reconnect_min_s: float = param(0.5, lo=0.05, hi=60.0, unit="s", doc="first reopen back-off")
    reconnect_max_s: float = param(8.0, lo=0.1, hi=600.0, unit="s", doc="largest reopen back-off")
    stream_window_s: float = param(2.0, lo=0.5, hi=30.0, unit="s", doc="window over which stream rates are measured")
    min_rate_fraction: float = param(0.7, lo=0.1, hi=1.0, doc="re-request a stream below this share of its rate")
    fc_system_id: int = param(0, lo=0, hi=255, doc="the flight controller's system id; 0 = the first autopilot "
                              "heard, locked after fc_lock_heartbeats consistent heartbeats")
    fc_component_id: int = param(0, lo=0, hi=255, doc="the flight controller's component id; 0 = any (the first "
                                 "autopilot component heard)")
    fc_lock_heartbeats: int = param(3, lo=1, hi=20, doc="consistent heartbeats (same ids, autopilot and type, "
                                    "sequence moving on) before an unconfigured flight controller is locked; "
                                    "released only when the link is lost")
    gcs_system_ids: tuple[int, ...] = param([], lo=1, hi=255, doc="ground stations whose commands we accept "
                                            "(today: TIMESYNC only); everyone else but the flight controller is "
                                            "counted by sender and ignored")


@dataclass(frozen=True, slots=True)
class StreamConfig:
    """Requested rates in Hz of the messages we read (0 = do not request)."""

    heartbeat: float = param(0.0, lo=0.0, hi=0.0, unit="Hz", doc="always 1 Hz from the autopilot; not requested")
    sys_status: float = param(2.0, lo=0.0, hi=50.0, unit="Hz")
    attitude: float = param(25.0, lo=0.0, hi=250.0, unit="Hz", doc="drives the setpoint schedule")
    raw_imu: float = param(25.0, lo=0.0, hi=250.0, unit="Hz")
    highres_imu: float = param(0.0, lo=0.0, hi=250.0, unit="Hz")
    gps_raw_int: float = param(5.0, lo=0.0, hi=50.0, unit="Hz")
    vfr_hud: float = param(10.0, lo=0.0, hi=50.0, unit="Hz")
    airspeed: float = param(10.0, lo=0.0, hi=50.0, unit="Hz", doc="ArduPilot 4.5+ AIRSPEED (#295)")
    scaled_pressure: float = param(10.0, lo=0.0, hi=50.0, unit="Hz")
    global_position_int: float = param(10.0, lo=0.0, hi=50.0, unit="Hz")


@dataclass(frozen=True, slots=True)
class ControlConfig:
    profile: Profile = param(Profile.ARDUPLANE, doc="how setpoints are encoded and modes are named")
    setpoint_rate_hz: float = param(25.0, lo=10.0, hi=100.0, unit="Hz", doc="on the flight controller's clock")
    max_attitude_age_s: float = param(0.5, lo=0.05, hi=5.0, unit="s",
                                      doc="attitude older than this: estimate unhealthy, no setpoint "
                                      "(was max_input_age_s)")
    max_gps_age_s: float = param(2.0, lo=0.2, hi=10.0, unit="s", doc="GPS fix older than this: estimate unhealthy")
    max_airspeed_age_s: float = param(2.0, lo=0.1, hi=10.0, unit="s",
                                      doc="airspeed older than this is not used (ground speed stands in)")
    request_guided: bool = param(False, doc="ask once for GUIDED/OFFBOARD when the estimate is healthy and the "
                                 "vehicle is armed; never again after the pilot leaves it")
    offboard_hold: bool = param(True, doc="PX4 only: while armed and healthy outside OFFBOARD, stream hold-what-you-"
                                "have setpoints (current attitude and throttle) so OFFBOARD can be entered; "
                                "request_guided asks after 1 s of it")
    engage_max_input_age_s: float = param(0.5, lo=0.05, hi=5.0, unit="s",
                                          doc="engagement: the estimate's clock sample (and the estimate) older "
                                          "than this, on the flight controller's clock: stop sending setpoints; GPS "
                                          "and air data count as the estimator uses them (its health)")
    on_stop: str = param("none", choices=("none", "loiter", "rtl"),
                         doc="when the companion stops controlling for a reason of its own (stale inputs, unhealthy "
                         "estimate, no valid mission) while still in its mode: also ask the FC for LOITER or RTL; "
                         "never after the pilot has left our mode")
    mission_floor_m: float = param(30.0, lo=-1000.0, hi=10000.0, unit="m",
                                   doc="mission check: items below this height above home are refused")


@dataclass(frozen=True, slots=True)
class HoldConfig:
    """The heading-and-altitude hold (a placeholder for mission guidance)."""

    heading_rad: float = param(0.0, key="heading_deg", scale=DEG_TO_RAD, lo=-360.0, hi=360.0, unit="deg",
                               doc="true heading to hold")
    alt_msl_m: float = param(100.0, lo=-500.0, hi=20000.0, unit="m", doc="altitude AMSL to hold")
    airspeed_mps: float = param(12.0, lo=3.0, hi=100.0, unit="m/s", doc="airspeed to hold")
    heading_tau_s: float = param(4.0, lo=0.5, hi=60.0, unit="s", doc="heading error time constant")
    max_bank_rad: float = param(math.radians(30.0), key="max_bank_deg", scale=DEG_TO_RAD, lo=5.0, hi=60.0,
                                unit="deg")
    alt_tau_s: float = param(5.0, lo=0.5, hi=60.0, unit="s", doc="height error time constant")
    max_climb_mps: float = param(2.0, lo=0.2, hi=20.0, unit="m/s")
    pitch_min_rad: float = param(math.radians(-15.0), key="pitch_min_deg", scale=DEG_TO_RAD, lo=-45.0, hi=0.0,
                                 unit="deg")
    pitch_max_rad: float = param(math.radians(15.0), key="pitch_max_deg", scale=DEG_TO_RAD, lo=0.0, hi=45.0,
                                 unit="deg")
    pitch_per_climb_rad_per_mps: float = param(math.radians(5.0), key="pitch_per_climb_deg", scale=DEG_TO_RAD,
                                               lo=0.0, hi=30.0, unit="deg/(m/s)", doc="climb-rate error to pitch")
    pitch_integral_rad_per_m: float = param(math.radians(1.0), key="pitch_integral_deg_per_m", scale=DEG_TO_RAD,
                                            lo=0.0, hi=20.0, unit="deg/m",
                                            doc="integrated climb-rate error (a height error) to pitch")
    thrust_trim: float = param(0.45, lo=0.0, hi=1.0, doc="thrust in level flight at the held airspeed")
    thrust_per_mps: float = param(0.08, lo=0.0, hi=1.0, unit="1/(m/s)", doc="airspeed error to thrust")
    thrust_per_climb: float = param(0.08, lo=0.0, hi=1.0, unit="1/(m/s)", doc="climb demand to thrust")
    thrust_integral_per_ms: float = param(0.02, lo=0.0, hi=1.0, unit="1/m", doc="integral of airspeed error")


@dataclass(frozen=True, slots=True)
class GuidanceConfig:
    """Which guidance law flies, and the mission follower's own settings (docs/guidance.md)."""

    law: str = param("hold", choices=("hold", "mission"),
                     doc="hold: the heading-and-altitude hold of [hold]; mission: fly the flight controller's "
                     "mission with NPFG ([npfg]) and TECS ([tecs])")
    airspeed_mps: float = param(12.0, lo=3.0, hi=100.0, unit="m/s",
                                doc="airspeed target on mission legs, until a DO_CHANGE_SPEED item sets another")
    airspeed_min_mps: float = param(9.0, lo=1.0, hi=100.0, unit="m/s",
                                    doc="lowest airspeed a mission may ask for (ArduPlane AIRSPEED_MIN, PX4 "
                                    "FW_AIRSPD_MIN); `companion mission check` calls a slower DO_CHANGE_SPEED a "
                                    "problem and the follower never flies slower")
    airspeed_max_mps: float = param(22.0, lo=1.0, hi=200.0, unit="m/s",
                                    doc="highest airspeed a mission may ask for (ArduPlane AIRSPEED_MAX, PX4 "
                                    "FW_AIRSPD_MAX); likewise")
    acceptance_radius_m: float = param(10.0, lo=0.5, hi=1000.0, unit="m",
                                       doc="waypoint acceptance radius when the item gives none")
    loiter_radius_m: float = param(40.0, lo=5.0, hi=5000.0, unit="m", doc="loiter radius when the item gives none, "
                                   "at the end of the mission and after return to launch")
    rtl_alt_rel_m: float = param(100.0, lo=0.0, hi=5000.0, unit="m", doc="return-to-launch altitude above home")
    loiter_capture_m: float = param(10.0, lo=0.5, hi=1000.0, unit="m",
                                    doc="within this of the circle a loiter counts as reached (turns and time "
                                    "counted from then)")


@dataclass(frozen=True, slots=True)
class NpfgConfig:
    """Nonlinear path following (Stastny & Siegwart 2019; PX4 src/lib/npfg defaults)."""

    period_s: float = param(10.0, lo=1.0, hi=60.0, unit="s", doc="period of the track-error response (NPFG_PERIOD)")
    damping: float = param(0.7071, lo=0.1, hi=2.0, doc="damping of the track-error response (NPFG_DAMPING)")
    roll_time_const_s: float = param(0.5, lo=0.0, hi=5.0, unit="s", doc="the flight controller's roll loop; "
                                     "the period is raised to at least 4 pi damping x this (0 = no bound)")
    max_bank_rad: float = param(math.radians(35.0), key="max_bank_deg", scale=DEG_TO_RAD, lo=5.0, hi=60.0,
                                unit="deg")
    airspeed_buffer_mps: float = param(1.5, lo=0.1, hi=10.0, unit="m/s",
                                       doc="bearing feasibility fades to 0 over this margin of airspeed over wind")
    min_ground_speed_mps: float = param(2.0, lo=0.1, hi=20.0, unit="m/s",
                                        doc="floor under the ground speed in the track-error bound")


@dataclass(frozen=True, slots=True)
class TecsConfig:
    """Total energy control (ArduPilot AP_TECS, PX4 src/lib/tecs). Energies are per unit weight (metres), so their
    rates are in m/s and one configuration fits aircraft of any size: pitch is an energy-balance rate over airspeed
    (a flight-path angle), throttle an energy rate over the throttle's energy-rate range (climb_max + sink_min)."""

    time_const_s: float = param(5.0, lo=1.0, hi=30.0, unit="s", doc="height error time constant (TECS_TIME_CONST)")
    height_rate_ff: float = param(1.0, lo=0.0, hi=1.0, doc="share of the height target's own rate (a mission leg's "
                                  "altitude ramp) fed forward into the climb-rate demand (PX4 FW_T_HRATE_FF); "
                                  "0 leaves a ramp's lag of rate x time_const_s")
    speed_time_const_s: float = param(2.5, lo=0.5, hi=30.0, unit="s", doc="airspeed error time constant")
    speed_weight: float = param(1.0, lo=0.0, hi=2.0, doc="0 flies height with pitch, 2 airspeed with pitch "
                                "(TECS_SPDWEIGHT)")
    climb_max_mps: float = param(5.0, lo=0.5, hi=50.0, unit="m/s", doc="climb at full throttle and the target "
                                 "airspeed: scales the throttle (TECS_CLMB_MAX, FW_T_CLMB_MAX)")
    climb_rate_mps: float = param(5.0, lo=0.2, hi=30.0, unit="m/s", doc="largest climb demanded (FW_T_CLMB_R_SP; "
                                  "at most climb_max_mps in effect)")
    sink_min_mps: float = param(2.0, lo=0.1, hi=20.0, unit="m/s", doc="sink at idle throttle (TECS_SINK_MIN)")
    sink_max_mps: float = param(5.0, lo=0.5, hi=30.0, unit="m/s", doc="largest sink demanded (TECS_SINK_MAX)")
    vert_accel_max_mps2: float = param(3.0, lo=0.1, hi=20.0, unit="m/s^2",
                                       doc="rate limit of the climb-rate demand (TECS_VERT_ACC 7 on ArduPilot)")
    speed_accel_max_mps2: float = param(2.0, lo=0.1, hi=20.0, unit="m/s^2", doc="largest airspeed rate demanded")
    throttle_trim: float = param(0.5, lo=0.0, hi=1.0, doc="throttle in level flight at the target airspeed")
    throttle_min: float = param(0.0, lo=0.0, hi=1.0)
    throttle_max: float = param(1.0, lo=0.0, hi=1.0)
    throttle_damping: float = param(0.5, lo=0.0, hi=5.0, doc="energy-rate error to throttle (x the throttle's "
                                    "energy-rate range; TECS_THR_DAMP)")
    throttle_integral_per_s: float = param(0.3, lo=0.0, hi=5.0, unit="1/s", doc="integral of the energy-rate "
                                           "error (an energy error) to throttle (TECS_INTEG_GAIN)")
    pitch_damping: float = param(0.1, lo=0.0, hi=5.0, doc="energy-balance-rate error to flight-path angle")
    pitch_integral_per_s: float = param(0.2, lo=0.0, hi=5.0, unit="1/s", doc="integral of the energy-balance-rate "
                                        "error (an energy-balance error) to flight-path angle")
    pitch_min_rad: float = param(math.radians(-15.0), key="pitch_min_deg", scale=DEG_TO_RAD, lo=-45.0, hi=0.0,
                                 unit="deg")
    pitch_max_rad: float = param(math.radians(15.0), key="pitch_max_deg", scale=DEG_TO_RAD, lo=0.0, hi=45.0,
                                 unit="deg")
    induced_drag_ratio: float = param(0.05, lo=0.0, hi=0.5, doc="induced drag over lift at the target airspeed: "
                                      "a bank phi costs (1/cos^2 phi - 1) x this x airspeed of energy rate "
                                      "(ArduPilot's TECS_RLL2THR in our units)")
    underspeed_ratio: float = param(0.8, lo=0.3, hi=1.0, doc="below this share of the target airspeed: underspeed "
                                    "protection (full throttle, pitch flies airspeed)")
    speed_filter_s: float = param(1.0, lo=0.05, hi=10.0, unit="s", doc="time constant of the airspeed and "
                                  "airspeed-rate filter (critically damped, second order)")


@dataclass(frozen=True, slots=True)
class TrackerConfig:
    """A trajectory tracker on the GPS fixes, beside the navigation estimate (seed 2's filters)."""

    kind: TrackerKind = param(TrackerKind.NONE)
    accel_sigma_mps2: float = param(1.0, lo=0.01, hi=50.0, unit="m/s^2", doc="manoeuvre (process) noise")
    pos_sigma_m: float = param(1.0, lo=0.01, hi=100.0, unit="m", doc="used when the fix reports no accuracy")
    vel_sigma_mps: float = param(0.3, lo=0.01, hi=20.0, unit="m/s", doc="used when the fix reports no accuracy")


@dataclass(frozen=True, slots=True)
class GpsConfig:
    nmea_device: str = param("", doc="a serial device with an NMEA 0183 GPS; empty = use the autopilot's GPS")
    nmea_baud: int = param(9600, lo=1200, hi=921600, unit="bit/s")


@dataclass(frozen=True, slots=True)
class LogConfig:
    level: LogLevel = param(LogLevel.INFO)


@dataclass(frozen=True, slots=True)
class RecordConfig:
    """The flight log (MCAP; see docs/logs.md)."""

    dir: str = param("", doc="folder for the flight logs; empty = do not record")
    armed_only: bool = param(False, doc="record only while the flight controller is armed (a file per arming)")
    chunk_bytes: int = param(128 * 1024, lo=16 * 1024, hi=4 * 1024 * 1024, unit="B",
                             doc="uncompressed chunk size: a chunk is written when it is this full")
    chunk_s: float = param(0.75, lo=0.05, hi=1.0, unit="s", doc="and at least this often: the most a crash loses")
    fsync: bool = param(True, doc="fsync each closed chunk (data survives a power cut too)")
    rotate_bytes: int = param(64 * 1024 * 1024, lo=1024 * 1024, hi=2**40, unit="B", doc="start a new file past this")
    rotate_s: float = param(600.0, lo=10.0, hi=86400.0, unit="s", doc="and after this long")
    max_total_bytes: int = param(4 * 1024**3, lo=0, hi=2**50, unit="B",
                                 doc="delete the oldest logs beyond this total (0 = no limit)")
    max_files: int = param(500, lo=0, hi=1_000_000, doc="delete the oldest logs beyond this many (0 = no limit)")
    min_free_bytes: int = param(256 * 1024 * 1024, lo=0, hi=2**50, unit="B",
                                doc="free-space floor: delete the oldest logs to keep it, else stop recording")
    queue_size: int = param(20_000, lo=100, hi=10_000_000,
                            doc="records waiting for the writer thread; more are dropped (and counted)")
    raw: bool = param(True, doc="record every MAVLink frame in and out (needed for replay)")
    sample_max_hz: float = param(12.5, lo=0.0, hi=1000.0, unit="Hz",
                                 doc="typed input samples kept per type and instance at most this often, for viewing "
                                 "(0 = all; /mavlink/in keeps every frame, so replay is exact and `log convert` "
                                 "decodes them all); 12.5 Hz takes every 2nd, 4th, 8th, 20th of a 25, 50, 100, "
                                 "250 Hz stream")
    zstd_level: int = param(3, lo=1, hi=19, doc="chunk compression level (3: a few % larger than 9 at a fifth of "
                            "its CPU)")
    foxglove_hz: float = param(10.0, lo=0.5, hi=100.0, unit="Hz",
                               doc="rate of the Foxglove views of our estimate (/tf, /foxglove/pose, "
                               "/foxglove/estimate); /nav/estimate keeps every estimate")


@dataclass(frozen=True, slots=True)
class LiveConfig:
    """The live view: our channels served to Foxglove over its WebSocket protocol (the [live] extra; docs/logs.md)."""

    enabled: bool = param(False, doc="serve the flight's channels live to Foxglove (needs the foxglove-sdk package)")
    host: str = param("127.0.0.1", doc="address to listen on; loopback by default (anything else is logged as a "
                      "warning: the protocol has no authentication)")
    port: int = param(8765, lo=0, hi=65535, doc="TCP port (Foxglove's default 8765; 0 = any free port)")
    queue_size: int = param(5000, lo=100, hi=1_000_000,
                            doc="records waiting for the live view's thread; more are dropped (and counted)")


@dataclass(frozen=True, slots=True)
class SigningSection:
    """MAVLink 2 signing (docs/signing.md). Off while key_file is empty."""

    key_file: str = param("", doc="the 32-byte key (mode 0600; `companion keygen --out FILE`); relative to "
                          "paths.state_dir; empty = signing off")
    link_id: int = param(0, lo=0, hi=255, doc="our link id in the signature")
    require: bool = param(True, doc="drop unsigned frames (except allow_unsigned) and count them")
    allow_unsigned: tuple[str, ...] = param(["RADIO_STATUS"], doc="message names accepted unsigned when require "
                                            "is on (a radio's own RADIO_STATUS is never signed)")


@dataclass(frozen=True, slots=True)
class PathsConfig:
    state_dir: str = param("/var/lib/companion", doc="the daemon's state (signing timestamp; the key by default)")


@dataclass(frozen=True, slots=True)
class NavConfig:
    """The navigation estimator and the INS filter's parameters (docs/navigation.md). Defaults from ArduPilot EKF3
    (AP_NavEKF3.cpp) and PX4 EKF2 (ekf2_params.c), fixed-wing values where they differ."""

    estimator: str = param("passthrough", choices=("passthrough", "ins_ekf"),
                           doc="passthrough: newest GPS fix + the FC's attitude; ins_ekf: our INS error-state EKF")
    compiled: bool = param(False, doc="run the filter's kernels compiled with numba (the [fast] extra): about 10x "
                           "less CPU per IMU sample, but numba adds ~60 MB resident (~250 MB peak while it compiles "
                           "at start); off by default so the daemon fits a 512 MB board (scripts/footprint.py)")
    imu_bias_corrected: bool = param(False, doc="the IMU input has its biases removed already (PX4 HIGHRES_IMU): "
                                     "the bias states start near zero as residuals (initial sigmas x 0.1)")
    gyro_noise_radps: float = param(0.015, lo=1e-5, hi=1.0, unit="rad/s", doc="gyro white noise (EKF3/EKF2)")
    accel_noise_mps2: float = param(0.35, lo=1e-4, hi=10.0, unit="m/s^2", doc="accel white noise (EKF3/EKF2)")
    gyro_bias_noise_radps2: float = param(1e-3, lo=0.0, hi=0.1, unit="rad/s^2", doc="gyro bias random walk")
    accel_bias_noise_mps3: float = param(3e-3, lo=0.0, hi=1.0, unit="m/s^3", doc="accel bias random walk (EKF2)")
    wind_noise_mps2: float = param(0.1, lo=0.0, hi=10.0, unit="m/s^2", doc="wind random walk (EKF3)")
    baro_offset_noise_mps: float = param(0.05, lo=0.0, hi=5.0, unit="m/s",
                                         doc="random walk of the baro height offset (weather, temperature)")
    init_gyro_bias_sigma_radps: float = param(0.01, lo=1e-5, hi=0.5, unit="rad/s")
    init_accel_bias_sigma_mps2: float = param(0.2, lo=1e-4, hi=5.0, unit="m/s^2")
    init_wind_sigma_mps: float = param(5.0, lo=0.1, hi=30.0, unit="m/s")
    init_att_sigma_rad: float = param(math.radians(3.0), key="init_att_sigma_deg", scale=DEG_TO_RAD, lo=0.1,
                                      hi=30.0, unit="deg", doc="roll/pitch after levelling")
    yaw_align_sigma_rad: float = param(math.radians(15.0), key="yaw_align_sigma_deg", scale=DEG_TO_RAD, lo=1.0,
                                       hi=90.0, unit="deg", doc="yaw uncertainty when aligned to the GPS course")
    yaw_align_speed_mps: float = param(5.0, lo=1.0, hi=50.0, unit="m/s",
                                       doc="GPS ground speed above which the yaw is aligned to the course (EKF3)")
    level_time_s: float = param(0.5, lo=0.05, hi=10.0, unit="s", doc="accelerometer averaging for levelling")
    origin_fixes: int = param(10, lo=1, hi=600, doc="good fixes averaged into the origin (seed 1)")
    origin_max_hdop: float = param(2.0, lo=0.5, hi=50.0, doc="a fix counts for the origin below this HDOP")
    origin_min_satellites: int = param(7, lo=0, hi=64, doc="... and with at least this many satellites")
    gps_delay_s: float = param(0.22, lo=0.0, hi=0.5, unit="s",
                               doc="GPS measurement age at arrival (u-blox lag in AP_GPS; EKF3 caps it at 0.25)")
    gps_pos_noise_m: float = param(0.5, lo=0.01, hi=50.0, unit="m", doc="floor under the reported hAcc (EKF3)")
    gps_hgt_noise_m: float = param(0.7, lo=0.01, hi=50.0, unit="m", doc="floor under the reported vAcc")
    gps_vel_noise_mps: float = param(0.5, lo=0.01, hi=10.0, unit="m/s", doc="floor under the reported sAcc (EKF3)")
    gps_pos_gate: float = param(5.0, lo=1.0, hi=100.0, unit="sigma")
    gps_vel_gate: float = param(5.0, lo=1.0, hi=100.0, unit="sigma")
    gps_hgt_gate: float = param(5.0, lo=1.0, hi=100.0, unit="sigma")
    gps_glitch_radius_m: float = param(25.0, lo=1.0, hi=1000.0, unit="m", doc="EKF3 GLITCH_RAD: reset variance "
                                       "(radius/2)^2 after a rejection lasting gps_retry_s")
    gps_retry_s: float = param(10.0, lo=0.5, hi=120.0, unit="s",
                               doc="GPS rejected this long: reset position and velocity to it (EKF3 10 s with TAS)")
    gps_timeout_s: float = param(2.0, lo=0.2, hi=30.0, unit="s",
                                 doc="no GPS fused for this long: dead reckoning (on airspeed + wind if fused)")
    lever_arm_frd_m: tuple[float, float, float] = param(
        [0.0, 0.0, 0.0], unit="m", doc="GPS antenna position in the body frame from the IMU")
    tas_noise_mps: float = param(1.4, lo=0.01, hi=20.0, unit="m/s", doc="EKF3/EKF2")
    tas_gate: float = param(5.0, lo=1.0, hi=100.0, unit="sigma", doc="EKF2 5, EKF3 4")
    tas_delay_s: float = param(0.1, lo=0.0, hi=0.5, unit="s")
    min_airspeed_mps: float = param(5.0, lo=0.0, hi=50.0, unit="m/s",
                                    doc="below this airspeed is not fused (on the ground)")
    sideslip_noise_rad: float = param(math.sqrt(0.03), lo=0.01, hi=2.0, unit="rad",
                                      doc="synthetic sideslip beta = 0 (EKF3: R = 0.03 rad^2)")
    sideslip_gate: float = param(5.0, lo=1.0, hi=100.0, unit="sigma")
    baro_noise_m: float = param(3.0, lo=0.01, hi=50.0, unit="m", doc="EKF3 3, EKF2 3.5")
    baro_gate: float = param(5.0, lo=1.0, hi=100.0, unit="sigma")
    baro_delay_s: float = param(0.06, lo=0.0, hi=0.5, unit="s", doc="EKF3")
    max_dead_reckoning_s: float = param(60.0, lo=1.0, hi=3600.0, unit="s",
                                        doc="dead reckoning longer than this: estimate unhealthy")
    max_pos_sigma_m: float = param(100.0, lo=1.0, hi=1e4, unit="m",
                                   doc="horizontal position sigma above this: estimate unhealthy")


@dataclass(frozen=True, slots=True)
class CompanionConfig:
    link: LinkConfig = field(default_factory=LinkConfig)
    streams: StreamConfig = field(default_factory=StreamConfig)
    control: ControlConfig = field(default_factory=ControlConfig)
    hold: HoldConfig = field(default_factory=HoldConfig)
    tracker: TrackerConfig = field(default_factory=TrackerConfig)
    gps: GpsConfig = field(default_factory=GpsConfig)
    log: LogConfig = field(default_factory=LogConfig)
    signing: SigningSection = field(default_factory=SigningSection)
    paths: PathsConfig = field(default_factory=PathsConfig)
    nav: NavConfig = field(default_factory=NavConfig)
    record: RecordConfig = field(default_factory=RecordConfig)
    live: LiveConfig = field(default_factory=LiveConfig)
    guidance: GuidanceConfig = field(default_factory=GuidanceConfig)
    npfg: NpfgConfig = field(default_factory=NpfgConfig)
    tecs: TecsConfig = field(default_factory=TecsConfig)


SECTIONS: dict[str, type[Any]] = {
    "link": LinkConfig,
    "streams": StreamConfig,
    "control": ControlConfig,
    "hold": HoldConfig,
    "tracker": TrackerConfig,
    "gps": GpsConfig,
    "log": LogConfig,
    "signing": SigningSection,
    "paths": PathsConfig,
    "nav": NavConfig,
    "record": RecordConfig,
    "live": LiveConfig,
    "guidance": GuidanceConfig,
    "npfg": NpfgConfig,
    "tecs": TecsConfig,
}


RENAMED = {("control", "max_input_age_s"): "control.max_attitude_age_s"}


def parse_config(data: Mapping[str, Any], source: str = "<config>") -> CompanionConfig:
    """Validate a parsed configuration document; ``source`` names it in errors (a file name)."""
    source = str(source)
    _check_sections(data, source)
    sections = {name: load_section(cls, data.get(name, {}), source, name) for name, cls in SECTIONS.items()}
    config = CompanionConfig(**sections)
    check_related(config, source)
    return config


def overlay_config(base: CompanionConfig, data: Mapping[str, Any], source: str = "<config>") -> CompanionConfig:
    """``base`` with the keys the document ``data`` sets (each validated as by :func:`parse_config`), every other
    key as in ``base``: ``log replay --config`` over the recorded configuration."""
    source = str(source)
    _check_sections(data, source)
    changes = {name: overlay(getattr(base, name), load_section(cls, data[name], source, name), data[name])
               for name, cls in SECTIONS.items() if name in data}
    config = dataclasses.replace(base, **changes)
    check_related(config, source)
    return config


def _check_sections(data: Mapping[str, Any], source: str) -> None:
    unknown = sorted(set(data) - set(SECTIONS))
    if unknown:
        raise ConfigError(f"{source}: unknown section [{unknown[0]}]; known sections: {', '.join(SECTIONS)}")
    for (section, key), new in RENAMED.items():
        table = data.get(section, {})
        if isinstance(table, Mapping) and key in table:
            raise ConfigError(f"{source}: {section}.{key} was renamed {new} (each input now has its own freshness "
                              f"limit: max_attitude_age_s, max_gps_age_s, max_airspeed_age_s)")


def check_related(config: CompanionConfig, source: str = "<config>") -> None:
    """Keys that are valid alone but not together; one line naming both."""
    link, hold = config.link, config.hold
    if link.reconnect_min_s > link.reconnect_max_s:
        raise ConfigError(f"{source}: link.reconnect_min_s = {link.reconnect_min_s:g} is above link.reconnect_max_s "
                          f"= {link.reconnect_max_s:g}; the first back-off cannot exceed the largest")
    if not hold.pitch_min_rad < hold.pitch_max_rad:
        raise ConfigError(f"{source}: hold.pitch_min_deg must be below hold.pitch_max_deg (both "
                          f"{hold.pitch_max_rad / DEG_TO_RAD:g})")
    tecs = config.tecs
    if not tecs.pitch_min_rad < tecs.pitch_max_rad:
        raise ConfigError(f"{source}: tecs.pitch_min_deg must be below tecs.pitch_max_deg (both "
                          f"{tecs.pitch_max_rad / DEG_TO_RAD:g})")
    if not tecs.throttle_min <= tecs.throttle_trim <= tecs.throttle_max or tecs.throttle_min >= tecs.throttle_max:
        raise ConfigError(f"{source}: tecs.throttle_trim = {tecs.throttle_trim:g} must lie in [tecs.throttle_min, "
                          f"tecs.throttle_max] = [{tecs.throttle_min:g}, {tecs.throttle_max:g}] (min below max)")
    if link.fc_component_id and not link.fc_system_id:
        raise ConfigError(f"{source}: link.fc_component_id = {link.fc_component_id} needs link.fc_system_id too "
                          "(0 = the first autopilot heard)")
    if link.fc_system_id and link.fc_system_id in link.gcs_system_ids:
        raise ConfigError(f"{source}: link.gcs_system_ids contains the flight controller's system id "
                          f"{link.fc_system_id}")
    if len(set(link.gcs_system_ids)) != len(link.gcs_system_ids):
        raise ConfigError(f"{source}: link.gcs_system_ids = {list(link.gcs_system_ids)} repeats an id")


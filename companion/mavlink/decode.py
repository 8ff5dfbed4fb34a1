"""MAVLink messages -> typed samples in SI units. Every unit conversion of incoming fields happens here.

The decoder keeps the little state decoding needs: the flight controller's newest clock reading (for messages
without a timestamp), its identity, and its sensor health (to tell a real airspeed from ArduPlane's synthetic one).
Bad messages (NaN, infinities, out-of-range values) are counted by reason and dropped; the reasons kept apart are
bounded (``MAX_REJECT_REASONS``; the rest are counted under ``OTHER_REASONS``), since the peer controls them.
A reboot of the flight controller (its clock going back) is itself a sample, :class:`FcReboot`, emitted before the
first sample on the new clock; it is believed only when the new clock and the packet sequence agree over several
messages (:meth:`Decoder._clock_went_back`): ``REBOOT_CONFIRM_MESSAGES`` timestamped messages in a row behind the
old clock by more than ``REBOOT_JUMP_US``, each no earlier than the last and at most ``REBOOT_MAX_STEP_US`` after it,
their sequence numbers moving on by 1..``SEQ_MAX_STEP``, and a heartbeat among them. Until then the messages on the
new clock are rejected ("clock went back, reboot not confirmed"); a message on the old clock ends the claim, counted
in ``reboot_claims_rejected``. A lone forged message claiming an earlier boot time costs that one message. A
reading more than ``AHEAD_JUMP_US`` ahead of the clock is held the same way (:meth:`Decoder._clock_jumped_ahead`,
believed after ``REBOOT_CONFIRM_MESSAGES`` agreeing readings, no heartbeat needed: a link back after a silence),
so one forged far-future timestamp cannot drag the clock forward and make the real stream look like a reboot.

Time: :data:`TIME_FIELDS` says, per message and per autopilot, which field of each decoded message is the flight
controller's boot clock (``BOOT``), UNIX/UTC time (``UTC``), or the boot clock but 0 while unknown (``BOOT_OR_UNSET``);
:meth:`Decoder.stamp` is the one function that applies it. Only boot-clock readings move ``fc_time_us`` (and so can
show a reboot); a UTC reading is kept as data (``Decoder.utc_us``, the newest UTC time, and ``utc_offset_us``, UTC
minus boot time, for log names and time sync); a 0 is "unset" and is never read as a clock going back. A message
whose field is not a clock (or that has none) is stamped with the newest boot-clock time. See docs/mavlink.md.
"""

from __future__ import annotations

import collections
import enum
import logging
import math
from collections.abc import Callable
from typing import Any

from companion.mavlink import modes
from companion.mavlink.dialect import mavlink
from companion.types import (
    AirData,
    Autopilot,
    BaroSample,
    FcAttitude,
    FcHealth,
    FcPosition,
    FcReboot,
    FcStatus,
    GpsFix,
    ImuSample,
    Sample,
)

log = logging.getLogger(__name__)

# Units, each once.
G0_MPS2 = 9.80665
MG_TO_MPS2 = G0_MPS2 / 1000.0  # SCALED_IMU*, RAW_IMU on ArduPilot: milli-g
MRAD_TO_RAD = 1e-3  # milli-radians (per second)
DEGE7_TO_DEG = 1e-7
MM_TO_M = 1e-3
CM_TO_M = 1e-2
CDEG_TO_RAD = math.pi / 18000.0
HPA_TO_PA = 100.0
CDEGC_TO_K = 0.01  # then + 273.15
UINT16_UNKNOWN = 0xFFFF
UINT8_UNKNOWN = 0xFF
UNIX_TIME_THRESHOLD_US = 10**15  # ~31 years after boot: larger time_usec values are UNIX time
REBOOT_JUMP_US = 2_000_000  # the clock moving back by more than this is a reboot
AHEAD_JUMP_US = 10_000_000  # a clock reading this far ahead is believed only when the next readings agree
REBOOT_CONFIRM_MESSAGES = 3  # timestamped messages in a row on the new clock before a reboot is believed
REBOOT_MAX_STEP_US = 5_000_000  # successive readings of a claimed new clock are at most this far apart
SEQ_MAX_STEP = 64  # a packet sequence number moving on by 1..this (mod 256) continues the same sender's stream
MAX_REJECT_REASONS = 32  # distinct "TYPE: reason" keys in Decoder.rejected; more go under OTHER_REASONS
OTHER_REASONS = "other reasons"

# ISA troposphere, for pressure altitude.
ISA_P0_PA = 101325.0
ISA_T0_K = 288.15
ISA_LAPSE_KPM = 0.0065
ISA_EXPONENT = 0.190263  # R * L / (g0 * M)


class TimeKind(enum.Enum):
    """What a message's time field holds."""

    BOOT = "boot"  # the flight controller's clock since boot: drives fc_time_us (and shows reboots)
    BOOT_OR_UNSET = "boot, 0 = unset"  # boot clock once known, 0 before (ArduPlane's GPS before its first fix)
    UTC = "utc"  # UNIX time (UTC), 0 while unknown: kept as data, never a clock source
    NONE = "none"  # no time field: stamped with the newest boot-clock time


# (message, autopilot) -> (field, kind); Autopilot.OTHER (no heartbeat yet) is the fallback for every message.
# Measured on ../shared/data/px4-sih-offboard.tlog and arduplane-sitl-guided-attitude.tlog (docs/mavlink.md).
_COMMON: dict[str, tuple[str | None, TimeKind]] = {
    "HEARTBEAT": (None, TimeKind.NONE),
    "SYS_STATUS": (None, TimeKind.NONE),
    "HIGHRES_IMU": ("time_usec", TimeKind.BOOT),
    "RAW_IMU": ("time_usec", TimeKind.BOOT),
    "SCALED_IMU": ("time_boot_ms", TimeKind.BOOT),
    "SCALED_IMU2": ("time_boot_ms", TimeKind.BOOT),
    "SCALED_IMU3": ("time_boot_ms", TimeKind.BOOT),
    "VFR_HUD": (None, TimeKind.NONE),
    "AIRSPEED": (None, TimeKind.NONE),
    "SCALED_PRESSURE": ("time_boot_ms", TimeKind.BOOT),
    "SCALED_PRESSURE2": ("time_boot_ms", TimeKind.BOOT),
    "SCALED_PRESSURE3": ("time_boot_ms", TimeKind.BOOT),
    "ATTITUDE": ("time_boot_ms", TimeKind.BOOT),
    "GLOBAL_POSITION_INT": ("time_boot_ms", TimeKind.BOOT),
    "SYSTEM_TIME": ("time_boot_ms", TimeKind.BOOT),
    # the GPS time field: unknown until the autopilot says who it is, so never a clock source then
    "GPS_RAW_INT": ("time_usec", TimeKind.UTC),
    "GPS2_RAW": ("time_usec", TimeKind.UTC),
}
TIME_FIELDS: dict[Autopilot, dict[str, tuple[str | None, TimeKind]]] = {
    Autopilot.OTHER: _COMMON,
    # ArduPilot: GPS time_usec is the fix time on the boot clock, 0 before the first fix
    Autopilot.ARDUPILOT: {**_COMMON, "GPS_RAW_INT": ("time_usec", TimeKind.BOOT_OR_UNSET),
                          "GPS2_RAW": ("time_usec", TimeKind.BOOT_OR_UNSET)},
    # PX4: GPS time_usec is the receiver's UTC time, 0 until the receiver knows it (always 0 in SIH)
    Autopilot.PX4: _COMMON,
}
# Fields that are data, not a clock, whatever the autopilot: SYSTEM_TIME.time_unix_usec (UTC; 0 in ArduPlane's
# SITL); SERVO_OUTPUT_RAW.time_usec (a uint32 of boot microseconds that wraps after 71.6 min; not decoded).
UTC_FIELDS: dict[str, str] = {"SYSTEM_TIME": "time_unix_usec"}


def time_field(autopilot: Autopilot, msg_type: str) -> tuple[str | None, TimeKind]:
    """Which field of this message is its time, and what kind of time it is, for this autopilot."""
    return TIME_FIELDS[autopilot].get(msg_type, (None, TimeKind.NONE))


StampRule = tuple[str | None, str | None, bool, bool]


def _stamp_rule(autopilot: Autopilot, msg_type: str) -> StampRule:
    """What :meth:`Decoder.stamp` does with a message of this type, from :data:`TIME_FIELDS` and
    :data:`UTC_FIELDS`: (the field kept as UTC data or None, the boot-clock field or None, whether that field is in
    milliseconds, whether 0 there means unset)."""
    name, kind = time_field(autopilot, msg_type)
    utc_name = UTC_FIELDS.get(msg_type)
    if kind is TimeKind.UTC and name is not None:
        utc_name = name
    if name is None or kind in (TimeKind.NONE, TimeKind.UTC):
        return utc_name, None, False, False
    return utc_name, name, name.endswith("_ms"), kind is TimeKind.BOOT_OR_UNSET


def pressure_altitude_m(pressure_pa: float) -> float:
    """ISA pressure altitude for a static pressure (troposphere)."""
    return float(ISA_T0_K / ISA_LAPSE_KPM * (1.0 - (pressure_pa / ISA_P0_PA) ** ISA_EXPONENT))


class BadMessageError(ValueError):
    """A message with a value that cannot be physical; the reason is the text."""


def _finite(*values: float) -> None:
    for v in values:
        if not math.isfinite(v):
            raise BadMessageError("non-finite value")


_isfinite = math.isfinite
_ID_HEARTBEAT = mavlink.MAVLINK_MSG_ID_HEARTBEAT
_AUTOPILOT_INVALID = mavlink.MAV_AUTOPILOT_INVALID
_ARDUPILOT, _PX4 = Autopilot.ARDUPILOT, Autopilot.PX4  # an enum member read from its class costs ~0.2 us in 3.11


def _optional(raw: int, unknown: int, scale: float) -> float | None:
    return None if raw == unknown else raw * scale


class _RebootClaim:
    """Messages that say the flight controller's clock restarted, not yet believed."""

    __slots__ = ("ahead", "count", "first_us", "heartbeat_seen", "last_us")

    def __init__(self, time_us: int, *, ahead: bool = False) -> None:
        self.first_us = self.last_us = time_us
        self.count = 1
        self.heartbeat_seen = False
        self.ahead = ahead


class Decoder:
    """Turns the flight controller's MAVLink messages into samples."""

    def __init__(self) -> None:
        self.fc_system_id: int | None = None
        self.fc_component_id: int | None = None
        self.autopilot = Autopilot.OTHER
        self.fc_time_us = 0
        self.reboots = 0
        self.reboot_claims_rejected = 0
        self.unread = 0  # messages from the flight controller that gave no sample and no rejection
        self.utc_us: int | None = None  # the newest UTC time the flight controller sent (data, not a clock)
        self.utc_offset_us: int | None = None  # UTC minus boot time at that moment
        self._reboot: FcReboot | None = None
        self._claim: _RebootClaim | None = None
        self._last_seq: int | None = None
        self._unsettled = False  # re-locked after a silence: the FC's status waits until its clock is believed
        self.statuses_withheld = 0
        self._seq_moves = False  # the FC's sequence numbers move on (some emulators send 0 always: not a check then)
        self.rejected: collections.Counter[str] = collections.Counter()
        self.decoded: collections.Counter[str] = collections.Counter()
        self._airspeed_present = False
        self._airspeed_healthy = False
        self._airspeed_flags: int | None = None
        self._stamp_rules: dict[str, StampRule] = {}  # per message type, for self.autopilot (cleared on a change)
        self._handlers: dict[int, Callable[[Any], list[Sample]]] = {
            mavlink.MAVLINK_MSG_ID_HEARTBEAT: self._heartbeat,
            mavlink.MAVLINK_MSG_ID_SYS_STATUS: self._sys_status,
            mavlink.MAVLINK_MSG_ID_HIGHRES_IMU: self._highres_imu,
            mavlink.MAVLINK_MSG_ID_RAW_IMU: self._raw_imu,
            mavlink.MAVLINK_MSG_ID_SCALED_IMU: self._scaled_imu(0),
            mavlink.MAVLINK_MSG_ID_SCALED_IMU2: self._scaled_imu(1),
            mavlink.MAVLINK_MSG_ID_SCALED_IMU3: self._scaled_imu(2),
            mavlink.MAVLINK_MSG_ID_GPS_RAW_INT: self._gps(0),
            mavlink.MAVLINK_MSG_ID_GPS2_RAW: self._gps(1),
            mavlink.MAVLINK_MSG_ID_VFR_HUD: self._vfr_hud,
            mavlink.MAVLINK_MSG_ID_AIRSPEED: self._airspeed,
            mavlink.MAVLINK_MSG_ID_SCALED_PRESSURE: self._scaled_pressure(0),
            mavlink.MAVLINK_MSG_ID_SCALED_PRESSURE2: self._scaled_pressure(1),
            mavlink.MAVLINK_MSG_ID_SCALED_PRESSURE3: self._scaled_pressure(2),
            mavlink.MAVLINK_MSG_ID_ATTITUDE: self._attitude,
            mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: self._global_position,
            mavlink.MAVLINK_MSG_ID_SYSTEM_TIME: self._system_time,
        }

    # -- dispatch -----------------------------------------------------------------------------------------------
    def decode(self, msg: Any) -> list[Sample]:
        """Samples from one message; ``[]`` for messages we do not read, from others, or that are bad."""
        if not self._from_autopilot(msg):
            return []
        self._follow_sequence(msg)
        handler = self._handlers.get(msg.get_msgId())
        if handler is None:
            self.unread += 1
            return []
        try:
            samples = handler(msg)
        except (BadMessageError, ValueError, OverflowError) as exc:
            self._reject(f"{msg.get_type()}: {exc}")
            samples = []
        else:
            if self._unsettled or self._claim is not None:
                samples = self._withhold_status_in_doubt(samples)
            if not samples:
                self.unread += 1
        if samples:
            self.decoded[msg.get_type()] += 1
        reboot = self._reboot
        if reboot is None:
            return samples
        self._reboot = None
        return [reboot, *samples]

    def _reject(self, reason: str) -> None:
        if reason not in self.rejected and len(self.rejected) >= MAX_REJECT_REASONS:
            reason = OTHER_REASONS
        self.rejected[reason] += 1

    def _from_autopilot(self, msg: Any) -> bool:
        if msg.get_msgId() == _ID_HEARTBEAT:
            if msg.autopilot == _AUTOPILOT_INVALID:
                return False  # a GCS or another companion
            if self.fc_system_id is None:
                self.fc_system_id = msg.get_srcSystem()
                self.fc_component_id = msg.get_srcComponent()
        if self.fc_system_id is None:
            return True  # before the first autopilot heartbeat, take what comes
        return bool(msg.get_srcSystem() == self.fc_system_id and msg.get_srcComponent() == self.fc_component_id)

    def lock_fc(self, system_id: int, component_id: int) -> None:
        """Decode only this flight controller's messages (the link has locked it, first or again after a loss).

        Locked again after a silence, its status (mode, armed) is held back until its clock is believed (the old
        clock going on, or a reboot confirmed): a flight controller that rebooted while we did not hear it comes
        back in its boot mode, and that is not the pilot leaving our mode."""
        self.fc_system_id, self.fc_component_id = system_id, component_id
        self._unsettled = self.fc_time_us > 0

    def _withhold_status_in_doubt(self, samples: list[Sample]) -> list[Sample]:
        if (self._unsettled or (self._claim is not None and not self._claim.ahead)) and any(
                isinstance(s, FcStatus) for s in samples):
            self.statuses_withheld += 1
            return [s for s in samples if not isinstance(s, FcStatus)]
        return samples

    # -- believable reboots ---------------------------------------------------------------------------------------
    def _follow_sequence(self, msg: Any) -> None:
        """Packet sequence numbers of the flight controller: a reboot claim whose messages do not continue one
        sequence (a forger's interleaved with the real stream) is dropped; a heartbeat that does continues it."""
        seq = int(msg.get_seq())
        last, self._last_seq = self._last_seq, seq
        claim = self._claim
        if last is None:
            return
        if claim is None:
            if seq != last:
                self._seq_moves = True
            return
        if self._seq_moves and not 1 <= (seq - last) % 256 <= SEQ_MAX_STEP:
            self._drop_claim()
        elif msg.get_msgId() == _ID_HEARTBEAT:
            claim.heartbeat_seen = True

    def _drop_claim(self) -> None:
        if self._claim is not None:
            self._claim = None
            self.reboot_claims_rejected += 1

    def _clock_went_back(self, time_us: int) -> int:
        """A time behind the boot clock by more than REBOOT_JUMP_US: a reboot once confirmed, else rejected.

        0 is no time at all (GPS_RAW_INT before the receiver has one): stamped with the current clock, no claim."""
        if time_us == 0:
            return self.fc_time_us
        claim = self._claim
        if (claim is None or claim.ahead or time_us < claim.last_us
                or time_us - claim.last_us > REBOOT_MAX_STEP_US):
            self._drop_claim()
            self._claim = claim = _RebootClaim(time_us)
        else:
            claim.count += 1
            claim.last_us = time_us
        if claim.count < REBOOT_CONFIRM_MESSAGES or not claim.heartbeat_seen:
            raise BadMessageError("clock went back, reboot not confirmed")
        self._claim = None
        self._unsettled = False
        self.reboots += 1
        self._reboot = FcReboot(time_us, self.fc_time_us)
        log.warning("flight controller clock went back %.1f s over %d messages: reboot",
                    (self.fc_time_us - time_us) / 1e6, claim.count)
        self.fc_time_us = time_us
        return time_us

    def _clock_jumped_ahead(self, time_us: int) -> int:
        """A time more than AHEAD_JUMP_US ahead of the boot clock: taken once the next readings agree."""
        claim = self._claim
        if (claim is None or not claim.ahead or time_us < claim.last_us
                or time_us - claim.last_us > REBOOT_MAX_STEP_US):
            self._drop_claim()
            self._claim = claim = _RebootClaim(time_us, ahead=True)
        else:
            claim.count += 1
            claim.last_us = time_us
        if claim.count < REBOOT_CONFIRM_MESSAGES:
            raise BadMessageError("clock jumped ahead, not confirmed")
        self._claim = None
        self._unsettled = False
        log.info("flight controller clock moved on %.1f s (a silence)", (time_us - self.fc_time_us) / 1e6)
        self.fc_time_us = time_us
        return time_us

    def stamp(self, msg: Any) -> int:
        """The boot-clock time of this message (``time_us`` of its samples), by :data:`TIME_FIELDS`.

        Only a boot-clock reading moves the clock (and can show a reboot); UTC is kept as data; 0 in a field that
        may be unset, and a UNIX-sized value in a boot field, stamp the newest boot-clock time instead.
        """
        msg_type = msg.get_type()
        rule = self._stamp_rules.get(msg_type)
        if rule is None:
            rule = self._stamp_rules[msg_type] = _stamp_rule(self.autopilot, msg_type)
        utc_name, clock_name, in_ms, may_be_unset = rule
        if utc_name is not None:
            self._keep_utc(int(getattr(msg, utc_name, 0)))
        if clock_name is None:
            return self.fc_time_us
        raw = int(getattr(msg, clock_name))
        time_us = raw * 1000 if in_ms else raw
        if raw == 0 and may_be_unset:
            return self.fc_time_us  # unset: no clock reading at all
        if time_us >= UNIX_TIME_THRESHOLD_US:
            self._keep_utc(time_us)  # a UNIX time where the boot clock was expected: data, not a clock
            return self.fc_time_us
        # the clock moving on (inline: this runs for nearly every message)
        fc_time_us = self.fc_time_us
        if time_us + REBOOT_JUMP_US < fc_time_us:
            return self._clock_went_back(time_us)
        if fc_time_us and time_us > fc_time_us + AHEAD_JUMP_US:
            return self._clock_jumped_ahead(time_us)
        if self._claim is not None:
            self._drop_claim()
        self._unsettled = False
        if time_us > fc_time_us:
            self.fc_time_us = time_us
        return time_us

    def _keep_utc(self, utc_us: int) -> None:
        if utc_us >= UNIX_TIME_THRESHOLD_US:
            self.utc_us = utc_us
            self.utc_offset_us = utc_us - self.fc_time_us

    # -- status -------------------------------------------------------------------------------------------------
    def _heartbeat(self, msg: Any) -> list[Sample]:
        autopilot = self.autopilot
        if msg.autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA:
            autopilot = _ARDUPILOT
        elif msg.autopilot == mavlink.MAV_AUTOPILOT_PX4:
            autopilot = _PX4
        if autopilot is not self.autopilot:
            self.autopilot = autopilot
            self._stamp_rules.clear()
        custom = int(msg.custom_mode)
        return [
            FcStatus(
                time_us=self.fc_time_us,
                autopilot=self.autopilot,
                mode=modes.mode_name(self.autopilot, custom),
                custom_mode=custom,
                armed=bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED),
                external_control=modes.is_external_control(self.autopilot, custom),
                system_status=int(msg.system_status),
            )
        ]

    def _sys_status(self, msg: Any) -> list[Sample]:
        bit_as = mavlink.MAV_SYS_STATUS_SENSOR_DIFFERENTIAL_PRESSURE
        present, health = msg.onboard_control_sensors_present, msg.onboard_control_sensors_health
        self._airspeed_present = bool(present & bit_as)
        self._airspeed_healthy = bool(present & bit_as and health & bit_as)
        remaining = None if msg.battery_remaining < 0 else msg.battery_remaining / 100.0
        return [
            FcHealth(
                time_us=self.fc_time_us,
                airspeed_present=self._airspeed_present,
                airspeed_healthy=self._airspeed_healthy,
                gps_healthy=bool(health & mavlink.MAV_SYS_STATUS_SENSOR_GPS),
                ahrs_healthy=bool(health & mavlink.MAV_SYS_STATUS_AHRS),
                battery_remaining_frac=remaining,
            )
        ]

    # -- IMU ----------------------------------------------------------------------------------------------------
    def _highres_imu(self, msg: Any) -> list[Sample]:
        if msg.fields_updated and (msg.fields_updated & 0x3F) != 0x3F:
            return []  # this message carries no new accel+gyro (mag or baro only)
        accel = (float(msg.xacc), float(msg.yacc), float(msg.zacc))
        gyro = (float(msg.xgyro), float(msg.ygyro), float(msg.zgyro))
        if not _isfinite(accel[0] + accel[1] + accel[2] + gyro[0] + gyro[1] + gyro[2]):
            _finite(*accel, *gyro)  # the sum of finite values may overflow: each one, then
        return [ImuSample(self.stamp(msg), accel, gyro, int(getattr(msg, "id", 0)))]

    def _milli_imu(self, time_us: int, msg: Any, instance: int) -> list[Sample]:
        accel = (msg.xacc * MG_TO_MPS2, msg.yacc * MG_TO_MPS2, msg.zacc * MG_TO_MPS2)
        gyro = (msg.xgyro * MRAD_TO_RAD, msg.ygyro * MRAD_TO_RAD, msg.zgyro * MRAD_TO_RAD)
        return [ImuSample(time_us, accel, gyro, instance=instance)]

    def _raw_imu(self, msg: Any) -> list[Sample]:
        # ArduPilot fills RAW_IMU with the same scaled units as SCALED_IMU (mG, mrad/s), not ADC counts.
        return self._milli_imu(self.stamp(msg), msg, int(getattr(msg, "id", 0)))

    def _scaled_imu(self, instance: int) -> Callable[[Any], list[Sample]]:
        def handle(msg: Any) -> list[Sample]:
            return self._milli_imu(self.stamp(msg), msg, instance)

        return handle

    # -- GPS ----------------------------------------------------------------------------------------------------
    def _gps(self, instance: int) -> Callable[[Any], list[Sample]]:
        def handle(msg: Any) -> list[Sample]:
            lat, lon = msg.lat * DEGE7_TO_DEG, msg.lon * DEGE7_TO_DEG
            if msg.fix_type >= 2 and not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
                raise BadMessageError("latitude or longitude out of range")
            h_acc = getattr(msg, "h_acc", 0)
            v_acc = getattr(msg, "v_acc", 0)
            vel_acc = getattr(msg, "vel_acc", 0)
            alt_ell = getattr(msg, "alt_ellipsoid", 0)
            return [
                GpsFix(
                    time_us=self.stamp(msg),
                    fix_type=int(msg.fix_type),
                    lat_deg=lat,
                    lon_deg=lon,
                    alt_msl_m=msg.alt * MM_TO_M,
                    ground_speed_mps=_optional(msg.vel, UINT16_UNKNOWN, CM_TO_M),
                    course_rad=_optional(msg.cog, UINT16_UNKNOWN, CDEG_TO_RAD),
                    satellites=None if msg.satellites_visible == UINT8_UNKNOWN else int(msg.satellites_visible),
                    hdop=_optional(msg.eph, UINT16_UNKNOWN, 0.01),
                    vdop=_optional(msg.epv, UINT16_UNKNOWN, 0.01),
                    h_acc_m=h_acc * MM_TO_M if h_acc else None,
                    v_acc_m=v_acc * MM_TO_M if v_acc else None,
                    vel_acc_mps=vel_acc * MM_TO_M if vel_acc else None,
                    alt_ellipsoid_m=alt_ell * MM_TO_M if alt_ell else None,
                    instance=instance,
                )
            ]

        return handle

    # -- air data -----------------------------------------------------------------------------------------------
    def _vfr_hud(self, msg: Any) -> list[Sample]:
        airspeed = float(msg.airspeed)
        _finite(airspeed)
        if not 0.0 <= airspeed < 200.0:
            raise BadMessageError("airspeed out of range")
        if self.autopilot is Autopilot.ARDUPILOT:
            # ArduPlane fills VFR_HUD.airspeed from its AHRS estimate when the sensor is absent or unhealthy.
            healthy = self._airspeed_healthy and (self._airspeed_flags is None or not self._airspeed_flags & 1)
            synthetic = not healthy
        else:
            healthy, synthetic = self._airspeed_healthy or not self._airspeed_present, False
        throttle = int(msg.throttle)
        return [AirData(self.fc_time_us, cas_mps=airspeed, healthy=healthy, synthetic=synthetic, source="VFR_HUD",
                        throttle_frac=throttle / 100.0 if 0 <= throttle <= 100 else None)]

    def _airspeed(self, msg: Any) -> list[Sample]:
        airspeed = float(msg.airspeed)
        _finite(airspeed)
        if not 0.0 <= airspeed < 200.0:
            raise BadMessageError("airspeed out of range")
        self._airspeed_flags = int(msg.flags)
        healthy = not msg.flags & mavlink.AIRSPEED_SENSOR_UNHEALTHY
        return [AirData(self.fc_time_us, cas_mps=airspeed, healthy=healthy, synthetic=False, source="AIRSPEED")]

    def _scaled_pressure(self, instance: int) -> Callable[[Any], list[Sample]]:
        def handle(msg: Any) -> list[Sample]:
            p_pa = float(msg.press_abs) * HPA_TO_PA
            _finite(p_pa, float(msg.press_diff))
            if not 1000.0 < p_pa < 120000.0:
                raise BadMessageError("static pressure out of range")
            return [
                BaroSample(
                    time_us=self.stamp(msg),
                    pressure_pa=p_pa,
                    temperature_k=msg.temperature * CDEGC_TO_K + 273.15,
                    pressure_alt_m=pressure_altitude_m(p_pa),
                    diff_pressure_pa=float(msg.press_diff) * HPA_TO_PA,
                    instance=instance,
                )
            ]

        return handle

    # -- the flight controller's own estimate -------------------------------------------------------------------
    def _attitude(self, msg: Any) -> list[Sample]:
        roll, pitch, yaw = msg.roll, msg.pitch, msg.yaw
        p, q, r = msg.rollspeed, msg.pitchspeed, msg.yawspeed
        if not _isfinite(roll + pitch + yaw + p + q + r):
            _finite(roll, pitch, yaw, p, q, r)  # the sum of finite values may overflow: each one, then
        if abs(roll) > 4.0 or abs(pitch) > 2.0 or abs(yaw) > 7.0:
            raise BadMessageError("attitude angle out of range")
        return [FcAttitude(self.stamp(msg), float(roll), float(pitch), float(yaw), (float(p), float(q), float(r)))]

    def _system_time(self, msg: Any) -> list[Sample]:
        self.stamp(msg)  # the boot clock moves; the UTC time is kept as data
        return []

    def _global_position(self, msg: Any) -> list[Sample]:
        lat, lon = msg.lat * DEGE7_TO_DEG, msg.lon * DEGE7_TO_DEG
        if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
            raise BadMessageError("latitude or longitude out of range")
        return [
            FcPosition(
                time_us=self.stamp(msg),
                lat_deg=lat,
                lon_deg=lon,
                alt_msl_m=msg.alt * MM_TO_M,
                rel_alt_m=msg.relative_alt * MM_TO_M,
                vel_ned_mps=(msg.vx * CM_TO_M, msg.vy * CM_TO_M, msg.vz * CM_TO_M),
                heading_rad=_optional(msg.hdg, UINT16_UNKNOWN, CDEG_TO_RAD),
            )
        ]

"""Which time field of each message is the flight controller's boot clock, per autopilot, on the real recordings:
the decoder replays both shared recordings with zero reboots, and only boot-clock fields move its clock."""

from __future__ import annotations

import itertools
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from companion.mavlink.decode import TIME_FIELDS, Decoder, TimeKind, time_field
from companion.mavlink.tlog import read_tlog
from companion.types import Autopilot, FcReboot, GpsFix

PX4_TLOG = "px4-sih-offboard.tlog"
ARDUPLANE_TLOG = "arduplane-sitl-guided-attitude.tlog"


def _replay(path: Path) -> tuple[Decoder, list[object], list[int]]:
    d = Decoder()
    samples: list[object] = []
    clock: list[int] = []
    for _, msg in read_tlog(path):
        samples.extend(d.decode(msg))
        clock.append(d.fc_time_us)
    return d, samples, clock


def _wire(msg: object, system: int = 1, component: int = 1) -> object:
    codec = mavlink.MAVLink(None, srcSystem=system, srcComponent=component)
    return mavlink.MAVLink(None).parse_buffer(msg.pack(codec))[0]  # type: ignore[attr-defined]


def _hb(autopilot: int) -> object:
    return _wire(mavlink.MAVLink_heartbeat_message(1, autopilot, 129, 0, 4, 3))


def test_px4_recording_decodes_with_zero_reboots(shared_data: Path) -> None:
    d, samples, clock = _replay(shared_data / PX4_TLOG)
    assert d.autopilot is Autopilot.PX4
    assert d.reboots == 0 and not any(isinstance(s, FcReboot) for s in samples)
    assert all(b >= a for a, b in itertools.pairwise(clock)), "the boot clock never goes back"
    fixes = [s for s in samples if isinstance(s, GpsFix)]
    assert len(fixes) == 435  # every GPS_RAW_INT of the file, each with time_usec = 0 (UTC, unknown in SIH)
    # stamped with the newest boot-clock time: the recording's 2.9 .. 57.2 s of boot time
    assert 2_800_000 < fixes[0].time_us < fixes[-1].time_us <= 57_192_000
    assert d.fc_time_us == 57_192_000  # the last ATTITUDE's time_boot_ms
    # SYSTEM_TIME's UTC time is kept as data: 2026-12-13, UTC - boot of the recording's PX4
    assert d.utc_us == 1_797_210_643_418_470
    assert d.utc_offset_us is not None and abs(d.utc_offset_us - (1_797_210_643_418_470 - 57_184_000)) < 20_000


def test_arduplane_recording_decodes_with_zero_reboots(shared_data: Path) -> None:
    d, samples, clock = _replay(shared_data / ARDUPLANE_TLOG)
    assert d.autopilot is Autopilot.ARDUPILOT
    assert d.reboots == 0 and not any(isinstance(s, FcReboot) for s in samples)
    assert all(b >= a for a, b in itertools.pairwise(clock))
    fixes = [s for s in samples if isinstance(s, GpsFix)]
    assert len(fixes) == 1621
    # the first 42 carry time_usec = 0 (no fix yet): unset, stamped with the newest boot time, never 0
    assert all(f.time_us > 0 for f in fixes)
    # SYSTEM_TIME.time_unix_usec is 0 for its first 11 (until the GPS knows the time), then UTC: kept as data
    assert d.utc_us == 1_797_133_269_656_890


def test_the_table_covers_every_decoded_message_for_every_autopilot() -> None:
    decoded = {"HEARTBEAT", "SYS_STATUS", "HIGHRES_IMU", "RAW_IMU", "SCALED_IMU", "SCALED_IMU2", "SCALED_IMU3",
               "GPS_RAW_INT", "GPS2_RAW", "VFR_HUD", "AIRSPEED", "SCALED_PRESSURE", "SCALED_PRESSURE2",
               "SCALED_PRESSURE3", "ATTITUDE", "GLOBAL_POSITION_INT", "SYSTEM_TIME"}
    for autopilot in Autopilot:
        assert decoded <= set(TIME_FIELDS[autopilot]), autopilot
    assert time_field(Autopilot.PX4, "GPS_RAW_INT") == ("time_usec", TimeKind.UTC)
    assert time_field(Autopilot.ARDUPILOT, "GPS_RAW_INT") == ("time_usec", TimeKind.BOOT_OR_UNSET)
    assert time_field(Autopilot.OTHER, "GPS_RAW_INT")[1] is TimeKind.UTC  # unknown autopilot: never a clock
    assert time_field(Autopilot.PX4, "SERVO_OUTPUT_RAW") == (None, TimeKind.NONE)


@pytest.mark.parametrize("gps_time_us", [0, 1_797_210_643_418_470])
def test_px4_gps_time_never_moves_the_clock(gps_time_us: int) -> None:
    d = Decoder()
    d.decode(_hb(mavlink.MAV_AUTOPILOT_PX4))
    d.decode(_wire(mavlink.MAVLink_attitude_message(60_000, 0, 0, 0, 0, 0, 0)))
    for _ in range(5):
        (fix,) = d.decode(_wire(mavlink.MAVLink_gps_raw_int_message(gps_time_us, 3, 1, 1, 0, 1, 1, 1, 1, 10)))
        assert isinstance(fix, GpsFix) and fix.time_us == 60_000_000
    assert d.reboots == 0 and d.fc_time_us == 60_000_000
    assert d.utc_us == (gps_time_us or None)


def test_arduplane_gps_fix_time_is_boot_clock_and_zero_is_unset() -> None:
    d = Decoder()
    d.decode(_hb(mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA))
    d.decode(_wire(mavlink.MAVLink_attitude_message(60_000, 0, 0, 0, 0, 0, 0)))
    (unset,) = d.decode(_wire(mavlink.MAVLink_gps_raw_int_message(0, 1, 0, 0, 0, 1, 1, 1, 1, 0)))
    assert isinstance(unset, GpsFix) and unset.time_us == 60_000_000 and d.reboots == 0
    (fix,) = d.decode(_wire(mavlink.MAVLink_gps_raw_int_message(60_100_000, 3, 1, 1, 0, 1, 1, 1, 1, 10)))
    assert isinstance(fix, GpsFix) and fix.time_us == 60_100_000 and d.fc_time_us == 60_100_000


def test_a_boot_clock_going_back_is_still_seen() -> None:
    """The boot clock going back is still a reboot, once believed (three readings on the new clock and a heartbeat
    among them, as the decoder's reboot belief requires); only UTC and unset fields can never show one."""
    d = Decoder()
    d.decode(_hb(mavlink.MAV_AUTOPILOT_PX4))
    d.decode(_wire(mavlink.MAVLink_attitude_message(60_000, 0, 0, 0, 0, 0, 0)))

    def imu(time_us: int) -> list[object]:
        return d.decode(_wire(mavlink.MAVLink_highres_imu_message(time_us, 0, 0, -9.8, 0, 0, 0, 0, 0, 0, 1013, 0, 0,
                                                                   20, 0x3F)))

    assert imu(1_000_000) == [] and d.reboots == 0
    d.decode(_hb(mavlink.MAV_AUTOPILOT_PX4))
    assert imu(1_020_000) == [] and d.reboots == 0
    out = imu(1_040_000)
    assert d.reboots == 1 and isinstance(out[0], FcReboot)

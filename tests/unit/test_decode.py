"""MAVLink -> samples: every unit conversion, the unknown markers, and bad messages counted and dropped."""

from __future__ import annotations

import math
from typing import Any

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from companion.mavlink.decode import MAX_REJECT_REASONS, OTHER_REASONS, Decoder, pressure_altitude_m
from companion.types import (
    AirData,
    Autopilot,
    BaroSample,
    FcAttitude,
    FcPosition,
    FcReboot,
    FcStatus,
    GpsFix,
    ImuSample,
)

G0 = 9.80665


def _wire(msg: object, system: int = 1, component: int = 1) -> object:
    """Pack and parse, so that the decoder sees what arrives from a socket."""
    codec = mavlink.MAVLink(None, srcSystem=system, srcComponent=component)
    data = msg.pack(codec)  # type: ignore[attr-defined]
    return mavlink.MAVLink(None).parse_buffer(data)[0]


def _hb(custom_mode: int = 15, armed: bool = True, autopilot: int = mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA) -> object:
    base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mavlink.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
    return _wire(mavlink.MAVLink_heartbeat_message(1, autopilot, base, custom_mode, 4, 3))


def _decoder() -> Decoder:
    d = Decoder()
    d.decode(_hb())
    return d


def test_heartbeat_arduplane_guided_armed() -> None:
    (s,) = Decoder().decode(_hb(15, True))
    assert isinstance(s, FcStatus)
    assert (s.autopilot, s.mode, s.armed, s.external_control) == (Autopilot.ARDUPILOT, "GUIDED", True, True)
    (s,) = Decoder().decode(_hb(10, False))
    assert isinstance(s, FcStatus)
    assert (s.mode, s.armed, s.external_control) == ("AUTO", False, False)


def test_heartbeat_px4_offboard() -> None:
    (s,) = Decoder().decode(_hb(6 << 16, True, mavlink.MAV_AUTOPILOT_PX4))
    assert isinstance(s, FcStatus)
    assert (s.autopilot, s.mode, s.external_control) == (Autopilot.PX4, "OFFBOARD", True)


def test_gcs_heartbeats_and_other_systems_are_ignored() -> None:
    d = _decoder()
    gcs = _wire(mavlink.MAVLink_heartbeat_message(6, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 4, 3), system=255)
    assert d.decode(gcs) == []
    other = _wire(mavlink.MAVLink_attitude_message(1000, 0.1, 0.2, 0.3, 0, 0, 0), system=2)
    assert d.decode(other) == []


def test_raw_imu_uses_ardupilot_milli_units() -> None:
    d = _decoder()
    (s,) = d.decode(_wire(mavlink.MAVLink_raw_imu_message(5_000_000, 100, -200, -1000, 10, -20, 30, 0, 0, 0)))
    assert isinstance(s, ImuSample)
    assert s.time_us == 5_000_000
    assert s.accel_frd_mps2 == pytest.approx((0.1 * G0, -0.2 * G0, -G0))
    assert s.gyro_frd_radps == pytest.approx((0.010, -0.020, 0.030))


def test_scaled_imu2_is_instance_1_and_stamped_in_ms() -> None:
    (s,) = _decoder().decode(_wire(mavlink.MAVLink_scaled_imu2_message(1234, 0, 0, -1000, 0, 0, 0, 0, 0, 0)))
    assert isinstance(s, ImuSample)
    assert (s.time_us, s.instance) == (1_234_000, 1)


def test_highres_imu_is_si() -> None:
    msg = mavlink.MAVLink_highres_imu_message(7_000_000, 0.5, 0.0, -9.8, 0.01, 0.02, 0.03, 0, 0, 0, 1000, 0, 0, 20,
                                              0x3F)
    (s,) = _decoder().decode(_wire(msg))
    assert isinstance(s, ImuSample)
    assert s.accel_frd_mps2 == pytest.approx((0.5, 0.0, -9.8))
    mag_only = mavlink.MAVLink_highres_imu_message(7_000_000, 0, 0, 0, 0, 0, 0, 0.2, 0, 0, 1000, 0, 0, 20, 0x1C0)
    assert _decoder().decode(_wire(mag_only)) == []


def test_gps_raw_int_units_and_unknowns() -> None:
    msg = mavlink.MAVLink_gps_raw_int_message(
        9_000_000, 3, -353632610, 1491652300, 584123, 80, 120, 1234, 9000, 12, 600000, 450, 800, 120)
    (s,) = _decoder().decode(_wire(msg))
    assert isinstance(s, GpsFix)
    assert (s.lat_deg, s.lon_deg) == pytest.approx((-35.363261, 149.16523))
    assert s.alt_msl_m == pytest.approx(584.123)
    assert s.ground_speed_mps == pytest.approx(12.34)
    assert s.course_rad == pytest.approx(math.pi / 2)
    assert (s.hdop, s.vdop, s.satellites) == pytest.approx((0.8, 1.2, 12))
    assert (s.h_acc_m, s.v_acc_m, s.vel_acc_mps) == pytest.approx((0.45, 0.8, 0.12))
    unknown = mavlink.MAVLink_gps_raw_int_message(9_000_000, 3, 0, 0, 0, 0xFFFF, 0xFFFF, 0xFFFF, 0xFFFF, 255)
    (u,) = _decoder().decode(_wire(unknown))
    assert isinstance(u, GpsFix)
    assert (u.ground_speed_mps, u.course_rad, u.hdop, u.vdop, u.satellites, u.h_acc_m) == (None,) * 6


def test_gps2_raw_is_instance_1() -> None:
    msg = mavlink.MAVLink_gps2_raw_message(1_000_000, 3, 10, 20, 1000, 100, 100, 500, 0, 10, 0, 0)
    (s,) = _decoder().decode(_wire(msg))
    assert isinstance(s, GpsFix)
    assert s.instance == 1


def test_unix_time_usec_does_not_move_the_boot_clock() -> None:
    d = _decoder()
    d.decode(_wire(mavlink.MAVLink_attitude_message(5000, 0, 0, 0, 0, 0, 0)))
    msg = mavlink.MAVLink_gps_raw_int_message(1_797_133_129_465_118, 3, 1, 1, 0, 1, 1, 1, 1, 10)
    (s,) = d.decode(_wire(msg))
    assert s.time_us == 5_000_000


def _sys_status(airspeed_healthy: bool) -> object:
    bit = mavlink.MAV_SYS_STATUS_SENSOR_DIFFERENTIAL_PRESSURE
    health = bit if airspeed_healthy else 0
    return _wire(mavlink.MAVLink_sys_status_message(bit, bit, health, 0, 12000, 0, 50, 0, 0, 0, 0, 0, 0))


def test_arduplane_synthetic_airspeed_is_detected() -> None:
    d = _decoder()
    d.decode(_sys_status(airspeed_healthy=False))
    (a,) = d.decode(_wire(mavlink.MAVLink_vfr_hud_message(21.5, 20.0, 90, 50, 100.0, 0.0)))
    assert isinstance(a, AirData)
    assert (a.cas_mps, a.tas_mps, a.synthetic, a.healthy) == (21.5, None, True, False)
    d.decode(_sys_status(airspeed_healthy=True))
    (a,) = d.decode(_wire(mavlink.MAVLink_vfr_hud_message(21.5, 20.0, 90, 50, 100.0, 0.0)))
    assert isinstance(a, AirData)
    assert (a.synthetic, a.healthy) == (False, True)
    (b,) = d.decode(_wire(mavlink.MAVLink_airspeed_message(0, 22.0, 2500, 1.2, mavlink.AIRSPEED_SENSOR_UNHEALTHY)))
    assert isinstance(b, AirData)
    assert (b.healthy, b.source) == (False, "AIRSPEED")
    (a,) = d.decode(_wire(mavlink.MAVLink_vfr_hud_message(21.5, 20.0, 90, 50, 100.0, 0.0)))
    assert isinstance(a, AirData)
    assert a.synthetic, "an AIRSPEED flagged unhealthy makes the VFR_HUD value synthetic"


def test_scaled_pressure() -> None:
    (b,) = _decoder().decode(_wire(mavlink.MAVLink_scaled_pressure_message(2000, 1013.25, 0.5, 2000)))
    assert isinstance(b, BaroSample)
    assert (b.pressure_pa, b.diff_pressure_pa, b.temperature_k) == pytest.approx((101325.0, 50.0, 293.15))
    assert b.pressure_alt_m == pytest.approx(0.0, abs=1e-6)
    assert pressure_altitude_m(89874.6) == pytest.approx(1000.0, abs=0.5)  # ISA table: 898.746 hPa at 1000 m


def test_attitude_and_global_position() -> None:
    d = _decoder()
    (a,) = d.decode(_wire(mavlink.MAVLink_attitude_message(3000, 0.1, -0.2, 3.0, 0.01, 0.02, 0.03)))
    assert isinstance(a, FcAttitude)
    assert (a.time_us, a.roll_rad, a.pitch_rad, a.yaw_rad) == pytest.approx((3_000_000, 0.1, -0.2, 3.0))
    msg = mavlink.MAVLink_global_position_int_message(3100, 10, 20, 584000, 100000, 1200, -50, 30, 9000)
    (p,) = d.decode(_wire(msg))
    assert isinstance(p, FcPosition)
    assert p.vel_ned_mps == pytest.approx((12.0, -0.5, 0.3))
    assert (p.alt_msl_m, p.rel_alt_m) == pytest.approx((584.0, 100.0))
    assert p.heading_rad == pytest.approx(math.pi / 2)


@pytest.mark.parametrize(
    "msg",
    [
        mavlink.MAVLink_attitude_message(1000, float("nan"), 0, 0, 0, 0, 0),
        mavlink.MAVLink_attitude_message(1000, float("inf"), 0, 0, 0, 0, 0),
        mavlink.MAVLink_attitude_message(1000, 10.0, 0, 0, 0, 0, 0),
        mavlink.MAVLink_vfr_hud_message(float("nan"), 0, 0, 0, 0, 0),
        mavlink.MAVLink_vfr_hud_message(-5.0, 0, 0, 0, 0, 0),
        mavlink.MAVLink_gps_raw_int_message(1, 3, 950000000, 0, 0, 1, 1, 1, 1, 10),
        mavlink.MAVLink_scaled_pressure_message(1000, 5.0, 0, 0),
        mavlink.MAVLink_highres_imu_message(1, float("nan"), 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0x3F),
    ],
)
def test_bad_values_are_counted_and_dropped(msg: object) -> None:
    d = _decoder()
    assert d.decode(_wire(msg)) == []
    assert sum(d.rejected.values()) == 1


class _Fc:
    """One flight controller's codec, so packet sequence numbers move on as a real one's do."""

    def __init__(self, system: int = 1, component: int = 1) -> None:
        self.codec = mavlink.MAVLink(None, srcSystem=system, srcComponent=component)
        self.parser = mavlink.MAVLink(None)

    def wire(self, msg: Any) -> object:
        data = msg.pack(self.codec)
        self.codec.seq = (self.codec.seq + 1) % 256  # what MAVLink.send does after pack
        return self.parser.parse_buffer(data)[0]

    def att(self, ms: int) -> object:
        return self.wire(mavlink.MAVLink_attitude_message(ms, 0, 0, 0, 0, 0, 0))

    def hb(self) -> object:
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        return self.wire(mavlink.MAVLink_heartbeat_message(1, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, base, 15, 4, 3))


def test_reboot_believed_when_the_new_clock_holds_over_messages_and_a_heartbeat() -> None:
    fc, d = _Fc(), Decoder()
    d.decode(fc.hb())
    d.decode(fc.att(60_000))
    d.decode(fc.att(59_500))  # jitter, not a reboot
    assert d.reboots == 0
    assert d.decode(fc.att(1_000)) == []  # the first message on a new clock: not believed yet
    assert d.decode(fc.att(1_040)) == []
    assert d.decode(fc.hb()) == []  # it continues the sequence; its status waits while the clock is in doubt
    assert d.statuses_withheld == 1
    samples = d.decode(fc.att(1_080))
    assert d.reboots == 1
    assert d.fc_time_us == 1_080_000
    # the reboot is a sample, before the first one on the new clock, so a replay of samples reproduces it
    assert samples[0] == FcReboot(time_us=1_080_000, previous_time_us=60_000_000)
    assert isinstance(samples[1], FcAttitude) and samples[1].time_us == 1_080_000
    assert d.decode(fc.att(1_120))[0].time_us == 1_120_000
    assert d.rejected["ATTITUDE: clock went back, reboot not confirmed"] == 2
    assert d.reboot_claims_rejected == 0


def test_a_lone_message_claiming_an_earlier_boot_time_is_rejected_and_counted() -> None:
    fc, d = _Fc(), Decoder()
    d.decode(fc.hb())
    d.decode(fc.att(60_000))
    assert d.decode(fc.att(1_000)) == []  # forged, or a stray old frame
    assert d.decode(fc.att(60_040))[0].time_us == 60_040_000  # the real clock goes on: the claim is dropped
    assert (d.reboots, d.reboot_claims_rejected, d.fc_time_us) == (0, 1, 60_040_000)
    assert d.rejected["ATTITUDE: clock went back, reboot not confirmed"] == 1


def test_a_lone_far_future_time_does_not_drag_the_clock_forward() -> None:
    fc, d = _Fc(), Decoder()
    d.decode(fc.hb())
    d.decode(fc.att(60_000))
    assert d.decode(fc.att(4_000_000_000)) == []  # forged: 46 days ahead
    assert d.fc_time_us == 60_000_000
    assert d.decode(fc.att(60_040))[0].time_us == 60_040_000  # the real stream is not taken for a reboot
    assert d.reboots == 0 and d.reboot_claims_rejected == 1
    # a real jump ahead (the link back after a 20 s silence) is taken at the third agreeing reading
    assert d.decode(fc.att(80_000)) == [] and d.decode(fc.att(80_040)) == []
    assert d.decode(fc.att(80_080))[0].time_us == 80_080_000
    assert d.fc_time_us == 80_080_000 and d.reboots == 0
    assert d.rejected["ATTITUDE: clock jumped ahead, not confirmed"] == 3


def test_a_reboot_claim_without_a_heartbeat_or_out_of_sequence_is_not_believed() -> None:
    fc, d = _Fc(), Decoder()
    d.decode(fc.hb())
    d.decode(fc.att(60_000))
    for ms in range(1_000, 2_000, 40):  # 25 messages on a new clock but no heartbeat among them
        assert d.decode(fc.att(ms)) == []
    assert d.reboots == 0
    forger = _Fc()  # same ids, its own sequence numbers
    forger.codec.seq = (fc.codec.seq + 128) % 256
    d.decode(forger.hb())  # a heartbeat out of the real sequence: ends the claim instead of confirming it
    assert d.reboot_claims_rejected == 1
    assert d.decode(fc.att(2_000)) == [] and d.reboots == 0


def test_reject_reasons_are_bounded() -> None:
    d = _decoder()
    for k in range(3 * MAX_REJECT_REASONS):  # a peer inventing a new reason with every message
        d._reject(f"ATTITUDE: reason {k}")
    assert len(d.rejected) == MAX_REJECT_REASONS + 1
    assert d.rejected[OTHER_REASONS] == 2 * MAX_REJECT_REASONS
    assert sum(d.rejected.values()) == 3 * MAX_REJECT_REASONS

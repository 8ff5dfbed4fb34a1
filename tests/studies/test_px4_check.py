"""The emulated PX4 against a recording of the real one: its streams and rates, GPS time, and its answers to the
same recorded companion frames (studies/px4_check.py; scripts/compare_px4.py prints the table)."""

from __future__ import annotations

from pathlib import Path

import pytest

from sitl.run import LOOP_HZ
from studies.px4_check import compare, table

REQUIRED = {"HIGHRES_IMU", "ATTITUDE", "ATTITUDE_QUATERNION", "GLOBAL_POSITION_INT", "GPS_RAW_INT", "VFR_HUD",
            "ALTITUDE", "SCALED_PRESSURE", "EXTENDED_SYS_STATE", "SYS_STATUS", "HEARTBEAT"}


def test_emulator_answers_like_px4(shared_data: Path) -> None:
    real, emu = compare(shared_data)
    print("\n" + table(real, emu))
    # the stream set: everything the emulator sends, real PX4 sends too; the required set is there
    assert REQUIRED <= set(emu.rates_hz) <= set(real.rates_hz), set(emu.rates_hz) - set(real.rates_hz)
    assert "RAW_IMU" not in real.rates_hz and "AIRSPEED" not in real.rates_hz
    assert "RAW_IMU" not in emu.rates_hz and "AIRSPEED" not in emu.rates_hz
    # rates within 20 %; ATTITUDE (100 Hz on PX4) is capped by the emulator's 50 Hz loop
    for name, hz in emu.rates_hz.items():
        assert hz == pytest.approx(min(real.rates_hz[name], LOOP_HZ), rel=0.2), name
    # GPS_RAW_INT's time_usec is 0 on both (the receiver's UTC time, unknown in SIH)
    assert real.gps_count > 400 and emu.gps_count > 200
    assert real.gps_time_nonzero == 0 and emu.gps_time_nonzero == 0
    # the same answers to the same companion frames
    assert emu.offboard_ack == real.offboard_ack == 0
    assert emu.modes_after == real.modes_after == ["OFFBOARD", "AUTO.LOITER"]
    assert emu.loiter_ack == real.loiter_ack == 0
    assert real.roll_err_max_deg is not None and emu.roll_err_max_deg is not None
    assert real.roll_err_max_deg < 0.5 and emu.roll_err_max_deg < 0.5
    assert real.pitch_err_max_deg is not None and emu.pitch_err_max_deg is not None
    assert real.pitch_err_max_deg < 0.5 and emu.pitch_err_max_deg < 0.5
    # what the README says PX4 answered the skeleton daemon
    assert emu.refused_results == real.refused_results == {"RAW_IMU": 4, "AIRSPEED": 4}
    assert emu.early_switch == real.early_switch == (2, "Switching to Offboard is currently not available")

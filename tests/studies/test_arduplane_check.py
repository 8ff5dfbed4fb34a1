"""The emulated ArduPlane against a recording of the real one answering the same commands."""

from __future__ import annotations

from pathlib import Path

import pytest

from studies.arduplane_check import LAST_ESTIMATE_ERRORS, compare, table


def test_emulator_answers_like_arduplane(shared_data: Path) -> None:
    real, emu = compare(shared_data)
    print("\n" + table(real, emu))  # shown with pytest -s; scripts/compare_arduplane.py prints the same
    est = LAST_ESTIMATE_ERRORS["replay"]
    print(f"FC estimate against the truth: {est.row()}")
    # the emulator's own estimate through steps, skids and throttle steps (no compass: the yaw follows the course)
    assert 0.0 < est.roll_rms_deg < 1.0 and 0.0 < est.pitch_rms_deg < 1.5 and 0.0 < est.yaw_rms_deg < 3.0
    # what must agree exactly: throttle mapping and slew, yaw-to-rudder, FBWA ignoring setpoints
    assert emu.throttle_pct_at_thrust == pytest.approx(real.throttle_pct_at_thrust, abs=1.0)
    assert emu.throttle_slew_pct_per_s == pytest.approx(real.throttle_slew_pct_per_s, rel=0.05)
    assert emu.rudder_with_yaw45 == pytest.approx(real.rudder_with_yaw45, abs=0.05)
    assert emu.rudder_with_yaw0 == pytest.approx(real.rudder_with_yaw0, abs=0.05)
    assert abs(emu.fbwa_roll_deg or 99) < 5 and abs(real.fbwa_roll_deg or 99) < 5
    # what must come close: the 3 s lapse, the attitude response times
    assert emu.lapse_s == pytest.approx(real.lapse_s, abs=0.3)
    # on the 6-DOF ArduPilot plane with the ArduPlane attitude loop: every response figure within 20 %
    for name in ("roll_rise63_30_s", "roll_rise63_60_s", "pitch_rise63_s", "roll_overshoot_30_deg"):
        assert getattr(emu, name) == pytest.approx(getattr(real, name), rel=0.2), name

"""The heading-and-altitude hold, in numbers: GIVEN errors, WHEN the law runs, THEN this bank, pitch and thrust.

Each expected value is worked by hand from the law's formulas (companion/guidance/hold.py), with the default
parameters written out here, as PX4's guidance tests (NpfgTest) do:
    bank   = clip(atan(V * wrap(psi_t - psi) / tau_psi / g), max_bank)
    climb  = clip((h_t - h) / tau_h, max_climb)
    pitch  = clip(asin(climb / V) + k_pitch * (climb - h_dot) + I_pitch, pitch_min, pitch_max)
    thrust = clip(trim + k_v * (V_t - V) + k_climb * climb + I_thrust, 0, 1)
with V the true airspeed, else the calibrated one, else the ground speed (never below 3 m/s).
"""

from __future__ import annotations

import math

import pytest

from companion.config import HoldConfig
from companion.guidance.hold import HeadingAltitudeHold
from companion.types import HeightDatum, NavOrigin, NavState

G = 9.80665
ORIGIN = NavOrigin(-35.36, 149.16, 100.0, HeightDatum.AMSL)
# the parameters the expectations below are worked with, given to the law explicitly
TAU_PSI_S, MAX_BANK, TAU_H_S, MAX_CLIMB = 4.0, math.radians(30.0), 5.0, 2.0
K_PITCH, K_PITCH_I, PITCH_MIN, PITCH_MAX = math.radians(5.0), math.radians(1.0), math.radians(-15), math.radians(15)
TRIM, K_V, K_CLIMB, K_THRUST_I = 0.45, 0.08, 0.08, 0.02


def nav(t_us: int = 1_000_000, *, yaw_deg: float = 0.0, alt_m: float = 100.0, climb_mps: float = 0.0,
        tas: float | None = None, cas: float | None = None, ground_speed: float = 10.0) -> NavState:
    return NavState(t_us, ORIGIN.lat_deg, ORIGIN.lon_deg, alt_m, (0.0, 0.0, 100.0 - alt_m),
                    (ground_speed, 0.0, -climb_mps), 0.0, 0.0, math.radians(yaw_deg), cas, tas, "test", True, ORIGIN)


def hold(heading_deg: float = 20.0, alt_m: float = 104.0, airspeed: float = 12.0) -> HeadingAltitudeHold:
    return HeadingAltitudeHold(HoldConfig(
        heading_rad=math.radians(heading_deg), alt_msl_m=alt_m, airspeed_mps=airspeed,
        heading_tau_s=TAU_PSI_S, max_bank_rad=MAX_BANK, alt_tau_s=TAU_H_S, max_climb_mps=MAX_CLIMB,
        pitch_min_rad=PITCH_MIN, pitch_max_rad=PITCH_MAX, pitch_per_climb_rad_per_mps=K_PITCH,
        pitch_integral_rad_per_m=K_PITCH_I, thrust_trim=TRIM, thrust_per_mps=K_V, thrust_per_climb=K_CLIMB,
        thrust_integral_per_ms=K_THRUST_I))


def test_small_errors_bank_pitch_and_thrust_in_the_linear_range() -> None:
    # GIVEN 20 deg of heading to the right, 4 m low, level, 15 m/s true airspeed (14 calibrated), 12 m/s asked
    law = hold(heading_deg=20.0, alt_m=104.0, airspeed=12.0)
    # WHEN
    sp = law.update(nav(yaw_deg=0.0, alt_m=100.0, climb_mps=0.0, tas=15.0, cas=14.0)).setpoint
    # THEN bank = atan(15 * (20 deg / 4 s) / g) = 7.60 deg to the right
    bank = math.atan(15.0 * math.radians(20.0) / TAU_PSI_S / G)
    assert sp.roll_rad == pytest.approx(bank, rel=1e-12)
    assert math.degrees(sp.roll_rad) == pytest.approx(7.603, abs=1e-3)
    # climb demand 4 m / 5 s = 0.8 m/s; pitch = asin(0.8 / 15) + 5 deg/(m/s) * 0.8 m/s = 3.06 + 4.00 deg
    pitch = math.asin(0.8 / 15.0) + K_PITCH * 0.8
    assert sp.pitch_rad == pytest.approx(pitch, rel=1e-12)
    assert math.degrees(sp.pitch_rad) == pytest.approx(7.057, abs=1e-3)
    # thrust = 0.45 + 0.08 * (12 - 15) + 0.08 * 0.8 = 0.274
    assert sp.thrust == pytest.approx(TRIM + K_V * (12.0 - 15.0) + K_CLIMB * 0.8, rel=1e-12)
    assert sp.thrust == pytest.approx(0.274, abs=1e-12)
    assert sp.yaw_rad == pytest.approx(math.radians(20.0), rel=1e-12)  # the held heading
    assert sp.time_us == 1_000_000


def test_large_errors_saturate_bank_climb_and_pitch() -> None:
    # GIVEN 170 deg of heading to the left, 50 m high, level, 12 m/s calibrated (no true airspeed)
    law = hold(heading_deg=-170.0, alt_m=50.0, airspeed=12.0)
    # WHEN
    sp = law.update(nav(yaw_deg=0.0, alt_m=100.0, cas=12.0)).setpoint
    # THEN bank = atan(12 * (-170 deg / 4 s) / g) = -69.9 deg, clipped to -30 deg
    assert math.degrees(math.atan(12.0 * math.radians(-170.0) / TAU_PSI_S / G)) < -30.0
    assert sp.roll_rad == pytest.approx(-MAX_BANK, rel=1e-12)
    # climb demand -50 / 5 = -10 m/s, clipped to -2; pitch = asin(-2/12) - 5 deg * 2 = -19.6 deg, clipped to -15
    assert math.degrees(math.asin(-2.0 / 12.0) + K_PITCH * -2.0) == pytest.approx(-19.594, abs=1e-3)
    assert sp.pitch_rad == pytest.approx(PITCH_MIN, rel=1e-12)
    # thrust = 0.45 + 0.08 * 0 + 0.08 * (-2) = 0.29
    assert sp.thrust == pytest.approx(0.29, abs=1e-12)


@pytest.mark.parametrize(("tas", "cas", "ground_speed", "speed"), [
    (15.0, 14.0, 10.0, 15.0),  # true airspeed when known
    (None, 14.0, 10.0, 14.0),  # else calibrated
    (None, None, 10.0, 10.0),  # else ground speed
    (None, None, 1.0, 3.0),  # never below 3 m/s
])
def test_the_speed_in_the_formulas(tas: float | None, cas: float | None, ground_speed: float, speed: float) -> None:
    # GIVEN 20 deg right, at the held height, level; WHEN; THEN bank and thrust follow the speed used
    sp = hold(heading_deg=20.0, alt_m=100.0).update(nav(tas=tas, cas=cas, ground_speed=ground_speed)).setpoint
    assert sp.roll_rad == pytest.approx(math.atan(speed * math.radians(20.0) / TAU_PSI_S / G), rel=1e-12)
    assert sp.thrust == pytest.approx(min(max(TRIM + K_V * (12.0 - speed), 0.0), 1.0), rel=1e-12)
    assert sp.pitch_rad == 0.0


def test_integrators_wind_with_time_and_reset_clears_them() -> None:
    # GIVEN 4 m low and 1 m/s slow (climb error 0.8 m/s, speed error 1 m/s), three steps 0.1 s apart
    law = hold(heading_deg=0.0, alt_m=104.0, airspeed=12.0)
    first, second, third = (law.update(nav(t, alt_m=100.0, tas=11.0)).setpoint
                            for t in (1_000_000, 1_100_000, 1_200_000))
    # THEN the first two are the same (dt = 0, then the integral is added after use), the third has
    # I_pitch = 1 deg/m * 0.8 m/s * 0.1 s and I_thrust = 0.02 * 1 m/s * 0.1 s
    assert second.pitch_rad == first.pitch_rad
    assert third.pitch_rad - first.pitch_rad == pytest.approx(K_PITCH_I * 0.8 * 0.1, rel=1e-9)
    assert third.thrust - first.thrust == pytest.approx(K_THRUST_I * 1.0 * 0.1, rel=1e-9)
    law.reset()
    assert law.update(nav(1_300_000, alt_m=100.0, tas=11.0)).setpoint.pitch_rad == first.pitch_rad


def test_a_long_gap_winds_the_integrators_for_half_a_second_only() -> None:
    law = hold(heading_deg=0.0, alt_m=104.0)
    first = law.update(nav(1_000_000, alt_m=100.0, tas=12.0)).setpoint
    law.update(nav(11_000_000, alt_m=100.0, tas=12.0))  # 10 s later
    third = law.update(nav(11_000_000, alt_m=100.0, tas=12.0)).setpoint
    assert third.pitch_rad - first.pitch_rad == pytest.approx(K_PITCH_I * 0.8 * 0.5, rel=1e-9)
    assert PITCH_MIN < third.pitch_rad < PITCH_MAX

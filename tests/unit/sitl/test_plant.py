"""The point-mass plant behind the Plant protocol: surfaces set rates, trim flies level, Truth's derived fields."""

from __future__ import annotations

import dataclasses
import math

import pytest

from sitl.atmosphere import G0_MPS2, calibrated_airspeed
from sitl.plant import Plant, Surfaces, Truth
from sitl.plant.point_mass import PointMassPlant, load_airframe


def plant() -> PointMassPlant:
    return PointMassPlant.airborne(load_airframe("xb-mia"), 684.0, 12.0, 0.0, (0.0, 0.0, 0.0))


def test_it_is_a_plant() -> None:
    p: Plant = plant()
    assert isinstance(p.truth, Truth)


def test_full_aileron_and_elevator_give_the_airframe_rates() -> None:
    p = plant()
    roll0, pitch0 = p.truth.roll_rad, p.truth.pitch_rad
    t = p.step(0.01, Surfaces(aileron=1.0, elevator=-0.5, throttle=0.5), (0.0, 0.0, 0.0))
    assert t.euler_rates_radps[0] == pytest.approx(math.radians(62.0), rel=1e-12)
    assert t.euler_rates_radps[1] == pytest.approx(-0.5 * math.radians(60.0), rel=1e-12)
    assert t.roll_rad - roll0 == pytest.approx(0.01 * math.radians(62.0), rel=1e-9)
    assert t.pitch_rad - pitch0 == pytest.approx(-0.005 * math.radians(60.0), rel=1e-9)
    # beyond full travel is full travel
    t2 = p.step(0.01, Surfaces(aileron=3.0, throttle=0.5), (0.0, 0.0, 0.0))
    assert t2.euler_rates_radps[0] == pytest.approx(math.radians(62.0), rel=1e-12)


def test_trimmed_flight_holds_height_and_speed_with_centred_surfaces() -> None:
    p = plant()
    pitch, throttle = p.trim(12.0)
    assert math.degrees(pitch) == pytest.approx(3.109, abs=0.001)
    assert throttle == pytest.approx(0.408, abs=0.001)
    for _ in range(1000):  # 10 s
        t = p.step(0.01, Surfaces(0.0, 0.0, 0.0, throttle), (0.0, 0.0, 0.0))
    # the trim ignores the small thrust-line lift, hence a slow 7 mm/s climb and a little speed lost to it
    assert t.alt_msl_m == pytest.approx(684.07, abs=0.01)
    assert t.airspeed_tas_mps == pytest.approx(11.983, abs=0.002)
    assert t.north_m == pytest.approx(119.88, abs=0.01)


def test_truth_derived_fields_in_level_flight_and_in_wind() -> None:
    p = plant()
    throttle = p.trim(12.0)[1]
    wind = (0.0, 3.0, 0.0)
    for _ in range(200):
        t = p.step(0.01, Surfaces(0.0, 0.0, 0.0, throttle), wind)
    # level and nearly unaccelerated (|a| < 4 mm/s^2): the accelerometer reads g tilted by the pitch
    pitch = t.pitch_rad
    fx, fy, fz = t.specific_force_frd_mps2
    assert fx == pytest.approx(G0_MPS2 * math.sin(pitch), abs=5e-3)
    assert fy == pytest.approx(0.0, abs=1e-6)
    assert fz == pytest.approx(-G0_MPS2 * math.cos(pitch), abs=5e-3)
    assert t.airspeed_cas_mps == pytest.approx(calibrated_airspeed(t.airspeed_tas_mps, t.alt_msl_m), rel=1e-15)
    assert t.airspeed_cas_mps == pytest.approx(11.60, abs=0.01)  # 684 m AMSL: sqrt(rho/rho0) = 0.967
    assert t.wind_ned_mps == wind
    assert t.vel_ned_mps[1] == pytest.approx(3.0, abs=1e-9)
    assert t.alpha_rad == pytest.approx(pitch - t.gamma_rad, abs=1e-15)
    assert t.quat[0] == pytest.approx(math.cos(pitch / 2), abs=1e-12)


def test_stamped_changes_the_time_and_nothing_else() -> None:
    t = plant().truth
    s = t.stamped(12.5)
    assert s.time_s == 12.5
    assert dataclasses.replace(s, time_s=t.time_s) == t

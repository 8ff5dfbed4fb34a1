"""The simulator's one earth (sitl/earth.py), checked against companion.geo's WGS-84 over 100 km."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from companion.geo import LocalFrame, ecef_to_geodetic, geodetic_to_ecef
from sitl.earth import LocalLevelFrame, mean_meridian_radius_m, meridian_radius_m, prime_vertical_radius_m
from sitl.plant.point_mass import PointMassPlant
from sitl.run import Simulation
from sitl.scenario import parse_scenario

LAT0, LON0, H0 = -35.363261, 149.165230, 684.0


def ecef(frame: LocalFrame, n: float, e: float, d: float) -> np.ndarray:
    return np.array(geodetic_to_ecef(*frame.to_geodetic(n, e, d)))


@pytest.mark.parametrize(("bearing_deg", "down_m"), [(0.0, 0.0), (90.0, -300.0), (45.0, 50.0), (200.0, -1000.0)])
def test_height_is_the_plants_at_any_distance_up_to_100_km(bearing_deg: float, down_m: float) -> None:
    frame, tangent = LocalLevelFrame(LAT0, LON0, H0), LocalFrame(LAT0, LON0, H0)
    b = math.radians(bearing_deg)
    for dist in np.linspace(0.0, 100e3, 21):
        n, e = dist * math.cos(b), dist * math.sin(b)
        # through companion.geo's ECEF and back: the ellipsoidal height is h0 - d, to a millimetre
        _, _, h = ecef_to_geodetic(*geodetic_to_ecef(*frame.to_geodetic(n, e, down_m)))
        assert h == pytest.approx(H0 - down_m, abs=1e-3)
    # the tangent plane (what the simulator used before) is d^2 / 2R too high at 100 km: 785 m here
    _, _, h_tangent = tangent.to_geodetic(100e3 * math.cos(b), 100e3 * math.sin(b), down_m)
    assert h_tangent - (H0 - down_m) == pytest.approx(100e3**2 / (2 * 6.37e6), rel=0.01)


def test_north_and_east_are_distances_on_the_ellipsoid_over_100_km() -> None:
    """Walk 100 km north and 100 km east in 1 km steps: each step is 1 km of companion.geo's ECEF, to 0.1 mm."""
    frame = LocalLevelFrame(LAT0, LON0, H0)
    for axis in (0, 1):
        prev = ecef(frame, 0.0, 0.0, 0.0)
        for k in range(1, 101):
            step = (k * 1000.0, 0.0) if axis == 0 else (0.0, k * 1000.0)
            here = ecef(frame, *step, 0.0)
            assert float(np.linalg.norm(here - prev)) == pytest.approx(1000.0, abs=1e-4)
            prev = here
    # and 100 km north is the meridian arc: the chord from the origin is 2 (M + h) sin(dlat / 2)
    lat, lon, _ = frame.to_geodetic(100e3, 0.0, 0.0)
    dlat = math.radians(lat - LAT0)
    assert lon == pytest.approx(LON0, abs=1e-12)
    chord = float(np.linalg.norm(ecef(frame, 100e3, 0.0, 0.0) - ecef(frame, 0.0, 0.0, 0.0)))
    m_mean = mean_meridian_radius_m(math.radians(LAT0), math.radians(lat))
    assert chord == pytest.approx(2 * (m_mean + H0) * math.sin(dlat / 2), abs=0.05)
    assert dlat * (m_mean + H0) == pytest.approx(100e3, abs=1e-6)


def test_near_the_origin_it_agrees_with_the_tangent_plane_and_inverts_everywhere() -> None:
    frame, tangent = LocalLevelFrame(LAT0, LON0, H0), LocalFrame(LAT0, LON0, H0)
    # 100 m away the curvature is 1 mm: both mappings give the same point
    for n, e, d in [(100.0, 0.0, 0.0), (0.0, -100.0, 5.0), (70.0, 70.0, -20.0)]:
        a, b = ecef(frame, n, e, d), ecef(tangent, n, e, d)
        assert float(np.linalg.norm(a - b)) < 2e-3
    for n, e, d in [(100e3, -100e3, -500.0), (-3e3, 2e4, 10.0), (0.0, 0.0, 0.0)]:
        assert frame.to_ned(*frame.to_geodetic(n, e, d)) == pytest.approx((n, e, d), abs=1e-6)


def test_radii_of_curvature() -> None:
    assert meridian_radius_m(0.0) == pytest.approx(6335439.327, abs=1e-3)
    assert prime_vertical_radius_m(0.0) == pytest.approx(6378137.0, abs=1e-6)
    assert meridian_radius_m(math.pi / 2) == pytest.approx(prime_vertical_radius_m(math.pi / 2), rel=1e-12)


def test_the_gps_and_the_fcs_position_report_use_the_same_earth_as_the_truth() -> None:
    sc = parse_scenario({"scenario": {"name": "t"}, "sensors": {"gps": {"h_sigma_m": 0.0, "v_sigma_m": 0.0}}},
                        Path("t.toml"), frozenset())
    sim = Simulation(sc)
    assert isinstance(sim.frame, LocalLevelFrame) and sim.sensors.frame is sim.frame and sim.server.frame is sim.frame
    # move the aircraft 45 km east (the plant's state, as after a long hold) and read what the sensors make of it
    assert isinstance(sim.plant, PointMassPlant)
    sim.plant._s.east_m += 45e3
    for _ in range(20):
        sim.step()
    gps = sim.sensors.gps
    assert gps is not None
    assert gps.alt_m == pytest.approx(sim.truth.alt_msl_m, abs=0.3)  # the plant moved on since the fix
    gpi = sim.server.message("GLOBAL_POSITION_INT", sim.time_s)
    assert gpi.alt / 1000.0 == pytest.approx(sim.truth.alt_msl_m, abs=0.001)
    assert gpi.relative_alt / 1000.0 == pytest.approx(sim.truth.alt_msl_m - H0, abs=0.001)

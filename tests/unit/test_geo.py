"""Geodesy and rotations against independent implementations (pymap3d, scipy), to 1 mm and 1e-9 rad."""

from __future__ import annotations

import math

import numpy as np
import pymap3d
import pytest
from scipy.spatial.transform import Rotation

from companion import geo

rng = np.random.default_rng(42)
POINTS = [(float(rng.uniform(-89.9, 89.9)), float(rng.uniform(-180, 180)), float(rng.uniform(-400, 20000)))
          for _ in range(200)]
ANGLES = [(float(rng.uniform(-math.pi, math.pi)), float(rng.uniform(-1.5, 1.5)), float(rng.uniform(-math.pi, math.pi)))
          for _ in range(200)]


def test_wgs84_constants_follow_a_and_b_not_the_seeds_typo() -> None:
    # The seed prints e^2 = 0.006694387999014; WGS84's is 0.00669437999014 (NIMA TR8350.2). From the seed's
    # b, rounded to 0.1 mm, we get it to 1.4e-11: far below a millimetre anywhere on Earth.
    assert pytest.approx(0.00669437999014, abs=1e-10) == geo.WGS84_E2
    assert pytest.approx(0.00673949674228, abs=1e-10) == geo.WGS84_EP2


@pytest.mark.parametrize(("lat", "lon", "h"), POINTS[:50])
def test_geodetic_to_ecef_matches_pymap3d_to_a_millimetre(lat: float, lon: float, h: float) -> None:
    ours = geo.geodetic_to_ecef(lat, lon, h)
    theirs = pymap3d.geodetic2ecef(lat, lon, h)
    assert max(abs(a - b) for a, b in zip(ours, theirs, strict=True)) < 1e-3


def test_ecef_to_geodetic_matches_pymap3d() -> None:
    for lat, lon, h in POINTS:
        x, y, z = pymap3d.geodetic2ecef(lat, lon, h)
        ours = geo.ecef_to_geodetic(x, y, z)
        assert ours[0] == pytest.approx(lat, abs=1e-9)  # 1e-9 deg ~ 0.1 mm
        assert ours[1] == pytest.approx(lon, abs=1e-9)
        assert ours[2] == pytest.approx(h, abs=1e-3)


def test_ecef_to_geodetic_on_the_pole_and_equator() -> None:
    assert geo.ecef_to_geodetic(0.0, 0.0, geo.WGS84_B_M + 10.0) == pytest.approx((90.0, 0.0, 10.0), abs=1e-6)
    assert geo.ecef_to_geodetic(geo.WGS84_A_M, 0.0, 0.0) == pytest.approx((0.0, 0.0, 0.0), abs=1e-6)


def test_local_ned_matches_pymap3d() -> None:
    lat0, lon0, h0 = -35.363261, 149.165230, 584.0
    frame = geo.LocalFrame(lat0, lon0, h0)
    for dn, de, dd in [(1000.0, -2000.0, -150.0), (-5.0, 3.0, 1.0), (20000.0, 15000.0, 300.0)]:
        lat, lon, h = pymap3d.ned2geodetic(dn, de, dd, lat0, lon0, h0)
        assert frame.to_ned(lat, lon, h) == pytest.approx((dn, de, dd), abs=1e-3)
        back = frame.to_geodetic(dn, de, dd)
        assert back[0] == pytest.approx(lat, abs=1e-9)
        assert back[1] == pytest.approx(lon, abs=1e-9)
        assert back[2] == pytest.approx(h, abs=1e-3)


@pytest.mark.parametrize(("roll", "pitch", "yaw"), ANGLES[:60])
def test_rotations_match_scipy(roll: float, pitch: float, yaw: float) -> None:
    ref = Rotation.from_euler("ZYX", [yaw, pitch, roll])  # intrinsic yaw, pitch, roll: aerospace ZYX
    x, y, z, w = ref.as_quat()
    q = geo.euler_to_quat(roll, pitch, yaw)
    sign = 1.0 if q[0] * w >= 0 else -1.0
    assert np.allclose(q, sign * np.array([w, x, y, z]), atol=1e-12)
    assert np.allclose(geo.euler_to_dcm(roll, pitch, yaw), ref.as_matrix(), atol=1e-12)
    assert np.allclose(geo.quat_to_dcm(q), ref.as_matrix(), atol=1e-12)
    assert np.allclose(geo.quat_to_euler(q), (roll, pitch, yaw), atol=1e-9)
    assert np.allclose(geo.dcm_to_euler(ref.as_matrix()), (roll, pitch, yaw), atol=1e-9)


def test_euler_to_dcm_is_seed_1_eq_c2() -> None:
    # body x axis of a 90 deg yaw points east; a 90 deg roll sends body y down
    assert np.allclose(geo.euler_to_dcm(0, 0, math.pi / 2) @ [1, 0, 0], [0, 1, 0], atol=1e-12)
    assert np.allclose(geo.euler_to_dcm(math.pi / 2, 0, 0) @ [0, 1, 0], [0, 0, 1], atol=1e-12)


def test_body_rates_invert_seed_1_eq_c8() -> None:
    for roll, pitch, _ in ANGLES[:50]:
        p, q, r = 0.3, -0.2, 0.5
        # eq. C.8: Euler rates from body rates
        phi_dot = p + q * math.sin(roll) * math.tan(pitch) + r * math.cos(roll) * math.tan(pitch)
        theta_dot = q * math.cos(roll) - r * math.sin(roll)
        psi_dot = (q * math.sin(roll) + r * math.cos(roll)) / math.cos(pitch)
        assert geo.body_rates_from_euler_rates(roll, pitch, phi_dot, theta_dot, psi_dot) == pytest.approx((p, q, r))


def test_wrap_pi() -> None:
    assert geo.wrap_pi(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert geo.wrap_pi(-3 * math.pi / 2) == pytest.approx(math.pi / 2)


def test_quat_normalize_refuses_zero() -> None:
    with pytest.raises(ValueError, match="normalise"):
        geo.quat_normalize((0.0, 0.0, 0.0, 0.0))

"""Round trips and invariants of the geodesy and rotations, over generated inputs."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from companion import geo

lat = st.floats(-89.999, 89.999)
lon = st.floats(-180.0, 180.0)
height = st.floats(-1000.0, 50000.0)
angle = st.floats(-math.pi, math.pi)
pitch = st.floats(-1.55, 1.55)


@settings(max_examples=300, deadline=None)
@given(lat, lon, height)
def test_geodetic_ecef_round_trip(la: float, lo: float, h: float) -> None:
    back = geo.ecef_to_geodetic(*geo.geodetic_to_ecef(la, lo, h))
    assert abs(back[0] - la) < 1e-9
    assert abs(geo.wrap_pi(math.radians(back[1] - lo))) < 1e-10
    assert abs(back[2] - h) < 1e-3


@settings(max_examples=200, deadline=None)
@given(lat, lon, st.floats(-30000, 30000), st.floats(-30000, 30000), st.floats(-3000, 3000))
def test_local_frame_round_trip(la: float, lo: float, n: float, e: float, d: float) -> None:
    frame = geo.LocalFrame(la, lo, 100.0)
    assert np.allclose(frame.to_ned(*frame.to_geodetic(n, e, d)), (n, e, d), atol=1e-3)


@settings(max_examples=300, deadline=None)
@given(angle, pitch, angle)
def test_quaternions_stay_unit_and_round_trip(r: float, p: float, y: float) -> None:
    q = geo.euler_to_quat(r, p, y)
    assert abs(sum(c * c for c in q) - 1.0) < 1e-12
    back = geo.quat_to_euler(q)
    assert all(abs(geo.wrap_pi(a - b)) < 1e-9 for a, b in zip(back, (r, p, y), strict=True))
    dcm = geo.quat_to_dcm(q)
    assert np.allclose(dcm @ dcm.T, np.eye(3), atol=1e-12)
    assert abs(np.linalg.det(dcm) - 1.0) < 1e-12
    q2 = geo.dcm_to_quat(dcm)
    assert abs(abs(float(np.dot(q, q2))) - 1.0) < 1e-9


@settings(max_examples=200, deadline=None)
@given(angle, pitch, angle, angle, pitch, angle)
def test_quaternion_product_composes_rotations(r1: float, p1: float, y1: float, r2: float, p2: float,
                                               y2: float) -> None:
    a, b = geo.euler_to_quat(r1, p1, y1), geo.euler_to_quat(r2, p2, y2)
    ab = geo.quat_multiply(a, b)
    assert abs(sum(c * c for c in ab) - 1.0) < 1e-12
    assert np.allclose(geo.quat_to_dcm(ab), geo.quat_to_dcm(a) @ geo.quat_to_dcm(b), atol=1e-12)

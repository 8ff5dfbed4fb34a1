"""The pass-through estimate: its origin and datum, the geoid separation, airspeeds and each input's freshness."""

from __future__ import annotations

import math

import pytest

from companion.geo import LocalFrame
from companion.nav.passthrough import PassThroughEstimator
from companion.types import AirData, FcAttitude, GpsFix, HeightDatum, NavOrigin

LAT, LON = -35.36, 149.16


def fix(t_us: int, lat: float = LAT, alt_msl: float = 100.0, alt_ell: float | None = None) -> GpsFix:
    return GpsFix(t_us, 3, lat, LON, alt_msl, 12.0, 0.0, 12, 0.8, 1.2, alt_ellipsoid_m=alt_ell)


def att(t_us: int) -> FcAttitude:
    return FcAttitude(t_us, 0.1, 0.05, 0.3, (0.0, 0.0, 0.0))


def test_the_origin_is_the_first_fix_amsl_and_part_of_the_estimate() -> None:
    est = PassThroughEstimator()
    for s in (fix(0, alt_msl=100.0), fix(200_000, lat=LAT + 0.001, alt_msl=105.0), att(200_000)):
        est.update(s)
    nav = est.estimate(200_000)
    assert nav is not None
    assert nav.origin == NavOrigin(LAT, LON, 100.0, HeightDatum.AMSL)
    assert nav.pos_ned_m == pytest.approx(LocalFrame(LAT, LON, 100.0).to_ned(LAT + 0.001, LON, 105.0), abs=1e-9)
    assert nav.pos_ned_m[0] == pytest.approx(110.9, abs=0.5)  # 0.001 deg of latitude, north
    assert nav.pos_ned_m[2] == pytest.approx(-5.0, abs=0.01)  # 5 m up
    assert nav.vel_ned_mps[2] == pytest.approx(-25.0)  # 5 m in 0.2 s


def test_heights_go_into_the_ellipsoidal_frame_with_the_geoid_separation() -> None:
    # GIVEN a receiver that reports both heights: geoid 20 m above the ellipsoid (N = +20 m)
    est = PassThroughEstimator()
    for s in (fix(0, alt_msl=100.0, alt_ell=120.0), fix(200_000, lat=LAT + 0.01, alt_msl=150.0, alt_ell=170.0),
              att(200_000)):
        est.update(s)
    nav = est.estimate(200_000)
    assert nav is not None
    # THEN the origin says AMSL 100 m, and the local maths is done on the ellipsoid: 120 m -> 170 m
    assert nav.origin == NavOrigin(LAT, LON, 100.0, HeightDatum.AMSL)
    assert nav.pos_ned_m == pytest.approx(LocalFrame(LAT, LON, 120.0).to_ned(LAT + 0.01, LON, 170.0), abs=1e-9)
    # using AMSL as if ellipsoidal would be off by N / R of the distance (1.1 km * 20 m / 6371 km = 3.5 mm)
    wrong = LocalFrame(LAT, LON, 100.0).to_ned(LAT + 0.01, LON, 150.0)
    assert abs(wrong[0] - nav.pos_ned_m[0]) == pytest.approx(1109.0 * 20.0 / 6.371e6, rel=0.05)


def test_airspeeds_and_their_own_freshness_limit() -> None:
    est = PassThroughEstimator(max_gps_age_s=2.0, max_attitude_age_s=0.5, max_airspeed_age_s=0.3)
    est.update(fix(0))
    est.update(AirData(0, cas_mps=14.0, healthy=True, synthetic=False, source="AIRSPEED", tas_mps=15.0))
    est.update(att(250_000))
    nav = est.estimate(250_000)
    assert nav is not None and (nav.airspeed_cas_mps, nav.airspeed_tas_mps) == (14.0, 15.0)
    est.update(att(400_000))
    nav = est.estimate(400_000)  # airspeed 0.4 s old, over its 0.3 s limit; GPS 0.4 s, under its own 2 s
    assert nav is not None and (nav.airspeed_cas_mps, nav.airspeed_tas_mps) == (None, None) and nav.healthy
    est.update(AirData(400_000, cas_mps=13.0, healthy=True, synthetic=True, source="VFR_HUD"))
    assert est.estimate(400_000).airspeed_cas_mps is None  # type: ignore[union-attr]  # synthetic: not used


@pytest.mark.parametrize(("att_t_s", "gps_t_s", "healthy"), [(1.9, 0.0, True), (1.4, 0.0, False), (1.9, -0.2, False)])
def test_attitude_and_gps_each_have_their_limit(att_t_s: float, gps_t_s: float, healthy: bool) -> None:
    est = PassThroughEstimator(max_gps_age_s=2.0, max_attitude_age_s=0.5)
    est.update(fix(round((gps_t_s + 0.1) * 1e6)))
    est.update(att(round(att_t_s * 1e6)))
    nav = est.estimate(2_000_000)
    assert nav is not None and nav.healthy is healthy
    assert math.isfinite(nav.pos_ned_m[0])

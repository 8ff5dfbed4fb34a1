"""Seed 1's GPS walks (table 3.4) with our GPS model: the table's statistics, and the fitted profile's walks."""

from __future__ import annotations

from dataclasses import replace

import pytest

from sitl.gps_profiles import PROFILES
from sitl.sensors import GpsParams
from studies import seed1_gps


def test_table_3_4_as_printed() -> None:
    assert len(seed1_gps.TABLE_3_4) == 50
    assert seed1_gps.table_stats(3.13) == pytest.approx((2.7484, 0.5280), abs=5e-4)
    assert seed1_gps.table_stats(4.13) == pytest.approx((2.7684, 0.5601), abs=5e-4)  # the seed's mean, not its std


def test_the_square_walk_closes() -> None:
    side = seed1_gps.WALK_S * seed1_gps.WALK_SPEED_MPS / 4
    n, e, *_ = seed1_gps._square(seed1_gps.WALK_S, side, seed1_gps.WALK_SPEED_MPS)
    assert (n, e) == pytest.approx((0.0, 0.0), abs=1e-9)
    n, e, vn, ve, _ = seed1_gps._square(seed1_gps.WALK_S * 0.375, side, seed1_gps.WALK_SPEED_MPS)
    assert (n, e, vn, ve) == pytest.approx((side, side / 2, 0.0, seed1_gps.WALK_SPEED_MPS))


def test_the_m8_profile_walks_within_the_seeds_one_sigma_band() -> None:
    prof = PROFILES["ublox-m8-open-sky"]
    assert prof.h_sigma_m == pytest.approx(seed1_gps.M8_CEP_M / seed1_gps.CEP_PER_SIGMA, abs=0.01)
    st = seed1_gps.walk_stats(replace(prof, rate_hz=1.0), 50)
    lo, hi = seed1_gps.SEED_MEAN_M - seed1_gps.SEED_STD_M, seed1_gps.SEED_MEAN_M + seed1_gps.SEED_STD_M
    assert lo < st.mean_m < hi
    assert st.mean_m == pytest.approx(seed1_gps.SEED_MEAN_M, abs=0.15)  # fitted to it, 50 runs of noise
    # the spread of independent walks is a zero-mean Gaussian norm's: at least 0.42 of the mean, the seed's 0.20
    assert st.std_m / st.mean_m > 0.4


def test_the_old_defaults_do_not_walk_like_the_seed() -> None:
    st = seed1_gps.walk_stats(replace(GpsParams(), rate_hz=1.0), 50)
    assert st.mean_m < seed1_gps.SEED_MEAN_M - seed1_gps.SEED_STD_M  # 1.1 m: the band test can fail

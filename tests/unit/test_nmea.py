"""NMEA 0183 GGA/RMC with seed 1's sample sentences (table 3.2) and its quality gate."""

from __future__ import annotations

import math

import pytest

from companion.errors import NmeaError
from companion.nmea import Gga, NmeaGps, Rmc, parse, passes_gate

# Seed 1, table 3.2. The seed prints GGA's fix and satellite fields as "2.07"; the checksum *69 holds only for
# "2,07" (quality 2, 7 satellites), as the digest reads it.
GGA = "$GPGGA,211623.00,2551.88362,N,10014.71562,W,2,07,1.43,452.6,M,-16.8,M,,0000*69"
GGA_AS_PRINTED = "$GPGGA,211623.00,2551.88362,N,10014.71562,W,2.07,1.43,452.6,M,-16.8,M,,0000*69"
RMC = "$GPRMC,211623.00,A,2551.88362,N,10014.71562,W,2.750,118.78,060314,,,D*7C"
VTG = "$GPVTG,118.78,T,,M,2.750,N,5.093,K,D*30"


def test_seed_gga() -> None:
    g = parse(GGA)
    assert isinstance(g, Gga)
    assert g.lat_deg == pytest.approx(25 + 51.88362 / 60)
    assert g.lon_deg == pytest.approx(-(100 + 14.71562 / 60))
    assert (g.quality, g.satellites, g.hdop, g.alt_msl_m, g.geoid_sep_m) == (2, 7, 1.43, 452.6, -16.8)
    assert g.utc_s == 21 * 3600 + 16 * 60 + 23


def test_the_seeds_printed_form_fails_its_checksum() -> None:
    with pytest.raises(NmeaError, match="checksum mismatch: computed 6B"):
        parse(GGA_AS_PRINTED)


def test_seed_rmc_and_other_sentences() -> None:
    r = parse(RMC)
    assert isinstance(r, Rmc)
    assert r.valid
    assert r.speed_mps == pytest.approx(2.750 * 1852 / 3600)
    assert r.course_rad == pytest.approx(math.radians(118.78))
    assert parse(VTG) is None


def test_gate_is_hdop_below_2_and_more_than_6_satellites() -> None:
    g = parse(GGA)
    assert isinstance(g, Gga)
    assert passes_gate(g)
    from dataclasses import replace

    assert not passes_gate(replace(g, satellites=6))
    assert not passes_gate(replace(g, hdop=2.0))
    assert not passes_gate(replace(g, quality=0))


@pytest.mark.parametrize("bad", ["GPGGA,1*00", "$GPGGA,211623.00*ZZ", "$GPGGA,211623.00,,N*5C", ""])
def test_malformed(bad: str) -> None:
    with pytest.raises(NmeaError):
        parse(bad)


def test_receiver_combines_rmc_velocity_and_counts_rejects() -> None:
    rx = NmeaGps()
    assert rx.feed(RMC, 1_000_000) is None
    fix = rx.feed(GGA, 1_000_000)
    assert fix is not None
    assert fix.ground_speed_mps == pytest.approx(1.4147, abs=1e-3)
    assert fix.alt_ellipsoid_m == pytest.approx(452.6 - 16.8)
    assert rx.feed(GGA_AS_PRINTED, 2_000_000) is None
    assert rx.rejected == 1

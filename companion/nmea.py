"""An optional directly attached GPS: NMEA 0183 GGA and RMC sentences, checksum verified, seed 1's quality gate.

Seed 1 (chapter 3) reads $GPGGA from a u-blox LEA-5H at 1 Hz and uses a fix only when HDOP < 2 and more than six
satellites are in view. RMC adds ground speed and course. Position fields are ddmm.mmmmm / dddmm.mmmmm.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

from companion.errors import NmeaError
from companion.types import GpsFix

KNOT_MPS = 1852.0 / 3600.0
GATE_MAX_HDOP = 2.0
GATE_MIN_SATELLITES = 7  # "more than 6"


@dataclass(frozen=True, slots=True)
class Gga:
    utc_s: float  # seconds since midnight
    lat_deg: float
    lon_deg: float
    quality: int  # 0 invalid, 1 GPS, 2 DGPS, 4 RTK fixed, 5 RTK float
    satellites: int
    hdop: float
    alt_msl_m: float
    geoid_sep_m: float


@dataclass(frozen=True, slots=True)
class Rmc:
    utc_s: float
    valid: bool
    lat_deg: float
    lon_deg: float
    speed_mps: float | None
    course_rad: float | None


def checksum(body: str) -> int:
    """XOR of every character between '$' and '*'."""
    return functools.reduce(lambda acc, ch: acc ^ ord(ch), body, 0)


def _split(sentence: str) -> list[str]:
    line = sentence.strip()
    if not line.startswith("$") or "*" not in line:
        raise NmeaError(f"not an NMEA sentence: {line[:40]!r}")
    body, _, given = line[1:].rpartition("*")
    try:
        expected = int(given[:2], 16)
    except ValueError as exc:
        raise NmeaError(f"bad checksum field {given!r}") from exc
    if checksum(body) != expected:
        raise NmeaError(f"checksum mismatch: computed {checksum(body):02X}, sentence says {given[:2]}")
    return body.split(",")


def _coord(value: str, hemi: str, degree_digits: int) -> float:
    if not value:
        raise NmeaError("empty coordinate")
    deg = float(value[:degree_digits]) + float(value[degree_digits:]) / 60.0
    if hemi in ("S", "W"):
        deg = -deg
    elif hemi not in ("N", "E"):
        raise NmeaError(f"bad hemisphere {hemi!r}")
    return deg


def _utc(value: str) -> float:
    if len(value) < 6:
        raise NmeaError(f"bad UTC time {value!r}")
    return int(value[0:2]) * 3600 + int(value[2:4]) * 60 + float(value[4:])


def parse(sentence: str) -> Gga | Rmc | None:
    """A GGA or RMC sentence (any talker: GP, GN, GL...); ``None`` for other valid sentences."""
    f = _split(sentence)
    kind = f[0][2:]
    try:
        if kind == "GGA":
            return Gga(
                utc_s=_utc(f[1]),
                lat_deg=_coord(f[2], f[3], 2),
                lon_deg=_coord(f[4], f[5], 3),
                quality=int(f[6] or 0),
                satellites=int(f[7] or 0),
                hdop=float(f[8]) if f[8] else math.inf,
                alt_msl_m=float(f[9] or "nan"),
                geoid_sep_m=float(f[11] or 0.0),
            )
        if kind == "RMC":
            return Rmc(
                utc_s=_utc(f[1]),
                valid=f[2] == "A",
                lat_deg=_coord(f[3], f[4], 2),
                lon_deg=_coord(f[5], f[6], 3),
                speed_mps=float(f[7]) * KNOT_MPS if f[7] else None,
                course_rad=math.radians(float(f[8])) if f[8] else None,
            )
    except (IndexError, ValueError) as exc:
        raise NmeaError(f"malformed {kind} sentence: {exc}") from exc
    return None


def passes_gate(gga: Gga) -> bool:
    """Seed 1's quality gate: a valid fix, HDOP < 2 and more than 6 satellites."""
    return gga.quality > 0 and gga.hdop < GATE_MAX_HDOP and gga.satellites >= GATE_MIN_SATELLITES


class NmeaGps:
    """Combines GGA (position) and RMC (velocity) of the same second into gated GpsFix samples."""

    def __init__(self) -> None:
        self._rmc: Rmc | None = None
        self.rejected = 0

    def feed(self, sentence: str, time_us: int) -> GpsFix | None:
        """A fix for a GGA that passes the gate; ``time_us`` is the flight-controller time it arrived at."""
        try:
            parsed = parse(sentence)
        except NmeaError:
            self.rejected += 1
            return None
        if isinstance(parsed, Rmc):
            self._rmc = parsed if parsed.valid else None
            return None
        if not isinstance(parsed, Gga):
            return None
        if not passes_gate(parsed) or not math.isfinite(parsed.alt_msl_m):
            self.rejected += 1
            return None
        rmc = self._rmc if self._rmc is not None and self._rmc.utc_s == parsed.utc_s else None
        return GpsFix(
            time_us=time_us,
            fix_type=4 if parsed.quality == 2 else 3,
            lat_deg=parsed.lat_deg,
            lon_deg=parsed.lon_deg,
            alt_msl_m=parsed.alt_msl_m,
            ground_speed_mps=rmc.speed_mps if rmc else None,
            course_rad=rmc.course_rad if rmc else None,
            satellites=parsed.satellites,
            hdop=parsed.hdop,
            vdop=None,
            alt_ellipsoid_m=parsed.alt_msl_m + parsed.geoid_sep_m,
        )

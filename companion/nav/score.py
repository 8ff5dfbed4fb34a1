"""Score an estimate against a truth: horizontal position, height and attitude errors (RMS), the same function for
any estimator (ours, the autopilot's), so the figures compare like with like.

Both are tracks of (time_us, lat_deg, lon_deg, alt_m, roll_deg, pitch_deg, yaw_deg) arrays; the estimate is
interpolated linearly to the truth's times (angles unwrapped first), the errors taken in a local flat-earth frame
(WGS-84 radii at the truth's latitude: below 1 mm error over a few km), yaw wrapped to +-180 deg.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

A_WGS84, E2_WGS84 = 6378137.0, 6.69437999014e-3
F64 = NDArray[np.float64]


class TrackLike(Protocol):
    @property
    def time_us(self) -> NDArray[np.int64]: ...
    @property
    def lat_deg(self) -> F64: ...
    @property
    def lon_deg(self) -> F64: ...
    @property
    def alt_m(self) -> F64: ...
    @property
    def roll_deg(self) -> F64: ...
    @property
    def pitch_deg(self) -> F64: ...
    @property
    def yaw_deg(self) -> F64: ...


@dataclass(frozen=True, slots=True)
class Score:
    horizontal_rms_m: float
    height_rms_m: float
    roll_rms_deg: float
    pitch_rms_deg: float
    yaw_rms_deg: float
    samples: int


def _interp_angle(t: F64, ts: F64, deg: F64) -> F64:
    return np.interp(t, ts, np.degrees(np.unwrap(np.radians(deg))))


def score(truth: TrackLike, est: TrackLike, start_us: int, end_us: int) -> Score:
    """RMS errors of ``est`` against ``truth`` at the truth's times in [start_us, end_us]."""
    tt = truth.time_us.astype(float)
    te = est.time_us.astype(float)
    sel = (tt >= max(start_us, te[0])) & (tt <= min(end_us, te[-1]))
    t = tt[sel]
    lat0 = math.radians(float(np.mean(truth.lat_deg[sel])))
    s = math.sin(lat0)
    rn = A_WGS84 * (1 - E2_WGS84) / (1 - E2_WGS84 * s * s) ** 1.5
    re = A_WGS84 / math.sqrt(1 - E2_WGS84 * s * s)
    dn = np.radians(np.interp(t, te, est.lat_deg) - truth.lat_deg[sel]) * rn
    de = np.radians(np.interp(t, te, est.lon_deg) - truth.lon_deg[sel]) * re * math.cos(lat0)
    dh = np.interp(t, te, est.alt_m) - truth.alt_m[sel]

    def ang(e: F64, tr: F64) -> float:
        err = (_interp_angle(t, te, e) - tr + 180.0) % 360.0 - 180.0
        return float(np.sqrt(np.mean(err ** 2)))

    return Score(float(np.sqrt(np.mean(dn ** 2 + de ** 2))), float(np.sqrt(np.mean(dh ** 2))),
                 ang(est.roll_deg, truth.roll_deg[sel]), ang(est.pitch_deg, truth.pitch_deg[sel]),
                 ang(est.yaw_deg, truth.yaw_deg[sel]), int(t.size))


def airborne_window(truth: TrackLike, above_m: float = 5.0) -> tuple[int, int]:
    """First and last truth time more than ``above_m`` above the truth's starting height."""
    up = np.nonzero(truth.alt_m > truth.alt_m[0] + above_m)[0]
    return int(truth.time_us[up[0]]), int(truth.time_us[up[-1]])


@dataclass(frozen=True, slots=True)
class EstimateTrack:
    """An estimator's output sampled at its clock samples (a TrackLike)."""

    time_us: NDArray[np.int64]
    lat_deg: F64
    lon_deg: F64
    alt_m: F64
    roll_deg: F64
    pitch_deg: F64
    yaw_deg: F64


def track_of(rows: list[tuple[int, float, float, float, float, float, float]]) -> EstimateTrack:
    """(time_us, lat, lon, alt, roll rad, pitch rad, yaw rad) rows -> a track in degrees."""
    a = np.array(rows, dtype=float).reshape(-1, 7)
    return EstimateTrack(a[:, 0].astype(np.int64), a[:, 1], a[:, 2], a[:, 3], np.degrees(a[:, 4]),
                         np.degrees(a[:, 5]), np.degrees(a[:, 6]))

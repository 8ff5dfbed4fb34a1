"""A seed-2 tracker (LKF, EKF or UKF) on the GPS fixes: constant velocity in north-east about the nav origin.

Heights going into the local frame are taken in the origin's own datum (the fix's AMSL height for an AMSL origin,
else its ellipsoidal one): only north and east are tracked, and those barely depend on the datum.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from companion.geo import LocalFrame
from companion.types import GpsFix, HeightDatum, NavOrigin, TrackerKind, TrackEstimate

if TYPE_CHECKING:  # the filters (filterpy, and scipy under it) are imported only when a tracker is built
    from companion.nav.trackers import Kind, Tracker

MAX_GAP_US = 5_000_000  # a longer gap restarts the track


FILTERS: dict[TrackerKind, Kind] = {TrackerKind.LKF: "lkf", TrackerKind.EKF: "ekf", TrackerKind.UKF: "ukf"}


class GpsTracker:
    def __init__(self, kind: TrackerKind, accel_sigma_mps2: float, pos_sigma_m: float, vel_sigma_mps: float) -> None:
        if kind not in FILTERS:
            raise ValueError(f"no tracker filter for {kind}")
        from companion.nav.trackers import constant_velocity_ne

        self.kind: Kind = FILTERS[kind]
        self._frame: tuple[NavOrigin, LocalFrame] | None = None
        self._model = constant_velocity_ne(accel_sigma_mps2, pos_sigma_m, vel_sigma_mps)
        self._tracker: Tracker | None = None
        self._last_us = 0

    def reset(self) -> None:
        self._tracker = None

    def update(self, fix: GpsFix, origin: NavOrigin) -> TrackEstimate | None:
        if not fix.has_3d_fix or fix.ground_speed_mps is None or fix.course_rad is None:
            return None
        if self._frame is None or self._frame[0] != origin:
            self._frame = (origin, LocalFrame(origin.lat_deg, origin.lon_deg, origin.height_m))
        height = fix.alt_msl_m
        if origin.datum is HeightDatum.ELLIPSOID and fix.alt_ellipsoid_m is not None:
            height = fix.alt_ellipsoid_m
        n, e, _ = self._frame[1].to_ned(fix.lat_deg, fix.lon_deg, height)
        v = fix.ground_speed_mps
        z = np.array([n, e, v * math.cos(fix.course_rad), v * math.sin(fix.course_rad)])
        if self._tracker is None or not 0 < fix.time_us - self._last_us <= MAX_GAP_US:
            from companion.nav.trackers import make_tracker

            self._tracker = make_tracker(self.kind, self._model, z, np.diag([4.0, 4.0, 1.0, 1.0]))
        else:
            self._tracker.step(z, np.zeros(0), (fix.time_us - self._last_us) * 1e-6)
        self._last_us = fix.time_us
        x, p = self._tracker.x, self._tracker.P
        return TrackEstimate(fix.time_us, self.kind, (float(x[0]), float(x[1])), (float(x[2]), float(x[3])),
                             math.sqrt(max(float(p[0, 0]), float(p[1, 1]))))

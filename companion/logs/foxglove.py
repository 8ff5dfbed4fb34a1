"""Foxglove's well-known message types (the subset we write), as frozen dataclasses, and the frame conversion.

Foxglove's panels recognise a topic by its schema's exact name (``foxglove.LocationFix`` for the Map,
``foxglove.FrameTransform`` and ``foxglove.PoseInFrame`` for the 3D panel, ``foxglove.Log`` for the Log panel). The
schemas we embed are generated from these dataclasses (:mod:`companion.logs.schema`); the tests validate every such
record against the schemas Foxglove publishes. Foxglove's 3D frames are ENU (map) and FLU (base_link); ours are NED
and FRD: :func:`enu_flu_pose` converts once, here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from companion.types import Vec3


@dataclass(frozen=True, slots=True)
class Time:
    """Seconds and nanoseconds (here: on the flight controller's clock, since its boot)."""

    SCHEMA_NAME: ClassVar[str] = "foxglove.Time"
    sec: int
    nsec: int


def fc_time(time_us: int) -> Time:
    t = max(time_us, 0)
    return Time(t // 1_000_000, (t % 1_000_000) * 1000)


@dataclass(frozen=True, slots=True)
class Vector3:
    SCHEMA_NAME: ClassVar[str] = "foxglove.Vector3"
    x: float
    y: float
    z: float


@dataclass(frozen=True, slots=True)
class Quaternion:
    SCHEMA_NAME: ClassVar[str] = "foxglove.Quaternion"
    x: float
    y: float
    z: float
    w: float


@dataclass(frozen=True, slots=True)
class Pose:
    SCHEMA_NAME: ClassVar[str] = "foxglove.Pose"
    position: Vector3
    orientation: Quaternion


@dataclass(frozen=True, slots=True)
class LocationFix:
    """A position on the Earth: latitude, longitude (deg), altitude (m, here AMSL), covariance ENU (m^2)."""

    SCHEMA_NAME: ClassVar[str] = "foxglove.LocationFix"
    timestamp: Time
    frame_id: str
    latitude: float
    longitude: float
    altitude: float
    position_covariance: tuple[float, float, float, float, float, float, float, float, float]
    position_covariance_type: int  # 0 unknown, 1 approximated, 2 diagonal known, 3 known


@dataclass(frozen=True, slots=True)
class FrameTransform:
    """The child frame's pose in the parent frame."""

    SCHEMA_NAME: ClassVar[str] = "foxglove.FrameTransform"
    timestamp: Time
    parent_frame_id: str
    child_frame_id: str
    translation: Vector3
    rotation: Quaternion


@dataclass(frozen=True, slots=True)
class PoseInFrame:
    """A pose in a named frame."""

    SCHEMA_NAME: ClassVar[str] = "foxglove.PoseInFrame"
    timestamp: Time
    frame_id: str
    pose: Pose


@dataclass(frozen=True, slots=True)
class Log:
    """A log line: level 1 debug, 2 info, 3 warning, 4 error, 5 fatal."""

    SCHEMA_NAME: ClassVar[str] = "foxglove.Log"
    timestamp: Time
    level: int
    message: str
    name: str
    file: str
    line: int


LOG_DEBUG, LOG_INFO, LOG_WARNING, LOG_ERROR, LOG_FATAL = 1, 2, 3, 4, 5
NO_COVARIANCE = (0.0,) * 9


def location_fix(time_us: int, frame_id: str, lat_deg: float, lon_deg: float, alt_m: float,
                 h_sigma_m: float | None = None, v_sigma_m: float | None = None) -> LocationFix:
    """A LocationFix with a diagonal ENU covariance when both sigmas are known, else none (type 0)."""
    if h_sigma_m is None or v_sigma_m is None:
        return LocationFix(fc_time(time_us), frame_id, lat_deg, lon_deg, alt_m, NO_COVARIANCE, 0)
    h2, v2 = h_sigma_m * h_sigma_m, v_sigma_m * v_sigma_m
    cov = (h2, 0.0, 0.0, 0.0, h2, 0.0, 0.0, 0.0, v2)
    return LocationFix(fc_time(time_us), frame_id, lat_deg, lon_deg, alt_m, cov, 2)


def enu_flu_pose(pos_ned_m: Vec3, roll_rad: float, pitch_rad: float, yaw_rad: float) -> Pose:
    """Our pose (position NED about the origin; body FRD relative to NED, Euler ZYX) as Foxglove's: position ENU,
    orientation of body FLU relative to ENU as a quaternion {x, y, z, w}.

    R_enu_flu = T R_ned_frd F with T swapping north/east and negating down, and F = diag(1, -1, -1). In Euler
    terms that is roll -> roll, pitch -> -pitch, yaw (from north, clockwise) -> pi/2 - yaw (from east,
    anticlockwise), composed ZYX again.
    """
    n, e, d = pos_ned_m
    r, p, y = roll_rad, -pitch_rad, math.pi / 2.0 - yaw_rad
    cr, sr = math.cos(r / 2.0), math.sin(r / 2.0)
    cp, sp = math.cos(p / 2.0), math.sin(p / 2.0)
    cy, sy = math.cos(y / 2.0), math.sin(y / 2.0)
    q = Quaternion(
        x=sr * cp * cy - cr * sp * sy,
        y=cr * sp * cy + sr * cp * sy,
        z=cr * cp * sy - sr * sp * cy,
        w=cr * cp * cy + sr * sp * sy,
    )
    return Pose(Vector3(e, n, -d), q)

"""WGS84 geodesy (geodetic <-> ECEF <-> local NED) and rotations (quaternion, rotation matrix, Euler ZYX).

Conventions:
- Geodetic: latitude and longitude in degrees, height in metres above the WGS84 ellipsoid.
- Local NED: north, east, down about an origin on the ellipsoid (tangent plane at the origin).
- Quaternions are ``(w, x, y, z)``, Hamilton convention, and rotate body-frame vectors into NED:
  ``v_ned = R(q) v_frd``. This is the MAVLink ``q`` of ATTITUDE_QUATERNION and SET_ATTITUDE_TARGET
  ("LOCAL_NED -> BODY_FRD" in MAVLink's words describes the same rotation as a frame transform).
- Euler angles are aerospace ZYX (yaw psi, then pitch theta, then roll phi); seed 1, eq. C.2.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

# WGS84 constants (seed 1, chapter 3). The seed prints e^2 = 0.006694387999014, one digit off the true
# 0.00669437999014 (it would move heights by ~50 mm and positions by ~0.3 m at mid latitudes): we derive both
# eccentricities from a and b, which the seed prints correctly; its e'^2 = 0.00673949674228 agrees with them.
WGS84_A_M = 6378137.0
WGS84_B_M = 6356752.3142
WGS84_E2 = 1.0 - (WGS84_B_M / WGS84_A_M) ** 2  # first eccentricity squared, 0.00669437999...
WGS84_EP2 = (WGS84_A_M / WGS84_B_M) ** 2 - 1.0  # second eccentricity squared, 0.00673949674...

Quat = tuple[float, float, float, float]
Vec3 = tuple[float, float, float]
Mat3 = npt.NDArray[np.float64]


def geodetic_to_ecef(lat_deg: float, lon_deg: float, h_m: float) -> Vec3:
    """Geodetic to Earth-centred Earth-fixed (seed 1, eq. 3.14): N = a / sqrt(1 - e^2 sin^2 lat)."""
    lat = math.radians(lat_deg)
    lon = math.radians(lon_deg)
    s_lat, c_lat = math.sin(lat), math.cos(lat)
    n = WGS84_A_M / math.sqrt(1.0 - WGS84_E2 * s_lat * s_lat)
    return (
        (n + h_m) * c_lat * math.cos(lon),
        (n + h_m) * c_lat * math.sin(lon),
        (n * (1.0 - WGS84_E2) + h_m) * s_lat,
    )


def ecef_to_geodetic(x_m: float, y_m: float, z_m: float) -> Vec3:
    """ECEF to geodetic, closed form (Zhu 1994 / Heikkinen 1982; exact to well below a millimetre)."""
    a, b, e2, ep2 = WGS84_A_M, WGS84_B_M, WGS84_E2, WGS84_EP2
    p = math.hypot(x_m, y_m)
    lon = math.atan2(y_m, x_m)
    if p < 1e-9:  # on the polar axis
        lat = math.copysign(math.pi / 2.0, z_m)
        return (math.degrees(lat), math.degrees(lon), abs(z_m) - b)
    z2 = z_m * z_m
    f = 54.0 * b * b * z2
    g = p * p + (1.0 - e2) * z2 - e2 * (a * a - b * b)
    c = e2 * e2 * f * p * p / (g * g * g)
    s = (1.0 + c + math.sqrt(c * c + 2.0 * c)) ** (1.0 / 3.0)
    k = s + 1.0 + 1.0 / s
    pp = f / (3.0 * k * k * g * g)
    q = math.sqrt(1.0 + 2.0 * e2 * e2 * pp)
    r0 = -(pp * e2 * p) / (1.0 + q) + math.sqrt(
        max(0.5 * a * a * (1.0 + 1.0 / q) - pp * (1.0 - e2) * z2 / (q * (1.0 + q)) - 0.5 * pp * p * p, 0.0)
    )
    t = p - e2 * r0
    u = math.sqrt(t * t + z2)
    v = math.sqrt(t * t + (1.0 - e2) * z2)
    z0 = b * b * z_m / (a * v)
    h = u * (1.0 - b * b / (a * v))
    lat = math.atan((z_m + ep2 * z0) / p)
    return (math.degrees(lat), math.degrees(lon), h)


def ecef_to_ned_matrix(lat_deg: float, lon_deg: float) -> Mat3:
    """Rotation taking ECEF vector components into NED components at (lat, lon)."""
    lat = math.radians(lat_deg)
    lon = math.radians(lon_deg)
    sl, cl = math.sin(lat), math.cos(lat)
    so, co = math.sin(lon), math.cos(lon)
    return np.array(
        [
            [-sl * co, -sl * so, cl],
            [-so, co, 0.0],
            [-cl * co, -cl * so, -sl],
        ]
    )


class LocalFrame:
    """A local NED tangent frame about a fixed geodetic origin."""

    __slots__ = ("_ecef0", "_r_ne", "alt_m", "lat_deg", "lon_deg")

    def __init__(self, lat_deg: float, lon_deg: float, alt_m: float) -> None:
        self.lat_deg = lat_deg
        self.lon_deg = lon_deg
        self.alt_m = alt_m
        self._ecef0 = np.array(geodetic_to_ecef(lat_deg, lon_deg, alt_m))
        self._r_ne = ecef_to_ned_matrix(lat_deg, lon_deg)

    def to_ned(self, lat_deg: float, lon_deg: float, alt_m: float) -> Vec3:
        d = np.array(geodetic_to_ecef(lat_deg, lon_deg, alt_m)) - self._ecef0
        n, e, dn = self._r_ne @ d
        return (float(n), float(e), float(dn))

    def to_geodetic(self, north_m: float, east_m: float, down_m: float) -> Vec3:
        x, y, z = self._ecef0 + self._r_ne.T @ np.array([north_m, east_m, down_m])
        return ecef_to_geodetic(float(x), float(y), float(z))


def wrap_pi(angle_rad: float) -> float:
    """Wrap an angle to [-pi, pi)."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


def euler_to_quat(roll_rad: float, pitch_rad: float, yaw_rad: float) -> Quat:
    """ZYX Euler angles to a unit quaternion (w, x, y, z) rotating body into NED."""
    cr, sr = math.cos(roll_rad / 2.0), math.sin(roll_rad / 2.0)
    cp, sp = math.cos(pitch_rad / 2.0), math.sin(pitch_rad / 2.0)
    cy, sy = math.cos(yaw_rad / 2.0), math.sin(yaw_rad / 2.0)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


def quat_to_euler(q: Quat) -> Vec3:
    """Unit quaternion (w, x, y, z) to ZYX Euler angles (roll, pitch, yaw); pitch clamped at +-90 deg."""
    w, x, y, z = q
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - x * z))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return (roll, pitch, yaw)


def quat_to_dcm(q: Quat) -> Mat3:
    """Unit quaternion to the rotation matrix R with v_ned = R v_frd."""
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def euler_to_dcm(roll_rad: float, pitch_rad: float, yaw_rad: float) -> Mat3:
    """ZYX Euler angles to the body-to-NED rotation matrix (seed 1, eq. C.2)."""
    sph, cph = math.sin(roll_rad), math.cos(roll_rad)
    sth, cth = math.sin(pitch_rad), math.cos(pitch_rad)
    sps, cps = math.sin(yaw_rad), math.cos(yaw_rad)
    return np.array(
        [
            [cps * cth, cps * sth * sph - sps * cph, cps * sth * cph + sps * sph],
            [sps * cth, sps * sth * sph + cps * cph, sps * sth * cph - cps * sph],
            [-sth, cth * sph, cth * cph],
        ]
    )


def dcm_to_euler(r: Mat3) -> Vec3:
    """Body-to-NED rotation matrix to ZYX Euler angles (roll, pitch, yaw)."""
    roll = math.atan2(float(r[2, 1]), float(r[2, 2]))
    pitch = -math.asin(max(-1.0, min(1.0, float(r[2, 0]))))
    yaw = math.atan2(float(r[1, 0]), float(r[0, 0]))
    return (roll, pitch, yaw)


def dcm_to_quat(r: Mat3) -> Quat:
    """Rotation matrix to a unit quaternion (Shepperd's method), with w >= 0."""
    tr = float(r[0, 0] + r[1, 1] + r[2, 2])
    if tr > 0.0:
        s = math.sqrt(tr + 1.0) * 2.0
        q = (0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s)
    elif r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
        s = math.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2]) * 2.0
        q = ((r[2, 1] - r[1, 2]) / s, 0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s)
    elif r[1, 1] > r[2, 2]:
        s = math.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2]) * 2.0
        q = ((r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s)
    else:
        s = math.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1]) * 2.0
        q = ((r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s)
    w, x, y, z = (float(c) for c in q)
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    return quat_normalize((w, x, y, z))


def quat_multiply(a: Quat, b: Quat) -> Quat:
    """Hamilton product a * b."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


def quat_normalize(q: Quat) -> Quat:
    n = math.sqrt(sum(c * c for c in q))
    if n == 0.0 or not math.isfinite(n):
        raise ValueError(f"cannot normalise quaternion {q}")
    return (q[0] / n, q[1] / n, q[2] / n, q[3] / n)


def body_rates_from_euler_rates(
    roll_rad: float, pitch_rad: float, roll_rate: float, pitch_rate: float, yaw_rate: float
) -> Vec3:
    """Body rates (p, q, r) from Euler angle rates: the inverse of seed 1's orientation equation (eq. C.8)."""
    sph, cph = math.sin(roll_rad), math.cos(roll_rad)
    sth, cth = math.sin(pitch_rad), math.cos(pitch_rad)
    p = roll_rate - yaw_rate * sth
    q = pitch_rate * cph + yaw_rate * sph * cth
    r = -pitch_rate * sph + yaw_rate * cph * cth
    return (p, q, r)

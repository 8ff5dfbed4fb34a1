"""The INS error-state EKF's arithmetic: small functions on numpy arrays, written once, run plain or compiled.

:func:`build` defines every kernel inside one closure with a decorator: the identity gives the plain numpy path (the
readable reference, :data:`PLAIN`), ``numba.njit`` the compiled one (:func:`compiled`, built on first use, only if
numba is installed: the ``[fast]`` extra). Both run the same source, so their results agree to rounding (a test
holds them to 1e-9 relative). Only numpy operations numba supports are used: explicit loops where numpy would
allocate, no fancy indexing, no keyword arguments between kernels. Reductions go through ``@`` (BLAS in both
paths), which keeps the two bit-identical today; ``np.sum`` sums pairwise in numpy and in order in numba, which
alone moved small cross-covariances by ~1e-9 relative when tried.

Layout (Sola 2017, arXiv:1711.02508, sections 5-7; the error attitude is in the body frame, q_true = q x q{dtheta}):

nominal ``x`` (19): quaternion w x y z (body FRD -> NED) 0:4, NED velocity m/s 4:7, NED position m about the origin
7:10, gyro bias rad/s 10:13, accel bias m/s^2 13:16, wind north/east m/s 16:18, baro offset m 18 (baro height minus
true height above the origin).

error ``dx`` (18): dtheta rad 0:3, dv 3:6, dp 6:9, d gyro bias 9:12, d accel bias 12:15, d wind 15:17, d baro
offset 17.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

F64 = NDArray[np.float64]
NX, NE = 19, 18
TH, DV, DP, DBG, DBA, DW, DBB = 0, 3, 6, 9, 12, 15, 17
# Noise parameter vector (see InsConfig): gyro, accel (white, per sqrt(s) as rate noise), gyro-bias, accel-bias,
# wind and baro-offset random walks.
N_GYRO, N_ACC, N_GB, N_AB, N_WIND, N_BARO = 0, 1, 2, 3, 4, 5


@dataclass(frozen=True, slots=True)
class Kernels:
    """One set of kernels (plain or compiled); see the module docstring for their arrays."""

    compiled: bool
    nominal_step: Callable[..., Any]
    predict: Callable[..., Any]
    propagate_many: Callable[..., Any]
    fuse: Callable[..., Any]
    gps_model: Callable[..., Any]
    tas_model: Callable[..., Any]
    sideslip_model: Callable[..., Any]
    baro_model: Callable[..., Any]


def build(jit: Callable[[Any], Any], compiled: bool) -> Kernels:
    """Define the kernels with ``jit`` applied to each (identity = plain)."""

    @jit
    def quat_mul(a: F64, b: F64) -> F64:
        out = np.empty(4)
        out[0] = a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3]
        out[1] = a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2]
        out[2] = a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1]
        out[3] = a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]
        return out

    @jit
    def quat_from_rotvec(r: F64) -> F64:
        """q{r}: the exact exponential of a rotation vector (rad)."""
        angle = np.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2])
        out = np.empty(4)
        if angle < 1e-9:
            out[0] = 1.0
            out[1] = 0.5 * r[0]
            out[2] = 0.5 * r[1]
            out[3] = 0.5 * r[2]
        else:
            s = np.sin(0.5 * angle) / angle
            out[0] = np.cos(0.5 * angle)
            out[1] = s * r[0]
            out[2] = s * r[1]
            out[3] = s * r[2]
        return out

    @jit
    def dcm(q: F64) -> F64:
        """Body -> NED rotation matrix of a unit quaternion."""
        w, x, y, z = q[0], q[1], q[2], q[3]
        r = np.empty((3, 3))
        r[0, 0] = 1.0 - 2.0 * (y * y + z * z)
        r[0, 1] = 2.0 * (x * y - w * z)
        r[0, 2] = 2.0 * (x * z + w * y)
        r[1, 0] = 2.0 * (x * y + w * z)
        r[1, 1] = 1.0 - 2.0 * (x * x + z * z)
        r[1, 2] = 2.0 * (y * z - w * x)
        r[2, 0] = 2.0 * (x * z - w * y)
        r[2, 1] = 2.0 * (y * z + w * x)
        r[2, 2] = 1.0 - 2.0 * (x * x + y * y)
        return r

    @jit
    def skew(v: F64) -> F64:
        s = np.zeros((3, 3))
        s[0, 1] = -v[2]
        s[0, 2] = v[1]
        s[1, 0] = v[2]
        s[1, 2] = -v[0]
        s[2, 0] = -v[1]
        s[2, 1] = v[0]
        return s

    @jit
    def nominal_step(x: F64, gyro: F64, accel: F64, dt: float, g: float) -> None:
        """Advance the nominal state in place by one IMU interval (rates already averaged over it)."""
        wdt, a = np.empty(3), np.empty(3)
        for i in range(3):  # element loops, not array expressions: numba compiles these much faster
            wdt[i] = (gyro[i] - x[10 + i]) * dt
            a[i] = accel[i] - x[13 + i]
        r = dcm(x[0:4])
        acc = r @ a
        acc[2] += g
        for i in range(3):
            x[7 + i] += x[4 + i] * dt + 0.5 * acc[i] * dt * dt
            x[4 + i] += acc[i] * dt
        q = quat_mul(x[0:4], quat_from_rotvec(wdt))
        n = np.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
        for i in range(4):
            x[i] = q[i] / n

    @jit
    def constrain(P: F64, var_min: F64, var_max: F64) -> None:
        """Symmetrise P (average of the triangles) and hold every variance within [var_min, var_max]."""
        n = P.shape[0]
        # in place, no array expression: numba compiles those slowly (6 s for this kernel on this machine)
        pt = P.T.copy()
        P += pt
        P *= 0.5
        d = np.diag(P).copy()
        for i in range(n):
            if d[i] < var_min[i]:
                P[i, i] = var_min[i]
            elif d[i] > var_max[i]:
                # scale the row and column so correlations are kept while the variance is capped
                s = np.sqrt(var_max[i] / d[i])
                for j in range(n):
                    P[i, j] *= s
                    P[j, i] *= s

    @jit
    def predict(x: F64, P: F64, gyro: F64, accel: F64, dt: float, g: float, noise: F64, var_min: F64,
                var_max: F64, frozen: F64) -> None:
        """One IMU prediction: the nominal step, and P <- F P F^T + Q (Sola eq. 269, dt^2 terms dropped).

        ``frozen`` (18, 0 or 1): states held out of the estimate (yaw and horizontal accel bias before the yaw is
        aligned): their cross-covariances are zeroed and their variance is held, so no fusion moves them.
        """
        w, a = np.empty(3), np.empty(3)
        for i in range(3):
            w[i] = gyro[i] - x[10 + i]
            a[i] = accel[i] - x[13 + i]
        r = dcm(x[0:4])
        F = np.eye(NE)
        # dtheta: R^T{w dt} ~ I - [w dt]x, and -I dt from the gyro bias
        sw = skew(w)
        ra = r @ skew(a)
        for i in range(3):
            for j in range(3):
                F[TH + i, TH + j] -= sw[i, j] * dt
                F[DV + i, TH + j] = -ra[i, j] * dt
                F[DV + i, DBA + j] = -r[i, j] * dt
            F[TH + i, DBG + i] = -dt
            F[DP + i, DV + i] = dt
        nominal_step(x, gyro, accel, dt, g)
        Pn = F @ P @ F.T
        qg = noise[N_GYRO] * noise[N_GYRO] * dt * dt
        qa = noise[N_ACC] * noise[N_ACC] * dt * dt
        qgb = noise[N_GB] * noise[N_GB] * dt
        qab = noise[N_AB] * noise[N_AB] * dt
        for i in range(3):
            Pn[TH + i, TH + i] += qg
            Pn[DV + i, DV + i] += qa
            Pn[DBG + i, DBG + i] += qgb
            Pn[DBA + i, DBA + i] += qab
        qw = noise[N_WIND] * noise[N_WIND] * dt
        Pn[DW, DW] += qw
        Pn[DW + 1, DW + 1] += qw
        Pn[DBB, DBB] += noise[N_BARO] * noise[N_BARO] * dt
        for i in range(NE):
            if frozen[i] > 0.5:
                keep = P[i, i]
                for j in range(NE):
                    Pn[i, j] = 0.0
                    Pn[j, i] = 0.0
                Pn[i, i] = keep
        constrain(Pn, var_min, var_max)
        P[:, :] = Pn

    @jit
    def propagate_many(x: F64, imu: F64, start: int, stop: int, g: float) -> None:
        """The output predictor's catch-up: nominal steps over buffered rows ``imu[start:stop]`` (dt, gyro, accel)."""
        for k in range(start, stop):
            nominal_step(x, imu[k, 1:4], imu[k, 4:7], imu[k, 0], g)

    @jit
    def inject(x: F64, dx: F64) -> None:
        """x <- x (+) dx: the attitude multiplicatively, the rest added (the reset Jacobian G is taken as I)."""
        q = quat_mul(x[0:4], quat_from_rotvec(dx[0:3]))
        n = np.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
        for i in range(4):
            x[i] = q[i] / n
        for i in range(3, NE):
            x[i + 1] += dx[i]

    @jit
    def fuse(x: F64, P: F64, innov: F64, H: F64, R: F64, gate: F64, group: F64, var_min: F64, var_max: F64,
             frozen: F64, ratio: F64, accepted: F64) -> int:
        """Sequential scalar fusion of m observations with uncorrelated noise, then one injection.

        Test ratio innov^2 / (gate^2 S) with the prior S (EKF3/EKF2); a group (same ``group`` value) is fused
        only if every member passes. Later scalars see ``innov - H dx`` (the state already corrected by the earlier
        ones), which makes the sequence equal to one batch update. A scalar that would make a variance negative is
        skipped (EKF3). Returns the number fused; ``ratio`` and ``accepted`` (0/1) are written per observation.
        """
        m = innov.shape[0]
        for i in range(m):
            s = H[i] @ P @ H[i] + R[i]
            ratio[i] = innov[i] * innov[i] / (gate[i] * gate[i] * s)
        for i in range(m):
            ok = 1.0
            for j in range(m):
                if group[j] == group[i] and ratio[j] > 1.0:
                    ok = 0.0
            accepted[i] = ok
        dx = np.zeros(NE)
        n_fused = 0
        h, k = np.empty(NE), np.empty(NE)
        for i in range(m):
            if accepted[i] < 0.5:
                continue
            ph = P @ H[i]
            for j in range(NE):  # frozen states: no gain
                f = 1.0 - frozen[j]
                h[j] = H[i, j] * f
                ph[j] *= f
            s = H[i] @ ph + R[i]
            bad = False
            for j in range(NE):
                k[j] = ph[j] / s
                bad = bad or P[j, j] - k[j] * ph[j] < 0.0
            if bad:
                accepted[i] = 0.0
                continue
            e = innov[i] - h @ dx
            for j in range(NE):
                dx[j] += k[j] * e
            kph = np.outer(k, ph)
            P -= kph
            n_fused += 1
        if n_fused > 0:
            constrain(P, var_min, var_max)
            inject(x, dx)
        return n_fused

    @jit
    def gps_model(x: F64, gyro: F64, lever: F64, meas: F64, dt_ahead: float, innov: F64, H: F64) -> None:
        """GPS NE velocity (rows 0:2) and NED position (rows 2:5) at the antenna, lever arm ``lever`` (body, m).

        ``meas`` = (vn, ve, pn, pe, pd). y_pos = p + R l, y_vel = v + R (w x l); H as Sola/Groves: d/dtheta
        -R[l]x and -R[w x l]x, d/dbg R[l]x. ``dt_ahead`` = t_measurement - t_state (s, small): the predicted
        position is moved by v dt_ahead. GPS_RAW_INT has no vertical velocity, so there is no vd row.
        """
        r = dcm(x[0:4])
        w = np.empty(3)
        for i in range(3):
            w[i] = gyro[i] - x[10 + i]
        wl = np.empty(3)
        wl[0] = w[1] * lever[2] - w[2] * lever[1]
        wl[1] = w[2] * lever[0] - w[0] * lever[2]
        wl[2] = w[0] * lever[1] - w[1] * lever[0]
        rwl, rl = r @ wl, r @ lever
        h_th_v = r @ skew(wl)  # negated below
        h_bg_v = r @ skew(lever)
        vel, pos = np.empty(3), np.empty(3)
        for i in range(3):
            vel[i] = x[4 + i] + rwl[i]
            pos[i] = x[7 + i] + rl[i] + x[4 + i] * dt_ahead
        H[:, :] = 0.0
        for i in range(2):
            innov[i] = meas[i] - vel[i]
            H[i, DV + i] = 1.0
            for j in range(3):
                H[i, TH + j] = -h_th_v[i, j]
                H[i, DBG + j] = h_bg_v[i, j]
        for i in range(3):
            innov[2 + i] = meas[2 + i] - pos[i]
            H[2 + i, DP + i] = 1.0
            H[2 + i, DV + i] = dt_ahead
            for j in range(3):
                H[2 + i, TH + j] = -h_bg_v[i, j]  # -R[l]x

    @jit
    def tas_model(x: F64, tas: float, innov: F64, H: F64) -> float:
        """True airspeed |v - [wn, we, 0]| (no vertical wind). Returns the predicted TAS."""
        rel = x[4:7].copy()
        rel[0] -= x[16]
        rel[1] -= x[17]
        pred = float(np.sqrt(rel[0] * rel[0] + rel[1] * rel[1] + rel[2] * rel[2]))
        H[:, :] = 0.0
        innov[0] = tas - pred
        if pred > 1e-3:
            for i in range(3):
                H[0, DV + i] = rel[i] / pred
            H[0, DW] = -rel[0] / pred
            H[0, DW + 1] = -rel[1] / pred
        return pred

    @jit
    def sideslip_model(x: F64, innov: F64, H: F64) -> float:
        """Synthetic sideslip: beta ~ v_air_y / v_air_x in the body frame, observed as 0. Returns v_air_x (m/s).

        v_air_body = R^T (v - wind); with the true attitude R (I + [dtheta]x) its error is [v_air_body]x dtheta.
        """
        r = dcm(x[0:4])
        rel = x[4:7].copy()
        rel[0] -= x[16]
        rel[1] -= x[17]
        vb = r.T @ rel
        H[:, :] = 0.0
        innov[0] = 0.0
        if vb[0] < 1.0:
            return float(vb[0])
        innov[0] = -vb[1] / vb[0]
        d_th = skew(vb)  # d vb / d dtheta
        # d beta = (d vy vx - vy d vx) / vx^2
        for j in range(3):
            H[0, TH + j] = (d_th[1, j] * vb[0] - vb[1] * d_th[0, j]) / (vb[0] * vb[0])
            H[0, DV + j] = (r[j, 1] * vb[0] - vb[1] * r[j, 0]) / (vb[0] * vb[0])
        for j in range(2):
            H[0, DW + j] = -(r[j, 1] * vb[0] - vb[1] * r[j, 0]) / (vb[0] * vb[0])
        return float(vb[0])

    @jit
    def baro_model(x: F64, height_above_origin: float, innov: F64, H: F64) -> None:
        """Baro height above the origin = -p_d + offset."""
        H[:, :] = 0.0
        innov[0] = height_above_origin - (-x[9] + x[18])
        H[0, DP + 2] = -1.0
        H[0, DBB] = 1.0

    return Kernels(compiled, nominal_step, predict, propagate_many, fuse, gps_model, tas_model, sideslip_model,
                   baro_model)


def _identity(f: Any) -> Any:
    return f


PLAIN = build(_identity, compiled=False)
_COMPILED: list[Kernels] = []


def numba_available() -> bool:
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


def compiled() -> Kernels:
    """The numba-compiled kernels (compiled once per process, on first call), or the plain ones without numba."""
    if not _COMPILED:
        try:
            import numba
        except ImportError:
            return PLAIN
        _COMPILED.append(build(numba.njit(cache=False, fastmath=False), compiled=True))
    return _COMPILED[0]

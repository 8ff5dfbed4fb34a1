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
# GPS rows vn, ve, pn, pe, pd are gated in three groups (EKF3): horizontal velocity, horizontal position, height
GPS_GROUPS = np.array([0.0, 0.0, 1.0, 1.0, 2.0])


@dataclass(frozen=True, slots=True)
class Kernels:
    """One set of kernels (plain or compiled); see the module docstring for their arrays."""

    compiled: bool
    nominal_step: Callable[..., Any]
    predict: Callable[..., Any]
    propagate_many: Callable[..., Any]
    fuse: Callable[..., Any]
    gps_fuse: Callable[..., Any]
    air_fuse: Callable[..., Any]
    baro_fuse: Callable[..., Any]
    gps_model: Callable[..., Any]
    tas_model: Callable[..., Any]
    sideslip_model: Callable[..., Any]
    baro_model: Callable[..., Any]


def build(jit: Callable[[Any], Any], compiled: bool) -> Kernels:
    """Define the kernels with ``jit`` applied to each (identity = plain)."""

    # Element-wise primitives over the error state, spelled twice: element loops compiled (numba compiles them
    # fast and runs them without temporaries), one numpy expression plain (Python loops over 18 or 324 elements
    # would cost the default path tens of microseconds). Each element sees the same IEEE operations in the same
    # order in both spellings (no reduction, no FMA: fastmath is off), so the two paths stay bit-identical.
    if compiled:
        @jit
        def axpy(y: F64, a: float, v: F64) -> None:
            """y += a v."""
            for j in range(y.shape[0]):
                y[j] += a * v[j]

        @jit
        def rank1_sub(P: F64, k: F64, ph: F64) -> None:
            """P -= k ph^T."""
            for i in range(P.shape[0]):
                ki = k[i]
                for j in range(P.shape[1]):
                    P[i, j] -= ki * ph[j]

        @jit
        def gain(k: F64, ph: F64, s: float, P: F64) -> bool:
            """k = ph / s; True when a variance would go negative (P_jj - k_j ph_j < 0)."""
            bad = False
            for j in range(k.shape[0]):
                k[j] = ph[j] / s
                bad = bad or P[j, j] - k[j] * ph[j] < 0.0
            return bad

        @jit
        def mask(v: F64, frozen: F64) -> None:
            """v *= 1 - frozen (frozen states get no gain)."""
            for j in range(v.shape[0]):
                v[j] *= 1.0 - frozen[j]

        @jit
        def symmetrise(P: F64) -> None:
            """P <- (P + P^T) / 2."""
            n = P.shape[0]
            for i in range(n):
                for j in range(i + 1, n):
                    v = (P[i, j] + P[j, i]) * 0.5
                    P[i, j] = v
                    P[j, i] = v

        @jit
        def nonzero(row: F64, idx: NDArray[np.int64]) -> int:
            """The indices of the non-zero entries of ``row`` into ``idx``; returns how many."""
            n = 0
            for j in range(row.shape[0]):
                if row[j] != 0.0:
                    idx[n] = j
                    n += 1
            return n

        @jit
        def dot_add(acc: float, a: F64, b: F64, idx: NDArray[np.int64], n: int) -> float:
            """acc + a_j b_j summed in order over j in idx[:n] (a sparse dot product)."""
            for c in range(n):
                acc += a[idx[c]] * b[idx[c]]
            return acc

        @jit
        def dot_sub(acc: float, a: F64, b: F64, idx: NDArray[np.int64], n: int) -> float:
            """acc - a_j b_j subtracted in order over j in idx[:n]."""
            for c in range(n):
                acc -= a[idx[c]] * b[idx[c]]
            return acc

        @jit
        def clamp_diag(P: F64, var_min: F64, var_max: F64) -> None:
            """Hold every variance within [var_min, var_max]; a capped one scales its row and column, so the
            correlations are kept (EKF3's ConstrainVariances caps without)."""
            n = P.shape[0]
            for i in range(n):
                d = P[i, i]
                if d < var_min[i]:
                    P[i, i] = var_min[i]
                elif d > var_max[i]:
                    s = np.sqrt(var_max[i] / d)
                    for j in range(n):
                        P[i, j] *= s
                        P[j, i] *= s
    else:
        def axpy(y: F64, a: float, v: F64) -> None:
            y += a * v

        def rank1_sub(P: F64, k: F64, ph: F64) -> None:
            P -= np.outer(k, ph)

        def gain(k: F64, ph: F64, s: float, P: F64) -> bool:
            np.divide(ph, s, out=k)
            return bool((np.diag(P) - k * ph < 0.0).any())

        def mask(v: F64, frozen: F64) -> None:
            v *= 1.0 - frozen

        def symmetrise(P: F64) -> None:
            P += P.T.copy()
            P *= 0.5

        def nonzero(row: F64, idx: NDArray[np.int64]) -> int:
            nz = np.flatnonzero(row)
            idx[:nz.shape[0]] = nz
            return int(nz.shape[0])

        # Python floats are IEEE doubles: the same products and sums in the same order as the loops above
        def dot_add(acc: float, a: F64, b: F64, idx: NDArray[np.int64], n: int) -> float:
            al, bl = a.tolist(), b.tolist()
            for j in idx[:n].tolist():
                acc += al[j] * bl[j]
            return float(acc)

        def dot_sub(acc: float, a: F64, b: F64, idx: NDArray[np.int64], n: int) -> float:
            al, bl = a.tolist(), b.tolist()
            for j in idx[:n].tolist():
                acc -= al[j] * bl[j]
            return float(acc)

        def clamp_diag(P: F64, var_min: F64, var_max: F64) -> None:
            d, lo, hi = np.diag(P).tolist(), var_min.tolist(), var_max.tolist()  # a capped row leaves d valid
            for i in range(len(d)):
                if d[i] < lo[i]:
                    P[i, i] = lo[i]
                elif d[i] > hi[i]:
                    s = np.sqrt(hi[i] / d[i])
                    P[i, :] *= s
                    P[:, i] *= s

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
        symmetrise(P)
        clamp_diag(P, var_min, var_max)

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
    def fuse_rows(x: F64, P: F64, innov: F64, H: F64, R: F64, gate: F64, group: F64, first: int,
                  var_min: F64, var_max: F64, frozen: F64, ratio: F64, accepted: F64) -> int:
        """Sequential scalar fusion of rows ``first:`` (uncorrelated noise), then one injection.

        Test ratio innov^2 / (gate^2 S) with the prior S (EKF3/EKF2); a group (same ``group`` value) is fused
        only if every member passes. Later scalars see ``innov - H dx`` (the state already corrected by the earlier
        ones, as EKF3 recomputes each innovation from the updated state), which makes the sequence equal to one
        batch update. A scalar that would make a variance negative is skipped (EKF3). H is sparse (at most 7 of 18
        entries in a GPS row), so P H^T is a sum of a few columns of P and every product runs over the non-zero
        entries only; no matrix inverse, no temporary matrix. Returns the number fused; ``ratio`` and
        ``accepted`` (0/1) are written per row (rows before ``first`` untouched).
        """
        m = innov.shape[0]
        ph, k, dx, hm = np.empty(NE), np.empty(NE), np.zeros(NE), np.empty(NE)
        prior = np.zeros((m, NE))  # P H_i^T of the prior, reused by the first row fused (P is unchanged until then)
        idx = np.empty((m, NE), dtype=np.int64)
        nnz = np.zeros(m, dtype=np.int64)
        for i in range(first, m):
            n = nonzero(H[i], idx[i])
            nnz[i] = n
            for c in range(n):
                axpy(prior[i], H[i, idx[i, c]], P[:, idx[i, c]])
            s = dot_add(R[i], H[i], prior[i], idx[i], n)
            ratio[i] = innov[i] * innov[i] / (gate[i] * gate[i] * s)
        for i in range(first, m):
            ok = 1.0
            for j in range(first, m):
                if group[j] == group[i] and ratio[j] > 1.0:
                    ok = 0.0
            accepted[i] = ok
        n_fused = 0
        for i in range(first, m):
            if accepted[i] < 0.5:
                continue
            n = nnz[i]
            ph[:] = prior[i]
            if n_fused > 0:  # P has changed: P H_i^T again
                ph[:] = 0.0
                for c in range(n):
                    axpy(ph, H[i, idx[i, c]], P[:, idx[i, c]])
            mask(ph, frozen)  # frozen states: no gain
            s = dot_add(R[i], H[i], ph, idx[i], n)
            hm[:] = H[i]
            mask(hm, frozen)
            e = dot_sub(innov[i], hm, dx, idx[i], n)
            if gain(k, ph, s, P):
                accepted[i] = 0.0
                continue
            axpy(dx, e, k)
            rank1_sub(P, k, ph)
            n_fused += 1
        if n_fused > 0:
            constrain(P, var_min, var_max)
            inject(x, dx)
        return n_fused

    @jit
    def fuse(x: F64, P: F64, innov: F64, H: F64, R: F64, gate: F64, group: F64, var_min: F64, var_max: F64,
             frozen: F64, ratio: F64, accepted: F64) -> int:
        """:func:`fuse_rows` over all rows of H (any measurement model)."""
        return int(fuse_rows(x, P, innov, H, R, gate, group, 0, var_min, var_max, frozen, ratio, accepted))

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

    @jit
    def gps_fuse(x: F64, P: F64, gyro: F64, lever: F64, meas: F64, var: F64, gates: F64, dt_ahead: float,
                 first: int, var_min: F64, var_max: F64, frozen: F64, out: F64) -> int:
        """One GPS fix in one call: :func:`gps_model`, then :func:`fuse_rows` of rows ``first:`` (0: all five, 2: a
        fix without velocity, position only) gated per group (horizontal velocity, horizontal position, height).

        ``out`` (3, 5), preallocated by the caller: innovations, test ratios and accepted (0/1) per row; the rows
        not fused are zero. Returns the number of scalars fused.
        """
        H = np.empty((5, NE))
        innov, ratio, accepted = out[0], out[1], out[2]
        gps_model(x, gyro, lever, meas, dt_ahead, innov, H)
        for i in range(first):
            innov[i] = 0.0
            ratio[i] = 0.0
            accepted[i] = 0.0
        return int(fuse_rows(x, P, innov, H, var, gates, GPS_GROUPS, first, var_min, var_max, frozen, ratio,
                             accepted))

    @jit
    def air_fuse(x: F64, P: F64, tas: float, noise: F64, min_vx: float, var_min: F64, var_max: F64, frozen: F64,
                 out: F64) -> int:
        """True airspeed, then synthetic sideslip on the corrected state, in one call.

        ``noise`` (4,): TAS variance, TAS gate, sideslip variance, sideslip gate. ``out`` (3, 2), preallocated:
        innovation, test ratio, accepted of the TAS (column 0) and the sideslip (column 1); the sideslip column
        is left as it was when the body-x air velocity is below ``min_vx`` (beta undefined). Returns 1 + 2 x
        (sideslip evaluated) when the TAS was accepted, 2 x (sideslip evaluated) otherwise.
        """
        H = np.empty((1, NE))
        innov, R, gate, ratio, acc = np.empty(1), np.empty(1), np.empty(1), np.empty(1), np.empty(1)
        group = np.zeros(1)
        tas_model(x, tas, innov, H)
        R[0], gate[0] = noise[0], noise[1]
        fuse_rows(x, P, innov, H, R, gate, group, 0, var_min, var_max, frozen, ratio, acc)
        out[0, 0], out[1, 0], out[2, 0] = innov[0], ratio[0], acc[0]
        code = 1 if acc[0] > 0.5 else 0
        if sideslip_model(x, innov, H) < min_vx:
            return code
        R[0], gate[0] = noise[2], noise[3]
        fuse_rows(x, P, innov, H, R, gate, group, 0, var_min, var_max, frozen, ratio, acc)
        out[0, 1], out[1, 1], out[2, 1] = innov[0], ratio[0], acc[0]
        return code + 2

    @jit
    def baro_fuse(x: F64, P: F64, height: float, noise: F64, var_min: F64, var_max: F64, frozen: F64,
                  out: F64) -> int:
        """Baro height in one call; ``noise`` (2,): variance, gate; ``out`` (3,): innovation, ratio, accepted."""
        H = np.empty((1, NE))
        innov, R, gate, ratio, acc = np.empty(1), np.empty(1), np.empty(1), np.empty(1), np.empty(1)
        baro_model(x, height, innov, H)
        R[0], gate[0] = noise[0], noise[1]
        n = int(fuse_rows(x, P, innov, H, R, gate, np.zeros(1), 0, var_min, var_max, frozen, ratio, acc))
        out[0], out[1], out[2] = innov[0], ratio[0], acc[0]
        return n

    return Kernels(compiled, nominal_step, predict, propagate_many, fuse, gps_fuse, air_fuse, baro_fuse, gps_model,
                   tas_model, sideslip_model, baro_model)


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


def warm_up(k: Kernels) -> None:
    """Call every kernel the filter calls once, with the filter's argument types (C-contiguous float64 arrays,
    float and int scalars), so that numba compiles them here and not on their first use. numba compiles a kernel
    on its first call: inside the daemon's loop that first IMU sample, and later the first GPS fix, stalled the
    loop for the whole compile (22.5 s and 12.3 s in one SITL flight over UDP here, over a minute under load),
    long enough for the link to be declared lost and for SIGTERM to wait unanswered."""
    g = 9.80665
    x = np.zeros(NX)
    x[0] = 1.0
    x[4] = 15.0
    P = np.eye(NE) * 0.1
    lo, hi, frozen = np.full(NE, 1e-12), np.full(NE, 1e6), np.zeros(NE)
    imu = np.zeros((2, 7))
    imu[:, 0], imu[:, 6] = 0.01, -g
    row = imu[0]
    k.nominal_step(x, row[1:4], row[4:7], 0.01, g)
    k.predict(x, P, row[1:4], row[4:7], row[0], g, np.full(6, 0.01), lo, hi, frozen)
    k.propagate_many(x, imu, 0, 2, g)
    meas, var = np.array([15.0, 0.0, 0.0, 0.0, 0.0]), np.ones(5)
    k.gps_fuse(x, P, row[1:4], np.zeros(3), meas, var, np.full(5, 5.0), 0.001, 0, lo, hi, frozen, np.zeros((3, 5)))
    k.air_fuse(x, P, 15.0, np.array([1.0, 5.0, 0.03, 5.0]), 1.0, lo, hi, frozen, np.zeros((3, 2)))
    k.baro_fuse(x, P, 0.0, np.array([9.0, 5.0]), lo, hi, frozen, np.zeros(3))


def compiled() -> Kernels:
    """The numba-compiled kernels (compiled once per process, on first call, all at once: :func:`warm_up`), or the
    plain ones without numba."""
    if not _COMPILED:
        try:
            import numba
        except ImportError:
            return PLAIN
        kernels = build(numba.njit(cache=False, fastmath=False), compiled=True)
        warm_up(kernels)
        _COMPILED.append(kernels)
    return _COMPILED[0]

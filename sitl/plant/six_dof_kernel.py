"""The 6-DOF's ``step`` compiled with numba (the ``fast`` extra): the same equations as ``SixDofModel.derivative``,
``loads`` and ``AeroModel.forces_moments`` (sitl/plant/six_dof.py, aero.py), fused into one function over plain
floats, RK4 substeps, surface slew and quaternion renormalisation included. The Python model stays the reference
(trim, linearised modes, energy); tests/unit/test_six_dof_kernel.py holds this one to it step by step.

One 20 ms loop (4 RK4 steps of 5 ms) costs ~130 us in Python, ~5 us here. Compiled on first use (cached on disk by
numba, so a later process loads it); without numba the plant runs the Python model. ``SITL_NO_NUMBA=1`` forces that.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from typing import Any

import numpy as np

from sitl.atmosphere import G0_MPS2

# Indices into the parameter vector built by :func:`params`.
(S, B, C, CL0, CL_A, CL_Q, CL_DE, CD_P, CD_Q, CD_DE, INDUCED, CM0, CM_A, CM_Q, CM_DE, STALL_A0, STALL_M,
 CY0, CELL0, CN0, REF0, LINEAR, PROP, K_MOTOR, MAX_THRUST, MASS, I0, INV0, N_PARAMS) = (
    0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 23, 29, 35, 38, 39, 40, 41, 42, 43, 52, 61)


def params(model: Any) -> np.ndarray:
    """The model's constants as one float vector (``model``: a SixDofModel)."""
    a = model.aero_model
    p = np.zeros(N_PARAMS)
    p[S], p[B], p[C] = a.s, a.b, a.c
    p[CL0], p[CL_A], p[CL_Q], p[CL_DE] = a.cl0, a.cl_alpha, a.cl_q, a.cl_de
    p[CD_P], p[CD_Q], p[CD_DE], p[INDUCED] = a.cd_p, a.cd_q, a.cd_de, a.induced
    p[CM0:CM0 + 4] = a.cm
    p[STALL_A0], p[STALL_M] = a.stall_a0, a.stall_m
    p[CY0:CY0 + 6], p[CELL0:CELL0 + 6], p[CN0:CN0 + 6] = a.cy, a.cell, a.cn
    p[REF0:REF0 + 3] = a.ref
    p[LINEAR] = 1.0 if a.model_linear else 0.0
    p[PROP], p[K_MOTOR], p[MAX_THRUST] = a.prop, a.k_motor, a.max_thrust
    p[MASS] = model.mass_kg
    p[I0:I0 + 9] = model._i
    p[INV0:INV0 + 9] = model._inv
    return p


def _derivative(x: np.ndarray, out: np.ndarray, p: np.ndarray, da: float, de: float, dr: float, throttle: float,
                wn: float, we: float, wd: float, rho: float, pg: float, qg: float, rg: float, aero: bool,
                thrust: bool) -> None:
    q0, q1, q2, q3 = x[6], x[7], x[8], x[9]
    u, v, w, pr, qr, rr = x[3], x[4], x[5], x[10], x[11], x[12]
    r11 = q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3
    r12 = 2 * (q1 * q2 - q0 * q3)
    r13 = 2 * (q1 * q3 + q0 * q2)
    r21 = 2 * (q1 * q2 + q0 * q3)
    r22 = q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3
    r23 = 2 * (q2 * q3 - q0 * q1)
    r31 = 2 * (q1 * q3 - q0 * q2)
    r32 = 2 * (q2 * q3 + q0 * q1)
    r33 = q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3
    # the air-relative body velocity: v_b - R^T wind
    ur = u - (r11 * wn + r21 * we + r31 * wd)
    vr = v - (r12 * wn + r22 * we + r32 * wd)
    wr = w - (r13 * wn + r23 * we + r33 * wd)
    va = math.sqrt(ur * ur + vr * vr + wr * wr)
    fx = fy = fz = mx = my = mz = 0.0
    if aero and va >= 0.1:
        alpha = math.atan2(wr, ur)
        beta = math.asin(max(-1.0, min(1.0, vr / va)))
        qs = 0.5 * rho * va * va * p[S]
        b, c = p[B], p[C]
        ph, qh, rh = b * (pr - pg) / (2.0 * va), c * (qr - qg) / (2.0 * va), b * (rr - rg) / (2.0 * va)
        m_, a0 = p[STALL_M], p[STALL_A0]
        e1 = math.exp(min(700.0, -m_ * (alpha - a0)))
        e2 = math.exp(min(700.0, m_ * (alpha + a0)))
        sigma = (1.0 + e1 + e2) / ((1.0 + e1) * (1.0 + e2))
        cl_lin = p[CL0] + p[CL_A] * alpha
        sa, ca = math.sin(alpha), math.cos(alpha)
        cl = (1.0 - sigma) * cl_lin + sigma * 2.0 * math.copysign(1.0, alpha) * sa * sa * ca
        cd = p[CD_P] + (1.0 - sigma) * cl_lin * cl_lin * p[INDUCED] + sigma * 2.0 * abs(sa) ** 3
        cl += p[CL_Q] * qh + p[CL_DE] * de
        cd += p[CD_Q] * qh + p[CD_DE] * abs(de)
        fx = qs * (-cd * ca + cl * sa)
        fz = qs * (-cd * sa - cl * ca)
        y, e, n = CY0, CELL0, CN0
        fy = qs * (p[y] + p[y + 1] * beta + p[y + 2] * ph + p[y + 3] * rh + p[y + 4] * da + p[y + 5] * dr)
        mx = qs * b * (p[e] + p[e + 1] * beta + p[e + 2] * ph + p[e + 3] * rh + p[e + 4] * da + p[e + 5] * dr)
        my = qs * c * (p[CM0] + p[CM0 + 1] * alpha + p[CM0 + 2] * qh + p[CM0 + 3] * de)
        mz = qs * b * (p[n] + p[n + 1] * beta + p[n + 2] * ph + p[n + 3] * rh + p[n + 4] * da + p[n + 5] * dr)
        rx, ry, rz = p[REF0], p[REF0 + 1], p[REF0 + 2]
        mx += ry * fz - rz * fy
        my += rz * fx - rx * fz
        mz += rx * fy - ry * fx
    if thrust:
        if p[LINEAR] != 0.0:
            fx += p[MAX_THRUST] * throttle
        else:
            k = p[K_MOTOR] * throttle
            fx += rho * p[PROP] * (k * k - va * va)
    inv_m = 1.0 / p[MASS]
    i = I0
    hx = p[i] * pr + p[i + 1] * qr + p[i + 2] * rr
    hy = p[i + 3] * pr + p[i + 4] * qr + p[i + 5] * rr
    hz = p[i + 6] * pr + p[i + 7] * qr + p[i + 8] * rr
    tx = mx - (qr * hz - rr * hy)
    ty = my - (rr * hx - pr * hz)
    tz = mz - (pr * hy - qr * hx)
    k = INV0
    g = G0_MPS2
    out[0] = r11 * u + r12 * v + r13 * w
    out[1] = r21 * u + r22 * v + r23 * w
    out[2] = r31 * u + r32 * v + r33 * w
    out[3] = rr * v - qr * w + fx * inv_m + g * r31
    out[4] = pr * w - rr * u + fy * inv_m + g * r32
    out[5] = qr * u - pr * v + fz * inv_m + g * r33
    out[6] = 0.5 * (-q1 * pr - q2 * qr - q3 * rr)
    out[7] = 0.5 * (q0 * pr + q2 * rr - q3 * qr)
    out[8] = 0.5 * (q0 * qr - q1 * rr + q3 * pr)
    out[9] = 0.5 * (q0 * rr + q1 * qr - q2 * pr)
    out[10] = p[k] * tx + p[k + 1] * ty + p[k + 2] * tz
    out[11] = p[k + 3] * tx + p[k + 4] * ty + p[k + 5] * tz
    out[12] = p[k + 6] * tx + p[k + 7] * ty + p[k + 8] * tz


def _jit() -> Callable[[Any], Any] | None:
    if os.environ.get("SITL_NO_NUMBA", "") not in ("", "0"):
        return None
    try:
        import numba
    except ImportError:
        return None
    jit: Callable[[Any], Any] = numba.njit(cache=True, fastmath=False)
    return jit


JIT = _jit()  # lazy: numba compiles (or loads from its cache) at the first call
_DERIV: Callable[..., None] = JIT(_derivative) if JIT is not None else _derivative


def _step(x: np.ndarray, surf: np.ndarray, cmd: np.ndarray, travel: np.ndarray, rate: np.ndarray, p: np.ndarray,
          n: int, h: float, lag: float, throttle: float, wn: float, we: float, wd: float, rho: float, pg: float,
          qg: float, rg: float, aero: bool, thrust: bool) -> None:
    """n RK4 steps of h in place on x (13) and surf (3, rad), as SixDofPlant.step's Python loop."""
    deriv = _DERIV
    k1 = np.empty(13)
    k2 = np.empty(13)
    k3 = np.empty(13)
    k4 = np.empty(13)
    xs = np.empty(13)
    for _ in range(n):
        for j in range(3):  # the actuators: lag, then slew, within the travel
            target = max(-travel[j], min(travel[j], cmd[j]))
            step_max = rate[j] * h
            surf[j] = surf[j] + max(-step_max, min(step_max, lag * (target - surf[j])))
        da, de, dr = surf[0], surf[1], surf[2]
        deriv(x, k1, p, da, de, dr, throttle, wn, we, wd, rho, pg, qg, rg, aero, thrust)
        for j in range(13):
            xs[j] = x[j] + 0.5 * h * k1[j]
        deriv(xs, k2, p, da, de, dr, throttle, wn, we, wd, rho, pg, qg, rg, aero, thrust)
        for j in range(13):
            xs[j] = x[j] + 0.5 * h * k2[j]
        deriv(xs, k3, p, da, de, dr, throttle, wn, we, wd, rho, pg, qg, rg, aero, thrust)
        for j in range(13):
            xs[j] = x[j] + h * k3[j]
        deriv(xs, k4, p, da, de, dr, throttle, wn, we, wd, rho, pg, qg, rg, aero, thrust)
        h6 = h / 6.0
        for j in range(13):
            x[j] = x[j] + h6 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
        qn = 1.0 / math.sqrt(x[6] * x[6] + x[7] * x[7] + x[8] * x[8] + x[9] * x[9])
        for j in range(6, 10):
            x[j] *= qn


_COMPILED: list[Callable[..., None] | None] = []


def compiled_step() -> Callable[..., None] | None:
    """The compiled step, or None without numba. Its machine code is compiled, or loaded from numba's cache, here,
    once per process (about a second: numba's import and the cache's load), by a call that takes no step, with the
    argument types ``SixDofPlant.step`` passes: so that second is spent when a plant is built, not in the first
    step of a flight."""
    if not _COMPILED:
        fn: Callable[..., None] | None = JIT(_step) if JIT is not None else None
        if fn is not None:
            x = np.zeros(13)
            x[6] = 1.0
            v3 = np.zeros(3)
            fn(x, v3.copy(), v3.copy(), v3.copy(), v3.copy(), np.zeros(N_PARAMS), 0, 0.005, 1.0, 0.0, 0.0, 0.0, 0.0,
               1.225, 0.0, 0.0, 0.0, True, True)
        _COMPILED.append(fn)
    return _COMPILED[0]

"""Wind-axis point-mass aircraft models for trajectory trackers (seed 2, chapters 3-5).

Continuous-time rates ``f(x, u)`` for the three state layouts the second seed thesis tracks, and their Jacobians.
Controls (thrust, lift coefficient, bank, mass) are known inputs, as in the seed. Signs follow the physically
correct wind-axis equations (seed 2, eqs. 3-10 and 3-11, as the digest reads them):
    V'      = T/m - rho V^2 S CD / (2m) - g sin(gamma)
    gamma'  = rho V S CL / (2m) - g cos(gamma) / V                  (wings level)
    chi'    = rho V S CL sin(mu) / (2m)                             (level turn)
    x' = V cos(gamma) cos(chi) - V_w,  y' = V cos(gamma) sin(chi),  h' = V sin(gamma)
with CD = CD0 + k CL^2, k = 1 / (pi A e). The seed's printed climb model (eq. 5-8) flips the signs of the gravity
terms and drops dt in its last row; its Jacobian (eq. 5-9) is the Jacobian of the equations above, which is how we
know the intent.

State layouts (SI units): climb ``[x_m, h_m, V_mps, gamma_rad]``, cruise ``[x_m, Vg_mps]`` (ground speed,
Vg = V - V_w), turn ``[x_m, y_m, V_mps, chi_rad]``. Inputs: climb and cruise ``[T_N, CL, m_kg]``, turn
``[T_N, CL, mu_rad, m_kg]``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.float64]
Rates = Callable[[Array, Array], Array]


@dataclass(frozen=True, slots=True)
class Airframe:
    """Seed 2's Cessna Citation CJ3+ (chapter 4) by default."""

    span_m: float = 16.26
    wing_area_m2: float = 27.32
    cd0: float = 0.00635
    oswald: float = 0.85
    cl0: float = 0.1379  # the appendix code's value; the text says 0 (see studies/seed2.py)
    cl_alpha_per_rad: float = 6.7781

    @property
    def k(self) -> float:
        """Induced-drag factor 1 / (pi A e)."""
        return 1.0 / (math.pi * self.span_m**2 / self.wing_area_m2 * self.oswald)

    def cl(self, alpha_rad: float) -> float:
        return self.cl0 + self.cl_alpha_per_rad * alpha_rad

    def cd(self, cl: float) -> float:
        return self.cd0 + self.k * cl * cl


@dataclass(frozen=True, slots=True)
class Air:
    density_kgpm3: float
    head_wind_mps: float = 25.0 / 3.0  # 8.333 m/s in every phase of the seed
    g_mps2: float = 9.81


class PointMass:
    """The three layouts' rates and Jacobians for one airframe in one air mass."""

    def __init__(self, airframe: Airframe, air: Air) -> None:
        self.af = airframe
        self.air = air

    def _half_rho_s(self) -> float:
        return 0.5 * self.air.density_kgpm3 * self.af.wing_area_m2

    # -- climb: [x, h, V, gamma], u = [T, CL, m] ----------------------------------------------------------------
    def climb(self, x: Array, u: Array) -> Array:
        _, _, v, gam = x
        t, cl, m = u
        q = self._half_rho_s()
        g = self.air.g_mps2
        return np.array([
            v * math.cos(gam) - self.air.head_wind_mps,
            v * math.sin(gam),
            t / m - q * v * v * self.af.cd(cl) / m - g * math.sin(gam),
            q * v * cl / m - g * math.cos(gam) / v,
        ])

    def climb_jacobian(self, x: Array, u: Array) -> tuple[Array, Array]:
        """(df/dx, df/d[T, CL])."""
        _, _, v, gam = x
        _t, cl, m = u
        q = self._half_rho_s()
        g = self.air.g_mps2
        cd = self.af.cd(cl)
        a = np.array([
            [0.0, 0.0, math.cos(gam), -v * math.sin(gam)],
            [0.0, 0.0, math.sin(gam), v * math.cos(gam)],
            [0.0, 0.0, -2.0 * q * v * cd / m, -g * math.cos(gam)],
            [0.0, 0.0, q * cl / m + g * math.cos(gam) / (v * v), g * math.sin(gam) / v],
        ])
        b = np.array([
            [0.0, 0.0],
            [0.0, 0.0],
            [1.0 / m, -q * v * v * 2.0 * self.af.k * cl / m],
            [0.0, q * v / m],
        ])
        return a, b

    # -- cruise: [x, Vg], u = [T, CL, m] ------------------------------------------------------------------------
    def cruise(self, x: Array, u: Array) -> Array:
        _, vg = x
        t, cl, m = u
        v = vg + self.air.head_wind_mps
        return np.array([vg, t / m - self._half_rho_s() * v * v * self.af.cd(cl) / m])

    def cruise_jacobian(self, x: Array, u: Array) -> tuple[Array, Array]:
        _, vg = x
        _t, cl, m = u
        v = vg + self.air.head_wind_mps
        q = self._half_rho_s()
        a = np.array([[0.0, 1.0], [0.0, -2.0 * q * v * self.af.cd(cl) / m]])
        b = np.array([[0.0, 0.0], [1.0 / m, -q * v * v * 2.0 * self.af.k * cl / m]])
        return a, b

    # -- turn: [x, y, V, chi], u = [T, CL, mu, m] ---------------------------------------------------------------
    def turn(self, x: Array, u: Array) -> Array:
        _, _, v, chi = x
        t, cl, mu, m = u
        q = self._half_rho_s()
        return np.array([
            v * math.cos(chi) - self.air.head_wind_mps,
            v * math.sin(chi),
            t / m - q * v * v * self.af.cd(cl) / m,
            q * v * cl * math.sin(mu) / m,
        ])

    def turn_jacobian(self, x: Array, u: Array) -> tuple[Array, Array]:
        """(df/dx, df/d[T, CL, mu])."""
        _, _, v, chi = x
        _t, cl, mu, m = u
        q = self._half_rho_s()
        a = np.array([
            [0.0, 0.0, math.cos(chi), -v * math.sin(chi)],
            [0.0, 0.0, math.sin(chi), v * math.cos(chi)],
            [0.0, 0.0, -2.0 * q * v * self.af.cd(cl) / m, 0.0],
            [0.0, 0.0, q * cl * math.sin(mu) / m, 0.0],
        ])
        b = np.array([
            [0.0, 0.0, 0.0],
            [0.0, 0.0, 0.0],
            [1.0 / m, -q * v * v * 2.0 * self.af.k * cl / m, 0.0],
            [0.0, q * v * math.sin(mu) / m, q * v * cl * math.cos(mu) / m],
        ])
        return a, b


def euler_step(f: Rates, x: Array, u: Array, dt: float) -> Array:
    """Forward Euler, the seed's discretisation (chapter 2.1)."""
    return x + dt * f(x, u)


def rk4_step(f: Rates, x: Array, u: Array, dt: float, substeps: int = 10) -> Array:
    """Classical Runge-Kutta over ``substeps`` sub-intervals, inputs held (zero-order hold)."""
    h = dt / substeps
    for _ in range(substeps):
        k1 = f(x, u)
        k2 = f(x + 0.5 * h * k1, u)
        k3 = f(x + 0.5 * h * k2, u)
        k4 = f(x + h * k3, u)
        x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x


def numerical_jacobian(step: Callable[[Array], Array], x: Array, rel: float = 1e-6) -> Array:
    """Central-difference Jacobian of a discrete map, for transitions without a closed form (RK4)."""
    n = len(x)
    out = np.empty((n, n))
    for i in range(n):
        h = rel * max(1.0, abs(x[i]))
        dx = np.zeros(n)
        dx[i] = h
        out[:, i] = (step(x + dx) - step(x - dx)) / (2.0 * h)
    return out


def expm(m: Array) -> Array:
    """Matrix exponential by scaling and squaring of a Taylor series (Moler & Van Loan 2003, method 3); ample
    for the small, well-scaled matrices of process-noise discretisation."""
    norm = float(np.max(np.sum(np.abs(m), axis=1)))
    squarings = max(0, math.ceil(math.log2(norm)) + 1) if norm > 0.5 else 0
    a = m / (2.0**squarings)
    term = np.eye(m.shape[0])
    out = term.copy()
    for k in range(1, 20):
        term = term @ a / k
        out = out + term
    for _ in range(squarings):
        out = out @ out
    return out


def discrete_process_noise(a: Array, g_qc_gt: Array, dt: float) -> Array:
    """Q_d = int_0^dt e^(A s) G Qc G' e^(A' s) ds for dx = A x dt + G dw, E[dw dw'] = Qc dt: Van Loan's method
    (Van Loan 1978; Brown & Hwang 2012, section 3.9)."""
    n = a.shape[0]
    big = np.zeros((2 * n, 2 * n))
    big[:n, :n] = -a
    big[:n, n:] = g_qc_gt
    big[n:, n:] = a.T
    e = expm(big * dt)
    q: Array = e[n:, n:].T @ e[:n, n:]
    return 0.5 * (q + q.T)

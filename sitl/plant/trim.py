"""Trim, numerical linearisation and the classical modes of the 6-DOF model (set-up and analysis; numpy only).

Trim: level, wings-level, straight flight at a true airspeed in calm air. The unknowns are alpha, beta, the three
surfaces and the throttle; pitch equals alpha (flight-path angle zero), roll is zero; the residuals are the six body
accelerations (u', v', w', p', q', r'). Damped Newton (Levenberg-Marquardt) on a central-difference Jacobian.

Linearisation: central differences of the state derivative about trim, in the 12-state Euler form
(n, e, d, u, v, w, roll, pitch, yaw, p, q, r) with inputs (aileron, elevator, rudder, throttle) normalised as the
plant's controls, split into the standard longitudinal (u, w, q, theta) and lateral (v, p, r, phi) models.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from sitl.atmosphere import G0_MPS2
from sitl.plant.six_dof import SixDofModel, TrimError, TrimResult, quat_from_euler

Array = npt.NDArray[np.float64]

STATE12 = ("n", "e", "d", "u", "v", "w", "phi", "theta", "psi", "p", "q", "r")
INPUTS = ("aileron", "elevator", "rudder", "throttle")
LON_STATES = (3, 5, 10, 7)  # u, w, q, theta
LON_INPUTS = (1, 3)  # elevator, throttle
LAT_STATES = (4, 9, 11, 6)  # v, p, r, phi
LAT_INPUTS = (0, 2)  # aileron, rudder


def _state13(model: SixDofModel, x12: Array) -> list[float]:
    q = quat_from_euler(float(x12[6]), float(x12[7]), float(x12[8]))
    return [
        float(x12[0]),
        float(x12[1]),
        float(x12[2]),
        float(x12[3]),
        float(x12[4]),
        float(x12[5]),
        *q,
        float(x12[9]),
        float(x12[10]),
        float(x12[11]),
    ]


def derivative12(model: SixDofModel, x12: Array, u4: Array, rho: float) -> Array:
    """The 12-state Euler-angle derivative; inputs normalised (surfaces times travel), calm air."""
    x13 = _state13(model, x12)
    tr = model.travel_rad
    surf = (float(u4[0]) * tr[0], float(u4[1]) * tr[1], float(u4[2]) * tr[2])
    d13 = model.derivative(x13, surf, float(u4[3]), (0.0, 0.0, 0.0), rho)
    phi, theta = float(x12[6]), float(x12[7])
    p, q, r = float(x12[9]), float(x12[10]), float(x12[11])
    sp, cp, tt, ct = math.sin(phi), math.cos(phi), math.tan(theta), math.cos(theta)
    euler_dot = (p + q * sp * tt + r * cp * tt, q * cp - r * sp, (q * sp + r * cp) / ct)
    out = np.empty(12)
    out[0:6] = d13[0:6]
    out[6:9] = euler_dot
    out[9:12] = d13[10:13]
    return out


def _trim_state(airspeed: float, z: Array) -> tuple[Array, Array]:
    alpha, beta = float(z[0]), float(z[1])
    x12 = np.zeros(12)
    x12[3] = airspeed * math.cos(alpha) * math.cos(beta)
    x12[4] = airspeed * math.sin(beta)
    x12[5] = airspeed * math.sin(alpha) * math.cos(beta)
    x12[7] = alpha
    u4 = np.array([z[2], z[3], z[4], z[5]], dtype=float)
    return x12, u4


def _residual(model: SixDofModel, airspeed: float, z: Array, rho: float) -> Array:
    x12, u4 = _trim_state(airspeed, z)
    d = derivative12(model, x12, u4, rho)
    return np.array([d[3], d[4], d[5], d[9], d[10], d[11]])


def solve_trim(model: SixDofModel, airspeed_mps: float, rho: float, *, tol: float = 1e-10) -> TrimResult:
    """Level flight at this true airspeed; raises TrimError outside the surfaces' travel or the throttle range."""
    lo = model.aero_model
    qs = 0.5 * rho * airspeed_mps**2 * lo.s
    cl_needed = model.mass_kg * G0_MPS2 / qs
    alpha0 = (cl_needed - lo.cl0) / lo.cl_alpha if lo.cl_alpha > 0 else 0.05
    z = np.array([max(-0.3, min(0.3, alpha0)), 0.0, 0.0, 0.0, 0.0, 0.5])
    mu = 1e-6
    res = _residual(model, airspeed_mps, z, rho)
    cost = float(res @ res)
    for _ in range(100):
        if math.sqrt(cost) < tol:
            break
        jac = np.empty((6, 6))
        for j in range(6):
            dz = np.zeros(6)
            dz[j] = 1e-6
            jac[:, j] = (
                _residual(model, airspeed_mps, z + dz, rho) - _residual(model, airspeed_mps, z - dz, rho)
            ) / 2e-6
        jtj = jac.T @ jac
        g = jac.T @ res
        while True:
            step = np.linalg.solve(jtj + mu * np.diag(np.diag(jtj) + 1e-12), -g)
            z_new = z + step
            res_new = _residual(model, airspeed_mps, z_new, rho)
            cost_new = float(res_new @ res_new)
            if cost_new < cost:
                z, res, cost = z_new, res_new, cost_new
                mu = max(mu / 10.0, 1e-12)
                break
            mu *= 10.0
            if mu > 1e8:
                break
        if mu > 1e8:
            break
    residual = float(np.max(np.abs(res)))
    alpha, beta, da, de, dr, dt = (float(v) for v in z)
    if residual > 1e-6:
        raise TrimError(f"no level trim at {airspeed_mps:g} m/s: residual {residual:.3g} after Newton")
    for name, value in (("aileron", da), ("elevator", de), ("rudder", dr)):
        if abs(value) > 1.0:
            raise TrimError(f"level trim at {airspeed_mps:g} m/s needs {name} {value:+.2f} of full travel")
    if not 0.0 <= dt <= 1.0:
        raise TrimError(f"level trim at {airspeed_mps:g} m/s needs throttle {dt:.2f}")
    return TrimResult(airspeed_mps, alpha, beta, alpha, de, da, dr, dt, residual)


@dataclass(frozen=True, slots=True)
class LinearModel:
    a: Array  # 12 x 12
    b: Array  # 12 x 4
    trim: TrimResult

    @property
    def a_lon(self) -> Array:
        return self.a[np.ix_(LON_STATES, LON_STATES)]

    @property
    def b_lon(self) -> Array:
        return self.b[np.ix_(LON_STATES, LON_INPUTS)]

    @property
    def a_lat(self) -> Array:
        return self.a[np.ix_(LAT_STATES, LAT_STATES)]

    @property
    def b_lat(self) -> Array:
        return self.b[np.ix_(LAT_STATES, LAT_INPUTS)]


def linearise(model: SixDofModel, trim: TrimResult, rho: float) -> LinearModel:
    """A = df/dx, B = df/du at trim by central differences (steps 1e-5 of each state and input)."""
    x0, u0 = _trim_state(
        trim.airspeed_mps,
        np.array([trim.alpha_rad, trim.beta_rad, trim.aileron, trim.elevator, trim.rudder, trim.throttle]),
    )
    a = np.zeros((12, 12))
    b = np.zeros((12, 4))
    h = 1e-5
    for j in range(12):
        dx = np.zeros(12)
        dx[j] = h
        a[:, j] = (derivative12(model, x0 + dx, u0, rho) - derivative12(model, x0 - dx, u0, rho)) / (2 * h)
    for j in range(4):
        du = np.zeros(4)
        du[j] = h
        b[:, j] = (derivative12(model, x0, u0 + du, rho) - derivative12(model, x0, u0 - du, rho)) / (2 * h)
    return LinearModel(a, b, trim)


@dataclass(frozen=True, slots=True)
class Mode:
    name: str
    eigenvalue: complex
    natural_freq_radps: float
    damping_ratio: float
    time_constant_s: float  # 1 / |Re|: the envelope's time constant (decay, or growth if unstable)
    period_s: float | None  # damped period 2 pi / Im, None for a real root

    @property
    def stable(self) -> bool:
        return self.eigenvalue.real < 0.0


def _mode(name: str, lam: complex) -> Mode:
    wn = abs(lam)
    zeta = -lam.real / wn if wn > 0 else 0.0
    tau = 1.0 / abs(lam.real) if lam.real != 0 else math.inf
    period = 2 * math.pi / abs(lam.imag) if abs(lam.imag) > 1e-9 else None
    return Mode(name, complex(lam.real, abs(lam.imag)), wn, zeta, tau, period)


def longitudinal_modes(a_lon: Array) -> list[Mode]:
    """Short period (the faster pair) and phugoid (the slower), from a 4x4 (u, w, q, theta) matrix.

    A pair that is two real roots is named with "(real)"; the two fastest roots make the short period.
    """
    eig = np.linalg.eigvals(a_lon)
    order = sorted(eig, key=lambda v: -abs(v))
    fast, slow = order[:2], order[2:]
    modes: list[Mode] = []
    for name, group in (("short period", fast), ("phugoid", slow)):
        if abs(group[0].imag) > 1e-9:
            modes.append(_mode(name, complex(group[0])))
        else:
            modes.extend(_mode(f"{name} (real)", complex(v)) for v in group)
    return modes


def lateral_modes(a_lat: Array) -> list[Mode]:
    """Roll (the fastest real root), spiral (the slowest real root) and Dutch roll (the pair), from (v, p, r, phi)."""
    eig = np.linalg.eigvals(a_lat)
    complex_roots = [complex(v) for v in eig if v.imag > 1e-9]
    real_roots = sorted((complex(v) for v in eig if abs(v.imag) <= 1e-9), key=lambda v: -abs(v))
    modes: list[Mode] = []
    if complex_roots:
        roll, spiral = real_roots[0], real_roots[-1]
        modes.append(_mode("roll", roll))
        modes.append(_mode("spiral", spiral))
        modes.append(_mode("Dutch roll", complex_roots[0]))
    else:  # four real roots: the Dutch roll is overdamped
        modes.append(_mode("roll", real_roots[0]))
        modes.append(_mode("spiral", real_roots[-1]))
        modes.extend(_mode("Dutch roll (real)", v) for v in real_roots[1:3])
    return modes

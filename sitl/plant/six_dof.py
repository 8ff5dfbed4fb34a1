"""A built-in 6-DOF fixed-wing plant: rigid body, quaternion attitude, RK4, flat earth.

State (13 floats): position NED about the start point (m), velocity over the ground in body FRD axes (u, v, w; m/s),
the body-to-NED attitude quaternion (q0 scalar first) and the body rates FRD (p, q, r; rad/s). Equations
(Beard & McLain 2012, eq. 3.14-3.17; Stevens & Lewis for the full inertia tensor):

    pos' = R(q) v_b
    v_b' = (F_aero + F_thrust) / m + R(q)^T g e3 - w x v_b
    q'   = 0.5 q (x) [0, w]
    w'   = I^-1 (M - w x I w)

The air-relative velocity is ``v_b - R^T wind_ned``; the wind is held over one ``step``. Gravity is g0 everywhere
(flat earth, no Coriolis: curvature and geodesy are handled elsewhere). RK4 at a fixed step of at most
``max_step_s`` (5 ms by default); a longer ``step(dt)`` is cut into equal substeps. The quaternion is renormalised
after each substep. Control surfaces are actuators inside the plant: each follows its normalised command at its
slew rate, within its travel, updated once per substep (held through the RK4 stages), after an optional first-order
lag (``servo_lag_s``: ArduPilot's SITL servo model, SIM_SERVO_SPEED). Throttle acts at once.

Controls: aileron, elevator and rudder normalised to -1..1 (1 = full travel, the travel in radians given by the
airframe) and throttle 0..1. Signs (see ``sitl.plant.aero``): positive elevator pitches the nose up, positive aileron
rolls right, positive rudder yaws the nose right.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from companion.errors import CompanionError, ConfigError
from companion.geo import euler_to_quat, quat_to_euler
from sitl.atmosphere import G0_MPS2, density
from sitl.plant.aero import AeroModel, SixDofAirframe
from sitl.plant.base import Surfaces, Truth

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]

# Indices into the 13-float state.
N, E, D, U, V, W, Q0, Q1, Q2, Q3, P, Q, R = range(13)


class TrimError(CompanionError):
    """No level-flight trim within the airframe's surface travel and throttle range."""


@dataclass(frozen=True, slots=True)
class TrimResult:
    """Level, wings-level, straight flight at an airspeed (calm air). Surfaces normalised as controls are."""

    airspeed_mps: float
    alpha_rad: float
    beta_rad: float
    pitch_rad: float
    elevator: float
    aileron: float
    rudder: float
    throttle: float
    residual: float  # the largest remaining acceleration, m/s^2 or rad/s^2

    @property
    def controls(self) -> Surfaces:
        return Surfaces(self.aileron, self.elevator, self.rudder, self.throttle)


# The quaternion <-> Euler conversions are companion.geo's (one convention for the whole project).
quat_from_euler = euler_to_quat
euler_from_quat = quat_to_euler


def dcm_from_quat(q: Quat) -> tuple[Vec3, Vec3, Vec3]:
    """The body-to-NED rotation matrix, rows."""
    q0, q1, q2, q3 = q
    return (
        (q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3, 2 * (q1 * q2 - q0 * q3), 2 * (q1 * q3 + q0 * q2)),
        (2 * (q1 * q2 + q0 * q3), q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3, 2 * (q2 * q3 - q0 * q1)),
        (2 * (q1 * q3 - q0 * q2), 2 * (q2 * q3 + q0 * q1), q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3),
    )


class SixDofModel:
    """The equations of motion of one airframe: a state derivative, pure (no state of its own)."""

    def __init__(self, airframe: SixDofAirframe, *, aero: bool = True, thrust: bool = True) -> None:
        self.airframe = airframe
        self.aero_model = AeroModel(airframe)
        self.aero_on = aero
        self.thrust_on = thrust
        # turbulence's angular gust (p_g, q_g, r_g), held by the caller over a step: the aerodynamic moments see
        # the body rates relative to the air, p - p_g (optional; zero unless a turbulence model sets it)
        self.gust_rates_frd_radps: Vec3 = (0.0, 0.0, 0.0)
        self.mass_kg = airframe.mass.mass_kg
        inertia = np.array(airframe.mass.tensor(), dtype=float)
        if np.any(np.linalg.eigvalsh(inertia) <= 0.0):
            raise ConfigError(f"mass: the inertia tensor {inertia.tolist()} is not positive definite")
        self.inertia = inertia
        inv = np.linalg.inv(inertia)
        self._i = tuple(float(v) for v in inertia.ravel())
        self._inv = tuple(float(v) for v in inv.ravel())
        s = airframe.surfaces
        self.travel_rad: Vec3 = (s.aileron_max_rad, s.elevator_max_rad, s.rudder_max_rad)
        self.rate_radps: Vec3 = (s.aileron_rate_radps, s.elevator_rate_radps, s.rudder_rate_radps)
        self.servo_lag_s = s.servo_lag_s

    def loads(
        self, x: list[float] | tuple[float, ...], surf_rad: Vec3, throttle: float, wind_ned: Vec3, rho: float
    ) -> tuple[float, float, float, float, float, float, float, float, float]:
        """Force (aero + thrust, N) and moment (N m) in body FRD, with airspeed, alpha, beta."""
        q0, q1, q2, q3 = x[Q0], x[Q1], x[Q2], x[Q3]
        wn, we, wd = wind_ned
        # Wind in body axes: R^T w.
        wbx = (q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3) * wn + 2 * (q1 * q2 + q0 * q3) * we + 2 * (q1 * q3 - q0 * q2) * wd
        wby = 2 * (q1 * q2 - q0 * q3) * wn + (q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3) * we + 2 * (q2 * q3 + q0 * q1) * wd
        wbz = 2 * (q1 * q3 + q0 * q2) * wn + 2 * (q2 * q3 - q0 * q1) * we + (q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3) * wd
        ur, vr, wr = x[U] - wbx, x[V] - wby, x[W] - wbz
        if self.aero_on:
            pg, qg, rg = self.gust_rates_frd_radps
            fx, fy, fz, mx, my, mz, va, alpha, beta = self.aero_model.forces_moments(
                rho, ur, vr, wr, x[P] - pg, x[Q] - qg, x[R] - rg, surf_rad[0], surf_rad[1], surf_rad[2]
            )
        else:
            va = math.sqrt(ur * ur + vr * vr + wr * wr)
            alpha = math.atan2(wr, ur) if va > 0.1 else 0.0
            beta = math.asin(max(-1.0, min(1.0, vr / va))) if va > 0.1 else 0.0
            fx = fy = fz = mx = my = mz = 0.0
        if self.thrust_on:
            fx += self.aero_model.thrust_n(throttle, va, rho)
        return fx, fy, fz, mx, my, mz, va, alpha, beta

    def derivative(
        self, x: list[float] | tuple[float, ...], surf_rad: Vec3, throttle: float, wind_ned: Vec3, rho: float
    ) -> list[float]:
        fx, fy, fz, mx, my, mz, _, _, _ = self.loads(x, surf_rad, throttle, wind_ned, rho)
        q0, q1, q2, q3 = x[Q0], x[Q1], x[Q2], x[Q3]
        u, v, w, p, q, r = x[U], x[V], x[W], x[P], x[Q], x[R]
        r11 = q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3
        r12 = 2 * (q1 * q2 - q0 * q3)
        r13 = 2 * (q1 * q3 + q0 * q2)
        r21 = 2 * (q1 * q2 + q0 * q3)
        r22 = q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3
        r23 = 2 * (q2 * q3 - q0 * q1)
        r31 = 2 * (q1 * q3 - q0 * q2)
        r32 = 2 * (q2 * q3 + q0 * q1)
        r33 = q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3
        inv_m = 1.0 / self.mass_kg
        g = G0_MPS2
        i = self._i
        # Angular momentum h = I w, then M - w x h.
        hx = i[0] * p + i[1] * q + i[2] * r
        hy = i[3] * p + i[4] * q + i[5] * r
        hz = i[6] * p + i[7] * q + i[8] * r
        tx = mx - (q * hz - r * hy)
        ty = my - (r * hx - p * hz)
        tz = mz - (p * hy - q * hx)
        k = self._inv
        return [
            r11 * u + r12 * v + r13 * w,
            r21 * u + r22 * v + r23 * w,
            r31 * u + r32 * v + r33 * w,
            r * v - q * w + fx * inv_m + g * r31,
            p * w - r * u + fy * inv_m + g * r32,
            q * u - p * v + fz * inv_m + g * r33,
            0.5 * (-q1 * p - q2 * q - q3 * r),
            0.5 * (q0 * p + q2 * r - q3 * q),
            0.5 * (q0 * q - q1 * r + q3 * p),
            0.5 * (q0 * r + q1 * q - q2 * p),
            k[0] * tx + k[1] * ty + k[2] * tz,
            k[3] * tx + k[4] * ty + k[5] * tz,
            k[6] * tx + k[7] * ty + k[8] * tz,
        ]

    def rk4(self, x: list[float], h: float, surf_rad: Vec3, throttle: float, wind_ned: Vec3, rho: float) -> list[float]:
        """One classical Runge-Kutta step of length h (no renormalisation of the quaternion)."""
        f = self.derivative
        k1 = f(x, surf_rad, throttle, wind_ned, rho)
        x2 = [a + 0.5 * h * b for a, b in zip(x, k1, strict=True)]
        k2 = f(x2, surf_rad, throttle, wind_ned, rho)
        x3 = [a + 0.5 * h * b for a, b in zip(x, k2, strict=True)]
        k3 = f(x3, surf_rad, throttle, wind_ned, rho)
        x4 = [a + h * b for a, b in zip(x, k3, strict=True)]
        k4 = f(x4, surf_rad, throttle, wind_ned, rho)
        h6 = h / 6.0
        return [a + h6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4) for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4, strict=True)]

    def energy_j(self, x: list[float] | tuple[float, ...]) -> float:
        """Kinetic (translational and rotational) plus potential energy, the start point as zero height."""
        u, v, w, p, q, r = x[U], x[V], x[W], x[P], x[Q], x[R]
        i = self._i
        rot = p * (i[0] * p + i[1] * q + i[2] * r) + q * (i[3] * p + i[4] * q + i[5] * r)
        rot += r * (i[6] * p + i[7] * q + i[8] * r)
        return 0.5 * self.mass_kg * (u * u + v * v + w * w) + 0.5 * rot - self.mass_kg * G0_MPS2 * x[D]


def _kernel_available() -> bool:
    """The compiled step is there (loaded now, if not before in this process)."""
    from sitl.plant.six_dof_kernel import compiled_step

    return compiled_step() is not None


def _slew(actual: float, command: float, max_step: float, limit: float, lag: float = 1.0) -> float:
    """Towards the command (within the travel): a first-order lag (``lag`` = 1 - exp(-h / tau), 1: none), then the
    slew limit."""
    target = max(-limit, min(limit, command))
    return actual + max(-max_step, min(max_step, lag * (target - actual)))


class SixDofPlant:
    """The plant the SITL runner steps: controls in, a frozen truth record out.

    ``alt_amsl_m`` is the start point's altitude above mean sea level (for the air density); positions are NED
    about the start point.
    """

    def __init__(
        self,
        airframe: SixDofAirframe,
        *,
        alt_amsl_m: float = 0.0,
        max_step_s: float = 0.005,
        aero: bool = True,
        thrust: bool = True,
        compiled: bool = True,
    ) -> None:
        if not 0.0 < max_step_s <= 0.005:
            raise ConfigError(f"max_step_s = {max_step_s}: the RK4 step must be in (0, 0.005] s")
        self.model = SixDofModel(airframe, aero=aero, thrust=thrust)
        self.alt_amsl_m = alt_amsl_m
        self.max_step_s = max_step_s
        self.time_s = 0.0
        self.x: list[float] = [0.0] * 13
        self.x[Q0] = 1.0
        self.surf_rad: Vec3 = (0.0, 0.0, 0.0)
        self.throttle = 0.0
        self.wind_ned: Vec3 = (0.0, 0.0, 0.0)
        self.trim_result: TrimResult | None = None
        self.substeps = 0  # RK4 steps taken, for cost measurements
        # step() runs the numba kernel (sitl/plant/six_dof_kernel.py) when numba is there, else the Python model;
        # the kernel's machine code is loaded here (once per process), the model's constants read into it on the
        # first step (the model is not changed after)
        self.compiled = compiled and _kernel_available()
        self._kernel: tuple[Callable[..., None], np.ndarray, np.ndarray, np.ndarray] | None = None

    # --- set-up -----------------------------------------------------------------------------------------------
    def rho(self) -> float:
        return density(self.alt_amsl_m - self.x[D])

    def set_state(
        self,
        *,
        pos_ned_m: Vec3 = (0.0, 0.0, 0.0),
        vel_body_mps: Vec3 = (0.0, 0.0, 0.0),
        quat_body_to_ned: Quat = (1.0, 0.0, 0.0, 0.0),
        rates_frd_radps: Vec3 = (0.0, 0.0, 0.0),
        surfaces_rad: Vec3 = (0.0, 0.0, 0.0),
        throttle: float = 0.0,
        time_s: float = 0.0,
    ) -> None:
        n = math.sqrt(sum(c * c for c in quat_body_to_ned))
        self.x = [*pos_ned_m, *vel_body_mps, *(c / n for c in quat_body_to_ned), *rates_frd_radps]
        self.surf_rad = surfaces_rad
        self.throttle = throttle
        self.time_s = time_s

    def trim(self, airspeed_mps: float) -> tuple[float, float]:
        """(pitch, throttle) of level flight at this true airspeed at the current altitude; set-up only.

        The surface trims and alpha are kept in ``trim_result``.
        """
        from sitl.plant.trim import solve_trim

        result = solve_trim(self.model, airspeed_mps, self.rho())
        self.trim_result = result
        return result.pitch_rad, result.throttle

    def start_at_trim(
        self, airspeed_mps: float, heading_rad: float = 0.0, wind_ned_mps: Vec3 = (0.0, 0.0, 0.0)
    ) -> TrimResult:
        """Place the aircraft at the start point in trimmed level flight (surfaces and throttle at trim).

        The trim is relative to the air: in a steady horizontal wind the ground velocity is the air velocity plus
        the wind, so the aircraft stays trimmed when stepped with the same wind.
        """
        from sitl.plant.trim import solve_trim

        t = solve_trim(self.model, airspeed_mps, density(self.alt_amsl_m))  # at the start point
        self.trim_result = t
        ca, cb = math.cos(t.alpha_rad), math.cos(t.beta_rad)
        quat = quat_from_euler(0.0, t.pitch_rad, heading_rad)
        rot = dcm_from_quat(quat)
        wind_b = tuple(
            rot[0][k] * wind_ned_mps[0] + rot[1][k] * wind_ned_mps[1] + rot[2][k] * wind_ned_mps[2] for k in range(3)
        )
        vel = (
            airspeed_mps * ca * cb + wind_b[0],
            airspeed_mps * math.sin(t.beta_rad) + wind_b[1],
            airspeed_mps * math.sin(t.alpha_rad) * cb + wind_b[2],
        )
        tr = self.model.travel_rad
        self.wind_ned = wind_ned_mps
        self.set_state(
            vel_body_mps=vel,
            quat_body_to_ned=quat,
            surfaces_rad=(t.aileron * tr[0], t.elevator * tr[1], t.rudder * tr[2]),
            throttle=t.throttle,
        )
        return t

    # --- running ----------------------------------------------------------------------------------------------
    def step(self, dt_s: float, controls: Surfaces, wind_ned_mps: Vec3 = (0.0, 0.0, 0.0)) -> Truth:
        """Advance dt_s seconds with these controls and this wind (NED, m/s, the air's velocity over the ground)."""
        if dt_s <= 0.0:
            return self.truth
        n = max(1, math.ceil(dt_s / self.max_step_s - 1e-9))
        h = dt_s / n
        self.wind_ned = wind_ned_mps
        self.throttle = max(0.0, min(1.0, controls.throttle))
        tr, rate = self.model.travel_rad, self.model.rate_radps
        cmd = (controls.aileron * tr[0], controls.elevator * tr[1], controls.rudder * tr[2])
        rho = self.rho()
        x = self.x
        tau = self.model.servo_lag_s
        lag = 1.0 - math.exp(-h / tau) if tau > 0.0 else 1.0
        kernel = self._compiled_kernel() if self.compiled else None
        if kernel is not None:
            fn, p, travel, rates = kernel
            xa, sa = np.array(x), np.array(self.surf_rad)
            pg, qg, rg = self.model.gust_rates_frd_radps
            fn(xa, sa, np.array(cmd), travel, rates, p, n, h, lag, self.throttle, wind_ned_mps[0], wind_ned_mps[1],
               wind_ned_mps[2], rho, pg, qg, rg, self.model.aero_on, self.model.thrust_on)
            self.x = xa.tolist()
            s0, s1, s2 = sa.tolist()
            self.surf_rad = (s0, s1, s2)
            self.substeps += n
            self.time_s += dt_s
            return self.truth
        for _ in range(n):
            s = self.surf_rad
            self.surf_rad = (
                _slew(s[0], cmd[0], rate[0] * h, tr[0], lag),
                _slew(s[1], cmd[1], rate[1] * h, tr[1], lag),
                _slew(s[2], cmd[2], rate[2] * h, tr[2], lag),
            )
            x = self.model.rk4(x, h, self.surf_rad, self.throttle, wind_ned_mps, rho)
            qn = 1.0 / math.sqrt(x[Q0] * x[Q0] + x[Q1] * x[Q1] + x[Q2] * x[Q2] + x[Q3] * x[Q3])
            x[Q0] *= qn
            x[Q1] *= qn
            x[Q2] *= qn
            x[Q3] *= qn
        self.x = x
        self.substeps += n
        self.time_s += dt_s
        return self.truth

    def _compiled_kernel(self) -> tuple[Callable[..., None], np.ndarray, np.ndarray, np.ndarray] | None:
        if self._kernel is None:
            from sitl.plant.six_dof_kernel import compiled_step, params

            fn = compiled_step()
            if fn is None:
                self.compiled = False
                return None
            m = self.model
            self._kernel = (fn, params(m), np.array(m.travel_rad), np.array(m.rate_radps))
        return self._kernel

    @property
    def truth(self) -> Truth:
        """The state after the last step (or at set-up), as the one truth record every plant gives."""
        x = self.x
        rho = self.rho()
        fx, fy, fz, _, _, _, va, alpha, beta = self.model.loads(x, self.surf_rad, self.throttle, self.wind_ned, rho)
        quat: Quat = (x[Q0], x[Q1], x[Q2], x[Q3])
        rot = dcm_from_quat(quat)
        u, v, w = x[U], x[V], x[W]
        vn, ve, vd = (row[0] * u + row[1] * v + row[2] * w for row in rot)
        roll, pitch, yaw = euler_from_quat(quat)
        inv_m = 1.0 / self.model.mass_kg
        sfx, sfy, sfz = fx * inv_m, fy * inv_m, fz * inv_m
        p, q, r = x[P], x[Q], x[R]
        sr, cr = math.sin(roll), math.cos(roll)
        cp = max(math.cos(pitch), 1e-9)
        euler_rates = (p + (q * sr + r * cr) * math.tan(pitch), q * cr - r * sr, (q * sr + r * cr) / cp)
        accel = tuple(row[0] * sfx + row[1] * sfy + row[2] * sfz for row in rot)
        wn, we, wd = self.wind_ned
        an, ae, ad = vn - wn, ve - we, vd - wd
        return Truth(
            time_s=self.time_s,
            pos_ned_m=(x[N], x[E], x[D]),
            alt_msl_m=self.alt_amsl_m - x[D],
            vel_ned_mps=(vn, ve, vd),
            accel_ned_mps2=(accel[0], accel[1], accel[2] + G0_MPS2),
            roll_rad=roll,
            pitch_rad=pitch,
            yaw_rad=yaw,
            euler_rates_radps=euler_rates,
            airspeed_tas_mps=va,
            alpha_rad=alpha,
            beta_rad=beta,
            gamma_rad=math.asin(max(-1.0, min(1.0, -ad / va))) if va > 0.1 else 0.0,
            course_air_rad=math.atan2(ae, an),
            wind_ned_mps=self.wind_ned,
            known_rates_frd_radps=(p, q, r),
            known_specific_force_frd_mps2=(sfx, sfy, sfz),
            quat_body_to_ned=quat,
            surfaces_rad=self.surf_rad,
            throttle=self.throttle,
        )

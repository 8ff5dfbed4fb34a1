"""A fixed-wing airframe as data, and its aerodynamic and propulsive forces and moments.

The model is Beard and McLain's (Small Unmanned Aircraft, Princeton 2012, ch. 4), which is also the structure of
ArduPilot's SITL ``plane`` model (libraries/SITL/SIM_Plane.cpp, after the last_letter simulator):

- Lift with stall, a sigmoid blend from the linear lift curve to a flat plate (B&M eq. 4.9-4.10):
  ``CL = (1 - s) (CL0 + CLa a) + s 2 sign(a) sin^2(a) cos(a)``,
  ``s = (1 + e^-M(a-a0) + e^M(a+a0)) / ((1 + e^-M(a-a0)) (1 + e^M(a+a0)))``.
- Drag: the parabolic polar of B&M eq. 4.11, ``CDp + (CL0 + CLa a)^2 / (pi e AR)``, blended by the same sigmoid
  to a flat plate's ``2 |sin a|^3`` past the stall (B&M and ArduPilot keep the parabola there, which grows without
  bound; both are identical below the stall).
- Stability-axis lift and drag turned into body X and Z by alpha (B&M eq. 4.18-4.19); side force, rolling, pitching
  and yawing moments linear in beta, the non-dimensional rates ``b p / 2V``, ``c q / 2V``, ``b r / 2V`` and the
  surface deflections. The elevator's drag acts on ``|de|`` (as ArduPilot's does).
- The aerodynamic forces act at a reference point offset from the centre of gravity (ArduPilot's ``CGOffset``):
  its moment ``r x F`` is added.
- Thrust along body x through the centre of gravity: Beard and McLain's motor model
  ``T = 0.5 rho S_prop C_prop ((k_motor dt)^2 - V^2)`` or a thrust proportional to throttle (ArduPilot's).

Sign conventions (body FRD): a positive surface deflection makes a positive moment about its axis. Positive
elevator = nose up (trailing edge up), positive aileron = right wing down, positive rudder = nose right (trailing
edge right). Deflections are in radians here; the plant's controls are normalised to the travel.
"""

from __future__ import annotations

import math
import tomllib
import typing
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from companion.errors import ConfigError
from companion.params import load_section, param

AIRCRAFT_DIR = Path(__file__).resolve().parent.parent / "aircraft"


@dataclass(frozen=True, slots=True)
class Geometry:
    wing_area_m2: float = param(0.0, lo=0.001, hi=500.0, unit="m^2")
    span_m: float = param(0.0, lo=0.05, hi=80.0, unit="m")
    chord_m: float = param(0.0, lo=0.01, hi=20.0, unit="m", doc="mean aerodynamic chord")
    aero_ref_from_cg_frd_m: tuple[float, ...] = param(
        [0.0, 0.0, 0.0], unit="m", doc="where the aerodynamic forces act, from the centre of gravity, body FRD"
    )

    @property
    def aspect_ratio(self) -> float:
        return self.span_m**2 / self.wing_area_m2


@dataclass(frozen=True, slots=True)
class MassProperties:
    """Mass and the inertia tensor about the centre of gravity, body FRD.

    Products of inertia are the integrals ``Ixy = sum(x y m)`` etc., so the tensor is
    ``[[Ixx, -Ixy, -Ixz], [-Ixy, Iyy, -Iyz], [-Ixz, -Iyz, Izz]]`` (B&M's ``Jxz`` is ``Ixz``).
    """

    mass_kg: float = param(0.0, lo=0.01, hi=1e5, unit="kg")
    ixx_kgm2: float = param(0.0, lo=1e-5, hi=1e6, unit="kg m^2")
    iyy_kgm2: float = param(0.0, lo=1e-5, hi=1e6, unit="kg m^2")
    izz_kgm2: float = param(0.0, lo=1e-5, hi=1e6, unit="kg m^2")
    ixy_kgm2: float = param(0.0, lo=-1e6, hi=1e6, unit="kg m^2")
    ixz_kgm2: float = param(0.0, lo=-1e6, hi=1e6, unit="kg m^2")
    iyz_kgm2: float = param(0.0, lo=-1e6, hi=1e6, unit="kg m^2")

    def tensor(self) -> tuple[tuple[float, float, float], ...]:
        return (
            (self.ixx_kgm2, -self.ixy_kgm2, -self.ixz_kgm2),
            (-self.ixy_kgm2, self.iyy_kgm2, -self.iyz_kgm2),
            (-self.ixz_kgm2, -self.iyz_kgm2, self.izz_kgm2),
        )


@dataclass(frozen=True, slots=True)
class Longitudinal:
    """Lift, drag and pitching moment; derivatives per radian, rates non-dimensional (c q / 2V)."""

    cl0: float = param(0.0, lo=-2.0, hi=2.0)
    cl_alpha: float = param(0.0, lo=0.0, hi=10.0, unit="1/rad")
    cl_q: float = param(0.0, lo=-50.0, hi=50.0)
    cl_de: float = param(0.0, lo=-5.0, hi=5.0, unit="1/rad")
    cd_p: float = param(0.0, lo=0.0, hi=2.0, doc="parasitic drag")
    oswald: float = param(0.9, lo=0.1, hi=1.0)
    cd_q: float = param(0.0, lo=-50.0, hi=50.0)
    cd_de: float = param(0.0, lo=0.0, hi=5.0, unit="1/rad", doc="acts on |de|")
    cm0: float = param(0.0, lo=-2.0, hi=2.0)
    cm_alpha: float = param(0.0, lo=-20.0, hi=5.0, unit="1/rad")
    cm_q: float = param(0.0, lo=-200.0, hi=10.0)
    cm_de: float = param(0.0, lo=-20.0, hi=20.0, unit="1/rad")
    stall_alpha_rad: float = param(0.4712, lo=0.05, hi=1.5, unit="rad", doc="alpha0 of the stall blend")
    stall_blend: float = param(50.0, lo=1.0, hi=500.0, doc="M, the sharpness of the stall blend")


@dataclass(frozen=True, slots=True)
class Lateral:
    """Side force, rolling (c_ell) and yawing (cn) moments; per radian, rates non-dimensional (b p / 2V)."""

    cy0: float = param(0.0, lo=-2.0, hi=2.0)
    cy_beta: float = param(0.0, lo=-10.0, hi=10.0, unit="1/rad")
    cy_p: float = param(0.0, lo=-10.0, hi=10.0)
    cy_r: float = param(0.0, lo=-10.0, hi=10.0)
    cy_da: float = param(0.0, lo=-10.0, hi=10.0, unit="1/rad")
    cy_dr: float = param(0.0, lo=-10.0, hi=10.0, unit="1/rad")
    c_ell0: float = param(0.0, lo=-2.0, hi=2.0)
    c_ell_beta: float = param(0.0, lo=-10.0, hi=10.0, unit="1/rad")
    c_ell_p: float = param(0.0, lo=-10.0, hi=10.0)
    c_ell_r: float = param(0.0, lo=-10.0, hi=10.0)
    c_ell_da: float = param(0.0, lo=-10.0, hi=10.0, unit="1/rad")
    c_ell_dr: float = param(0.0, lo=-10.0, hi=10.0, unit="1/rad")
    cn0: float = param(0.0, lo=-2.0, hi=2.0)
    cn_beta: float = param(0.0, lo=-10.0, hi=10.0, unit="1/rad")
    cn_p: float = param(0.0, lo=-10.0, hi=10.0)
    cn_r: float = param(0.0, lo=-10.0, hi=10.0)
    cn_da: float = param(0.0, lo=-10.0, hi=10.0, unit="1/rad")
    cn_dr: float = param(0.0, lo=-10.0, hi=10.0, unit="1/rad")


@dataclass(frozen=True, slots=True)
class Surfaces:
    """Travel (the deflection a normalised command of 1 means) and slew rate of each control surface."""

    aileron_max_rad: float = param(0.35, lo=0.01, hi=1.2, unit="rad")
    elevator_max_rad: float = param(0.35, lo=0.01, hi=1.2, unit="rad")
    rudder_max_rad: float = param(0.35, lo=0.01, hi=1.2, unit="rad")
    aileron_rate_radps: float = param(6.0, lo=0.01, hi=100.0, unit="rad/s")
    elevator_rate_radps: float = param(6.0, lo=0.01, hi=100.0, unit="rad/s")
    rudder_rate_radps: float = param(6.0, lo=0.01, hi=100.0, unit="rad/s")
    servo_lag_s: float = param(0.0, lo=0.0, hi=2.0, unit="s",
                               doc="first-order lag of every servo before its slew limit (0: none); optional")


@dataclass(frozen=True, slots=True)
class Propulsion:
    model: str = param("beard_mclain", choices=("beard_mclain", "linear"), doc="thrust law")
    s_prop_m2: float = param(0.0, lo=0.0, hi=100.0, unit="m^2", doc="beard_mclain: propeller disc area")
    c_prop: float = param(1.0, lo=0.0, hi=10.0, doc="beard_mclain: propeller efficiency coefficient")
    k_motor_mps: float = param(0.0, lo=0.0, hi=500.0, unit="m/s", doc="beard_mclain: slipstream speed at full")
    max_thrust_n: float = param(0.0, lo=0.0, hi=1e6, unit="N", doc="linear: thrust at full throttle")


@dataclass(frozen=True, slots=True)
class SixDofAirframe:
    """A complete 6-DOF airframe; every key of every section must be given in its TOML file."""

    geometry: Geometry
    mass: MassProperties
    longitudinal: Longitudinal
    lateral: Lateral
    surfaces: Surfaces
    propulsion: Propulsion


def airframe_from_toml(data: dict[str, Any], file: Path | str) -> SixDofAirframe:
    """Build an airframe from a parsed TOML document, refusing unknown and missing keys by name."""
    for name, cls in typing.get_type_hints(SixDofAirframe).items():
        section = data.get(name)
        if not isinstance(section, dict):
            raise ConfigError(f"{file}: missing table [{name}]")
        missing = sorted(g.name for g in fields(cls) if g.name not in section)
        # The thrust law needs only its own keys; the other law's keys may be left out.
        if name == "propulsion":
            model = section.get("model", "beard_mclain")
            optional = {"max_thrust_n"} if model == "beard_mclain" else {"s_prop_m2", "c_prop", "k_motor_mps"}
            missing = [m for m in missing if m not in optional]
        if name == "surfaces":
            missing = [m for m in missing if m != "servo_lag_s"]
        if missing:
            raise ConfigError(f"{file}: missing key {name}.{missing[0]}")
    unknown = sorted(set(data) - {f.name for f in fields(SixDofAirframe)})
    if unknown:
        raise ConfigError(f"{file}: unknown table [{unknown[0]}]")
    sections = {
        name: load_section(cls, data[name], file, name) for name, cls in typing.get_type_hints(SixDofAirframe).items()
    }
    return SixDofAirframe(**sections)


def load_six_dof_airframe(name: str) -> SixDofAirframe:
    """Load ``sitl/aircraft/<name>.toml``."""
    path = AIRCRAFT_DIR / f"{name}.toml"
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError as exc:
        known = ", ".join(sorted(p.stem for p in AIRCRAFT_DIR.glob("*.toml")))
        raise ConfigError(f"aircraft.model = {name!r}: no such airframe; known: {known}") from exc
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: {exc}") from exc
    return airframe_from_toml(data, path)


class AeroModel:
    """The airframe's coefficients flattened into floats, for a fast scalar evaluation."""

    __slots__ = (
        "b",
        "c",
        "cd_de",
        "cd_p",
        "cd_q",
        "cell",
        "cl0",
        "cl_alpha",
        "cl_de",
        "cl_q",
        "cm",
        "cn",
        "cy",
        "induced",
        "k_motor",
        "max_thrust",
        "model_linear",
        "prop",
        "ref",
        "s",
        "stall_a0",
        "stall_m",
    )

    def __init__(self, af: SixDofAirframe) -> None:
        g, lo, la, pr = af.geometry, af.longitudinal, af.lateral, af.propulsion
        self.s, self.b, self.c = g.wing_area_m2, g.span_m, g.chord_m
        ref = g.aero_ref_from_cg_frd_m
        if len(ref) != 3:
            raise ConfigError(f"geometry.aero_ref_from_cg_frd_m = {ref!r}: three numbers (m, body FRD)")
        self.ref = (float(ref[0]), float(ref[1]), float(ref[2]))
        self.cl0, self.cl_alpha, self.cl_q, self.cl_de = lo.cl0, lo.cl_alpha, lo.cl_q, lo.cl_de
        self.cd_p, self.cd_q, self.cd_de = lo.cd_p, lo.cd_q, lo.cd_de
        self.induced = 1.0 / (math.pi * lo.oswald * g.aspect_ratio)
        self.cm = (lo.cm0, lo.cm_alpha, lo.cm_q, lo.cm_de)
        self.stall_a0, self.stall_m = lo.stall_alpha_rad, lo.stall_blend
        self.cy = (la.cy0, la.cy_beta, la.cy_p, la.cy_r, la.cy_da, la.cy_dr)
        self.cell = (la.c_ell0, la.c_ell_beta, la.c_ell_p, la.c_ell_r, la.c_ell_da, la.c_ell_dr)
        self.cn = (la.cn0, la.cn_beta, la.cn_p, la.cn_r, la.cn_da, la.cn_dr)
        self.model_linear = pr.model == "linear"
        self.prop = 0.5 * pr.s_prop_m2 * pr.c_prop
        self.k_motor = pr.k_motor_mps
        self.max_thrust = pr.max_thrust_n

    def stall_sigma(self, alpha: float) -> float:
        m, a0 = self.stall_m, self.stall_a0
        # Written with the exponents bounded: exp(700) is near the float limit.
        e1 = math.exp(min(700.0, -m * (alpha - a0)))
        e2 = math.exp(min(700.0, m * (alpha + a0)))
        return (1.0 + e1 + e2) / ((1.0 + e1) * (1.0 + e2))

    def lift_drag(self, alpha: float) -> tuple[float, float]:
        """Static CL and CD at an angle of attack (no rate or elevator terms)."""
        sigma = self.stall_sigma(alpha)
        cl_lin = self.cl0 + self.cl_alpha * alpha
        sa = math.sin(alpha)
        cl = (1.0 - sigma) * cl_lin + sigma * 2.0 * math.copysign(1.0, alpha) * sa * sa * math.cos(alpha)
        cd = self.cd_p + (1.0 - sigma) * cl_lin * cl_lin * self.induced + sigma * 2.0 * abs(sa) ** 3
        return cl, cd

    def thrust_n(self, throttle: float, airspeed_mps: float, rho: float) -> float:
        if self.model_linear:
            return self.max_thrust * throttle
        k = self.k_motor * throttle
        return rho * self.prop * (k * k - airspeed_mps * airspeed_mps)

    def forces_moments(
        self,
        rho: float,
        ur: float,
        vr: float,
        wr: float,
        p: float,
        q: float,
        r: float,
        da: float,
        de: float,
        dr: float,
    ) -> tuple[float, float, float, float, float, float, float, float, float]:
        """Aerodynamic force (N) and moment (N m) about the CG, body FRD, from the air-relative body velocity.

        Returns (fx, fy, fz, l, m, n, airspeed, alpha, beta). Below 0.1 m/s of airspeed there is no aerodynamic load.
        """
        va = math.sqrt(ur * ur + vr * vr + wr * wr)
        if va < 0.1:
            return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, va, 0.0, 0.0
        alpha = math.atan2(wr, ur)
        beta = math.asin(max(-1.0, min(1.0, vr / va)))
        qs = 0.5 * rho * va * va * self.s
        b, c = self.b, self.c
        ph, qh, rh = b * p / (2.0 * va), c * q / (2.0 * va), b * r / (2.0 * va)
        cl, cd = self.lift_drag(alpha)
        cl += self.cl_q * qh + self.cl_de * de
        cd += self.cd_q * qh + self.cd_de * abs(de)
        ca, sa = math.cos(alpha), math.sin(alpha)
        fx = qs * (-cd * ca + cl * sa)
        fz = qs * (-cd * sa - cl * ca)
        cy = self.cy
        fy = qs * (cy[0] + cy[1] * beta + cy[2] * ph + cy[3] * rh + cy[4] * da + cy[5] * dr)
        ce, cn, cm = self.cell, self.cn, self.cm
        mx = qs * b * (ce[0] + ce[1] * beta + ce[2] * ph + ce[3] * rh + ce[4] * da + ce[5] * dr)
        my = qs * c * (cm[0] + cm[1] * alpha + cm[2] * qh + cm[3] * de)
        mz = qs * b * (cn[0] + cn[1] * beta + cn[2] * ph + cn[3] * rh + cn[4] * da + cn[5] * dr)
        rx, ry, rz = self.ref
        mx += ry * fz - rz * fy
        my += rz * fx - rx * fz
        mz += rx * fy - ry * fx
        return fx, fy, fz, mx, my, mz, va, alpha, beta

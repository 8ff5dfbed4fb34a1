"""Dryden turbulence (MIL-F-8785C section 3.7.2 / MIL-HDBK-1797 appendix, low altitude, below 1000 ft AGL), a discrete
1-cosine gust, and the wind's power-law shear with height.

Low-altitude scales and intensities (h in ft AGL, W20 the wind speed at 20 ft: 15 / 30 / 45 kt for light /
moderate / severe):

    L_w = h,  L_u = L_v = h / (0.177 + 0.000823 h)^1.2,   sigma_w = 0.1 W20,  sigma_u = sigma_v = sigma_w /
    (0.177 + 0.000823 h)^0.4

The gust velocities are white noise through the Dryden shaping filters at the airspeed V (Taylor's frozen field):

    H_u(s) = sigma_u sqrt(2 L_u / (pi V)) / (1 + (L_u / V) s)
    H_v(s) = sigma_v sqrt(L_v / (pi V)) (1 + sqrt(3) (L_v / V) s) / (1 + (L_v / V) s)^2     (w likewise)

discretised per step dt: u exactly (a first-order Gauss-Markov update), v and w as their second-order state space
(semi-implicit Euler, the step a small fraction of L / V), driven by white noise of variance pi / dt (the spectra are
one-sided in rad/s: sigma^2 = integral over 0..inf of Phi). u is along the aircraft's x axis, v along y, w along z
(body axes, as the specification's "aircraft-carried" frame for a wind-aligned flight); the caller rotates them to
NED. The angular gusts (MIL-F-8785C, b the wingspan), given a span:

    p_g = sigma_w sqrt(0.8 / (2 L_w V)) (pi / 4b)^(1/6) / (1 + (4b / pi V) s)   on white noise
    q_g = (s / V) / (1 + (4b / pi V) s) w_g,    r_g = -(s / V) / (1 + (3b / pi V) s) v_g

(q_g and r_g as (x - lowpass(x)) / (V T), p_g as a first-order Gauss-Markov update); the 6-DOF takes them as the
body rates' air-relative offset.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

FT = 0.3048
KT = 0.514444
W20_KT = {"light": 15.0, "moderate": 30.0, "severe": 45.0}
LEVELS = ("none", *W20_KT)


@dataclass(frozen=True, slots=True)
class DrydenScales:
    """Length scales (m) and intensities (m/s) of the low-altitude model at one height."""

    length_u_m: float
    length_v_m: float
    length_w_m: float
    sigma_u_mps: float
    sigma_v_mps: float
    sigma_w_mps: float


def low_altitude_scales(level: str, height_agl_m: float) -> DrydenScales:
    """MIL-F-8785C low-altitude scales; heights below 10 ft use 10 ft, above 1000 ft use 1000 ft."""
    h = min(max(height_agl_m / FT, 10.0), 1000.0)
    k = 0.177 + 0.000823 * h
    sigma_w = 0.1 * W20_KT[level] * KT
    lu = h / k**1.2 * FT
    su = sigma_w / k**0.4
    return DrydenScales(lu, lu, h * FT, su, su, sigma_w)


class Dryden:
    """Body-axis gust velocities (u, v, w) in m/s, one :meth:`step` per loop, from its own seeded generator."""

    def __init__(self, level: str, rng: np.random.Generator, span_m: float | None = None) -> None:
        if level not in W20_KT:
            raise ValueError(f"turbulence level {level!r}: one of {', '.join(W20_KT)}")
        self.level = level
        self.rng = rng
        self.u = 0.0
        self._v = [0.0, 0.0]  # the second-order filters' states (z, dz/dt)
        self._w = [0.0, 0.0]
        self.gust_frd_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self.span_m = span_m
        self.p_g = 0.0
        self._w_low = 0.0  # w_g and v_g through the rate filters' low passes
        self._v_low = 0.0
        self.rates_frd_radps: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def step(self, dt_s: float, airspeed_mps: float, height_agl_m: float) -> tuple[float, float, float]:
        sc = low_altitude_scales(self.level, height_agl_m)
        v_air = max(airspeed_mps, 1.0)
        n = self.rng.standard_normal(3)
        a = math.exp(-v_air * dt_s / sc.length_u_m)
        self.u = a * self.u + sc.sigma_u_mps * math.sqrt(1.0 - a * a) * float(n[0])
        v = _second_order(self._v, dt_s, sc.length_v_m / v_air, sc.sigma_v_mps, float(n[1]))
        w = _second_order(self._w, dt_s, sc.length_w_m / v_air, sc.sigma_w_mps, float(n[2]))
        self.gust_frd_mps = (self.u, v, w)
        if self.span_m is not None:
            b = self.span_m
            tp, tq, tr = 4 * b / (math.pi * v_air), 4 * b / (math.pi * v_air), 3 * b / (math.pi * v_air)
            k = sc.sigma_w_mps * math.sqrt(0.8 / (2 * sc.length_w_m * v_air)) * (math.pi / (4 * b)) ** (1 / 6)
            sigma_p = k * math.sqrt(math.pi / (2 * tp))  # the stationary std of the lag on noise of intensity pi
            ap = math.exp(-dt_s / tp)
            self.p_g = ap * self.p_g + sigma_p * math.sqrt(1.0 - ap * ap) * float(self.rng.standard_normal())
            self._w_low += (1.0 - math.exp(-dt_s / tq)) * (w - self._w_low)
            self._v_low += (1.0 - math.exp(-dt_s / tr)) * (v - self._v_low)
            self.rates_frd_radps = (self.p_g, (w - self._w_low) / (v_air * tq), -(v - self._v_low) / (v_air * tr))
        return self.gust_frd_mps


def _second_order(x: list[float], dt: float, tau: float, sigma: float, n: float) -> float:
    """One step of sigma sqrt(tau / pi) (1 + sqrt(3) tau s) / (1 + tau s)^2 on white noise of variance pi / dt."""
    w = n * math.sqrt(math.pi / dt)
    z, dz = x
    dz += dt * (w - z - 2.0 * tau * dz) / (tau * tau)
    z += dt * dz
    x[0], x[1] = z, dz
    return sigma * math.sqrt(tau / math.pi) * (z + math.sqrt(3.0) * tau * dz)


def one_minus_cosine(t_s: float, start_s: float, length_m: float, amplitude_mps: float, airspeed_mps: float) -> float:
    """The discrete gust of MIL-F-8785C 3.7.3: amplitude/2 (1 - cos(pi x / d_m)) over x in [0, 2 d_m], then 0;
    ``length_m`` is d_m, half the gust's length, x the distance flown through it at the airspeed."""
    x = (t_s - start_s) * max(airspeed_mps, 1.0)
    if x < 0.0 or x > 2.0 * length_m:
        return 0.0
    return 0.5 * amplitude_mps * (1.0 - math.cos(math.pi * x / length_m))


def shear_factor(height_agl_m: float, ref_agl_m: float, exponent: float) -> float:
    """The power-law profile W(h) = W(ref) (h / ref)^exponent (1/7 over open terrain), h at least 1 m."""
    if exponent == 0.0:
        return 1.0
    return float((max(height_agl_m, 1.0) / ref_agl_m) ** exponent)

"""Dryden turbulence against MIL-F-8785C's low-altitude scales: std and correlation length within 15 % over a long
seeded run; the 1-cosine gust and the shear; the turbulence reaches the plant's aerodynamics."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from sitl.plant.six_dof import SixDofPlant
from sitl.run import LOOP_HZ, Simulation
from sitl.scenario import parse_scenario
from sitl.turbulence import Dryden, low_altitude_scales, one_minus_cosine, shear_factor

V, H, DT = 12.0, 100.0, 0.1


def autocorrelation(x: np.ndarray) -> np.ndarray:
    x = x - x.mean()
    n = len(x)
    f = np.fft.rfft(x, 2 * n)
    r = np.fft.irfft(f * np.conj(f))[:n]
    return np.asarray(r / r[0])


def first_below(rho: np.ndarray, level: float) -> float:
    k = int(np.argmax(rho < level))
    return k * DT * V  # metres flown (frozen field)


def test_scales_are_the_low_altitude_formulas() -> None:
    sc = low_altitude_scales("moderate", 100.0)
    h_ft = 100.0 / 0.3048
    assert sc.length_w_m == pytest.approx(100.0)
    assert sc.length_u_m == pytest.approx(h_ft / (0.177 + 0.000823 * h_ft) ** 1.2 * 0.3048)
    assert sc.sigma_w_mps == pytest.approx(0.1 * 30 * 0.514444)
    assert sc.sigma_u_mps == pytest.approx(sc.sigma_w_mps / (0.177 + 0.000823 * h_ft) ** 0.4)
    print(f"moderate at 100 m AGL: L_u = L_v {sc.length_u_m:.0f} m, L_w {sc.length_w_m:.0f} m, "
          f"sigma_u = sigma_v {sc.sigma_u_mps:.2f} m/s, sigma_w {sc.sigma_w_mps:.2f} m/s")


def test_dryden_std_and_correlation_length_match_the_spec() -> None:
    level = "moderate"  # the levels differ only in W20, a scale (the formulas' test above)
    d = Dryden(level, np.random.default_rng(11))
    n = round(30000.0 / DT)
    out = np.array([d.step(DT, V, H) for _ in range(n)])
    sc = low_altitude_scales(level, H)
    std = out.std(axis=0)
    # u: exp(-x / L) reaches 1/e at L; v, w: exp(-x / L)(1 - x / 2L) reaches 1/(2e) at L
    lengths = (first_below(autocorrelation(out[:, 0]), math.exp(-1.0)),
               first_below(autocorrelation(out[:, 1]), 0.5 * math.exp(-1.0)),
               first_below(autocorrelation(out[:, 2]), 0.5 * math.exp(-1.0)))
    print(f"{level} over 30000 s at {V} m/s, {H} m AGL: std u/v/w {std} (spec {sc.sigma_u_mps:.3f}, "
          f"{sc.sigma_v_mps:.3f}, {sc.sigma_w_mps:.3f}); correlation lengths {lengths} m (spec {sc.length_u_m:.0f}, "
          f"{sc.length_v_m:.0f}, {sc.length_w_m:.0f})")
    assert std == pytest.approx([sc.sigma_u_mps, sc.sigma_v_mps, sc.sigma_w_mps], rel=0.15)
    assert lengths == pytest.approx((sc.length_u_m, sc.length_v_m, sc.length_w_m), rel=0.15)


def test_the_one_minus_cosine_gust_and_the_shear() -> None:
    assert one_minus_cosine(9.9, 10.0, 30.0, 4.0, 12.0) == 0.0
    assert one_minus_cosine(10.0 + 30.0 / 12.0, 10.0, 30.0, 4.0, 12.0) == pytest.approx(4.0)  # peak at d_m
    assert one_minus_cosine(10.0 + 60.0 / 12.0 + 0.01, 10.0, 30.0, 4.0, 12.0) == 0.0
    assert shear_factor(200.0, 100.0, 1.0 / 7.0) == pytest.approx(2 ** (1 / 7))
    assert shear_factor(50.0, 100.0, 0.0) == 1.0


def fly(wind: dict[str, Any], seconds: float = 20.0) -> tuple[np.ndarray, np.ndarray]:
    sc = parse_scenario({"scenario": {"name": "t", "seed": 2}, "aircraft": {"model": "xb-mia-6dof"},
                         "wind": wind}, Path("t.toml"), frozenset())
    sim = Simulation(sc)
    winds, alphas = [], []
    for _ in range(round(seconds * LOOP_HZ)):
        sim.step()
        winds.append(sim.truth.wind_ned_mps)
        alphas.append(sim.truth.alpha_rad or 0.0)
    return np.array(winds), np.array(alphas)


def test_turbulence_reaches_the_aerodynamics() -> None:
    calm_w, calm_a = fly({})
    w, a = fly({"turbulence": "moderate"})
    sc = low_altitude_scales("moderate", 100.0)
    print(f"20 s moderate: wind std NED {w.std(axis=0)}, alpha std {np.degrees(a.std()):.2f} deg "
          f"(calm {np.degrees(calm_a.std()):.2f})")
    assert float(np.abs(calm_w).max()) == 0.0
    assert float(w[:, 2].std()) > 0.3 * sc.sigma_w_mps  # a 20 s window of a ~8 s process
    assert float(a.std()) > 3.0 * float(calm_a.std()) + math.radians(0.2)


def test_a_gust_arrives_at_its_time() -> None:
    w, _ = fly({"gust_at_s": 5.0, "gust_length_m": 24.0, "gust_down_mps": -3.0}, seconds=12.0)
    t = np.arange(1, len(w) + 1) / LOOP_HZ
    assert float(np.abs(w[t < 4.99, 2]).max()) == 0.0
    assert float(w[:, 2].min()) == pytest.approx(-3.0, abs=0.1)
    assert 5.0 < float(t[np.argmin(w[:, 2])]) < 8.0


def test_angular_gusts_have_the_spec_std_and_reach_the_moments() -> None:
    b, dt, n = 2.0, 0.02, 30000
    d = Dryden("moderate", np.random.default_rng(5), span_m=b)
    rates = []
    for _ in range(n):
        d.step(dt, V, H)
        rates.append(d.rates_frd_radps)
    r = np.array(rates)
    sc = low_altitude_scales("moderate", H)
    tp = 4 * b / (math.pi * V)
    k = sc.sigma_w_mps * math.sqrt(0.8 / (2 * sc.length_w_m * V)) * (math.pi / (4 * b)) ** (1 / 6)
    sigma_p = k * math.sqrt(math.pi / (2 * tp))
    print(f"angular gusts over {n * dt:.0f} s: std p/q/r {r.std(axis=0)} rad/s (p spec {sigma_p:.4f})")
    assert float(r[:, 0].std()) == pytest.approx(sigma_p, rel=0.10)
    assert 0.001 < float(r[:, 1].std()) < 0.5 and 0.001 < float(r[:, 2].std()) < 0.5
    sim = Simulation(parse_scenario({"scenario": {"name": "t"}, "aircraft": {"model": "xb-mia-6dof"}},
                                    Path("t.toml"), frozenset()))
    assert isinstance(sim.plant, SixDofPlant)
    model, x = sim.plant.model, sim.plant.x
    calm = model.loads(x, (0.0, 0.0, 0.0), 0.5, (0.0, 0.0, 0.0), 1.1)
    model.gust_rates_frd_radps = (0.5, 0.0, 0.0)
    gusty = model.loads(x, (0.0, 0.0, 0.0), 0.5, (0.0, 0.0, 0.0), 1.1)
    assert gusty[3] - calm[3] > 0.1  # roll damping acts on p - p_g: a positive p_g rolls the aircraft right
    assert gusty[4] == pytest.approx(calm[4], abs=1e-9)

"""Seed 2's experiment: the seed configuration is the seed's, the models are right, and ours beats it."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from companion.nav.trackers import KINDS
from studies import seed2
from studies.pointmass import Air, Airframe, PointMass, numerical_jacobian

ROOT = Path(__file__).resolve().parents[2]


def test_seed_constants_and_tables() -> None:
    sc = seed2.SCENARIOS
    assert sc["climb"].q_seed == (0.0069, 0.1111, 1.0, 4.0) and sc["climb"].r_var == 0.5535  # eqs. 5-3, 5-4
    assert sc["cruise"].q_seed == (0.16, 0.64) and sc["cruise"].r_var == 0.7035  # eqs. 5-13, 5-14
    assert sc["turn"].q_seed == (0.0069, 0.1111, 25.0, 4.0) and sc["turn"].r_var == 0.6992  # eqs. 5-23, 5-24
    # the cruise Q is the appendix's sigma_a = 0.8 piecewise white noise with its off-diagonals zeroed
    assert sc["cruise"].q_seed == pytest.approx((0.8**2 / 4, 0.8**2))
    assert seed2.DURATION_S == 181 and pytest.approx(0.1261666, abs=1e-6) == seed2.FUEL_KGPS
    af = Airframe()
    assert af.span_m**2 / af.wing_area_m2 == pytest.approx(9.6774, abs=1e-4)
    # the tables' densities are the seed's ISA (eq. 4-1) at the phases' altitudes
    assert seed2.isa_density(200.0) == pytest.approx(1.202, abs=1e-3)
    assert seed2.isa_density(3000.0) == pytest.approx(0.9086, abs=1e-3)
    # eq. 4-10 runs 3900 -> 6000 N over t = 20..40 s
    assert seed2.SCENARIOS["thrust"].controls(20.0).thrust_n == pytest.approx(3900.0)
    assert seed2.SCENARIOS["thrust"].controls(40.0).thrust_n == pytest.approx(6000.0)


def test_seed_model_is_euler_with_the_seeds_matrices() -> None:
    sc = seed2.SCENARIOS["cruise"]
    truth = seed2.simulate_truth(sc)
    m = seed2.seed_model(sc, truth)
    assert np.allclose(m.Q(np.zeros(2), 1.0, np.zeros(3)), np.diag([0.16, 0.64]))
    assert np.allclose(m.R, np.eye(2) * 0.7035) and np.allclose(m.H, np.eye(2))
    x, u = np.array([0.0, 86.667]), np.array([1563.0, Airframe().cl(math.radians(2)), 5000.0])
    pm = PointMass(Airframe(), Air(0.9086))
    assert np.allclose(m.fx(x, 1.0, u), x + pm.cruise(x, u))  # one forward-Euler step of 1 s
    a, b, c = m.linearisation.at(0, 1.0)  # type: ignore[union-attr]
    # eq. 5-16: [[1, dt], [0, 1 - dt/m rho (x2e + Vw) S CD]]; eq. 5-17; and no affine term
    cd = Airframe().cd(Airframe().cl(math.radians(2)))
    assert a == pytest.approx(np.array([[1.0, 1.0], [0.0, 1.0 - 0.9086 * 95.0 * 27.32 * cd / 5000.0]]))
    assert b[1, 0] == pytest.approx(1.0 / 5000.0)
    assert not c.any()


@pytest.mark.parametrize("layout", ["climb", "cruise", "turn"])
def test_analytic_jacobians_match_numerical(layout: str) -> None:
    pm = PointMass(Airframe(), Air(1.0))
    x = {"climb": [100.0, 500.0, 90.0, 0.07], "cruise": [10.0, 140.0], "turn": [5.0, 7.0, 150.0, 1.2]}[layout]
    u = {"climb": [5000.0, 0.37, 4990.0], "cruise": [4000.0, 0.3, 4990.0], "turn": [4000.0, 0.16, 0.35, 4990.0]}
    f = getattr(pm, layout)
    a, b = getattr(pm, f"{layout}_jacobian")(np.array(x), np.array(u[layout]))
    assert np.allclose(a, numerical_jacobian(lambda y: f(y, np.array(u[layout])), np.array(x)), rtol=1e-5,
                       atol=1e-9)
    n_in = b.shape[1]
    num_b = np.column_stack([
        (f(np.array(x), np.array(u[layout]) + d) - f(np.array(x), np.array(u[layout]) - d)) / (2 * d[i])
        for i, d in ((i, np.eye(len(u[layout]))[i] * 1e-4 * max(1.0, abs(u[layout][i]))) for i in range(n_in))
    ])
    assert np.allclose(b, num_b, rtol=1e-5, atol=1e-10)


def test_truth_straight_leg_of_the_turn_is_trimmed() -> None:
    # 1543 N balances drag at 103 m/s in level flight: the straight part holds its speed
    truth = seed2.simulate_truth(seed2.SCENARIOS["turn"])
    v = truth.state[:61, 3]
    assert np.ptp(v) < 0.5
    assert truth.state[-1, 5] > math.radians(120)  # then it turns, at g tan(mu) / V


def test_ours_beats_half_the_seeds_best_in_every_phase() -> None:
    results = seed2.run_all(seeds=3)
    assert not [r for r in results if r.diverged]
    for name, sc in seed2.SCENARIOS.items():
        ours = {k: np.mean([r.mae_m for r in results if (r.scenario, r.config, r.kind) == (name, "ours", k)])
                for k in KINDS}
        assert min(ours.values()) <= 0.5 * sc.seed_best_m, (name, ours)
        seed_cfg = {k: np.mean([r.mae_m for r in results if (r.scenario, r.config, r.kind) == (name, "seed", k)])
                    for k in KINDS}
        if name in ("climb", "turn"):  # where the thesis's ordering is clear, our faithful build keeps it
            assert max(seed_cfg, key=seed_cfg.__getitem__) == "lkf"
        if name == "turn":
            assert min(seed_cfg, key=seed_cfg.__getitem__) == "ukf"


def test_reproduction_script_prints_the_table_and_plots(tmp_path: Path) -> None:
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "reproduce_seed2.py"), "--seeds", "1", "--out",
                           str(tmp_path)], capture_output=True, text=True, timeout=300, check=False)
    assert proc.returncode == 0, proc.stderr
    assert "| turn (x, after 60 s) | 75.52 | 9.09 | 1.3 |" in proc.stdout
    assert "Target (best of ours <= half the thesis's best in every phase): met." in proc.stdout
    assert len(list(tmp_path.glob("seed2-*.png"))) == 10

"""Seed 2's experiment: a point-mass Citation CJ3+ in five scenarios, tracked by LKF, EKF and UKF.

The truth integrates the full wind-axis point-mass state ``[x, y, h, V, gamma, chi, m]`` with RK4 at 10 ms, with
its own code (not the trackers' models). Measurements come at 1 Hz (or any rate) with seeded Gaussian noise whose
variances are the diagonals of the seed's R matrices. Two tracker configurations:

- ``seed``: the seed's own filters: forward-Euler models, its Q, R and P0 (eqs. 5-2..5-4, 5-12..5-14, 5-22..5-24),
  its LKF (``x' = A x + B u`` with A, B at the scenario's operating point, eqs. 5-6, 5-16, 5-26), its UKF weights
  (lambda = 3 - n: Merwe points with alpha 1, beta 0, kappa 3 - n), inputs held from the start of each interval.
- ``ours``: what we would do (each choice explained where it is made, in :func:`our_model`).

Where the seed contradicts itself we follow the digest (../shared/reference/seeds-digest.md), and say so here:
- gravity signs and the dt of the climb's last row follow eqs. 3-10/3-11 and the Jacobian 5-9, not the printed 5-8;
- the printed last rows of 5-10, 5-28 and 5-30 drop ``+ x4``; the EKF rows show the intent, which we build;
- the LKF climb matrix A (5-6) prints its last row without dt and identity; we use 5-9's row at the operating point;
- CL0 = 0.1379 as in the appendix code that produced the results (the text says 0: its climb porpoises +-10 deg);
- the alpha-varied formulas (4-8, 4-9) are garbled: alpha ramps linearly from 2 to 4 deg over t = 20..40 s, with
  thrust 3900 -> 3800 (t 20) -> 3700 (t 30) -> 3500 N (t 40), table 4-4;
- the thrust-varied scenario uses 4-10 on t = 20..40 s (3900 -> 6000 N), alpha 2 -> 1.75 -> 1.5 deg (table 4-5);
- the turn: 60 s straight at 103 m/s and 1543 N (which balances drag there: trimmed), then bank 20 deg and 3982 N;
  the table's 165 m/s is where the aircraft is headed, not a jump (speed follows T - D); the text's "radius 275 m"
  and "chi_dot 25 rad/s" contradict its own equations (radius ~7.6 km at 165 m/s); lift holds the level turn
  (L cos mu = m g) and the trackers are given that CL, as the seed gives its inputs;
- cruise phases are level by the seed's own assumption (m g - L = 0, eq. 4-7): the truth holds h, and drag uses
  CL(alpha) as the seed's equations do; all phases last 181 s (the appendix's N_it), density per the seed's tables;
- the turn's heading measurement has the seed's R variance 0.6992 rad^2, as the issue asks.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from companion.nav.trackers import KINDS, Kind, Linearisation, Tracker, TrackerModel, make_tracker, rts_smooth
from studies.pointmass import (
    Air,
    Airframe,
    PointMass,
    discrete_process_noise,
    euler_step,
    numerical_jacobian,
    rk4_step,
)

Array = npt.NDArray[np.float64]
G = 9.81
MASS0_KG = 5000.0
FUEL_KGPS = 757.0 / 6000.0  # the appendix's CC; 0.1261666 kg/s
HEAD_WIND_MPS = 25.0 / 3.0
DURATION_S = 181.0
TRUTH_DT_S = 0.01


def isa_density(h_m: float) -> float:
    """Seed 2, eq. 4-1, with its constants (lambda -6.5e-3 K/m, T0 288.15 K, g0 9.81, R 287)."""
    lam, t0, r = -6.5e-3, 288.15, 287.0
    return float(1.225 * (1.0 + lam * h_m / t0) ** (-G / (r * lam) - 1.0))


@dataclass(frozen=True)
class Controls:
    thrust_n: float
    alpha_rad: float | None  # None: lift holds level flight (the turn)
    bank_rad: float = 0.0


@dataclass(frozen=True)
class Scenario:
    name: str
    title: str
    layout: str  # climb, cruise, turn
    density: float
    h0_m: float
    v0_mps: float
    gamma0_rad: float
    controls: Callable[[float], Controls]
    level: bool
    r_var: float  # the seed's R diagonal
    q_seed: tuple[float, ...]
    window_s: float  # errors averaged from here on (the seed's windows)
    seed_best_m: float  # the seed's best mean absolute error in this phase (chapter 7)
    seed_table: tuple[float, float, float]  # LKF, EKF, UKF as the seed reports them


def _alpha_varied(t: float) -> Controls:
    thrust = 3900.0 if t < 20 else 3800.0 if t < 30 else 3700.0 if t < 40 else 3500.0
    alpha = 2.0 + 2.0 * min(max((t - 20.0) / 20.0, 0.0), 1.0)
    return Controls(thrust, math.radians(alpha))


def _thrust_varied(t: float) -> Controls:
    if t < 20:
        return Controls(3900.0, math.radians(2.0))
    if t <= 40:
        return Controls(-35.0 / 3.0 * t * t + 805.0 * t - 22600.0 / 3.0, math.radians(1.75))
    return Controls(6000.0, math.radians(1.5))


def _turn(t: float) -> Controls:
    return Controls(1543.0, None) if t < 60 else Controls(3982.0, None, math.radians(20.0))


SCENARIOS: dict[str, Scenario] = {s.name: s for s in [
    Scenario("climb", "climb (x)", "climb", 1.202, 200.0, 94.0, math.radians(4.0),
             lambda t: Controls(4964.0, math.radians(2.0)), False, 0.5535, (0.0069, 0.1111, 1.0, 4.0), 3.0, 0.6,
             (5.5, 0.6, 0.7)),
    Scenario("cruise", "cruise, steady", "cruise", 0.9086, 3000.0, 95.0, 0.0,
             lambda t: Controls(1563.0, math.radians(2.0)), True, 0.7035, (0.16, 0.64), 3.0, 0.68,
             (0.79, 0.68, 0.70)),
    Scenario("alpha", "cruise, alpha varied", "cruise", 0.9086, 3000.0, 155.0, 0.0, _alpha_varied, True, 0.7035,
             (0.16, 0.64), 3.0, 0.7, (1.3, 0.7, 1.65)),
    Scenario("thrust", "cruise, thrust varied", "cruise", 0.9086, 3000.0, 155.0, 0.0, _thrust_varied, True,
             0.7035, (0.16, 0.64), 3.0, 0.69, (0.70, 0.69, 1.43)),
    Scenario("turn", "turn (x, after 60 s)", "turn", 0.9086, 3000.0, 103.0, 0.0, _turn, True, 0.6992,
             (0.0069, 0.1111, 25.0, 4.0), 60.0, 1.30, (75.52, 9.09, 1.30)),
]}

AIRFRAME = Airframe()


def mass_at(t: float) -> float:
    return MASS0_KG - FUEL_KGPS * t


def lift_coefficient(sc: Scenario, c: Controls, v: float, m: float) -> float:
    if c.alpha_rad is not None:
        return AIRFRAME.cl(c.alpha_rad)
    return 2.0 * m * G / (sc.density * v * v * AIRFRAME.wing_area_m2 * math.cos(c.bank_rad))


# -- truth ------------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Truth:
    t: Array  # sample times, s
    state: Array  # [x, y, h, V, gamma, chi, m] at each sample
    inputs: Callable[[float], Array]  # the trackers' known inputs at any time (layout order)


def _truth_rates(sc: Scenario, t: float, s: Array) -> Array:
    _, _, _, v, gam, chi, m = s
    c = sc.controls(t)
    cl = lift_coefficient(sc, c, v, m)
    q = 0.5 * sc.density * v * v * AIRFRAME.wing_area_m2
    lift, drag = q * cl, q * AIRFRAME.cd(cl)
    v_dot = (c.thrust_n - drag) / m - G * math.sin(gam)
    gam_dot = 0.0 if sc.level else (lift * math.cos(c.bank_rad) - m * G * math.cos(gam)) / (m * v)
    chi_dot = lift * math.sin(c.bank_rad) / (m * v * math.cos(gam))
    return np.array([v * math.cos(gam) * math.cos(chi) - HEAD_WIND_MPS, v * math.cos(gam) * math.sin(chi),
                     v * math.sin(gam), v_dot, gam_dot, chi_dot, -FUEL_KGPS])


def simulate_truth(sc: Scenario, sample_dt_s: float = 1.0) -> Truth:
    """RK4 at 10 ms (time-varying inputs evaluated inside each stage), sampled every ``sample_dt_s``."""
    s = np.array([0.0, 0.0, sc.h0_m, sc.v0_mps, sc.gamma0_rad, 0.0, MASS0_KG])
    n = round(DURATION_S / sample_dt_s)
    per = round(sample_dt_s / TRUTH_DT_S)
    h = TRUTH_DT_S
    out = [s.copy()]
    t = 0.0
    for _ in range(n):
        for _ in range(per):
            k1 = _truth_rates(sc, t, s)
            k2 = _truth_rates(sc, t + h / 2, s + h / 2 * k1)
            k3 = _truth_rates(sc, t + h / 2, s + h / 2 * k2)
            k4 = _truth_rates(sc, t + h, s + h * k3)
            s = s + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            t += h
        out.append(s.copy())
    times = np.arange(n + 1, dtype=float) * sample_dt_s
    states = np.array(out)

    def inputs(at: float) -> Array:
        i = min(round(at / sample_dt_s), n)
        v, m = states[i, 3], mass_at(at)
        c = sc.controls(at)
        cl = lift_coefficient(sc, c, v, m)
        if sc.layout == "turn":
            return np.array([c.thrust_n, cl, c.bank_rad, m])
        return np.array([c.thrust_n, cl, m])

    return Truth(times, states, inputs)


def true_layout_state(sc: Scenario, s: Array) -> Array:
    """The truth in the trackers' layout."""
    if sc.layout == "climb":
        return np.array([s[0], s[2], s[3], s[4]])
    if sc.layout == "cruise":
        return np.array([s[0], s[3] - HEAD_WIND_MPS])
    return np.array([s[0], s[1], s[3], s[5]])


def measurements(sc: Scenario, truth: Truth, rng: np.random.Generator) -> Array:
    """Every state but the climb's gamma is measured (seed 2, chapter 5), with the seed's R variances."""
    states = np.array([true_layout_state(sc, s) for s in truth.state])
    z = states[:, :3] if sc.layout == "climb" else states
    return z + rng.normal(0.0, math.sqrt(sc.r_var), z.shape)


# -- the two configurations -------------------------------------------------------------------------------------
def _physics(sc: Scenario) -> tuple[PointMass, Callable[[Array, Array], Array], Callable[..., tuple[Array, Array]]]:
    pm = PointMass(AIRFRAME, Air(sc.density, HEAD_WIND_MPS, G))
    rates = {"climb": pm.climb, "cruise": pm.cruise, "turn": pm.turn}[sc.layout]
    jac = {"climb": pm.climb_jacobian, "cruise": pm.cruise_jacobian, "turn": pm.turn_jacobian}[sc.layout]
    return pm, rates, jac


def _h(sc: Scenario) -> Array:
    return np.eye(4)[:3] if sc.layout == "climb" else np.eye(2 if sc.layout == "cruise" else 4)


def _operating_point(sc: Scenario) -> tuple[Array, Array]:
    """The seed's linearisation point: the scenario's nominal values (section 5.2.1: x3e = 94, x4e = 4 deg)."""
    m = MASS0_KG
    if sc.layout == "climb":
        return np.array([0.0, sc.h0_m, sc.v0_mps, sc.gamma0_rad]), np.array([4964.0, AIRFRAME.cl(math.radians(2)), m])
    if sc.layout == "cruise":
        c = sc.controls(0.0)
        return np.array([0.0, sc.v0_mps - HEAD_WIND_MPS]), np.array([c.thrust_n, AIRFRAME.cl(c.alpha_rad or 0.0), m])
    v, mu = 165.0, math.radians(20.0)  # the turn's table values
    cl = 2.0 * m * G / (sc.density * v * v * AIRFRAME.wing_area_m2 * math.cos(mu))
    return np.array([0.0, 0.0, v, 0.0]), np.array([3982.0, cl, mu, m])


def seed_model(sc: Scenario, truth: Truth, dt: float = 1.0) -> TrackerModel:
    _, rates, jac = _physics(sc)
    q = np.diag(sc.q_seed)
    n = len(sc.q_seed)
    xe, ue = _operating_point(sc)
    a_c, b_c = jac(xe, ue)
    a_op, b_op = np.eye(n) + a_c * dt, b_c * dt

    def lin(_k: int, _dt: float) -> tuple[Array, Array, Array]:
        return a_op, b_op, np.zeros(n)  # the seed's x' = A x + B u: no affine term, no wind

    return TrackerModel(
        name=f"{sc.name} (seed)",
        fx=lambda x, step_dt, u: euler_step(rates, x, u, step_dt),
        jacobian=lambda x, step_dt, u: np.eye(n) + jac(x, u)[0] * step_dt,
        H=_h(sc), Q=lambda _x, _dt, _u: q, R=np.eye(_h(sc).shape[0]) * sc.r_var,
        angle_states=(3,) if sc.layout == "turn" else (),
        linearisation=Linearisation(lin),
    )


# Our input uncertainties, as 1-sigma errors correlated over about a second (so their white-noise spectral density
# is sigma^2 x 1 s): thrust 1 % + 10 N (engine model), lift coefficient 1 % (gusts, trim), bank 0.2 deg.
THRUST_SIGMA_FRAC, THRUST_SIGMA_N, CL_SIGMA_FRAC, BANK_SIGMA_RAD = 0.01, 10.0, 0.01, math.radians(0.2)
POSITION_WALK_M2PS = 1e-3  # a floor, so no state is ever believed exactly


def our_model(sc: Scenario, truth: Truth, x0: Array, dt: float = 1.0) -> TrackerModel:
    """What we do instead, and why:
    - transition by RK4 (10 substeps) instead of one Euler step: at 1 s the Euler step's own error is ~0.1 m in
      position per step in the turn and climb, as big as what the filter is trying to resolve;
    - inputs taken at the middle of each interval, not held from its start (the thrust ramp of 4-10 moves
      ~100 N/s: a held input is a systematic model error);
    - process noise derived from the model: the known inputs' uncertainties mapped through the input Jacobian
      (Qc = B S B') and discretised with Van Loan's method, instead of the seed's hand-set Q (whose 4 rad^2 per
      step on the flight-path and heading angles says the model knows nothing about them);
    - the linear filter linearised about the nominal trajectory (the model flown from the initial estimate with
      the known inputs: Simon 2006, section 13.1), instead of one fixed point plus no affine term;
    - the UKF with beta = 2 (optimal for Gaussian priors, Wan & van der Merwe 2000) and kappa = 0, so no sigma
      point has a negative weight (the seed's lambda = 3 - n gives W0 = -1/3 for n = 4).
    """
    _, rates, jac = _physics(sc)
    n = len(x0)
    mid = dt / 2.0

    def fx(x: Array, step_dt: float, u: Array) -> Array:
        return rk4_step(rates, x, u, step_dt, substeps=10)

    def fjac(x: Array, step_dt: float, u: Array) -> Array:
        return numerical_jacobian(lambda y: fx(y, step_dt, u), x)

    def q(x: Array, step_dt: float, u: Array) -> Array:
        a_c, b_c = jac(x, u)
        sig = [THRUST_SIGMA_FRAC * abs(u[0]) + THRUST_SIGMA_N, CL_SIGMA_FRAC * abs(u[1])]
        if sc.layout == "turn":
            sig.append(BANK_SIGMA_RAD)
        qc = b_c @ np.diag(np.square(sig)) @ b_c.T
        qc[0, 0] += POSITION_WALK_M2PS
        if sc.layout != "cruise":
            qc[1, 1] += POSITION_WALK_M2PS
        return discrete_process_noise(a_c, qc, step_dt)

    nominal = [np.array(x0, dtype=float)]
    for k in range(len(truth.t) - 1):
        nominal.append(fx(nominal[-1], dt, truth.inputs(k * dt + mid)))

    def lin(k: int, step_dt: float) -> tuple[Array, Array, Array]:
        xn = nominal[min(k, len(nominal) - 1)]
        a = fjac(xn, step_dt, truth.inputs(k * dt + mid))
        nxt = nominal[min(k + 1, len(nominal) - 1)]
        return a, np.zeros((n, 0)), nxt - a @ xn

    return TrackerModel(
        name=f"{sc.name} (ours)", fx=fx, jacobian=fjac, H=_h(sc), Q=q, R=np.eye(_h(sc).shape[0]) * sc.r_var,
        angle_states=(3,) if sc.layout == "turn" else (), linearisation=Linearisation(lin),
    )


def ukf_options(config: str, n: int) -> dict[str, float]:
    """Merwe scaled sigma points. The seed's lambda = 3 - n is alpha 1, beta 0, kappa 3 - n (chapter 2.3)."""
    if config == "seed":
        return {"alpha": 1.0, "beta": 0.0, "kappa": float(3 - n)}
    return {"alpha": 1.0, "beta": 2.0, "kappa": 0.0}


@dataclass
class RunResult:
    scenario: str
    config: str
    kind: str
    seed: int
    mae_m: float | None  # mean absolute error on the seed's axis (x) over the seed's window; None if diverged
    mae_other_m: float | None  # the other position axis (climb h, turn y)
    mae_smoothed_m: float | None  # RTS-smoothed (offline), ours only
    mae_measured_m: float
    diverged: str | None
    t: Array
    truth: Array
    z: Array
    prior: Array
    post: Array


def run_one(sc: Scenario, truth: Truth, config: str, kind: Kind, seed: int, dt: float = 1.0) -> RunResult:
    rng = np.random.default_rng([seed, list(SCENARIOS).index(sc.name)])
    z = measurements(sc, truth, rng)
    x_true = np.array([true_layout_state(sc, s) for s in truth.state])
    x0 = x_true[0].copy()
    n = len(x0)
    model = seed_model(sc, truth, dt) if config == "seed" else our_model(sc, truth, x0, dt)
    options = ukf_options(config, n) if kind == "ukf" else {}
    tracker: Tracker = make_tracker(kind, model, x0, np.eye(n), **options)
    priors, posts = [x0.copy()], [x0.copy()]
    diverged = None
    try:
        for k in range(1, len(truth.t)):
            t_prev = truth.t[k - 1]
            u = truth.inputs(t_prev + dt / 2) if config == "ours" else truth.inputs(t_prev)
            step = tracker.step(z[k], u, dt)
            priors.append(step.x_prior)
            posts.append(step.x_post)
    except (FloatingPointError, np.linalg.LinAlgError, ValueError) as exc:
        diverged = f"{type(exc).__name__}: {exc}"
    prior, post = np.array(priors), np.array(posts)
    window = truth.t >= sc.window_s
    other = 1
    mae = mae_other = smoothed = None
    if diverged is None:
        err = np.abs(post[:, 0] - x_true[:, 0])
        mae = float(np.mean(err[window]))
        if sc.layout != "cruise":
            mae_other = float(np.mean(np.abs(post[:, other] - x_true[:, other])[window]))
        if mae > 1e4 or not math.isfinite(mae):
            diverged = f"error {mae:.3g} m"
        if config == "ours" and diverged is None:
            xs = np.vstack([x0, rts_smooth(tracker)])
            smoothed = float(np.mean(np.abs(xs[:, 0] - x_true[:, 0])[window]))
    measured = float(np.mean(np.abs(z[:, 0] - x_true[:, 0])[window]))
    return RunResult(sc.name, config, kind, seed, mae, mae_other, smoothed, measured, diverged, truth.t, x_true, z,
                     prior, post)


def run_all(seeds: int, dt: float = 1.0, scenarios: list[str] | None = None) -> list[RunResult]:
    out = []
    for name in scenarios or list(SCENARIOS):
        sc = SCENARIOS[name]
        truth = simulate_truth(sc, dt)
        for config in ("seed", "ours"):
            for kind in KINDS:
                for seed in range(seeds):
                    out.append(run_one(sc, truth, config, kind, seed, dt))
    return out

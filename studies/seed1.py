"""Seed 1's longitudinal control design (chapter 2.3) checked on its own model and on our 6-DOF XB-MIA.

The seed (../shared/reference/seeds-digest.md, chapter 2.3; the full text is shared/seeds/000_aba10225605e8c36.txt,
eq. 2.26-2.27 and the transfer functions after them) linearises the XB-MIA at V = 10.36 m/s, alpha = 1.0726 deg,
prints (A, B) for the state (u, w, q, theta) and the inputs (thrust, flap, elevator), prints four transfer functions,
and designs C(s) = (2661 s^2 + 7982 s + 5321) / (s^2 + 30 s) on elevator -> pitch, claiming a phase margin of 50
(51) deg, a gain margin of 20 dB, a bandwidth of 16 rad/s and a step response of about 1.2 s; then an LQR on
(A, B) with unstated weights. What this module finds, and the readings it builds on:

- the printed A's eigenvalues are -6.40 +- 9.66i and +0.040 +- 1.27i (an unstable phugoid), not the claimed
  -10.64 +- 9.87i and -0.0029 +- 0.99i; the printed transfer functions match neither: the elevator one's
  denominator s^2 + 2.567 s + 13.44 has roots -1.28 +- 3.43i, and the printed (A, B) gives a fourth-order
  theta/E with a numerator gain of 0.00264, not 1. We treat each printed object as data and analyse the
  compensator on both: the printed elevator -> pitch transfer function ("seed TF") and the one the printed (A, B)
  yields ("seed (A, B)");
- the input units are not stated; the compensator is applied as printed, in the seed's units, on the seed's
  models; on our model (elevator in radians, positive nose up as in the seed's TF) as printed, rescaled so that
  its gain crossover is where it is on the seed's TF (the loop shape the seed designed), and rescaled so that its
  phase margin is the seed's required 50 deg (the seed's design rule on our plant: the one flown);
- the LQR weights are not given: Bryson's rule with the maxima in :data:`BRYSON_STATE_MAX` and
  :func:`input_maxima`, the inputs weighed by the accelerations they produce so that both models are treated
  alike; integral action on the pitch error gives the seed's "zero steady-state error to a step".
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sitl.atmosphere import density
from sitl.plant.aero import load_six_dof_airframe
from sitl.plant.six_dof import SixDofPlant, TrimResult
from sitl.plant.trim import linearise
from studies.lincontrol import (
    Array,
    CArray,
    Margins,
    StepMetrics,
    Tf,
    bandwidth,
    bryson,
    feedback,
    freq_response,
    lqr,
    margins,
    poles,
    poly,
    series,
    ss_to_tf,
    step_metrics,
    step_ss,
    step_tf,
)

TRIM_SPEED_MPS = 10.36  # eq. 2.26's trim
TRIM_ALPHA_DEG = 1.0726

# eq. 2.26-2.27: state (u, w, q, theta), inputs (thrust, flap, elevator), units as printed
A_SEED = np.array(
    [
        [-0.052208, 0.503867, 0.0, -9.81],
        [-1.89476, -9.52485, 8.81156, 0.0],
        [0.0000244488, -11.7177, -3.14465, 0.0],
        [0.0, 0.0, 1.0, 0.0],
    ]
)
B_SEED = np.array(
    [
        [-0.00362702, 0.0, 0.0],
        [0.0, 0.00161562, 0.0],
        [0.0, 0.0, 0.00264023],
        [0.0, 0.0, 0.0],
    ]
)
SEED_STATES = ("u", "w", "q", "theta")
SEED_INPUTS = ("thrust", "flap", "elevator")
CLAIMED_ROOTS = (complex(-0.0029, 0.99), complex(-10.64, 9.87))  # phugoid, short period (and conjugates)

# the transfer functions printed after eq. 2.27
TF_THRUST_U: Tf = (poly([1.0, 0.0]), poly([1.0, 0.0308045, 1.94388]))
TF_THRUST_THETA: Tf = (poly([0.198153]), poly([1.0, 0.0308045, 1.94388]))
TF_ELEV_Q: Tf = (poly([1.0, 0.0]), poly([1.0, 2.56728, 13.4435]))
TF_ELEV_THETA: Tf = (poly([1.0]), poly([1.0, 2.56728, 13.4435]))

COMPENSATOR: Tf = (poly([2661.0, 7982.0, 5321.0]), poly([1.0, 30.0, 0.0]))


@dataclass(frozen=True, slots=True)
class Claims:
    phase_margin_deg: float = 50.0  # the requirement; the text reports 51 deg reached
    gain_margin_db: float = 20.0
    bandwidth_radps: float = 16.0
    step_s: float = 1.2  # "the step response takes about 1.2 s"


CLAIMS = Claims()

# Bryson's rule maxima (our choice; the seed gives no weights): the largest acceptable excursion of each state
BRYSON_STATE_MAX = {"u": 1.0, "w": 1.0, "q": 1.0, "theta": math.radians(10.0), "int_theta_err": 0.1}
INPUT_ACCEL_MAX = {"thrust": 2.0, "flap": 2.0}  # m/s^2 along body x and z; the elevator: our full travel's q'


# --- the seed's model --------------------------------------------------------------------------------------------
def seed_eigenvalues() -> CArray:
    return np.asarray(sorted(np.linalg.eigvals(A_SEED), key=lambda v: (abs(v), v.imag)), dtype=np.complex128)


def seed_tf_from_ab(input_name: str, output_name: str) -> Tf:
    """A transfer function of the printed (A, B), for comparison with the printed ones."""
    j = SEED_INPUTS.index(input_name)
    c = np.zeros(4)
    c[SEED_STATES.index(output_name)] = 1.0
    return ss_to_tf(A_SEED, B_SEED[:, j], c)


# --- our model ---------------------------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class OurModel:
    a_lon: Array  # (u, w, q, theta)
    b_lon: Array  # columns: elevator (rad, positive nose up), throttle (0..1)
    trim: TrimResult
    elevator_travel_rad: float


def our_model(airspeed_mps: float = TRIM_SPEED_MPS) -> OurModel:
    """The XB-MIA 6-DOF trimmed level at the seed's speed at sea level, linearised (sitl/plant/trim.py)."""
    plant = SixDofPlant(load_six_dof_airframe("xb-mia-6dof"))
    trim = plant.start_at_trim(airspeed_mps)
    lin = linearise(plant.model, trim, density(0.0))
    travel = plant.model.travel_rad[1]
    b = lin.b_lon.copy()
    b[:, 0] = b[:, 0] / travel
    return OurModel(lin.a_lon, b, trim, travel)


def our_elevator_to_pitch(model: OurModel) -> Tf:
    return ss_to_tf(model.a_lon, model.b_lon[:, 0], np.array([0.0, 0.0, 0.0, 1.0]))


# --- the compensator ---------------------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class LoopResult:
    name: str
    gain_scale: float  # C is multiplied by this (1 = as printed)
    margins: Margins
    bandwidth_radps: float | None
    closed_poles: CArray
    stable: bool
    step: StepMetrics
    effort_per_rad: float  # the compensator's output just after a unit step of the pitch demand (C's D term)
    t: Array
    y: Array


def scaled(tf: Tf, k: float) -> Tf:
    return tf[0] * k, tf[1]


def crossover_scale(plant: Tf, w_radps: float, comp: Tf = COMPENSATOR) -> float:
    """The gain k for which |k C G(j w)| = 1: moves the gain crossover of C G to w."""
    return 1.0 / abs(complex(freq_response(series(comp, plant), np.array([w_radps]))[0]))


def phase_margin_scale(plant: Tf, pm_deg: float, comp: Tf = COMPENSATOR, lo: float = 1e-4, hi: float = 1.0) -> float:
    """The gain k for which k C G has this phase margin (bisection in log k; the margin falls as k grows here)."""
    def pm(k: float) -> float:
        return margins(series(scaled(comp, k), plant)).phase_margin_deg

    if not pm(lo) > pm_deg > pm(hi):
        raise ValueError(f"phase margin {pm_deg} deg not bracketed by k in [{lo}, {hi}]")
    for _ in range(60):
        mid = math.sqrt(lo * hi)
        if pm(mid) > pm_deg:
            lo = mid
        else:
            hi = mid
    return math.sqrt(lo * hi)


def analyse_loop(name: str, plant: Tf, k: float = 1.0, comp: Tf = COMPENSATOR, t_end_s: float = 6.0,
                 dt_s: float = 0.001) -> LoopResult:
    c = scaled(comp, k)
    loop = series(c, plant)
    closed = feedback(loop)
    cl = poles(closed)
    stable = bool(np.all(cl.real < 0))
    t, y = step_tf(closed, t_end_s, dt_s)
    effort = float(c[0][0] / c[1][0]) if c[0].size == c[1].size else 0.0
    return LoopResult(name, k, margins(loop), bandwidth(closed), cl, stable, step_metrics(t, y), effort, t, y)


# --- LQR -------------------------------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class LqrResult:
    name: str
    inputs: tuple[str, ...]
    input_max: tuple[float, ...]
    state_max: tuple[float, ...]  # u, w, q, theta, integral of the pitch error
    gain: Array  # u = -K [du, dw, q, theta - theta_ref, integral of (theta - theta_ref)]
    closed_poles: CArray
    step: StepMetrics
    peak_inputs: tuple[float, ...]  # the largest |input| during a unit pitch step
    poles_without_w: CArray  # closed-loop eigenvalues with w's column of K zeroed (no angle of attack measured)
    t: Array
    y: Array


def input_maxima(b: Array, inputs: tuple[str, ...], elevator_accel: float) -> tuple[float, ...]:
    """Each input's Bryson maximum, in its own unit: the input that makes the stated acceleration."""
    out = []
    for j, name in enumerate(inputs):
        if name == "elevator":
            out.append(elevator_accel / abs(float(b[2, j])))
        elif name in ("thrust", "throttle"):
            out.append(INPUT_ACCEL_MAX["thrust"] / abs(float(b[0, j])))
        else:
            out.append(INPUT_ACCEL_MAX["flap"] / abs(float(b[1, j])))
    return tuple(out)


def lqr_pitch(name: str, a: Array, b: Array, inputs: tuple[str, ...], input_max: tuple[float, ...],
              t_end_s: float = 6.0, dt_s: float = 0.001) -> LqrResult:
    """LQR with integral action on theta (state 3), weights by Bryson's rule, and its unit pitch-step response."""
    n, m = a.shape[0], b.shape[1]
    aa = np.zeros((n + 1, n + 1))
    aa[:n, :n] = a
    aa[n, 3] = 1.0  # d/dt integral = theta - theta_ref
    ba = np.vstack([b, np.zeros((1, m))])
    smax = tuple(BRYSON_STATE_MAX[k] for k in ("u", "w", "q", "theta", "int_theta_err"))
    k, _p, cl = lqr(aa, ba, bryson(smax), bryson(input_max))
    acl = aa - ba @ k
    # the reference as the flight controller applies it (sitl/fc/pitch_seed1.py): u = -K [dx with theta - ref,
    # integral of (theta - ref)], so it enters through K's theta column and the integrator
    ref = (ba @ k[:, 3]).copy()
    ref[n] -= 1.0
    c = np.zeros(n + 1)
    c[3] = 1.0
    t, y = step_ss(acl, ref, c, 0.0, t_end_s, dt_s)
    # input histories: u = -K z; z from the same simulation (linear: rerun with C = -K row)
    peaks = []
    for j in range(m):
        _, uj = step_ss(acl, ref, -k[j, :], 0.0, t_end_s, dt_s)
        peaks.append(float(np.max(np.abs(uj))))
    k_no_w = k.copy()
    k_no_w[:, 1] = 0.0
    no_w = np.asarray(np.linalg.eigvals(aa - ba @ k_no_w), dtype=np.complex128)
    return LqrResult(name, inputs, input_max, smax, k, cl, step_metrics(t, y), tuple(peaks), no_w, t, y)


# --- the whole study ---------------------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class Study:
    seed_eigs: CArray
    our: OurModel
    our_eigs: CArray
    plants: dict[str, Tf]
    loops: list[LoopResult]
    lqrs: list[LqrResult]
    flights: list[PitchFlight]


def run_study() -> Study:
    our = our_model()
    g_seed = TF_ELEV_THETA
    g_ab = seed_tf_from_ab("elevator", "theta")
    g_our = our_elevator_to_pitch(our)
    seed_loop = analyse_loop("seed TF", g_seed)
    wc = seed_loop.margins.gain_crossover_radps
    assert wc is not None
    loops = [
        seed_loop,
        analyse_loop("seed (A, B)", g_ab, t_end_s=60.0, dt_s=0.005),
        analyse_loop("ours, as printed", g_our),
        analyse_loop("ours, rescaled to the seed TF's crossover", g_our, crossover_scale(g_our, wc)),
        analyse_loop("ours, rescaled to PM 50 deg (flown)", g_our, phase_margin_scale(g_our, CLAIMS.phase_margin_deg)),
    ]
    elevator_accel = abs(float(our.b_lon[2, 0])) * our.elevator_travel_rad  # q' at full travel
    seed_in = input_maxima(B_SEED, SEED_INPUTS, elevator_accel)
    our_in = input_maxima(our.b_lon, ("elevator", "throttle"), elevator_accel)
    lqrs = [
        lqr_pitch("seed (A, B)", A_SEED, B_SEED, SEED_INPUTS, seed_in),
        lqr_pitch("ours", our.a_lon, our.b_lon, ("elevator", "throttle"), our_in),
        lqr_pitch("ours, elevator only", our.a_lon, our.b_lon[:, :1], ("elevator",), our_in[:1]),
    ]
    plants = {"seed TF": g_seed, "seed (A, B)": g_ab, "ours": g_our}
    our_eigs = np.asarray(np.linalg.eigvals(our.a_lon), dtype=np.complex128)
    flights = [
        fly_pitch_step("seed1_compensator"),
        fly_pitch_step("seed1_compensator", loops[3].gain_scale),
        fly_pitch_step("seed1_lqr"),
        fly_pitch_step("seed1_lqr", with_alpha=True),
    ]
    return Study(seed_eigenvalues(), our, our_eigs, plants, loops, lqrs, flights)


# --- the loops on the nonlinear 6-DOF (servo slew, sampled), before the flight controller flies them -----------
@dataclass(frozen=True, slots=True)
class _PitchView:
    pitch_rad: float
    alpha_rad: float | None
    airspeed_tas_mps: float
    body_rates_frd_radps: tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class PitchFlight:
    name: str
    step_deg: float
    rise_s: float
    overshoot_pct: float
    final_deg: float  # mean over the last second
    limit_cycle_deg: float  # std of pitch over the last 2 s
    elevator_min: float  # normalised
    elevator_max: float
    t: Array
    pitch_deg: Array  # relative to trim


def fly_pitch_step(name: str, scale: float | None = None, *, step_deg: float = 3.0, loop_hz: float = 50.0,
                   duration_s: float = 6.0, with_alpha: bool = False) -> PitchFlight:
    """A pitch-demand step at t = 1 s on the nonlinear 6-DOF XB-MIA at the seed's trim, throttle held; ``name`` one
    of sitl.fc.pitch_seed1's loops (``scale`` overrides the compensator's), the loop run at ``loop_hz`` (50 Hz, as
    the flight controller's attitude loop), on the true pitch, rate and airspeed; the angle of attack only
    ``with_alpha`` (a flight controller has none: the LQR then leaves w out)."""
    from sitl.fc.pitch_seed1 import CompensatorPitch, LqrPitch, PitchTrim
    from sitl.plant import Surfaces

    plant = SixDofPlant(load_six_dof_airframe("xb-mia-6dof"))
    trim = plant.start_at_trim(TRIM_SPEED_MPS)
    pt = PitchTrim(trim.elevator, TRIM_SPEED_MPS, trim.alpha_rad, plant.model.travel_rad[1])
    ctl: CompensatorPitch | LqrPitch
    if name == "seed1_compensator":
        ctl = CompensatorPitch(pt) if scale is None else CompensatorPitch(pt, scale)
    elif name == "seed1_lqr":
        ctl = LqrPitch(pt)
    else:
        raise ValueError(name)
    dt = 1.0 / loop_hz
    theta0 = trim.pitch_rad
    n = round(duration_s / dt)
    t = np.arange(n, dtype=float) * dt
    pitch = np.empty(n)
    elev = np.empty(n)
    for k in range(n):
        tr = plant.truth
        view = _PitchView(tr.pitch_rad, tr.alpha_rad if with_alpha else None, tr.airspeed_tas_mps,
                          tr.body_rates_frd_radps)
        cmd = theta0 + (math.radians(step_deg) if t[k] >= 1.0 else 0.0)
        elev[k] = ctl.elevator(cmd, view, dt)
        pitch[k] = math.degrees(tr.pitch_rad - theta0)
        plant.step(dt, Surfaces(0.0, float(elev[k]), 0.0, trim.throttle), (0.0, 0.0, 0.0))
    after = t >= 1.0
    sm = step_metrics(t[after] - 1.0, pitch[after] / step_deg)
    last1, last2 = t >= duration_s - 1.0, t >= duration_s - 2.0
    peak = float(np.max(pitch[after]))
    label = (name if scale is None else f"{name} x{scale:.4g}") + (" (with alpha)" if with_alpha else "")
    return PitchFlight(label, step_deg, sm.rise_s,
                       max(0.0, (peak / step_deg - 1.0) * 100.0), float(np.mean(pitch[last1])),
                       float(np.std(pitch[last2])), float(np.min(elev[after])), float(np.max(elev[after])), t, pitch)

"""Seed 1's pitch loops flown: the XB-MIA 6-DOF with the emulated ArduPlane, its pitch loop the profile's own, the
seed's compensator or the LQR (``[autopilot] pitch_controller``), the companion in the loop (in process, lockstep)
holding an altitude 10 m above, then 10 m below, the start.

Each run starts level at the seed's trim speed (10.36 m/s), heading north, in the autopilot's CRUISE; the companion
takes GUIDED and holds the start heading, the stepped altitude and the start airspeed. Measured from the moment
the companion engages: the pitch tracking error (the flight controller's pitch demand, i.e. the companion's
setpoint, against the true pitch) and the altitude error against the held altitude (the whole flight, and after
the scenario's settle time). Calm air only: the simulator has no turbulence yet (``[wind] turbulence`` accepts
"none").
"""

from __future__ import annotations

import math
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sitl.run.lockstep import Runner
from sitl.run.metrics import METRIC_KEYS
from sitl.scenario import Scenario, parse_scenario

CONTROLLERS = ("default", "seed1_compensator", "seed1_lqr")
START_ALT_M = 684.0
STEPS_M = (10.0, -10.0)


def scenario(controller: str, step_m: float, *, duration_s: float = 60.0, seed: int = 1,
             airspeed_mps: float = 10.36) -> Scenario:
    data: dict[str, Any] = {
        "scenario": {"name": f"seed1-{controller}-{step_m:+g}m", "duration_s": duration_s, "seed": seed,
                     "settle_s": 20.0},
        "aircraft": {"model": "xb-mia-6dof"},
        "autopilot": {"profile": "arduplane", "pitch_controller": controller},
        "start": {"alt_m": START_ALT_M, "airspeed_mps": airspeed_mps, "heading_deg": 0.0, "mode": "CRUISE"},
        "sensors": {"gps": {"rate_hz": 5, "h_sigma_m": 0.5, "v_sigma_m": 0.8, "latency_s": 0.085}},
        "hold": {"heading_deg": 0.0, "alt_m": START_ALT_M + step_m, "airspeed_mps": airspeed_mps},
    }
    return parse_scenario(data, Path(f"<seed1 {controller} {step_m:+g} m>"), METRIC_KEYS)


class _Recorder(Runner):
    """The lockstep runner, recording the pitch demand and the truth every loop."""

    def __init__(self, sc: Scenario, out_dir: Path) -> None:
        super().__init__(sc, out_dir, in_process=True)
        self.rows: list[tuple[float, float, float, float, float, bool]] = []

    def _record(self, t: float) -> None:
        super()._record(t)
        s, fc = self.sim.truth, self.sim.fc
        self.rows.append((t, fc.demands.pitch_rad, s.pitch_rad, s.alt_msl_m, fc.last_surfaces.elevator,
                          fc.in_guided and bool(fc.axes)))


@dataclass(frozen=True, slots=True)
class Flown:
    controller: str
    step_m: float
    engaged_at_s: float | None
    pitch_err_rms_deg: float
    pitch_err_max_deg: float
    pitch_err_rms_settled_deg: float
    alt_err_rms_m: float  # from engagement
    alt_err_rms_settled_m: float  # after settle_s
    alt_overshoot_m: float  # beyond the held altitude, in the step's direction
    rise_s: float  # 10-90 % of the altitude step, from engagement
    elevator_std: float  # normalised, after settle: how busy the surface is
    elevator_saturated: float  # fraction of the loops after settle at full travel
    passed: bool
    t: np.ndarray
    alt_m: np.ndarray
    pitch_deg: np.ndarray
    pitch_cmd_deg: np.ndarray
    elevator: np.ndarray


def fly(controller: str, step_m: float, **kw: Any) -> Flown:
    sc = scenario(controller, step_m, **kw)
    with tempfile.TemporaryDirectory() as tmp:
        runner = _Recorder(sc, Path(tmp))
        result = runner.run()
    rows = np.array([r[:5] for r in runner.rows], dtype=float)
    guided = np.array([r[5] for r in runner.rows], dtype=bool)
    t = rows[:, 0]
    engaged = float(t[np.argmax(guided)]) if guided.any() else None
    on = t >= (engaged if engaged is not None else math.inf)
    settled = t >= (engaged + sc.scenario.settle_s if engaged is not None else math.inf)
    err_pitch = np.degrees(rows[:, 1] - rows[:, 2])
    target = sc.hold_alt_m
    alt_err = rows[:, 3] - target

    def rms(x: np.ndarray) -> float:
        return float(np.sqrt(np.mean(np.square(x)))) if x.size else math.nan

    progress = (rows[:, 3] - START_ALT_M) / step_m
    rise = math.nan
    if engaged is not None and on.any():
        tp, pp = t[on] - engaged, progress[on]
        i10, i90 = np.flatnonzero(pp >= 0.1), np.flatnonzero(pp >= 0.9)
        if i10.size and i90.size:
            rise = float(tp[i90[0]] - tp[i10[0]])
    over = float(np.max(progress[on]) - 1.0) * abs(step_m) if on.any() else math.nan
    elev = rows[:, 4]
    return Flown(
        controller=controller, step_m=step_m, engaged_at_s=engaged, pitch_err_rms_deg=rms(err_pitch[on]),
        pitch_err_max_deg=float(np.max(np.abs(err_pitch[on]))) if on.any() else math.nan,
        pitch_err_rms_settled_deg=rms(err_pitch[settled]), alt_err_rms_m=rms(alt_err[on]),
        alt_err_rms_settled_m=rms(alt_err[settled]), alt_overshoot_m=max(0.0, over), rise_s=rise,
        elevator_std=float(np.std(elev[settled])) if settled.any() else math.nan,
        elevator_saturated=float(np.mean(np.abs(elev[settled]) >= 0.999)) if settled.any() else math.nan,
        passed=bool(result.get("pass", False)), t=t, alt_m=rows[:, 3], pitch_deg=np.degrees(rows[:, 2]),
        pitch_cmd_deg=np.degrees(rows[:, 1]), elevator=elev)


def fly_all(steps: tuple[float, ...] = STEPS_M, **kw: Any) -> list[Flown]:
    return [fly(c, s, **kw) for c in CONTROLLERS for s in steps]


def table(flights: list[Flown]) -> str:
    lines = [
        "## Flown: the companion's altitude steps, XB-MIA 6-DOF, emulated ArduPlane, calm air",
        "",
        "From the companion's engagement: pitch tracking (FC pitch demand minus true pitch), altitude error against "
        "the held altitude (all of it, and after the 20 s settle), overshoot beyond the held altitude, 10-90 % "
        "rise of the altitude step, elevator activity after settling. Calm air only: no turbulence model yet.",
        "",
        "| pitch loop | step (m) | engaged (s) | pitch err rms (deg) | pitch err max (deg) "
        "| pitch err rms settled (deg) | alt err rms (m) | alt err rms settled (m) | overshoot (m) | rise (s) "
        "| elevator std settled | elevator saturated |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for f in flights:
        eng = "never" if f.engaged_at_s is None else f"{f.engaged_at_s:.1f}"
        lines.append(f"| {f.controller} | {f.step_m:+g} | {eng} | {f.pitch_err_rms_deg:.2f} | "
                     f"{f.pitch_err_max_deg:.2f} | {f.pitch_err_rms_settled_deg:.2f} | {f.alt_err_rms_m:.2f} | "
                     f"{f.alt_err_rms_settled_m:.3f} | {f.alt_overshoot_m:.2f} | {f.rise_s:.1f} | "
                     f"{f.elevator_std:.3f} | {100 * f.elevator_saturated:.0f} % |")
    return "\n".join(lines)


@dataclass(frozen=True, slots=True)
class OwnHold:
    """The flight controller's own CRUISE hold (no companion): a smooth pitch demand, the estimate's noise only."""

    controller: str
    pitch_err_rms_deg: float
    elevator_std: float
    elevator_saturated: float


def own_hold(controller: str, duration_s: float = 30.0, skip_s: float = 10.0) -> OwnHold:
    from sitl.run.simulation import LOOP_HZ, Simulation

    sim = Simulation(scenario(controller, 0.0))
    elev, err = [], []
    for k in range(round(duration_s * LOOP_HZ)):
        sim.step()
        if k >= skip_s * LOOP_HZ:
            elev.append(sim.fc.last_surfaces.elevator)
            err.append(math.degrees(sim.fc.demands.pitch_rad - sim.truth.pitch_rad))
    e = np.array(elev)
    return OwnHold(controller, float(np.sqrt(np.mean(np.square(err)))), float(np.std(e)),
                   float(np.mean(np.abs(e) >= 0.999)))


def own_hold_table(rows: list[OwnHold]) -> str:
    lines = [
        "The same loops under the flight controller's own CRUISE hold (no companion, 20 s after 10 s): a smooth "
        "pitch demand, so only the estimate's noise drives the elevator.",
        "",
        "| pitch loop | pitch err rms (deg) | elevator std | elevator saturated |",
        "| --- | ---: | ---: | ---: |",
    ]
    lines += [f"| {r.controller} | {r.pitch_err_rms_deg:.3f} | {r.elevator_std:.4f} | "
              f"{100 * r.elevator_saturated:.0f} % |" for r in rows]
    return "\n".join(lines)

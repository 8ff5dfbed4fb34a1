"""The 6-DOF's compiled step (sitl/plant/six_dof_kernel.py) against the Python model it fuses, step by step: the
same state to 1e-9 after 20 s of moving surfaces, wind and angular gusts, with aerodynamics and thrust on and off."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pytest

from sitl.plant import Surfaces
from sitl.plant.aero import load_six_dof_airframe
from sitl.plant.six_dof import SixDofPlant
from sitl.plant.six_dof_kernel import compiled_step

pytestmark = pytest.mark.skipif(compiled_step() is None, reason="numba is not installed (the [fast] extra) "
                                "or SITL_NO_NUMBA is set: the plant runs the Python model")


def fly(compiled: bool, *, aero: bool, thrust: bool, airframe: str) -> list[list[float]]:
    af = load_six_dof_airframe(airframe)
    trimmed = SixDofPlant(af, alt_amsl_m=684.0)
    trim = trimmed.start_at_trim(12.0 if airframe == "xb-mia-6dof" else 22.0, 0.3, (1.0, -2.0, 0.0))
    plant = SixDofPlant(af, alt_amsl_m=684.0, aero=aero, thrust=thrust, compiled=compiled)
    x = trimmed.x
    plant.set_state(pos_ned_m=(x[0], x[1], x[2]), vel_body_mps=(x[3], x[4], x[5]),
                    quat_body_to_ned=(x[6], x[7], x[8], x[9]), rates_frd_radps=(x[10], x[11], x[12]),
                    surfaces_rad=trimmed.surf_rad, throttle=trimmed.throttle)
    states = []
    for k in range(1000):
        plant.model.gust_rates_frd_radps = (0.02 * math.sin(k * 0.05), -0.01, 0.005 * math.cos(k * 0.1))
        c = Surfaces(0.4 * math.sin(k * 0.013), trim.elevator + 0.2 * math.sin(k * 0.031),
                     0.2 * math.cos(k * 0.021), 0.5 + 0.4 * math.sin(k * 0.007))
        truth = plant.step(0.02, c, (1.0, -2.0, 0.2 * math.sin(k * 0.05)))
        states.append([*plant.x, *plant.surf_rad, truth.airspeed_tas_mps, truth.alpha_rad])
    return states


@pytest.mark.parametrize("airframe", ["xb-mia-6dof", "arduplane-sitl-plane"])
@pytest.mark.parametrize(("aero", "thrust"), [(True, True), (False, False), (True, False)])
def test_compiled_step_is_the_python_model(airframe: str, aero: bool, thrust: bool) -> None:
    reference = fly(False, aero=aero, thrust=thrust, airframe=airframe)
    fast = fly(True, aero=aero, thrust=thrust, airframe=airframe)
    assert reference[-1] != reference[0]  # it moved
    worst = max(abs(a - b) for ra, rb in zip(reference, fast, strict=True) for a, b in zip(ra, rb, strict=True))
    assert worst < 1e-9


READY = """
from sitl.plant import Surfaces
from sitl.plant.aero import load_six_dof_airframe
from sitl.plant.six_dof import SixDofPlant
from sitl.plant.six_dof_kernel import compiled_step

plant = SixDofPlant(load_six_dof_airframe("xb-mia-6dof"), alt_amsl_m=684.0)
trim = plant.start_at_trim(12.0, 0.0, (0.0, 0.0, 0.0))
loaded = list(compiled_step().signatures)
plant.step(0.02, Surfaces(trim.aileron, trim.elevator, trim.rudder, trim.throttle), (1.0, -2.0, 0.0))
plant.step(0.02, Surfaces(0.1, trim.elevator, 0.0, 1.0), (0.0, 0.0, 0.0))
print(len(loaded), len(compiled_step().signatures))
"""


def test_the_kernel_is_ready_when_the_plant_is_built() -> None:
    """Building a plant loads the kernel's machine code (numba's import and cache, about a second) with the argument
    types a step passes: the first step of a flight compiles nothing (a second signature would mean the warm-up
    typed an argument differently, and the flight's first loop would pay the compile). In a process of its own:
    this one's kernel was compiled by the tests above."""
    root = Path(__file__).resolve().parents[2]
    out = subprocess.run([sys.executable, "-c", READY], cwd=root, capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["1", "1"]

"""The flight controller's rooms: one encoder per message, the attitude loop's numbers, and the walls (the FC never
reaches into the plant; companion never imports studies)."""

from __future__ import annotations

import ast
import math
from pathlib import Path

import pytest

from sitl.fc import ARDUPLANE, PROFILES
from sitl.fc.attitude import AttitudeController, AttitudeInput, SurfaceAuthority, slew
from sitl.fc.encoders import ENCODERS
from sitl.fc.profile import AttitudeTuning
from sitl.plant.point_mass import PointMassPlant, load_airframe

ROOT = Path(__file__).resolve().parents[3]


def imports(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
    return names


def test_every_streamable_message_has_exactly_one_encoder() -> None:
    used: set[str] = set()
    for profile in PROFILES.values():
        assert set(profile.available) <= set(ENCODERS) | set(profile.encoders), profile.name
        assert set(profile.encoders) <= set(profile.available), profile.name
        assert set(profile.default_intervals_hz) <= set(profile.available)
        used |= set(profile.available)
    assert used == set(ENCODERS), "an encoder no profile streams"


def test_attitude_loop_asks_for_the_rate_that_closes_the_error_in_tau() -> None:
    s0 = PointMassPlant.airborne(load_airframe("xb-mia"), 600.0, 12.0, 0.0, (0.0, 0.0, 0.0)).truth
    truth = AttitudeInput(s0.roll_rad, s0.pitch_rad, s0.body_rates_frd_radps, s0.airspeed_cas_mps)
    ctl = AttitudeController(AttitudeTuning(roll_tau_s=0.4, pitch_tau_s=0.5),
                             SurfaceAuthority(roll_rate_full_radps=1.0, pitch_rate_full_radps=2.0))
    # GIVEN 0.2 rad of roll error and 0.1 rad of pitch error WHEN tau is 0.4 s and 0.5 s THEN the rates asked are
    # 0.5 and 0.2 rad/s: half and a tenth of full travel
    s = ctl.surfaces(0.2, truth.pitch_rad + 0.1, 0.25, 0.6, truth)
    assert s.aileron == pytest.approx(0.5, rel=1e-12)
    assert s.elevator == pytest.approx(0.1, rel=1e-12)
    assert (s.rudder, s.throttle) == (0.25, 0.6)
    # GIVEN a 60 deg roll error THEN the aileron saturates at full travel
    assert ctl.surfaces(math.radians(60.0), truth.pitch_rad, 0.0, 0.5, truth).aileron == 1.0
    assert ctl.surfaces(-math.radians(60.0), truth.pitch_rad, 0.0, 0.5, truth).aileron == -1.0


def test_throttle_slews_at_its_rate() -> None:
    assert slew(0.3, 0.9, 1.0, 0.02) == pytest.approx(0.32, abs=1e-15)
    assert slew(0.3, 0.305, 1.0, 0.02) == pytest.approx(0.305, abs=1e-15)
    assert slew(0.3, 0.0, 1.0, 0.02) == pytest.approx(0.28, abs=1e-15)


def test_arduplane_reads_the_mask_its_way() -> None:
    class Msg:
        def __init__(self, mask: int, thrust: float) -> None:
            self.type_mask, self.thrust = mask, thrust

    # GIVEN mask 132 (ArduPlane's: attitude from q except yaw, thrust used) WHEN roll 60 deg THEN roll clamps at 45
    axes = ARDUPLANE.attitude_target_axes(Msg(132, 0.7), math.radians(60.0), math.radians(5.0), math.radians(45.0))
    assert axes == {"roll": pytest.approx(math.radians(45.0)), "pitch": pytest.approx(math.radians(5.0)),
                    "throttle": 0.7}
    # GIVEN mask 7 (bit 128 clear) THEN the yaw of q is the rudder: 45 deg = 4500 cdeg = full
    axes = ARDUPLANE.attitude_target_axes(Msg(7, 0.5), 0.0, 0.0, math.radians(22.5))
    assert axes["rudder"] == pytest.approx(0.5)
    # GIVEN bit 64 set THEN the thrust is not taken
    assert "throttle" not in ARDUPLANE.attitude_target_axes(Msg(132 | 64, 0.5), 0.0, 0.0, 0.0)


@pytest.mark.parametrize("path", sorted((ROOT / "sitl" / "fc").glob("*.py")), ids=lambda p: p.name)
def test_the_flight_controller_never_reaches_into_the_plant_or_the_runner(path: Path) -> None:
    names = imports(path)
    assert not {n for n in names if n.startswith(("sitl.plant.point_mass", "sitl.run"))}


@pytest.mark.parametrize("path", sorted((ROOT / "companion").rglob("*.py")), ids=lambda p: str(p.relative_to(ROOT)))
def test_companion_never_imports_studies(path: Path) -> None:
    assert not {n for n in imports(path) if n == "studies" or n.startswith("studies.")}


@pytest.mark.parametrize("path", sorted((ROOT / "sitl").rglob("*.py")), ids=lambda p: str(p.relative_to(ROOT)))
def test_the_simulator_never_imports_studies(path: Path) -> None:
    assert not {n for n in imports(path) if n == "studies" or n.startswith("studies.")}

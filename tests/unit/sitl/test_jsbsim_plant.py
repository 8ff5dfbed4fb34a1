"""The JSBSim plant: JSBSim's c172p, trimmed by JSBSim, its truth in SI, flown closed loop by the real daemon.

The tests that fly JSBSim skip, saying why, only where the jsbsim package is absent (it is in the dev extra, so
scripts/test and CI have it); the ones about configuration run everywhere.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import pytest

from companion.errors import ConfigError
from sitl.atmosphere import G0_MPS2
from sitl.plant import Surfaces
from sitl.plant.factory import PlantKind, _gains, attitude_loop, build_plant, read_airframe
from sitl.plant.jsbsim import FT_M, KT_MPS, JsbsimMissingError, JsbsimPlant, jsbsim_available

ROOT = Path(__file__).resolve().parents[3]
SCENARIO = ROOT / "sitl" / "scenarios" / "jsbsim-c172.toml"
needs_jsbsim = pytest.mark.skipif(not jsbsim_available(),
                                  reason="the jsbsim package is not installed (pip install '.[jsbsim]')")
ALT_M, TAS_MPS = 1600.0, 50.0


def c172(wind: tuple[float, float, float] = (0.0, 0.0, 0.0), heading_rad: float = 0.0) -> JsbsimPlant:
    af = read_airframe("jsbsim:c172p")
    plant = build_plant(af, ALT_M, TAS_MPS, heading_rad, wind, -35.363261, 149.165230)
    assert isinstance(plant, JsbsimPlant)
    return plant


def fly(plant: JsbsimPlant, seconds: float, surfaces: Surfaces, wind: tuple[float, float, float] = (0.0, 0.0, 0.0)):
    truth = plant.truth
    for _ in range(round(seconds * 50)):
        truth = plant.step(0.02, surfaces, wind)
    return truth


@needs_jsbsim
def test_c172_starts_airborne_trimmed_and_flies_straight_and_level_for_30_s() -> None:
    plant = c172()
    t0 = plant.truth
    pitch, throttle = plant.trim(TAS_MPS)
    # JSBSim's own trim of a C172 at 97 kt, 1600 m: about 1 deg nose up on 70 % throttle
    assert math.degrees(pitch) == pytest.approx(1.0, abs=2.0)
    assert throttle == pytest.approx(0.72, abs=0.1)
    assert t0.alt_msl_m == pytest.approx(ALT_M, abs=0.01) and t0.pos_ned_m == pytest.approx((0.0, 0.0, 0.0), abs=0.01)
    assert t0.airspeed_tas_mps == pytest.approx(TAS_MPS, abs=0.01)
    assert plant.base_dt_s == pytest.approx(1.0 / 120.0)
    t = fly(plant, 30.0, plant.trim_surfaces)
    assert t.time_s == pytest.approx(30.0)
    assert plant.fdm_steps == 1500 * 3  # a 20 ms loop is three JSBSim steps of 1/150 s
    assert t.pos_ned_m[0] == pytest.approx(30.0 * TAS_MPS, abs=5.0)  # flew north, 1500 m
    assert abs(t.pos_ned_m[1]) < 5.0
    assert abs(t.alt_msl_m - ALT_M) < 3.0  # measured: 0.2 m
    assert abs(math.degrees(t.roll_rad)) < 2.0 and abs(math.degrees(t.pitch_rad - pitch)) < 1.0
    assert t.airspeed_tas_mps == pytest.approx(TAS_MPS, abs=0.5)
    assert abs(t.vel_ned_mps[2]) < 0.5


@needs_jsbsim
def test_truth_is_in_si_units_against_jsbsims_own_properties() -> None:
    plant = c172(wind=(0.0, 10.0, 0.0))
    s = plant.trim_surfaces
    # a rolling, yawing, pitching moment so the rates and accelerations are not zero
    t = fly(plant, 3.0, Surfaces(s.aileron + 0.2, s.elevator + 0.05, s.rudder + 0.1, s.throttle), (0.0, 10.0, 0.0))
    f = plant.fdm
    assert t.alt_msl_m == pytest.approx(f["position/h-sl-meters"], abs=1e-6)
    assert t.alt_msl_m == pytest.approx(f["position/h-sl-ft"] * 0.3048, abs=1e-6)
    assert t.alt_msl_m == pytest.approx(ALT_M - t.pos_ned_m[2], abs=0.01)  # within the earth's curvature
    assert t.airspeed_tas_mps == pytest.approx(f["velocities/vtrue-kts"] * 1852.0 / 3600.0, rel=1e-9)
    # calibrated airspeed: ours from the TAS and our ISA, JSBSim's from its own atmosphere; within 0.5 %
    assert t.airspeed_cas_mps == pytest.approx(f["velocities/vc-kts"] * KT_MPS, rel=0.005)
    assert t.vel_ned_mps[0] == pytest.approx(f["velocities/v-north-fps"] * 0.3048, rel=1e-9)
    assert t.vel_ned_mps[2] == pytest.approx(f["velocities/v-down-fps"] * 0.3048, rel=1e-9)
    assert math.degrees(t.alpha_rad) == pytest.approx(f["aero/alpha-deg"], abs=1e-6)
    assert math.degrees(t.beta_rad) == pytest.approx(f["aero/beta-deg"], abs=1e-6)
    assert math.degrees(t.roll_rad) == pytest.approx(f["attitude/phi-deg"], abs=1e-6)
    assert t.heading_deg == pytest.approx(f["attitude/psi-deg"] % 360.0, abs=1e-6)
    assert abs(math.degrees(t.roll_rad)) > 10.0  # it did roll
    assert abs(t.body_rates_frd_radps[2]) > 0.02 and t.body_rates_frd_radps == pytest.approx(
        (f["velocities/p-rad_sec"], f["velocities/q-rad_sec"], f["velocities/r-rad_sec"]), rel=1e-12)
    # the accelerometer at the pilot: JSBSim's normalised load n_z = f_z / g0 (negative in level flight)
    assert t.specific_force_frd_mps2[2] / G0_MPS2 == pytest.approx(f["accelerations/n-pilot-z-norm"], rel=1e-6)
    assert t.specific_force_frd_mps2[2] == pytest.approx(-G0_MPS2 * 1.08, abs=0.5)  # a 1.08 g turn
    assert t.specific_force_frd_mps2[0] == pytest.approx(f["accelerations/a-pilot-x-ft_sec2"] * FT_M, rel=1e-9)
    # the wind is the air's velocity over the ground: ground velocity less wind is the air velocity, |.| = TAS
    assert t.wind_ned_mps == (0.0, 10.0, 0.0)
    assert f["atmosphere/wind-east-fps"] * 0.3048 == pytest.approx(10.0)
    air = [v - w for v, w in zip(t.vel_ned_mps, t.wind_ned_mps, strict=True)]
    assert math.hypot(*air) == pytest.approx(t.airspeed_tas_mps, rel=1e-3)
    # the quaternion is the Euler angles' (scalar part positive); the position is the geodetic one, in metres
    q = t.quat
    assert q[0] > 0.0 and math.hypot(*q) == pytest.approx(1.0)
    assert math.hypot(t.pos_ned_m[0], t.pos_ned_m[1]) == pytest.approx(
        math.hypot(f["position/distance-from-start-lat-mt"], f["position/distance-from-start-lon-mt"]), rel=0.01)


@needs_jsbsim
def test_surface_signs_are_this_sitls_roll_right_nose_up_yaw_right() -> None:
    plant = c172()
    s = plant.trim_surfaces
    rates = []
    for k in range(3):
        plant.trim(TAS_MPS)
        d = [0.0, 0.0, 0.0]
        d[k] = 0.3 if k != 1 else 0.05
        t = fly(plant, 0.5, Surfaces(s.aileron + d[0], s.elevator + d[1], s.rudder + d[2], s.throttle))
        rates.append(t.body_rates_frd_radps[k])
    assert rates[0] == pytest.approx(0.25, abs=0.1)  # p, rad/s: measured 0.24 after 0.5 s
    assert rates[1] == pytest.approx(0.03, abs=0.02)  # q: measured 0.03
    assert rates[2] == pytest.approx(0.10, abs=0.04)  # r: measured 0.11


@needs_jsbsim
def test_closed_loop_heading_hold_on_the_c172_with_the_real_daemon_in_process(tmp_path: Path) -> None:
    from sitl.run import Runner
    from sitl.scenario import load_scenario

    sc = load_scenario(SCENARIO)
    assert sc.aircraft.model == "jsbsim:c172p"
    runner = Runner(sc, tmp_path, in_process=True)
    assert isinstance(runner.sim.plant, JsbsimPlant)
    m = runner.run()
    assert m["pass"], m["failures"]
    assert m["engaged_at_s"] == pytest.approx(1.0, abs=0.1)
    g = m["guidance"]
    # the scenario's thresholds (heading 10 deg, altitude 25 m); measured 2.3 deg and 11.7 m
    assert g["heading_err_max_deg"] < 5.0
    assert g["alt_err_max_m"] < 20.0
    assert g["airspeed_err_rms_mps"] < 2.0  # measured 0.5 m/s (calibrated)
    assert m["link"]["missed_deadlines"] == 0
    assert runner.sim.truth.heading_deg == pytest.approx(90.0, abs=5.0)


def test_attitude_gains_file_is_checked_by_name(tmp_path: Path) -> None:
    path = tmp_path / "x.toml"
    g = _gains({"attitude": {"roll_tconst_s": 0.6, "roll": {"ff": 0.8, "p": 0.9}}}, path)
    assert g.roll_tconst_s == 0.6 and g.roll.ff == 0.8 and g.roll.i == 0.25  # the rest at ArduPlane's values
    with pytest.raises(ConfigError, match=r"attitude.roll_tau: unknown"):
        _gains({"attitude": {"roll_tau": 0.5}}, path)
    with pytest.raises(ConfigError, match=r"attitude.pitch.kp: unknown"):
        _gains({"attitude": {"pitch": {"kp": 0.5}}}, path)
    with pytest.raises(ConfigError, match=r"unknown table \[mass\]"):
        _gains({"mass": {}}, path)


@needs_jsbsim
def test_c172_gains_come_from_its_file_and_unknown_aircraft_are_named() -> None:
    af = read_airframe("jsbsim:c172p")
    assert af.kind is PlantKind.JSBSIM and af.attitude_gains is not None
    assert af.attitude_gains.scaling_speed_mps == 50.0 and af.attitude_gains.roll.ff == 0.8
    loop = attitude_loop(af)
    assert loop is not None and loop.rate_hz == 50.0
    with pytest.raises(ConfigError, match=r"ships no aircraft 'c999'; known: .*c172p"):
        read_airframe("jsbsim:c999")


def test_without_jsbsim_the_error_says_how_to_install(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "jsbsim", None)  # import jsbsim now raises ImportError
    assert not jsbsim_available()
    with pytest.raises(JsbsimMissingError, match=r"pip install '\.\[jsbsim\]'"):
        read_airframe("jsbsim:c172p")

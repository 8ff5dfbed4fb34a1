"""The 6-DOF in the Plant seam: the airframe file's kind picks the plant; ArduPlane's attitude loop; the FC's own
estimate."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from companion.errors import ConfigError
from companion.geo import LocalFrame
from sitl.fc.attitude import AcPid, ArduPlaneAttitude, AttitudeInput, RatePid
from sitl.fc.estimator import FcEstimator
from sitl.plant import Surfaces, Truth
from sitl.plant.factory import PlantKind, _kind, build_plant, read_airframe
from sitl.plant.point_mass import PointMassPlant
from sitl.plant.six_dof import SixDofPlant
from sitl.run.simulation import Simulation
from sitl.scenario import parse_scenario
from sitl.sensors import GpsReading, ImuReading, SensorReadings


def test_the_file_kind_picks_the_plant() -> None:
    pm, six = read_airframe("xb-mia"), read_airframe("arduplane-sitl-plane")
    assert (pm.kind, six.kind) == (PlantKind.POINT_MASS, PlantKind.SIX_DOF)
    assert isinstance(build_plant(pm, 684.0, 12.0, 0.0, (0.0, 0.0, 0.0)), PointMassPlant)
    plant = build_plant(six, 644.0, 22.0, math.pi / 2, (0.0, 0.0, 0.0))
    assert isinstance(plant, SixDofPlant)
    t = plant.truth
    assert isinstance(t, Truth)
    assert t.airspeed_tas_mps == pytest.approx(22.0, abs=1e-9)
    assert t.heading_deg == pytest.approx(90.0, abs=1e-9)
    assert t.alt_msl_m == pytest.approx(644.0, abs=1e-9)


@pytest.mark.parametrize(("data", "match"), [
    ({"geometry": {}, "airframe": {}}, "both a point-mass"),
    ({"wing": {}}, "not an airframe"),
    ({"kind": "glider", "airframe": {}}, "not an airframe kind"),
    ({"airframe": {}, "lateral": {}}, "both a point-mass"),
    ({"kind": "six_dof", "airframe": {}}, "unknown table \\[airframe\\] in a six_dof airframe"),
    ({"geometry": {}, "extra": {}}, "unknown table \\[extra\\]"),
])
def test_malformed_airframe_files_are_refused_by_name(data: dict[str, object], match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        _kind(data, Path("x.toml"))  # type: ignore[arg-type]


def test_a_six_dof_file_missing_a_table_is_refused_not_defaulted(tmp_path: Path,
                                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    from sitl.plant import factory

    (tmp_path / "half.toml").write_text("[geometry]\nwing_area_m2 = 0.45\n", encoding="utf-8")
    monkeypatch.setattr(factory, "AIRCRAFT_DIR", tmp_path)
    with pytest.raises(ConfigError, match="missing"):
        read_airframe("half")
    with pytest.raises(ConfigError, match="no such airframe"):
        read_airframe("nothing")


def test_a_scenario_on_a_six_dof_airframe_flies_it_at_the_loop_rate() -> None:
    sc = parse_scenario({"scenario": {"name": "x"}, "aircraft": {"model": "arduplane-sitl-plane"},
                         "start": {"airspeed_mps": 22.0, "alt_m": 644.0}}, Path("x"), frozenset())
    sim = Simulation(sc)
    assert isinstance(sim.plant, SixDofPlant) and isinstance(sim.fc.attitude, ArduPlaneAttitude)
    for _ in range(50 * 20):
        sim.step()
    plant = sim.plant
    assert plant.substeps == 4 * 50 * 20  # 5 ms RK4 steps inside the 50 Hz loop
    s = sim.truth
    assert abs(math.degrees(s.roll_rad)) < 1.0  # CRUISE: wings level on its heading
    assert abs(s.alt_msl_m - 644.0) < 3.0 and abs(s.airspeed_tas_mps - 22.0) < 1.0


def test_ac_pid_filters_its_target_and_feeds_it_forward() -> None:
    pid = AcPid(RatePid(ff=0.5, p=0.0, i=0.0, d=0.0, fltt_hz=3.0))
    pid.update(0.0, 0.0, 0.02, False)
    pid.update(1.0, 0.0, 0.02, False)
    alpha = 0.02 / (0.02 + 1.0 / (2.0 * math.pi * 3.0))
    assert pid.target == pytest.approx(alpha, rel=1e-12)
    assert pid.ff() == pytest.approx(0.5 * alpha, rel=1e-12)


def test_ac_pid_integrator_holds_while_the_output_is_limited() -> None:
    pid = AcPid(RatePid(ff=0.0, p=0.0, i=1.0, d=0.0, imax=0.3))
    for _ in range(10):
        pid.update(1.0, 0.0, 0.1, False)
    assert pid.integrator == pytest.approx(0.3)  # IMAX
    pid.integrator = 0.1
    pid.update(1.0, 0.0, 0.1, True)
    assert pid.integrator == pytest.approx(0.1)  # limited: no growth
    pid.update(-1.0, 0.0, 0.1, True)
    assert pid.integrator < 0.1  # but it may shrink


def test_arduplane_loop_rate_limit_speed_scaler_and_rudder_mix() -> None:
    loop = ArduPlaneAttitude()
    assert loop.speed_scaler(22.0) == pytest.approx(15.0 / 22.0)
    assert loop.speed_scaler(None) == 1.0
    assert loop.speed_scaler(100.0) == pytest.approx(0.25)  # SCALING_SPEED / (2 AIRSPEED_MAX)
    level = AttitudeInput(0.0, 0.0, (0.0, 0.0, 0.0), 22.0, 1.0)
    s = loop.surfaces(math.radians(60.0), 0.0, None, 0.5, level, 0.0)
    assert loop.last_rates_dps[0] == pytest.approx(90.0)  # 60 deg / 0.25 s = 240 deg/s, limited to RMAX 90
    # first call: FF + P on the unfiltered target; scaled by the speed scaler (FF once, P twice)
    sc = 15.0 / 22.0
    ff = math.degrees(0.237212 * math.radians(90.0) * sc * sc / sc)
    p = math.degrees(0.3 * math.radians(90.0) * sc * sc)
    assert s.aileron == pytest.approx(min(1.0, (ff + p) / 45.0), rel=1e-9)
    assert s.rudder == pytest.approx(0.5 * s.aileron)  # KFF_RDDRMIX
    s2 = loop.surfaces(math.radians(60.0), 0.0, 0.25, 0.5, level, 0.02)
    assert s2.rudder == 0.25  # a commanded rudder goes straight out


def test_servo_lag_of_the_arduplane_airframe() -> None:
    plant = build_plant(read_airframe("arduplane-sitl-plane"), 644.0, 22.0, 0.0, (0.0, 0.0, 0.0))
    assert isinstance(plant, SixDofPlant)
    e0 = plant.surf_rad[1]
    plant.step(0.005, Surfaces(0.0, 1.0, 0.0, 0.5))
    travel = plant.model.travel_rad[1]
    expected = e0 + (travel - e0) * (1.0 - math.exp(-0.005 / 0.14))  # SIM_SERVO_SPEED 0.14 s, under the slew limit
    assert plant.surf_rad[1] == pytest.approx(expected, rel=1e-12)


FRAME = LocalFrame(-35.36, 149.16, 600.0)


def _imu(t: float, gyro: tuple[float, float, float], accel: tuple[float, float, float]) -> SensorReadings:
    """50 Hz IMU; a 5 Hz GPS standing still at the origin."""
    k = math.floor(t * 5.0 + 1e-9)
    gps = GpsReading(k / 5.0, FRAME.lat_deg, FRAME.lon_deg, FRAME.alt_m, (0.0, 0.0, 0.0), 0.0)
    return SensorReadings(gps=gps, imu=ImuReading(t, accel, gyro))


def test_estimator_integrates_the_gyro_and_the_accelerometer_levels_it() -> None:
    est = FcEstimator(FRAME, 0.0, 0.0, 0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    for k in range(1, 51):  # 1 s of 0.1 rad/s roll rate with an accelerometer that says "level"
        est.update(_imu(k * 0.02, (0.1, 0.0, 0.0), (0.0, 0.0, -9.80665)), k * 0.02)
    roll_1s = est.estimate.roll_rad
    assert 0.085 < roll_1s < 0.1  # the gyro, less a little pull back to level
    for k in range(51, 51 + 50 * 30):  # 30 s still: the accelerometer levels it, the bias learns nothing real
        est.update(_imu(k * 0.02, (0.0, 0.0, 0.0), (0.0, 0.0, -9.80665)), k * 0.02)
    assert abs(est.estimate.roll_rad) < 0.01 < roll_1s


def test_estimator_learns_a_gyro_bias() -> None:
    est = FcEstimator(FRAME, 0.0, 0.0, 0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    for k in range(1, 50 * 300):
        est.update(_imu(k * 0.02, (0.01, -0.005, 0.0), (0.0, 0.0, -9.80665)), k * 0.02)
    assert est.bias[0] == pytest.approx(0.01, abs=0.002)
    assert est.bias[1] == pytest.approx(-0.005, abs=0.002)
    assert abs(est.estimate.roll_rad) < 0.01 and abs(est.estimate.pitch_rad) < 0.01


def test_fc_reports_its_estimate_not_the_truth() -> None:
    sc = parse_scenario({"scenario": {"name": "x", "seed": 3}, "aircraft": {"model": "arduplane-sitl-plane"},
                         "start": {"airspeed_mps": 22.0, "alt_m": 644.0, "mode": "GUIDED"}}, Path("x"), frozenset())
    sim = Simulation(sc)
    for _ in range(50 * 10):
        sim.step()
    msg = sim.server.message("ATTITUDE", sim.time_s)
    e, s = sim.fc.estimate, sim.truth
    assert e is not None
    assert msg.roll == pytest.approx(e.roll_rad, abs=1e-6)
    assert msg.roll != s.roll_rad  # an estimate, with its own error...
    assert abs(msg.roll - s.roll_rad) < math.radians(1.5)  # ... a small one in a steady loiter
    gpi = sim.server.message("GLOBAL_POSITION_INT", sim.time_s)
    assert gpi.alt / 1000.0 == pytest.approx(e.alt_msl_m, abs=1e-3)
    assert abs(gpi.alt / 1000.0 - s.alt_msl_m) < 2.0


def test_servo_output_raw_reports_the_attitude_loops_surfaces() -> None:
    sc = parse_scenario({"scenario": {"name": "x"}, "aircraft": {"model": "arduplane-sitl-plane"},
                         "start": {"airspeed_mps": 22.0, "alt_m": 644.0, "mode": "GUIDED"}}, Path("x"), frozenset())
    sim = Simulation(sc)
    for _ in range(25):
        sim.step()
    sf = sim.fc.last_surfaces
    msg = sim.server.message("SERVO_OUTPUT_RAW", sim.time_s)
    assert abs(sf.aileron) > 0.01  # entering its loiter: the ailerons work
    assert (msg.servo1_raw, msg.servo2_raw, msg.servo4_raw) == (
        1500 + round(400 * sf.aileron), 1500 + round(400 * sf.elevator), 1500 + round(400 * sf.rudder))
    assert msg.servo3_raw == 1000 + round(sim.fc.throttle * 1000)


def test_the_estimate_is_seeded_and_deterministic() -> None:
    def fly(seed: int) -> tuple[float, ...]:
        sc = parse_scenario({"scenario": {"name": "x", "seed": seed}, "aircraft": {"model": "arduplane-sitl-plane"},
                             "start": {"airspeed_mps": 22.0, "alt_m": 644.0, "mode": "GUIDED"}}, Path("x"),
                            frozenset())
        sim = Simulation(sc)
        for _ in range(150):
            sim.step()
        e = sim.fc.estimate
        assert e is not None
        return (*e.quat_body_to_ned, *e.gyro_bias_frd_radps, e.alt_msl_m)

    assert fly(7) == fly(7)
    assert fly(7) != fly(8)

"""The built-in 6-DOF plant: trim, free flight, conservation laws, control signs, actuators, linear modes."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import numpy.typing as npt
import pytest
import scipy.linalg

from companion.errors import ConfigError
from sitl.atmosphere import G0_MPS2
from sitl.plant.aero import SixDofAirframe, airframe_from_toml, load_six_dof_airframe
from sitl.plant.base import Surfaces
from sitl.plant.six_dof import SixDofPlant, TrimError, dcm_from_quat, euler_from_quat, quat_from_euler
from sitl.plant.trim import LON_INPUTS, LON_STATES, derivative12, lateral_modes, linearise, longitudinal_modes

RHO0 = 1.225  # ISA sea level; the plants below start at 0 m AMSL

# Seed 1's printed longitudinal model (eq. 2.26), states (u, w, q, theta).
SEED1_A = np.array(
    [
        [-0.052208, 0.503867, 0.0, -9.81],
        [-1.89476, -9.52485, 8.81156, 0.0],
        [0.0000244488, -11.7177, -3.14465, 0.0],
        [0.0, 0.0, 1.0, 0.0],
    ]
)


@pytest.fixture(scope="module")
def xb_mia() -> SixDofAirframe:
    return load_six_dof_airframe("xb-mia-6dof")


@pytest.fixture(scope="module")
def ardu() -> SixDofAirframe:
    return load_six_dof_airframe("arduplane-sitl-plane")


# --- airframe files ------------------------------------------------------------------------------------------
def test_airframe_file_refuses_unknown_and_missing_keys() -> None:
    import tomllib

    from sitl.plant.aero import AIRCRAFT_DIR

    data = tomllib.loads((AIRCRAFT_DIR / "xb-mia-6dof.toml").read_text())
    data["lateral"]["cn_betta"] = 0.1
    with pytest.raises(ConfigError, match=r"unknown key lateral\.cn_betta"):
        airframe_from_toml(data, "x.toml")
    del data["lateral"]["cn_betta"]
    del data["longitudinal"]["cm_q"]
    with pytest.raises(ConfigError, match=r"missing key longitudinal\.cm_q"):
        airframe_from_toml(data, "x.toml")
    with pytest.raises(ConfigError, match="no such airframe"):
        load_six_dof_airframe("no-such-plane")


# --- trim ----------------------------------------------------------------------------------------------------
def test_xb_mia_trims_in_level_flight_near_the_seeds_point(xb_mia: SixDofAirframe) -> None:
    plant = SixDofPlant(xb_mia)
    pitch, throttle = plant.trim(10.36)
    t = plant.trim_result
    assert t is not None
    # The airframe file puts the seed's trim (10.36 m/s, alpha 1.0726 deg) at zero elevator; thrust carries a
    # little of the weight (T sin(alpha)), so alpha is a little lower.
    assert math.degrees(t.alpha_rad) == pytest.approx(1.046, abs=0.01)
    assert pitch == t.alpha_rad
    assert t.elevator == pytest.approx(-0.003, abs=0.002)
    assert throttle == pytest.approx(0.626, abs=0.005)
    assert (t.aileron, t.rudder, t.beta_rad) == pytest.approx((0.0, 0.0, 0.0), abs=1e-9)
    assert t.residual < 1e-9
    # Across 10-11 m/s: slower flight needs more alpha and (on this side of the drag bucket) less throttle.
    a10, a11 = (SixDofPlant(xb_mia).start_at_trim(v) for v in (10.0, 11.0))
    assert a10.alpha_rad > t.alpha_rad > a11.alpha_rad
    assert 0.5 < a10.throttle < a11.throttle < 0.8


def test_arduplane_sitl_plane_trims_at_22_mps_near_half_throttle(ardu: SixDofAirframe) -> None:
    t = SixDofPlant(ardu).start_at_trim(22.0)
    # plane.parm: AIRSPEED_CRUISE 22, TRIM_THROTTLE 50. Drag 0.5 rho V^2 S (0.1 + CL^2 / (pi e AR)) = 13.5 N
    # against 28.02 N of full thrust.
    assert t.throttle == pytest.approx(0.482, abs=0.005)
    assert math.degrees(t.alpha_rad) == pytest.approx(-3.38, abs=0.02)  # CL0 0.56 is far above the 0.147 needed
    assert abs(t.elevator) < 0.05


def test_trim_refuses_what_the_airframe_cannot_do(xb_mia: SixDofAirframe) -> None:
    assert SixDofPlant(xb_mia).start_at_trim(16.0).throttle == pytest.approx(0.946, abs=0.005)
    with pytest.raises(TrimError, match=r"needs throttle 1\.06"):
        SixDofPlant(xb_mia).trim(18.0)  # the 20 m/s slipstream cannot pull the drag at 18 m/s


# --- free flight ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize(("name", "speed"), [("xb-mia-6dof", 10.36), ("arduplane-sitl-plane", 22.0)])
def test_released_at_trim_the_aircraft_holds_altitude_and_speed(name: str, speed: float) -> None:
    plant = SixDofPlant(load_six_dof_airframe(name))
    trim = plant.start_at_trim(speed, heading_rad=0.7, wind_ned_mps=(-3.0, 2.0, 0.0))
    worst_alt = worst_speed = worst_roll = 0.0
    for _ in range(20 * 50):
        truth = plant.step(0.02, trim.controls, (-3.0, 2.0, 0.0))
        worst_alt = max(worst_alt, abs(truth.alt_rel_m))
        worst_speed = max(worst_speed, abs(truth.airspeed_tas_mps - speed))
        worst_roll = max(worst_roll, abs(truth.roll_rad))
    # The trim residual is 1e-11 m/s^2 or less: 20 s of free flight in a steady wind stays on the trim to
    # millimetres. (Both airframes' spirals are stable, so nothing diverges here.)
    assert worst_alt < 1e-3
    assert worst_speed < 1e-4
    assert worst_roll < 1e-6
    assert truth.time_s == pytest.approx(20.0)
    travelled = math.hypot(truth.pos_ned_m[0] + 3.0 * 20, truth.pos_ned_m[1] - 2.0 * 20)
    assert travelled == pytest.approx(speed * 20.0, rel=1e-4)  # through the air: 20 s at the trim speed
    assert math.atan2(truth.vel_ned_mps[1] - 2.0, truth.vel_ned_mps[0] + 3.0) == pytest.approx(0.7, abs=1e-6)


def test_perturbed_xb_mia_returns_to_trim_within_20_s(xb_mia: SixDofAirframe) -> None:
    plant = SixDofPlant(xb_mia)
    trim = plant.start_at_trim(10.36)
    x = plant.x
    plant.set_state(
        vel_body_mps=(x[3] + 1.0, 0.0, x[5]),  # 1 m/s fast
        quat_body_to_ned=quat_from_euler(math.radians(5.0), trim.pitch_rad, 0.0),  # 5 deg of bank
        surfaces_rad=plant.surf_rad,
        throttle=trim.throttle,
    )
    alts, speeds, rolls = [], [], []
    for _ in range(20 * 50):
        truth = plant.step(0.02, trim.controls)
        alts.append(truth.alt_rel_m)
        speeds.append(truth.airspeed_tas_mps)
        rolls.append(truth.roll_rad)
    # The phugoid (damping ratio 0.30, 1.12 rad/s) trades the 1 m/s for about 1 m of height and dies out;
    # the stable spiral (time constant 13 s) takes the bank back slowly, turning a little meanwhile.
    # The 1 m/s is 1.11 m of height: the climb overshoots it once and settles below it (drag grows with speed).
    assert 1.0 < max(alts) < 1.6
    assert max(abs(a - alts[-1]) for a in alts[-250:]) < 0.05  # settled over the last 5 s
    assert 0.5 < alts[-1] < 1.11
    assert abs(speeds[-1] - 10.36) < 0.01
    assert 0.0 < rolls[-1] < math.radians(1.5)  # from 5 deg, e-folding in about 13 s


# --- conservation laws ---------------------------------------------------------------------------------------
def test_energy_and_angular_momentum_are_conserved_without_aerodynamics_and_thrust(xb_mia: SixDofAirframe) -> None:
    # The seed's full inertia tensor (with its Ixy and Iyz) to exercise every coupling term.
    af = dataclasses.replace(xb_mia, mass=dataclasses.replace(xb_mia.mass, ixy_kgm2=0.0386, iyz_kgm2=0.0664))
    plant = SixDofPlant(af, aero=False, thrust=False)
    plant.set_state(
        vel_body_mps=(10.0, 2.0, -3.0), rates_frd_radps=(2.0, -1.5, 3.0), quat_body_to_ned=(0.9, 0.1, 0.3, -0.2)
    )
    model = plant.model

    def momentum() -> npt.NDArray[np.float64]:  # angular momentum in NED: torque free, so constant
        rot = np.array(dcm_from_quat((plant.x[6], plant.x[7], plant.x[8], plant.x[9])))
        return rot @ model.inertia @ np.array(plant.x[10:13])

    e0, h0 = model.energy_j(plant.x), momentum()
    vd0 = plant.truth.vel_ned_mps[2]
    worst_e = worst_h = 0.0
    for _ in range(20 * 200):
        plant.step(0.005, Surfaces(0.5, -0.5, 1.0, 1.0))  # surfaces and throttle act on nothing
        worst_e = max(worst_e, abs(model.energy_j(plant.x) - e0))
        worst_h = max(worst_h, float(np.linalg.norm(momentum() - h0)))
    # 20 s of tumbling free fall (1.8 km, 12 kJ of kinetic energy gained): RK4 at 5 ms keeps the total to 0.1 mJ.
    assert -plant.x[2] == pytest.approx(-0.5 * G0_MPS2 * 20.0**2 - vd0 * 20.0, rel=1e-8)
    assert worst_e < 1e-4
    assert worst_h < 1e-8 * float(np.linalg.norm(h0)) * 10


def test_the_quaternion_stays_unit(xb_mia: SixDofAirframe) -> None:
    model = SixDofPlant(xb_mia).model
    q = quat_from_euler(0.3, -0.4, 2.0)
    x = [0.0, 0.0, 0.0, 12.0, 1.0, 2.0, *q, 2.0, -1.5, 3.0]
    worst = 0.0
    for _ in range(20 * 200):  # RK4 alone, without the plant's renormalisation
        x = model.rk4(x, 0.005, (0.1, -0.05, 0.1), 0.8, (2.0, -1.0, 0.5), RHO0)
        worst = max(worst, abs(math.sqrt(sum(c * c for c in x[6:10])) - 1.0))
    assert worst < 1e-8
    assert worst > 0.0  # it does drift, a little: the plant renormalises
    plant = SixDofPlant(xb_mia)
    plant.set_state(vel_body_mps=(12.0, 1.0, 2.0), quat_body_to_ned=q, rates_frd_radps=(2.0, -1.5, 3.0))
    for _ in range(1000):
        truth = plant.step(0.02, Surfaces(0.2, -0.3, 0.1, 0.8))
    assert math.sqrt(sum(c * c for c in truth.quat)) == pytest.approx(1.0, abs=1e-14)
    roll, pitch, yaw = euler_from_quat(truth.quat)
    assert (truth.roll_rad, truth.pitch_rad, truth.yaw_rad) == (roll, pitch, yaw)
    back = quat_from_euler(roll, pitch, yaw)
    assert (
        min(
            np.linalg.norm(np.subtract(back, truth.quat)),
            np.linalg.norm(np.add(back, truth.quat)),
        )
        < 1e-9
    )


# --- signs and sizes of the controls -------------------------------------------------------------------------
def test_control_deflections_give_the_hand_computed_initial_angular_accelerations(xb_mia: SixDofAirframe) -> None:
    plant = SixDofPlant(xb_mia)
    trim = plant.start_at_trim(10.36)
    model = plant.model
    x, s0 = plant.x, plant.surf_rad

    def accel(da: float, de: float, dr: float) -> tuple[float, float, float]:
        base = model.derivative(x, s0, trim.throttle, (0.0, 0.0, 0.0), RHO0)
        d = model.derivative(x, (s0[0] + da, s0[1] + de, s0[2] + dr), trim.throttle, (0.0, 0.0, 0.0), RHO0)
        return d[10] - base[10], d[11] - base[11], d[12] - base[12]

    qs = 0.5 * 1.225 * 10.36**2 * 0.29  # 19.064 N
    half = 0.5 * 0.349  # half travel, rad
    gamma = 0.156 * 0.0938 - 0.0586**2  # Ixx Izz - Ixz^2
    # Elevator +: nose up. q' = q S c Cm_de de / Iyy = 19.064 * 0.22 * 0.786 * 0.1745 / 0.163.
    dp, dq, dr_ = accel(0.0, half, 0.0)
    assert dq == pytest.approx(qs * 0.22 * 0.786 * half / 0.163, rel=1e-6)
    assert dq == pytest.approx(3.529, abs=0.001)
    assert (dp, dr_) == pytest.approx((0.0, 0.0), abs=1e-12)
    # Aileron +: right wing down. L = q S b Cl_da da, N = q S b Cn_da da; p' = (Izz L + Ixz N) / G.
    roll_m, yaw_m = qs * 1.32 * 0.08 * half, qs * 1.32 * 0.06 * half
    dp, dq, dr_ = accel(half, 0.0, 0.0)
    assert dp == pytest.approx((0.0938 * roll_m + 0.0586 * yaw_m) / gamma, rel=1e-6)
    assert dr_ == pytest.approx((0.0586 * roll_m + 0.156 * yaw_m) / gamma, rel=1e-6)
    assert dp == pytest.approx(4.321, abs=0.001)
    assert dq == pytest.approx(0.0, abs=1e-12)
    # Rudder +: nose right. N = q S b Cn_dr dr (Cn_dr +0.0399), L = q S b Cl_dr dr (-0.0066); r' = (Ixz L + Ixx N) / G.
    roll_m, yaw_m = qs * 1.32 * -0.0066 * half, qs * 1.32 * 0.0399 * half
    dp, dq, dr_ = accel(0.0, 0.0, half)
    assert dr_ == pytest.approx((0.0586 * roll_m + 0.156 * yaw_m) / gamma, rel=1e-6)
    assert dp == pytest.approx((0.0938 * roll_m + 0.0586 * yaw_m) / gamma, rel=1e-6)
    assert dr_ == pytest.approx(2.289, abs=0.001)
    assert dp == pytest.approx(0.674, abs=0.001)  # through Ixz the yaw moment also rolls the aircraft right


def test_a_positive_elevator_step_pitches_the_flying_aircraft_up(xb_mia: SixDofAirframe) -> None:
    plant = SixDofPlant(xb_mia)
    trim = plant.start_at_trim(10.36)
    c = dataclasses.replace(trim.controls, elevator=trim.elevator + 0.2)
    for _ in range(25):
        truth = plant.step(0.02, c)
    assert truth.body_rates_frd_radps[1] > 0.04
    assert truth.pitch_rad > trim.pitch_rad + math.radians(1.5)
    assert truth.alpha_rad > trim.alpha_rad


def test_surfaces_slew_at_their_rate_and_stop_at_their_travel(xb_mia: SixDofAirframe) -> None:
    plant = SixDofPlant(xb_mia)
    plant.start_at_trim(10.36)
    e0 = plant.surf_rad[1]
    truth = plant.step(0.02, Surfaces(aileron=-1.0, elevator=1.0, rudder=0.1, throttle=0.6))
    assert truth.surfaces_rad[1] - e0 == pytest.approx(6.0 * 0.02, abs=1e-12)  # 6 rad/s for 20 ms
    assert truth.surfaces_rad[0] == pytest.approx(-0.12, abs=1e-12)
    assert truth.surfaces_rad[2] == pytest.approx(0.0349, abs=1e-12)  # reached 0.1 of travel within the step
    for _ in range(10):
        truth = plant.step(0.02, Surfaces(aileron=-1.0, elevator=3.0, rudder=0.1, throttle=0.6))
    assert truth.surfaces_rad == pytest.approx((-0.349, 0.349, 0.0349), abs=1e-12)


def test_truth_record_in_level_flight(xb_mia: SixDofAirframe) -> None:
    plant = SixDofPlant(xb_mia, alt_amsl_m=684.0)
    trim = plant.start_at_trim(10.36)
    truth = plant.step(0.1, trim.controls)
    theta = trim.pitch_rad
    # Unaccelerated: the accelerometer reads minus gravity in body axes.
    assert truth.specific_force_frd_mps2 == pytest.approx(
        (G0_MPS2 * math.sin(theta), 0.0, -G0_MPS2 * math.cos(theta)), abs=1e-9
    )
    assert truth.airspeed_tas_mps == pytest.approx(10.36, abs=1e-9)
    assert truth.airspeed_cas_mps == pytest.approx(10.36 * math.sqrt(1.1474 / 1.225), abs=0.005)  # ISA 684 m
    assert truth.alpha_rad == pytest.approx(trim.alpha_rad, abs=1e-9)
    assert truth.vel_ned_mps == pytest.approx((10.36, 0.0, 0.0), abs=1e-9)
    assert truth.alt_msl_m == pytest.approx(684.0, abs=1e-6)
    # trim() works at the current altitude: 3 km up, the thinner air needs more alpha for the same TAS.
    plant.set_state(pos_ned_m=(0.0, 0.0, -2316.0))
    plant.trim(10.36)
    assert plant.trim_result is not None
    assert plant.trim_result.alpha_rad > trim.alpha_rad + math.radians(2.0)


# --- linearisation and modes ---------------------------------------------------------------------------------
def test_mode_extraction_on_the_seeds_printed_matrix() -> None:
    sp, ph = longitudinal_modes(SEED1_A)
    # The digest: the printed A gives -6.40 +- 9.66i and +0.040 +- 1.27i (not the text's claimed roots).
    assert (sp.name, ph.name) == ("short period", "phugoid")
    assert sp.eigenvalue == pytest.approx(complex(-6.401, 9.657), abs=0.001)
    assert ph.eigenvalue == pytest.approx(complex(0.0403, 1.2732), abs=0.0005)
    assert sp.natural_freq_radps == pytest.approx(11.585, abs=0.002)
    assert sp.damping_ratio == pytest.approx(0.5525, abs=0.0005)
    assert not ph.stable
    assert ph.damping_ratio == pytest.approx(-0.0316, abs=0.0005)
    assert ph.time_constant_s == pytest.approx(24.8, abs=0.1)  # the unstable phugoid's envelope e-folds in 25 s


def test_linearisation_has_the_analytic_entries(xb_mia: SixDofAirframe) -> None:
    plant = SixDofPlant(xb_mia)
    trim = plant.start_at_trim(10.36)
    lin = linearise(plant.model, trim, RHO0)
    a = lin.a_lon
    theta, v = trim.pitch_rad, 10.36
    assert a[0, 3] == pytest.approx(-G0_MPS2 * math.cos(theta), rel=1e-7)  # X_theta
    assert a[1, 3] == pytest.approx(-G0_MPS2 * math.sin(theta), rel=1e-5)  # Z_theta
    assert a[3, :] == pytest.approx([0.0, 0.0, 1.0, 0.0], abs=1e-9)
    # M_q = q S c Cm_q (c / 2V) / Iyy and M_w = q S c Cm_a / (V Iyy) (with u0 = V cos(alpha)).
    qs = 0.5 * 1.225 * v**2 * 0.29
    assert a[2, 2] == pytest.approx(qs * 0.22 * -10.5 * 0.22 / (2 * v) / 0.163, rel=1e-3)
    assert a[2, 1] == pytest.approx(qs * 0.22 * -1.79 / (v * math.cos(trim.alpha_rad)) / 0.163, rel=2e-2)
    assert lin.b_lon[2, 0] == pytest.approx(qs * 0.22 * 0.786 * 0.349 / 0.163, rel=1e-6)  # per unit elevator


def test_the_linear_model_predicts_the_nonlinear_response(xb_mia: SixDofAirframe) -> None:
    plant = SixDofPlant(xb_mia)
    trim = plant.start_at_trim(10.36)
    lin = linearise(plant.model, trim, RHO0)
    a, b = lin.a_lon, lin.b_lon
    dt, pulse = 0.01, 0.02  # a 2 % elevator pulse for 0.5 s, then 2.5 s free
    ad = scipy.linalg.expm(a * dt)
    bd = np.linalg.solve(a, (ad - np.eye(4))) @ b
    xl = np.zeros(4)
    worst_q = peak_q = worst_theta = 0.0
    for k in range(300):
        de = pulse if k < 50 else 0.0
        truth = plant.step(dt, dataclasses.replace(trim.controls, elevator=trim.elevator + de))
        xl = ad @ xl + bd @ np.array([de, 0.0])
        peak_q = max(peak_q, abs(truth.body_rates_frd_radps[1]))
        worst_q = max(worst_q, abs(truth.body_rates_frd_radps[1] - xl[2]))
        worst_theta = max(worst_theta, abs(truth.pitch_rad - trim.pitch_rad - xl[3]))
    assert peak_q > 0.005
    # The surface's slew (6 rad/s: 1.2 ms for 0.007 rad) is the linear model's only omission besides the
    # non-linearity itself.
    assert worst_q < 0.03 * peak_q
    assert worst_theta < 0.03 * max(abs(xl[3]), 0.01) + 5e-4


def test_modes_of_both_airframes_are_classified(xb_mia: SixDofAirframe, ardu: SixDofAirframe) -> None:
    for af, v in ((xb_mia, 10.36), (ardu, 22.0)):
        plant = SixDofPlant(af)
        trim = plant.start_at_trim(v)
        lin = linearise(plant.model, trim, RHO0)
        lon = longitudinal_modes(lin.a_lon)
        lat = lateral_modes(lin.a_lat)
        assert [m.name for m in lon] == ["short period", "phugoid"]
        assert [m.name for m in lat] == ["roll", "spiral", "Dutch roll"]
        eig = np.sort_complex(np.linalg.eigvals(lin.a_lon))
        found = np.sort_complex(np.array([m.eigenvalue for m in lon] + [m.eigenvalue.conjugate() for m in lon]))
        assert found == pytest.approx(eig, abs=1e-9)
        assert all(m.stable for m in lon + lat)
    assert LON_STATES == (3, 5, 10, 7) and LON_INPUTS == (1, 3)


def test_derivative12_matches_the_quaternion_model(xb_mia: SixDofAirframe) -> None:
    plant = SixDofPlant(xb_mia)
    x12 = np.array([1.0, 2.0, -3.0, 11.0, 0.5, 0.8, 0.2, 0.1, 1.0, 0.3, -0.2, 0.1])
    d12 = derivative12(plant.model, x12, np.array([0.1, -0.2, 0.05, 0.6]), RHO0)
    # Euler rates by finite difference of the quaternion integration.
    q = quat_from_euler(0.2, 0.1, 1.0)
    x13 = [1.0, 2.0, -3.0, 11.0, 0.5, 0.8, *q, 0.3, -0.2, 0.1]
    surf = (0.0349, -0.0698, 0.01745)
    fwd = plant.model.rk4(x13, 1e-5, surf, 0.6, (0.0, 0.0, 0.0), RHO0)
    back = plant.model.rk4(x13, -1e-5, surf, 0.6, (0.0, 0.0, 0.0), RHO0)
    e_f = np.array(euler_from_quat((fwd[6], fwd[7], fwd[8], fwd[9])))
    e_b = np.array(euler_from_quat((back[6], back[7], back[8], back[9])))
    assert (e_f - e_b) / 2e-5 == pytest.approx(d12[6:9], rel=1e-6)
    d13 = plant.model.derivative(x13, surf, 0.6, (0.0, 0.0, 0.0), RHO0)
    assert d12[:6] == pytest.approx(d13[:6], rel=1e-12)
    assert d12[9:] == pytest.approx(d13[10:], rel=1e-12)


# --- the polar and the integrator's substeps ------------------------------------------------------------------
def test_lift_and_drag_blend_to_a_flat_plate_past_the_stall(xb_mia: SixDofAirframe) -> None:
    aero = SixDofPlant(xb_mia).model.aero_model
    ar = 1.32**2 / 0.29
    cl, cd = aero.lift_drag(math.radians(5.0))  # below the stall: the linear lift and the parabolic polar
    assert cl == pytest.approx(0.3064 + 2.875 * math.radians(5.0), rel=1e-6)
    assert cd == pytest.approx(0.0437 + cl**2 / (math.pi * 0.9 * ar), rel=1e-6)
    at_stall = aero.lift_drag(0.4712)[0]
    past = aero.lift_drag(0.4712 + math.radians(8.0))[0]
    assert at_stall == pytest.approx(
        0.5 * (0.3064 + 2.875 * 0.4712) + 0.5 * 2 * math.sin(0.4712) ** 2 * math.cos(0.4712), rel=1e-6
    )
    assert past < 0.75 * (0.3064 + 2.875 * (0.4712 + math.radians(8.0)))  # lift lost past the stall
    cl90, cd90 = aero.lift_drag(math.pi / 2)
    assert cl90 == pytest.approx(0.0, abs=1e-9)  # a flat plate broadside: no lift, drag 2 (+ the parasitic)
    assert cd90 == pytest.approx(0.0437 + 2.0, rel=1e-9)
    assert aero.lift_drag(-math.radians(40.0))[0] < 0.0


def test_a_long_step_is_cut_into_5_ms_rk4_substeps(xb_mia: SixDofAirframe) -> None:
    one, four = SixDofPlant(xb_mia), SixDofPlant(xb_mia)
    trim = one.start_at_trim(10.36)
    four.start_at_trim(10.36)
    c = dataclasses.replace(trim.controls, aileron=0.3, elevator=0.1)
    a = one.step(0.02, c, (1.0, -2.0, 0.5))
    for _ in range(4):
        b = four.step(0.005, c, (1.0, -2.0, 0.5))
    assert (one.substeps, four.substeps) == (4, 4)
    # The same four RK4 steps, but the air density is taken once per step(): at the height of its start.
    assert a.pos_ned_m == pytest.approx(b.pos_ned_m, rel=1e-6)
    assert a.body_rates_frd_radps == pytest.approx(b.body_rates_frd_radps, rel=1e-6)
    assert a.pos_ned_m != b.pos_ned_m
    assert SixDofPlant(xb_mia).step(0.0121, c).time_s == pytest.approx(0.0121)
    with pytest.raises(ConfigError, match="max_step_s"):
        SixDofPlant(xb_mia, max_step_s=0.01)

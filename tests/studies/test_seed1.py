"""Seed 1's control design: its printed model and claims, the figures we find, and our model beside it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from studies import seed1
from studies.lincontrol import feedback, freq_response, series


@pytest.fixture(scope="module")
def study() -> seed1.Study:
    return seed1.run_study()


def test_the_printed_a_has_an_unstable_phugoid_not_the_claimed_roots() -> None:
    eig = seed1.seed_eigenvalues()
    upper = sorted((v for v in eig if v.imag > 0), key=abs)
    assert upper[0] == pytest.approx(complex(0.04029, 1.27320), abs=1e-4)  # phugoid: Re > 0
    assert upper[1] == pytest.approx(complex(-6.40115, 9.65681), abs=1e-4)
    for claimed, got in zip(seed1.CLAIMED_ROOTS, upper, strict=True):
        assert abs(claimed - got) > 0.25
    # the printed elevator TF's poles are neither
    assert np.sort_complex(np.roots(seed1.TF_ELEV_THETA[1]))[1] == pytest.approx(complex(-1.28364, 3.43450), abs=1e-4)
    # and the printed (A, B) gives a fourth-order theta/E whose gain is B's 0.00264, not 1
    num, den = seed1.seed_tf_from_ab("elevator", "theta")
    assert num[0] == pytest.approx(0.00264023, rel=1e-9) and den.size == 5


def test_compensator_on_the_seed_tf_misses_the_claims(study: seed1.Study) -> None:
    r = study.loops[0]
    assert r.name == "seed TF" and r.stable
    assert r.margins.phase_margin_deg == pytest.approx(31.73, abs=0.01)  # claimed 50 (51)
    assert math.isinf(r.margins.gain_margin_db)  # claimed 20 dB: the phase never crosses -180 deg
    assert r.margins.gain_crossover_radps == pytest.approx(47.58, abs=0.01)
    assert r.bandwidth_radps == pytest.approx(75.46, abs=0.05)  # claimed 16 rad/s
    assert r.step.overshoot_pct == pytest.approx(38.9, abs=0.1)
    assert r.step.settling_s == pytest.approx(1.616, abs=0.005)  # the one figure near the claim's ~1.2 s
    # the margins at the crossover, by hand from C and G
    wc = r.margins.gain_crossover_radps
    assert wc is not None
    lval = complex(freq_response(series(seed1.COMPENSATOR, seed1.TF_ELEV_THETA), np.array([wc]))[0])
    assert abs(lval) == pytest.approx(1.0, abs=1e-9)
    assert 180 + math.degrees(np.angle(lval)) == pytest.approx(r.margins.phase_margin_deg, abs=1e-9)
    # zero steady-state error: the integrator
    closed = feedback(series(seed1.COMPENSATOR, seed1.TF_ELEV_THETA))
    assert closed[0][-1] / closed[1][-1] == pytest.approx(1.0, abs=1e-12)


def test_compensator_cannot_stabilise_the_printed_ab(study: seed1.Study) -> None:
    r = study.loops[1]
    assert r.name == "seed (A, B)" and not r.stable
    unstable = r.closed_poles[r.closed_poles.real > 0]
    assert unstable.size == 2 and float(unstable[0].real) == pytest.approx(0.0155, abs=5e-4)


def test_our_model_at_the_seed_trim(study: seed1.Study) -> None:
    assert study.our.trim.airspeed_mps == seed1.TRIM_SPEED_MPS
    assert math.degrees(study.our.trim.alpha_rad) == pytest.approx(1.0455, abs=0.01)  # the seed's 1.0726
    assert np.all(study.our_eigs.real < 0)  # our phugoid is damped
    as_printed, rescaled = study.loops[2], study.loops[3]
    assert as_printed.margins.gain_crossover_radps == pytest.approx(231.1, abs=0.5)
    assert as_printed.margins.phase_margin_deg == pytest.approx(7.76, abs=0.05)
    assert rescaled.margins.gain_crossover_radps == pytest.approx(study.loops[0].margins.gain_crossover_radps)
    assert rescaled.gain_scale == pytest.approx(0.04911, abs=1e-4)
    assert rescaled.margins.phase_margin_deg == pytest.approx(34.16, abs=0.05)
    flown = study.loops[4]
    assert flown.margins.phase_margin_deg == pytest.approx(50.0, abs=1e-6)
    assert flown.margins.gain_crossover_radps == pytest.approx(28.69, abs=0.01)
    assert flown.gain_scale == pytest.approx(0.021435, abs=1e-6)


def test_lqr_designs_stabilise_and_track(study: seed1.Study) -> None:
    for q in study.lqrs:
        assert np.all(q.closed_poles.real < -0.5), q.name
        assert np.all(q.poles_without_w.real < -0.5), q.name
        assert q.step.final == pytest.approx(1.0, abs=0.01), q.name
        assert 5.0 < q.step.overshoot_pct < 15.0, q.name
        assert q.step.rise_s == pytest.approx(0.30, abs=0.01), q.name
    seed_lqr = study.lqrs[0]
    assert seed_lqr.name == "seed (A, B)"
    assert seed_lqr.step.settling_s == pytest.approx(1.666, abs=0.01)
    # Bryson: the input maxima are the stated accelerations over each input's B entry
    assert seed_lqr.input_max[0] == pytest.approx(2.0 / 0.00362702)
    full_travel_qdot = abs(study.our.b_lon[2, 0]) * study.our.elevator_travel_rad
    assert seed_lqr.input_max[2] * 0.00264023 == pytest.approx(full_travel_qdot)


def test_the_flight_controller_options_carry_the_study_gains(study: seed1.Study) -> None:
    from sitl.fc import pitch_seed1

    assert pytest.approx(study.loops[4].gain_scale, rel=1e-4) == pitch_seed1.COMPENSATOR_SCALE_XB_MIA
    elevator_only = study.lqrs[2]
    assert elevator_only.inputs == ("elevator",)
    assert np.allclose(pitch_seed1.LQR_GAIN_XB_MIA, elevator_only.gain[0], rtol=1e-3)


def test_the_discrete_compensator_follows_c_of_s() -> None:
    """A unit pitch-error step held: the output is k (2661 + 5321/30 t - r (1 - exp(-30 t)) / 30)."""
    from sitl.fc.pitch_seed1 import CompensatorPitch, PitchTrim
    from sitl.plant import Truth

    trim = PitchTrim(elevator=0.0, airspeed_mps=10.36, alpha_rad=0.018, elevator_travel_rad=1e6)
    comp = CompensatorPitch(trim, scale=1.0)
    truth = Truth(0.0, (0.0, 0.0, 0.0), 100.0, (10.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0, 0.0, 0.0, (0.0, 0.0, 0.0),
                  10.0, 0.0, 0.0, 0.0, 0.0, (0.0, 0.0, 0.0))
    dt, e = 0.01, 1e-3
    outs = [comp.elevator(e, truth, dt) * 1e6 for _ in range(100)]
    r = 30 * 2661 - 7982 - 5321 / 30
    for k in (0, 9, 49, 99):
        t = (k + 1) * dt
        expect = e * (2661 + 5321 / 30 * t - r * (1 - math.exp(-30 * t)) / 30)
        assert outs[k] == pytest.approx(expect, rel=1e-9)


def test_on_the_nonlinear_6dof_the_crossover_rescaled_compensator_limit_cycles(study: seed1.Study) -> None:
    pm50, at_crossover, lqr, lqr_alpha = study.flights
    assert at_crossover.limit_cycle_deg > 0.3 and at_crossover.elevator_min == -1.0  # bang-bang against the slew
    for f in (pm50, lqr, lqr_alpha):
        assert f.limit_cycle_deg < 0.05, f.name
        assert f.final_deg == pytest.approx(f.step_deg, abs=0.1), f.name
        assert f.rise_s < 0.6, f.name

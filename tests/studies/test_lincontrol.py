"""studies/lincontrol.py against scipy and against independent calculations (polynomial roots, closed forms)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg
import scipy.signal

from studies import lincontrol as lc

PLANT = (lc.poly([1.0]), lc.poly([1.0, 2.56728, 13.4435]))
COMP = (lc.poly([2661.0, 7982.0, 5321.0]), lc.poly([1.0, 30.0, 0.0]))


def _crossovers_by_polynomial(num: np.ndarray, den: np.ndarray) -> list[float]:
    """|N(jw)|^2 = |D(jw)|^2 as a polynomial in w, solved by its roots: independent of the grid search."""
    def sq_mag(p: np.ndarray) -> np.ndarray:
        # p(jw) = re(w) + j im(w) with real polynomials in w
        n = p.size - 1
        re = np.zeros(n + 1)
        im = np.zeros(n + 1)
        for k, c in enumerate(p[::-1]):  # c * (j w)^k
            jk = 1j**k
            (re if abs(jk.real) > 0.5 else im)[n - k] += c * (jk.real if abs(jk.real) > 0.5 else jk.imag)
        return np.polyadd(np.polymul(re, re), np.polymul(im, im))

    poly = np.polysub(sq_mag(num), sq_mag(den))
    return sorted(float(r.real) for r in np.roots(poly) if abs(r.imag) < 1e-6 and r.real > 0)


def test_margins_of_the_seed_loop_against_an_independent_calculation() -> None:
    loop = lc.series(COMP, PLANT)
    m = lc.margins(loop)
    (wc,) = _crossovers_by_polynomial(*loop)
    assert m.gain_crossover_radps == pytest.approx(wc, rel=1e-9)
    phase = math.degrees(
        np.angle(np.polyval(COMP[0], 1j * wc)) - np.angle(np.polyval(COMP[1], 1j * wc))
        - np.angle(np.polyval(PLANT[1], 1j * wc))
    )
    assert m.phase_margin_deg == pytest.approx(180.0 + phase, abs=1e-6)
    assert m.phase_margin_deg == pytest.approx(31.73, abs=0.01)
    assert wc == pytest.approx(47.58, abs=0.01)
    assert math.isinf(m.gain_margin_db) and m.phase_crossover_radps is None  # the phase never reaches -180


def test_gain_margin_of_a_third_order_loop_in_closed_form() -> None:
    # L = K / (s + 1)^3: phase -180 at w = sqrt(3), |L| = K / 8 there, so GM = 20 log10(8 / K)
    k = 2.0
    loop = (lc.poly([k]), lc.poly(np.poly([-1.0, -1.0, -1.0])))
    m = lc.margins(loop)
    assert m.phase_crossover_radps == pytest.approx(math.sqrt(3.0), rel=1e-9)
    assert m.gain_margin_db == pytest.approx(20 * math.log10(8.0 / k), abs=1e-9)
    # gain crossover: (w^2 + 1)^(3/2) = 2, w = sqrt(2^(2/3) - 1); phase -3 atan(w)
    wc = math.sqrt(2 ** (2 / 3) - 1)
    assert m.gain_crossover_radps == pytest.approx(wc, rel=1e-9)
    assert m.phase_margin_deg == pytest.approx(180.0 - 3 * math.degrees(math.atan(wc)), abs=1e-7)


def test_margins_agree_with_scipy_frequency_response() -> None:
    loop = lc.series(COMP, PLANT)
    m = lc.margins(loop)
    assert m.gain_crossover_radps is not None
    _w, h = scipy.signal.freqresp(scipy.signal.lti(*loop), w=[m.gain_crossover_radps])
    assert abs(h[0]) == pytest.approx(1.0, abs=1e-9)
    assert 180.0 + math.degrees(np.angle(h[0])) == pytest.approx(m.phase_margin_deg, abs=1e-7)


def test_bandwidth_is_the_minus_3_db_point() -> None:
    # first order 1/(s/a + 1): bandwidth a
    assert lc.bandwidth((lc.poly([5.0]), lc.poly([1.0, 5.0]))) == pytest.approx(5.0, rel=1e-9)
    closed = lc.feedback(lc.series(COMP, PLANT))
    bw = lc.bandwidth(closed)
    assert bw is not None
    _w, h = scipy.signal.freqresp(scipy.signal.lti(*closed), w=[bw])
    assert abs(h[0]) == pytest.approx(lc.dc_gain(closed) / math.sqrt(2.0), rel=1e-9)


def test_expm_and_zoh_match_scipy() -> None:
    rng = np.random.default_rng(1)
    for scale in (0.1, 3.0, 40.0):
        m = rng.normal(size=(5, 5)) * scale
        assert np.allclose(lc.expm(m), scipy.linalg.expm(m), rtol=1e-9, atol=1e-9 * np.abs(scipy.linalg.expm(m)).max())
    a = np.array([[0.0, 1.0], [-13.4435, -2.56728]])
    b = np.array([[0.0], [1.0]])
    ad, bd = lc.zoh(a, b, 0.01)
    sad, sbd, *_ = scipy.signal.cont2discrete((a, b, np.eye(2), np.zeros((2, 1))), 0.01, method="zoh")
    assert np.allclose(ad, sad, atol=1e-12) and np.allclose(bd, sbd, atol=1e-12)


def test_ss_tf_round_trip_and_against_scipy() -> None:
    a = np.array([[-0.05, 0.5, 0.0, -9.81], [-1.9, -9.5, 8.8, 0.0], [0.0, -11.7, -3.1, 0.0], [0.0, 0.0, 1.0, 0.0]])
    b = np.array([0.0, 0.0, 0.00264, 0.0])
    c = np.array([0.0, 0.0, 0.0, 1.0])
    num, den = lc.ss_to_tf(a, b, c)
    snum, sden = scipy.signal.ss2tf(a, b.reshape(-1, 1), c.reshape(1, -1), np.zeros((1, 1)))
    assert np.allclose(den, sden, rtol=1e-10)
    assert np.allclose(num, lc.poly(np.where(np.abs(snum[0]) < 1e-12, 0.0, snum[0])), rtol=1e-8)
    a2, b2, c2, d2 = lc.tf_to_ss(lc.feedback(lc.series(COMP, PLANT)))
    num2, den2 = lc.ss_to_tf(a2, b2, c2, d2)
    ref = lc.feedback(lc.series(COMP, PLANT))
    assert np.allclose(den2, ref[1] / ref[1][0])
    w = np.logspace(-2, 3, 50)
    assert np.allclose(lc.freq_response((num2, den2), w), lc.freq_response(ref, w), rtol=1e-9)


def test_step_response_and_metrics_against_scipy_and_closed_form() -> None:
    closed = lc.feedback(lc.series(COMP, PLANT))
    t, y = lc.step_tf(closed, 3.0, 0.001)
    _ts, ys = scipy.signal.step(scipy.signal.lti(*closed), T=t)
    assert np.max(np.abs(y - ys)) < 1e-6
    # second order, zeta 0.5, wn 2: overshoot exp(-pi zeta / sqrt(1 - zeta^2)) = 16.30 %, peak at pi / wd
    zeta, wn = 0.5, 2.0
    t, y = lc.step_tf((lc.poly([wn * wn]), lc.poly([1.0, 2 * zeta * wn, wn * wn])), 20.0, 0.0005)
    sm = lc.step_metrics(t, y)
    assert sm.overshoot_pct == pytest.approx(100 * math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2)), abs=1e-3)
    assert sm.peak_s == pytest.approx(math.pi / (wn * math.sqrt(1 - zeta**2)), abs=1e-3)
    # first order 1/(s + 1): rise 10-90 % = ln 9, settling 2 % = ln 50
    t, y = lc.step_tf((lc.poly([1.0]), lc.poly([1.0, 1.0])), 30.0, 0.0005)
    sm = lc.step_metrics(t, y)
    assert sm.rise_s == pytest.approx(math.log(9.0), abs=1e-3)
    assert sm.settling_s == pytest.approx(math.log(50.0), abs=1e-3)
    assert sm.overshoot_pct == pytest.approx(0.0, abs=1e-9)


def test_care_and_lqr_match_scipy() -> None:
    a = np.array([[-0.052208, 0.503867, 0.0, -9.81], [-1.89476, -9.52485, 8.81156, 0.0],
                  [0.0000244488, -11.7177, -3.14465, 0.0], [0.0, 0.0, 1.0, 0.0]])
    b = np.array([[-0.0036, 0.0], [0.0, 0.0], [0.0, 0.00264], [0.0, 0.0]])
    q = lc.bryson([1.0, 1.0, 1.0, 0.17])
    r = lc.bryson([500.0, 2600.0])
    p = lc.care(a, b, q, r)
    ps = scipy.linalg.solve_continuous_are(a, b, q, r)
    assert np.allclose(p, ps, rtol=1e-8, atol=1e-10)
    k, _p, cl = lc.lqr(a, b, q, r)
    assert np.allclose(k, np.linalg.solve(r, b.T @ ps), rtol=1e-7)
    assert np.all(cl.real < 0)
    residual = a.T @ p + p @ a - p @ b @ np.linalg.solve(r, b.T @ p) + q
    assert np.max(np.abs(residual)) < 1e-8 * np.max(np.abs(p))

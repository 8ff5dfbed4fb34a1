"""The three trackers against analytic cases, and against each other where theory says they must agree."""

from __future__ import annotations

import math

import numpy as np
import pytest
from filterpy.common import Q_discrete_white_noise
from filterpy.kalman import MerweScaledSigmaPoints, rts_smoother

from companion.nav.trackers import KINDS, Linearisation, TrackerModel, constant_velocity_ne, make_tracker, rts_smooth


def cv_1d(accel_sigma: float, z_sigma: float) -> TrackerModel:
    """1-D nearly-constant velocity, position measured: the alpha-beta tracker's model."""
    def jac(_x: np.ndarray, dt: float, _u: np.ndarray) -> np.ndarray:
        return np.array([[1.0, dt], [0.0, 1.0]])

    return TrackerModel(
        name="cv-1d", fx=lambda x, dt, u: jac(x, dt, u) @ x, jacobian=jac, H=np.array([[1.0, 0.0]]),
        Q=lambda _x, dt, _u: np.asarray(Q_discrete_white_noise(2, dt=dt, var=accel_sigma**2)),
        R=np.array([[z_sigma**2]]),
        linearisation=Linearisation(lambda _k, dt: (jac(np.zeros(2), dt, np.zeros(0)), np.zeros((2, 0)),
                                                    np.zeros(2))),
    )


@pytest.mark.parametrize(("accel_sigma", "z_sigma", "dt"), [(0.5, 2.0, 1.0), (3.0, 1.0, 0.5), (0.1, 5.0, 1.0)])
def test_lkf_reaches_the_alpha_beta_steady_state_gains(accel_sigma: float, z_sigma: float, dt: float) -> None:
    # Kalata (1984): tracking index lambda = sigma_a dt^2 / sigma_z gives the steady-state gains
    lam = accel_sigma * dt * dt / z_sigma
    r = math.sqrt(lam * lam + 8 * lam)
    alpha = -(lam * lam + 8 * lam - (lam + 4) * r) / 8
    beta = (lam * lam + 4 * lam - lam * r) / 4
    t = make_tracker("lkf", cv_1d(accel_sigma, z_sigma), np.zeros(2), np.eye(2) * 100.0)
    rng = np.random.default_rng(3)
    for k in range(400):
        t.step(np.array([2.0 * k * dt + rng.normal(0, z_sigma)]), np.zeros(0), dt)
    gain = t.kf.K[:, 0]  # type: ignore[attr-defined]
    assert gain[0] == pytest.approx(alpha, rel=1e-6)
    assert gain[1] == pytest.approx(beta / dt, rel=1e-6)


def test_the_three_filters_agree_on_a_linear_model() -> None:
    # On a linear-Gaussian model the EKF is the KF, and the unscented transform is exact.
    model = constant_velocity_ne(0.3, 1.5, 0.2)
    rng = np.random.default_rng(7)
    zs = [np.array([10.0 * k, -3.0 * k, 10.0, -3.0]) + rng.normal(0, [1.5, 1.5, 0.2, 0.2]) for k in range(60)]
    runs = {}
    for kind in KINDS:
        t = make_tracker(kind, model, np.zeros(4), np.eye(4) * 50.0)
        runs[kind] = [t.step(z, np.zeros(0), 1.0) for z in zs]
    for kind in ("ekf", "ukf"):
        for a, b in zip(runs["lkf"], runs[kind], strict=True):
            assert np.allclose(a.x_post, b.x_post, atol=1e-8)
            assert np.allclose(a.P_post, b.P_post, atol=1e-8)


def test_rts_matches_filterpy_on_a_linear_model_and_helps() -> None:
    model = constant_velocity_ne(0.3, 1.5, 0.2)
    rng = np.random.default_rng(11)
    truth = [np.array([5.0 * k, 2.0 * k, 5.0, 2.0]) for k in range(80)]
    t = make_tracker("lkf", model, truth[0], np.eye(4))
    for x in truth[1:]:
        t.step(x + rng.normal(0, [1.5, 1.5, 0.2, 0.2]), np.zeros(0), 1.0)
    ours = rts_smooth(t)
    xs = np.array([h[2] for h in t.history])
    ps = np.array([h[3] for h in t.history])
    fs = np.array([model.jacobian(x, 1.0, np.zeros(0)) for x in xs])
    qs = np.array([model.Q(x, 1.0, np.zeros(0)) for x in xs])
    theirs = rts_smoother(xs, ps, fs, qs)[0]
    assert np.allclose(ours, theirs, atol=1e-9)
    err_f = np.abs(xs[:, 0] - np.array(truth[1:])[:, 0]).mean()
    err_s = np.abs(ours[:, 0] - np.array(truth[1:])[:, 0]).mean()
    assert err_s < err_f


def test_seed_ukf_weights_are_lambda_3_minus_n() -> None:
    # seed 2, chapter 2.3: W0 = lambda / (lambda + n), Wi = 1 / (2 (lambda + n)), lambda = 3 - n
    for n in (2, 4):
        pts = MerweScaledSigmaPoints(n, alpha=1.0, beta=0.0, kappa=3 - n)
        lam = 3 - n
        assert pts.Wm[0] == pytest.approx(lam / (lam + n))
        assert pts.Wc[0] == pytest.approx(lam / (lam + n))
        assert np.allclose(pts.Wm[1:], 1 / (2 * (lam + n)))


def test_unknown_kind_and_missing_linearisation_are_refused() -> None:
    model = constant_velocity_ne(0.3, 1.5, 0.2)
    with pytest.raises(ValueError, match="unknown tracker kind"):
        make_tracker("imm", model, np.zeros(4), np.eye(4))  # type: ignore[arg-type]
    bare = TrackerModel("x", model.fx, model.jacobian, model.H, model.Q, model.R)
    with pytest.raises(ValueError, match="no linearisation"):
        make_tracker("lkf", bare, np.zeros(4), np.eye(4))

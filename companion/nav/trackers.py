"""Trajectory trackers: linear, extended and unscented Kalman filters on filterpy, behind one interface.

A :class:`TrackerModel` says how a state moves (a discrete transition ``fx(x, dt, u)`` and its Jacobian), what is
measured (``z = H x``), and the noises. :func:`make_tracker` builds any of the three filters from it, so the same
model can be tracked by each and compared fairly (seed 2's question). ``step(z, u, dt)`` predicts over ``dt`` with
the known inputs ``u`` and corrects with ``z`` (or only predicts when ``z`` is None), returning prior and posterior.

The linear filter needs the model linearised: :class:`Linearisation` gives ``x' = A x + B u + c`` for each step,
about a fixed operating point (seed 2's way) or about a nominal trajectory.
Notes on filterpy (2.0): ``KalmanFilter`` and ``ExtendedKalmanFilter`` update in Joseph form; the EKF's own
``predict`` is linear, so we override ``predict_x`` with the model's transition and set ``F`` to its Jacobian first;
``UnscentedKalmanFilter`` passes keyword arguments of ``predict`` on to ``fx``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
import numpy.typing as npt
from filterpy.common import Q_discrete_white_noise
from filterpy.kalman import ExtendedKalmanFilter, KalmanFilter, MerweScaledSigmaPoints, UnscentedKalmanFilter

Array = npt.NDArray[np.float64]
Kind = Literal["lkf", "ekf", "ukf"]
KINDS: tuple[Kind, ...] = ("lkf", "ekf", "ukf")


@dataclass(frozen=True)
class Linearisation:
    """``x_k+1 = A x_k + B u_k + c`` for step k (called with k, dt)."""

    at: Callable[[int, float], tuple[Array, Array, Array]]


@dataclass(frozen=True)
class TrackerModel:
    name: str
    fx: Callable[[Array, float, Array], Array]  # x_k+1 = fx(x_k, dt, u_k)
    jacobian: Callable[[Array, float, Array], Array]  # d fx / d x
    H: Array  # z = H x
    Q: Callable[[Array, float, Array], Array]  # process noise for the step from x over dt with u
    R: Array
    angle_states: tuple[int, ...] = ()  # residuals of these states (and of z rows measuring them) wrap at pi
    linearisation: Linearisation | None = None
    state_names: tuple[str, ...] = field(default=())

    @property
    def dim_x(self) -> int:
        return int(self.H.shape[1])

    @property
    def dim_z(self) -> int:
        return int(self.H.shape[0])

    def z_angles(self) -> list[int]:
        return [i for i in range(self.dim_z) if any(self.H[i, j] != 0 for j in self.angle_states)]


def _wrap(v: Array, idx: Sequence[int]) -> Array:
    v = np.array(v, dtype=float)
    for i in idx:
        v[i] = (v[i] + math.pi) % (2.0 * math.pi) - math.pi
    return v


@dataclass(frozen=True)
class TrackStep:
    x_prior: Array
    x_post: Array
    P_post: Array


class Tracker:
    """Common face of the three filters."""

    kind: Kind

    def __init__(self, model: TrackerModel) -> None:
        self.model = model
        self.k = 0
        # per step: (x_prior, P_prior, x_post, P_post, F), for the smoother
        self.history: list[tuple[Array, Array, Array, Array, Array]] = []

    _f: Any  # the wrapped filterpy filter

    @property
    def x(self) -> Array:
        return np.asarray(self._f.x, dtype=float)

    @property
    def P(self) -> Array:
        return np.asarray(self._f.P, dtype=float)

    def step(self, z: Array | None, u: Array, dt: float) -> TrackStep:
        F = self._predict(u, dt, self.model.Q(self.x, dt, u))
        prior, p_prior = self.x.copy(), self.P.copy()
        if z is not None:
            self._update(np.asarray(z, dtype=float))
        self.k += 1
        self.history.append((prior, p_prior, self.x.copy(), self.P.copy(), F))
        if not np.all(np.isfinite(self.x)):
            raise FloatingPointError(f"{self.kind} on {self.model.name} diverged at step {self.k}")
        return TrackStep(prior, self.x.copy(), self.P.copy())

    def _predict(self, u: Array, dt: float, Q: Array) -> Array:
        """Predict over dt; return the state-transition matrix used (the smoother needs it)."""
        raise NotImplementedError

    def _update(self, z: Array) -> None:
        raise NotImplementedError


class LinearTracker(Tracker):
    kind: Kind = "lkf"

    def __init__(self, model: TrackerModel, x0: Array, P0: Array) -> None:
        super().__init__(model)
        if model.linearisation is None:
            raise ValueError(f"model {model.name} has no linearisation for a linear Kalman filter")
        self.lin = model.linearisation
        self.kf = KalmanFilter(dim_x=model.dim_x, dim_z=model.dim_z)
        self.kf.x = np.array(x0, dtype=float)
        self.kf.P = np.array(P0, dtype=float)
        self.kf.H = model.H
        self.kf.R = model.R
        self._f = self.kf

    def _predict(self, u: Array, dt: float, Q: Array) -> Array:
        A, B, c = self.lin.at(self.k, dt)
        # the affine term rides on an extra, constant input of 1
        self.kf.predict(u=np.append(u[: B.shape[1]], 1.0), B=np.column_stack([B, c]), F=A, Q=Q)
        return A

    def _update(self, z: Array) -> None:
        self.kf.update(z)


class _Ekf(ExtendedKalmanFilter):  # type: ignore[misc]
    def __init__(self, dim_x: int, dim_z: int, fx: Callable[[Array, float, Array], Array]) -> None:
        super().__init__(dim_x, dim_z)
        self._fx = fx
        self.dt = 1.0

    def predict_x(self, u: Any = 0) -> None:
        x: Array = self.x  # type: ignore[has-type]  # filterpy sets it untyped in __init__
        self.x = self._fx(x, self.dt, u)


class ExtendedTracker(Tracker):
    kind: Kind = "ekf"

    def __init__(self, model: TrackerModel, x0: Array, P0: Array) -> None:
        super().__init__(model)
        self.ekf = _Ekf(model.dim_x, model.dim_z, model.fx)
        self.ekf.x = np.array(x0, dtype=float)
        self.ekf.P = np.array(P0, dtype=float)
        self.ekf.R = model.R
        self._f = self.ekf
        self._z_angles = model.z_angles()

    def _predict(self, u: Array, dt: float, Q: Array) -> Array:
        F = self.model.jacobian(self.x, dt, u)
        self.ekf.dt = dt
        self.ekf.F = F
        self.ekf.Q = Q
        self.ekf.predict(u=u)
        return F

    def _update(self, z: Array) -> None:
        H = self.model.H
        self.ekf.update(z, HJacobian=lambda _x: H, Hx=lambda x: H @ x,
                        residual=lambda a, b: _wrap(a - b, self._z_angles))
        self.ekf.x = _wrap(self.ekf.x, self.model.angle_states)


class UnscentedTracker(Tracker):
    kind: Kind = "ukf"

    def __init__(self, model: TrackerModel, x0: Array, P0: Array, *, alpha: float = 1.0, beta: float = 2.0,
                 kappa: float = 0.0) -> None:
        super().__init__(model)
        n = model.dim_x
        angles, z_angles = model.angle_states, model.z_angles()
        points = MerweScaledSigmaPoints(n, alpha=alpha, beta=beta, kappa=kappa,
                                        subtract=lambda a, b: _wrap(a - b, angles))
        H = model.H
        self.ukf = UnscentedKalmanFilter(
            dim_x=n, dim_z=model.dim_z, dt=1.0, hx=lambda x: H @ x,
            fx=lambda x, dt, u: model.fx(x, dt, u),  # noqa: PLW0108 - filterpy passes u by keyword
            points=points, residual_x=lambda a, b: _wrap(a - b, angles),
            residual_z=lambda a, b: _wrap(a - b, z_angles),
            x_mean_fn=_circular_mean(angles), z_mean_fn=_circular_mean(z_angles),
        )
        self.ukf.x = np.array(x0, dtype=float)
        self.ukf.P = np.array(P0, dtype=float)
        self.ukf.R = model.R
        self._f = self.ukf

    def _predict(self, u: Array, dt: float, Q: Array) -> Array:
        F = self.model.jacobian(self.x, dt, u)  # not used by the UKF itself: for the (extended) RTS smoother
        self.ukf.Q = Q
        self.ukf.predict(dt=dt, u=u)
        return F

    def _update(self, z: Array) -> None:
        self.ukf.update(z)
        self.ukf.x = _wrap(self.ukf.x, self.model.angle_states)


def _circular_mean(angles: Sequence[int]) -> Callable[[Array, Array], Array]:
    def mean(sigmas: Array, wm: Array) -> Array:
        x: Array = np.dot(wm, sigmas)
        for i in angles:
            x[i] = math.atan2(float(np.dot(wm, np.sin(sigmas[:, i]))), float(np.dot(wm, np.cos(sigmas[:, i]))))
        return x

    return mean


def make_tracker(kind: Kind, model: TrackerModel, x0: Array, P0: Array, **options: float) -> Tracker:
    if kind == "lkf":
        return LinearTracker(model, x0, P0)
    if kind == "ekf":
        return ExtendedTracker(model, x0, P0)
    if kind == "ukf":
        return UnscentedTracker(model, x0, P0, **options)
    raise ValueError(f"unknown tracker kind {kind!r}; known: {', '.join(KINDS)}")


def rts_smooth(tracker: Tracker) -> Array:
    """Rauch-Tung-Striebel smoothing of a finished run (offline), on the filter's own stored priors and
    posteriors (Rauch, Tung & Striebel 1965; Särkkä 2013, eq. 8.6, in its extended form for the EKF/UKF runs):
    C_k = P_k F_k+1' (P_k+1^-)^-1, x^s_k = x_k + C_k (x^s_k+1 - x^-_k+1). filterpy's ``rts_smoother``
    re-predicts with ``F @ x``, which drops inputs, affine terms and nonlinear transitions, so it is not used."""
    hist = tracker.history
    angles = tracker.model.angle_states
    xs = [h[2] for h in hist]
    ps = [h[3] for h in hist]
    for k in range(len(hist) - 2, -1, -1):
        x_prior_next, p_prior_next, _, _, f_next = hist[k + 1]
        c = ps[k] @ f_next.T @ np.linalg.inv(p_prior_next)
        xs[k] = _wrap(xs[k] + c @ _wrap(xs[k + 1] - x_prior_next, angles), angles)
        ps[k] = ps[k] + c @ (ps[k + 1] - p_prior_next) @ c.T
    return np.array(xs)


def constant_velocity_ne(accel_sigma_mps2: float, pos_sigma_m: float, vel_sigma_mps: float) -> TrackerModel:
    """North-east position and velocity from GPS fixes: nearly constant velocity, piecewise white acceleration
    (Bar-Shalom, Li & Kirubarajan 2001, section 6.3.3). State ``[n, e, vn, ve]``, measured all four."""
    var = accel_sigma_mps2**2

    def fx(x: Array, dt: float, _u: Array) -> Array:
        return np.array([x[0] + dt * x[2], x[1] + dt * x[3], x[2], x[3]])

    def jac(_x: Array, dt: float, _u: Array) -> Array:
        return np.array([[1, 0, dt, 0], [0, 1, 0, dt], [0, 0, 1, 0], [0, 0, 0, 1]], dtype=float)

    def q(_x: Array, dt: float, _u: Array) -> Array:
        return np.asarray(Q_discrete_white_noise(2, dt=dt, var=var, block_size=2, order_by_dim=False), dtype=float)

    def lin(_k: int, dt: float) -> tuple[Array, Array, Array]:
        return jac(np.zeros(4), dt, np.zeros(0)), np.zeros((4, 0)), np.zeros(4)

    return TrackerModel(
        name="constant-velocity NE", fx=fx, jacobian=jac, H=np.eye(4), Q=q,
        R=np.diag([pos_sigma_m**2, pos_sigma_m**2, vel_sigma_mps**2, vel_sigma_mps**2]),
        linearisation=Linearisation(lin), state_names=("north_m", "east_m", "vn_mps", "ve_mps"),
    )

"""The few linear-control routines seed 1's reproduction needs, in numpy only (tested against scipy).

Polynomials are numpy coefficient arrays, highest power first (``np.polyval`` order). A transfer function is a
``(num, den)`` pair of them. Single input, single output except where said.

- frequency response, unity-feedback closing, the controllable canonical realisation, SISO ``ss -> tf``;
- stability margins: crossings found on a logarithmic frequency grid, each refined by bisection on a continuous
  function (``log|L| = 0`` for the gain crossover, ``Im L = 0`` with ``Re L < 0`` for the phase crossover);
- the closed loop's -3 dB bandwidth, the same way;
- the matrix exponential (scaling and squaring of a Taylor series), the exact zero-order-hold discretisation, the
  step response and its rise (10-90 %), overshoot and 2 % settling time;
- the continuous algebraic Riccati equation by the stable invariant subspace of the Hamiltonian, and the LQR gain.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.float64]
CArray = npt.NDArray[np.complex128]
Tf = tuple[Array, Array]


def poly(coeffs: npt.ArrayLike) -> Array:
    """Coefficients as a float array with leading zeros removed (at least one coefficient kept)."""
    c = np.atleast_1d(np.asarray(coeffs, dtype=float))
    nz = np.flatnonzero(np.abs(c) > 0.0)
    return c[nz[0]:] if nz.size else np.zeros(1)


def series(a: Tf, b: Tf) -> Tf:
    return poly(np.polymul(a[0], b[0])), poly(np.polymul(a[1], b[1]))


def feedback(loop: Tf) -> Tf:
    """Unity negative feedback around ``loop``: L / (1 + L)."""
    num, den = loop
    return poly(num), poly(np.polyadd(den, num))


def freq_response(tf: Tf, w_radps: Array) -> CArray:
    s = 1j * np.asarray(w_radps, dtype=float)
    return np.asarray(np.polyval(tf[0], s) / np.polyval(tf[1], s), dtype=np.complex128)


def poles(tf: Tf) -> CArray:
    return np.asarray(np.roots(tf[1]), dtype=np.complex128)


def zeros(tf: Tf) -> CArray:
    return np.asarray(np.roots(tf[0]), dtype=np.complex128)


def dc_gain(tf: Tf) -> float:
    return float(tf[0][-1] / tf[1][-1])


def ss_to_tf(a: Array, b: Array, c: Array, d: float = 0.0) -> Tf:
    """SISO ``c (sI - A)^-1 b + d`` by the determinant lemma: det(sI - A + b c) - det(sI - A) over det(sI - A)."""
    b = np.asarray(b, dtype=float).reshape(-1, 1)
    c = np.asarray(c, dtype=float).reshape(1, -1)
    den = np.poly(a)
    num = np.polysub(np.poly(a - b @ c), den) + d * den
    num[np.abs(num) < 1e-12 * max(1.0, float(np.max(np.abs(num))))] = 0.0
    return poly(num), poly(den)


def tf_to_ss(tf: Tf) -> tuple[Array, Array, Array, float]:
    """Controllable canonical realisation (A, b, c, d) of a proper transfer function."""
    num, den = poly(tf[0]), poly(tf[1])
    n = den.size - 1
    if num.size > den.size:
        raise ValueError("improper transfer function")
    num, den = num / den[0], den / den[0]
    num = np.concatenate([np.zeros(n + 1 - num.size), num])
    d = float(num[0])
    rest = num[1:] - d * den[1:]
    a = np.zeros((n, n))
    if n > 1:
        a[:-1, 1:] = np.eye(n - 1)
    a[-1, :] = -den[1:][::-1]
    b = np.zeros((n, 1))
    b[-1, 0] = 1.0
    c = rest[::-1].reshape(1, n)
    return a, b, c, d


# --- margins and bandwidth ----------------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class Margins:
    phase_margin_deg: float  # inf when |L| never crosses 1
    gain_margin_db: float  # inf when the phase never crosses -180 deg
    gain_crossover_radps: float | None
    phase_crossover_radps: float | None


def _bisect(fn: Callable[[float], float], lo: float, hi: float, iters: int = 80) -> float:
    """A root of fn between lo and hi (fn changes sign there), bisecting in log frequency."""
    flo = fn(lo)
    for _ in range(iters):
        mid = math.sqrt(lo * hi)
        fm = fn(mid)
        if (fm > 0) == (flo > 0):
            lo, flo = mid, fm
        else:
            hi = mid
        if hi / lo - 1.0 < 1e-13:
            break
    return math.sqrt(lo * hi)


def _grid(w_lo: float, w_hi: float, n: int) -> Array:
    return np.logspace(math.log10(w_lo), math.log10(w_hi), n)


def margins(loop: Tf, w_lo: float = 1e-3, w_hi: float = 1e4, n: int = 20000) -> Margins:
    """Phase and gain margins of the open loop ``loop`` (the smallest of each over all crossings in the band)."""
    w = _grid(w_lo, w_hi, n)
    resp = freq_response(loop, w)

    def logmag(x: float) -> float:
        return math.log(abs(complex(freq_response(loop, np.array([x]))[0])))

    def imag(x: float) -> float:
        return float(freq_response(loop, np.array([x]))[0].imag)

    lm = np.log(np.abs(resp))
    pm, wc = math.inf, None
    for i in np.flatnonzero(np.sign(lm[:-1]) != np.sign(lm[1:])):
        x = _bisect(logmag, float(w[i]), float(w[i + 1]))
        phase = math.degrees(np.angle(complex(freq_response(loop, np.array([x]))[0])))
        m = 180.0 + phase  # angle in (-180, 180], so the margin in (0, 360]
        m = m - 360.0 if m > 180.0 else m
        if abs(m) < abs(pm):
            pm, wc = m, x
    gm, w180 = math.inf, None
    im = resp.imag
    for i in np.flatnonzero(np.sign(im[:-1]) != np.sign(im[1:])):
        if resp[i].real >= 0 and resp[i + 1].real >= 0:
            continue
        x = _bisect(imag, float(w[i]), float(w[i + 1]))
        val = complex(freq_response(loop, np.array([x]))[0])
        if val.real >= 0:
            continue
        g = -20.0 * math.log10(abs(val))
        if abs(g) < abs(gm):
            gm, w180 = g, x
    return Margins(pm, gm, wc, w180)


def bandwidth(closed: Tf, w_lo: float = 1e-3, w_hi: float = 1e4, n: int = 20000) -> float | None:
    """The lowest frequency where |T(jw)| falls 3 dB below its DC value; None if it never does in the band."""
    ref = abs(dc_gain(closed)) / math.sqrt(2.0)
    w = _grid(w_lo, w_hi, n)
    mag = np.abs(freq_response(closed, w))
    below = np.flatnonzero(mag < ref)
    if below.size == 0:
        return None
    i = int(below[0])
    if i == 0:
        return float(w[0])

    def f(x: float) -> float:
        return float(abs(complex(freq_response(closed, np.array([x]))[0])) - ref)

    return _bisect(f, float(w[i - 1]), float(w[i]))


# --- time domain --------------------------------------------------------------------------------------------------
def expm(m: Array) -> Array:
    """Matrix exponential: scale to norm below 1/2, 20 Taylor terms, square back."""
    m = np.asarray(m, dtype=float)
    norm = float(np.max(np.sum(np.abs(m), axis=1))) if m.size else 0.0
    k = max(0, math.ceil(math.log2(norm / 0.5))) if norm > 0.5 else 0
    x = m / (2.0**k)
    out = np.eye(m.shape[0])
    term = np.eye(m.shape[0])
    for j in range(1, 21):
        term = term @ x / j
        out = out + term
    for _ in range(k):
        out = out @ out
    return out


def zoh(a: Array, b: Array, dt_s: float) -> tuple[Array, Array]:
    """Exact zero-order-hold discretisation (Ad, Bd) from the exponential of [[A, B], [0, 0]] dt."""
    n, m = a.shape[0], b.shape[1]
    big = np.zeros((n + m, n + m))
    big[:n, :n] = a
    big[:n, n:] = b
    e = expm(big * dt_s)
    return e[:n, :n], e[:n, n:]


def step_ss(a: Array, b: Array, c: Array, d: float, t_end_s: float, dt_s: float) -> tuple[Array, Array]:
    """Response of a SISO state-space model to a unit step at t = 0 (exact at the samples)."""
    b = np.asarray(b, dtype=float).reshape(-1, 1)
    c = np.asarray(c, dtype=float).reshape(1, -1)
    ad, bd = zoh(a, b, dt_s)
    steps = round(t_end_s / dt_s)
    x = np.zeros((a.shape[0], 1))
    y = np.empty(steps + 1)
    for k in range(steps + 1):
        y[k] = float((c @ x)[0, 0]) + d
        x = ad @ x + bd
    return np.arange(steps + 1, dtype=float) * dt_s, y


def step_tf(tf: Tf, t_end_s: float, dt_s: float) -> tuple[Array, Array]:
    a, b, c, d = tf_to_ss(tf)
    return step_ss(a, b, c, d, t_end_s, dt_s)


@dataclass(frozen=True, slots=True)
class StepMetrics:
    final: float  # the value the response settles to (the last sample)
    rise_s: float  # 10 % to 90 % of the final value
    overshoot_pct: float  # peak above the final value, % of it (0 if none)
    settling_s: float  # last time outside +-2 % of the final value
    peak_s: float


def step_metrics(t: Array, y: Array, band: float = 0.02) -> StepMetrics:
    final = float(y[-1])
    if final == 0.0 or not np.all(np.isfinite(y)):
        return StepMetrics(final, math.nan, math.nan, math.nan, math.nan)

    def first_cross(level: float) -> float:
        idx = np.flatnonzero(y / final >= level)
        if idx.size == 0:
            return math.nan
        i = int(idx[0])
        if i == 0:
            return float(t[0])
        y0, y1 = y[i - 1] / final, y[i] / final
        return float(t[i - 1] + (t[i] - t[i - 1]) * (level - y0) / (y1 - y0))

    rise = first_cross(0.9) - first_cross(0.1)
    ipk = int(np.argmax(y / final))
    over = max(0.0, float(y[ipk] / final - 1.0) * 100.0)
    outside = np.flatnonzero(np.abs(y / final - 1.0) > band)
    settle = float(t[min(int(outside[-1]) + 1, t.size - 1)]) if outside.size else float(t[0])
    return StepMetrics(final, rise, over, settle, float(t[ipk]))


# --- LQR ----------------------------------------------------------------------------------------------------------
def care(a: Array, b: Array, q: Array, r: Array) -> Array:
    """P solving A'P + PA - P B R^-1 B' P + Q = 0, from the stable eigenvectors of the Hamiltonian."""
    n = a.shape[0]
    rinv = np.linalg.inv(r)
    ham = np.block([[a, -b @ rinv @ b.T], [-q, -a.T]])
    vals, vecs = np.linalg.eig(ham)
    stable = vecs[:, vals.real < 0]
    if stable.shape[1] != n:
        raise ValueError("the Hamiltonian has eigenvalues on the imaginary axis: (A, B) not stabilisable")
    x1, x2 = stable[:n, :], stable[n:, :]
    p = np.real(x2 @ np.linalg.inv(x1))
    return np.asarray(0.5 * (p + p.T), dtype=float)


def lqr(a: Array, b: Array, q: Array, r: Array) -> tuple[Array, Array, CArray]:
    """(K, P, closed-loop eigenvalues) of the LQR u = -K x."""
    p = care(a, b, q, r)
    k = np.asarray(np.linalg.solve(r, b.T @ p), dtype=float)
    return k, p, np.asarray(np.linalg.eigvals(a - b @ k), dtype=np.complex128)


def bryson(maxima: list[float] | tuple[float, ...]) -> Array:
    """Bryson's rule: a diagonal weight of 1 / max^2 for each variable."""
    return np.diag([1.0 / (m * m) for m in maxima])

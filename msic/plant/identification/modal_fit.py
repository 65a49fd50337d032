"""Sums of damped sinusoids fitted to records: matrix pencil, then variable projection.

The model of every signal s of a record (times t, the poles shared):

    y_s(t) = c_s + sum_k exp(-sigma_k t) (a_sk cos(w_dk t) + b_sk sin(w_dk t))

``sigma`` (1/s) and ``w_d`` (rad/s) are the nonlinear parameters, the offset
``c`` and the amplitudes ``a``, ``b`` the linear ones.

1. :func:`pencil`: the stacked-Hankel matrix pencil (Hua & Sarkar 1990) on at
   most ``PENCIL_SAMPLES`` samples (the SVD is cubic in them; the caller hands
   it a copy decimated to span the whole record, see
   :func:`msic.plant.identification.modal_order.pencil_poles`): the starting poles and the model
   order from the singular values above the noise floor (at least the order
   asked), capped at ``MAX_ORDER``;
2. :func:`screen`: noise poles dropped by a linear fit (amplitude < 3 standard
   errors);
3. :func:`fit`: least squares in (sigma, w_d) only, the linear parameters
   projected out (variable projection, Golub & Pereyra 1973, with Kaufman's
   Jacobian): 2K unknowns instead of 2K + S (1 + 2K), so the Jacobian stays
   S n x 2K; the full covariance s^2 (J^T J)^-1 of every parameter is then
   assembled from its blocks (the basis is shared by the signals).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import solve_triangular
from scipy.optimize import least_squares

from msic.types import FloatArray

__all__ = [
    "Fit", "MAX_ORDER", "PENCIL_SAMPLES", "Poles", "SIGNIFICANCE", "amp_std", "basis", "evaluate",
    "fit", "information", "pencil", "screen",
]

SIGNIFICANCE = 3.0
MAX_ORDER = 60
PENCIL_SAMPLES = 1024


@dataclass(frozen=True)
class Poles:
    """Continuous-time poles from the pencil, the model order used, and whether it hit the cap."""

    lam: NDArray[np.complex128]
    order: int
    capped: bool


def pencil(y: FloatArray, dt: float, order: int | None) -> Poles:
    """Poles lambda = log(z) / dt of the stacked-Hankel pencil of ``y`` (signals, n).

    One SVD: the order is the number of singular values above the noise floor,
    or ``order`` if that is larger.

    Parameters
    ----------
    y : ndarray
        Signals, shape (S, n); only the first ``PENCIL_SAMPLES`` are used.
    dt : float
        Sample interval, s.
    order : int or None
        Smallest model order [none: from the singular values alone].

    Returns
    -------
    Poles
    """
    y = y[:, :PENCIL_SAMPLES]
    n = y.shape[1]
    L = n // 2
    H = np.vstack([np.lib.stride_tricks.sliding_window_view(row, L + 1) for row in y])
    _, sv, vh = np.linalg.svd(H, full_matrices=False)
    floor = float(np.median(sv[sv.size // 2:]))
    order = max(int(np.sum(sv > max(4.0 * floor, 1e-10 * sv[0]))), order or 0)
    capped = order > MAX_ORDER
    order = int(min(max(order, 2), MAX_ORDER, L - 1))
    V = vh[:order].conj().T
    z = np.linalg.eigvals(np.linalg.pinv(V[:-1]) @ V[1:])
    z = z[np.abs(z) > 0]
    return Poles(np.log(z.astype(complex)) / dt, order, capped)


def basis(t: FloatArray, sig: FloatArray, wd: FloatArray) -> tuple[FloatArray, FloatArray]:
    """exp(-sigma t) cos(w_d t) and ... sin(w_d t), (n, K) each.

    Parameters
    ----------
    t : ndarray
        Sample times, s.
    sig, wd : ndarray
        Decay rates sigma (1/s) and damped frequencies w_d (rad/s) of K modes.

    Returns
    -------
    (cos, sin) : tuple of ndarray
    """
    with np.errstate(over="ignore"):        # a trial step of the fit may overshoot
        e = np.exp(-np.outer(t, sig))
    return e * np.cos(np.outer(t, wd)), e * np.sin(np.outer(t, wd))


def _design(c: FloatArray, s: FloatArray) -> FloatArray:
    """Columns: offset, then (cos, sin) per mode."""
    n = c.shape[0]
    return np.hstack([np.ones((n, 1)), np.stack((c, s), axis=2).reshape(n, -1)])


def screen(t: FloatArray, y: FloatArray, sig: FloatArray,
           wd: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Drop the pencil's noise poles by a cheap linear fit: weakest insignificant first.

    Parameters
    ----------
    t : ndarray
        Sample times, s.
    y : ndarray
        Signals, (S, n).
    sig, wd : ndarray
        The pencil's poles: decay rates (1/s), damped frequencies (rad/s).

    Returns
    -------
    (sig, wd) : tuple of ndarray
        The significant poles.
    """
    while sig.size > 1:
        B = _design(*basis(t, sig, wd))
        coef, *_ = np.linalg.lstsq(B, y.T, rcond=None)
        r = y.T - B @ coef
        s2 = np.sum(r**2, axis=0) / max(t.size - B.shape[1], 1)     # per signal
        ginv = np.linalg.pinv(B.T @ B)
        a, b = coef[1::2], coef[2::2]                                 # (K, signals)
        strength = np.sqrt(np.sum(a**2 + b**2, axis=1))
        # var of the amplitude norm: sum over signals of (g^T cov g), g the unit direction
        da, db = np.diag(ginv)[1::2], np.diag(ginv)[2::2]
        cab = np.diag(ginv, 1)[1::2]
        var = np.sum(s2 * (a**2 * da[:, None] + b**2 * db[:, None]
                           + 2 * a * b * cab[:, None]), axis=1) / np.maximum(strength**2, 1e-300)
        bad = strength < SIGNIFICANCE * np.sqrt(var)
        if not bad.any():
            break
        worst = np.flatnonzero(bad)[np.argmin(strength[bad])]
        sig, wd = np.delete(sig, worst), np.delete(wd, worst)
    return sig, wd


@dataclass(frozen=True)
class Fit:
    """x = (sigma (K), w_d (K), per signal (c, a_1, b_1, ..., a_K, b_K)); cov of all of x."""

    x: FloatArray
    cov: FloatArray
    residual: FloatArray
    """(signals, n)."""


class _Projection:
    """The linear solve for given poles, cached for the residual and Jacobian calls."""

    def __init__(self, t: FloatArray, y: FloatArray) -> None:
        self.t, self.y = t, y
        self.theta: FloatArray | None = None

    def at(self, theta: FloatArray) -> _Projection:
        with np.errstate(invalid="ignore", over="ignore"):     # a trial step may overshoot
            return self._at(theta)

    def _at(self, theta: FloatArray) -> _Projection:
        if self.theta is not None and np.array_equal(theta, self.theta):
            return self
        K = theta.size // 2
        self.c, self.s = basis(self.t, theta[:K], theta[K:])
        B = _design(self.c, self.s)
        q, r = np.linalg.qr(B)
        d = np.abs(np.diag(r))
        if d.min() > d.max() * max(B.shape) * np.finfo(float).eps:   # full rank: QR is enough
            self.u = q
            self.coef = solve_triangular(r, q.T @ self.y.T)             # (1 + 2K, S)
        else:
            u, sv, vh = np.linalg.svd(B, full_matrices=False)
            keep = sv > sv[0] * max(B.shape) * np.finfo(float).eps
            self.u = u[:, keep]
            self.coef = (vh[keep].T / sv[keep]) @ (self.u.T @ self.y.T)
        self.B = B
        self.theta = theta.copy()
        return self

    def residual(self) -> FloatArray:
        with np.errstate(invalid="ignore", over="ignore"):
            return (self.B @ self.coef - self.y.T).T                     # (S, n)

    def dmodel(self) -> FloatArray:
        """d(model)/d(sigma_k, w_dk) at fixed linear parameters: (n, 2K, S)."""
        a, b = self.coef[1::2], self.coef[2::2]                       # (K, S)
        tt = self.t[:, None, None]
        c, s = self.c[:, :, None], self.s[:, :, None]
        d_sig = -tt * (c * a + s * b)
        d_wd = tt * (c * b - s * a)
        return np.concatenate((d_sig, d_wd), axis=1)


def fit(t: FloatArray, y: FloatArray, sig0: FloatArray, wd0: FloatArray,
        tol: float = 1e-12) -> Fit:
    """Joint least squares of every signal in ``y`` (S, n) from the poles (sig0, wd0).

    Parameters
    ----------
    t : ndarray
        Sample times, s.
    y : ndarray
        Signals, (S, n).
    sig0, wd0 : ndarray
        Starting poles: decay rates (1/s), damped frequencies (rad/s).
    tol : float
        The solver's xtol, ftol and gtol (a looser one for trial starts).

    Returns
    -------
    Fit
    """
    S, n = y.shape
    K = sig0.size
    proj = _Projection(t, y)

    def res(theta: FloatArray) -> FloatArray:
        return proj.at(theta).residual().ravel()

    def jac(theta: FloatArray) -> FloatArray:
        p = proj.at(theta)
        d = p.dmodel().reshape(n, -1)
        d = (d - p.u @ (p.u.T @ d)).reshape(n, 2 * K, S)              # Kaufman: P_perp dB c
        return d.transpose(2, 0, 1).reshape(S * n, 2 * K)

    theta0 = np.concatenate((sig0, wd0))
    sol = least_squares(res, theta0, jac=jac, method="lm", xtol=tol, ftol=tol, gtol=tol,
                        max_nfev=200 * theta0.size)
    return _result(proj, sol.x)


def evaluate(t: FloatArray, y: FloatArray, sig: FloatArray, wd: FloatArray) -> Fit:
    """The fit at fixed poles: linear parameters solved, covariance as :func:`fit` gives it.

    Parameters
    ----------
    t : ndarray
        Sample times, s.
    y : ndarray
        Signals, (S, n).
    sig, wd : ndarray
        Poles: decay rates (1/s), damped frequencies (rad/s).

    Returns
    -------
    Fit
    """
    return _result(_Projection(t, y), np.concatenate((sig, wd)))


def information(t: FloatArray, y: FloatArray, sig: FloatArray, wd: FloatArray) -> FloatArray:
    """J^T J of the full model (poles, then per signal offset and amplitudes) at these poles.

    Divided by the noise variance, the Fisher information of the record.

    Parameters
    ----------
    t : ndarray
        Sample times, s.
    y : ndarray
        Signals, (S, n): the linear parameters are their least squares fit.
    sig, wd : ndarray
        Poles: decay rates (1/s), damped frequencies (rad/s).

    Returns
    -------
    ndarray
        Square, 2K + S (1 + 2K).
    """
    p = _Projection(t, y).at(np.concatenate((sig, wd)))
    return _normal_matrix(p.dmodel(), p.B)


def _result(proj: _Projection, theta: FloatArray) -> Fit:
    p = proj.at(theta)
    S, n = proj.y.shape
    K = theta.size // 2
    r = p.residual()
    n_par = 2 * K + S * (1 + 2 * K)
    s2 = float(np.sum(r * r)) / max(S * n - n_par, 1)
    cov = s2 * _inverse(_normal_matrix(p.dmodel(), p.B))
    x = np.concatenate((theta, p.coef.T.ravel()))
    return Fit(x, cov, r)


def _normal_matrix(d: FloatArray, B: FloatArray) -> FloatArray:
    """J^T J of the full model from its blocks: J_s = [d_s | 0 .. B .. 0] per signal."""
    n, twoK, S = d.shape
    m = B.shape[1]
    N = np.zeros((twoK + S * m, twoK + S * m))
    N[:twoK, :twoK] = np.einsum("nis,njs->ij", d, d)
    btb = B.T @ B
    for s in range(S):                  # a handful of signals; each block is vectorized
        lo = twoK + s * m
        cross = d[:, :, s].T @ B
        N[:twoK, lo:lo + m] = cross
        N[lo:lo + m, :twoK] = cross.T
        N[lo:lo + m, lo:lo + m] = btb
    return N


def _inverse(N: FloatArray) -> FloatArray:
    try:
        return np.linalg.inv(N)
    except np.linalg.LinAlgError:
        return np.linalg.pinv(N)


def amp_std(cov: FloatArray, lin: FloatArray, K: int, n_sig: int) -> FloatArray:
    """Standard error of each mode's amplitude norm over all signals (delta method).

    Parameters
    ----------
    cov : ndarray
        Covariance of the linear coefficients.
    lin : ndarray
        The linear coefficients.
    K : int
        Modes.
    n_sig : int
        Signals.

    Returns
    -------
    ndarray
        One standard error per mode.
    """
    out = np.empty(K)
    for k in range(K):
        rows, grad = [], []
        for s in range(n_sig):
            base = 2 * K + s * (1 + 2 * K)
            ia, ib = base + 1 + 2 * k, base + 2 + 2 * k
            rows += [ia, ib]
            grad += [lin[s, 1 + 2 * k], lin[s, 2 + 2 * k]]
        g = np.asarray(grad)
        norm = float(np.linalg.norm(g))
        g = g / norm if norm > 0 else g
        out[k] = math.sqrt(max(float(g @ cov[np.ix_(rows, rows)] @ g), 0.0))
    return out

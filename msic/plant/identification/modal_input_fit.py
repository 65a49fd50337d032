"""Modes from a record of the response to a known input: the output-error fit.

A free-response fit (:mod:`msic.plant.identification.modal_fit`) gives every mode of every
signal its own amplitude and phase.  Where the axis' whole history from rest is
known (a calibration's excitation: the drive played it tick by tick), each
mode's part of signal ``s`` is ``g_si r_i(t; w_i, zeta_i)``, with ``r_i`` the
mode's p = 1 response to that history (the paper's Eq. 1, solved exactly as
Eq. 3-4: :func:`msic.plant.model.simulate.modal_response`).  So a mode costs one
gain per signal instead of two, its phase is the physics', and the move itself
(where the response is largest) is data as well as the free response after it.

Fit: variable projection.  For given ``(w, zeta)`` the gains and one offset per
signal are a linear least squares; ``scipy.optimize.least_squares`` moves the
``2 K`` nonlinear parameters, each signal weighted by 1 / its noise (the
residual's rms).  The standard errors come from the Jacobian of all parameters
(gains and offsets included) at the solution, so they carry the gains'
uncertainty as the Fisher information does.

Where the record's clock is not the axis' (an external sensor's log), one more
nonlinear parameter, the delay ``d`` (the record's time of the history's
``t = 0``), moves with them: each basis is ``r_i(t - d)``; and with
``clock_rate`` a second, the record clock's rate error ``e`` (a logger's crystal:
tens to hundreds of ppm): ``r_i((t - d) / (1 + e))``.  On the free response alone
``e`` is one with a common scaling of the frequencies; the move's timing against
the axis' (its start and end, its steps) is what tells them apart.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import least_squares

from msic.core.profile import Profile
from msic.errors import DesignError
from msic.plant.model.simulate import modal_response
from msic.types import FloatArray

if TYPE_CHECKING:
    from msic.plant.identification.identify import Identification

__all__ = ["ACCEPT", "InputFit", "fit_with_input", "project", "refine_identification",
           "response_basis"]

ZETA_MAX = 0.99
ACCEPT = 1.25
"""The output-error fit replaces the free-response one when every signal's residual is
within this factor of the free fit's (the noise): more and the input the fit was told is
not the one the load had (a drive's following error, a sensor's delay)."""


@dataclass(frozen=True)
class InputFit:
    """The modes the output-error fit settles on, their standard errors and the gains."""

    freqs: FloatArray
    zetas: FloatArray
    freqs_std: FloatArray
    zetas_std: FloatArray
    gains: FloatArray
    """(S, K): each signal's gain on each mode's p = 1 response."""
    residual_rms: FloatArray
    """(S,): per signal, in its units."""
    delay: float = 0.0
    """The record's time of the history's t = 0, s (0 unless the fit was asked for it)."""
    delay_std: float = 0.0
    rate: float = 0.0
    """The record clock's rate error (its seconds per the axis' second, minus 1)."""
    rate_std: float = 0.0


def response_basis(t: FloatArray, history: Profile, w: FloatArray, z: FloatArray) -> FloatArray:
    """Each mode's p = 1 response to ``history`` at times ``t``, then a constant.

    Parameters
    ----------
    t : ndarray
        Sample times (n,), s, on the history's clock.
    history : Profile
    w, z : ndarray
        Modes, rad/s, and damping ratios (K,).

    Returns
    -------
    ndarray
        (n, K + 1).
    """
    r, _ = modal_response(history, w, z, np.ones(w.size), t)
    return np.hstack([r.T, np.ones((t.size, 1))])


def project(B: FloatArray, yw: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The least-squares fit of every signal on one basis.

    Parameters
    ----------
    B : ndarray
        Basis (n, K + 1).
    yw : ndarray
        Signals (S, n).

    Returns
    -------
    (ndarray, ndarray)
        Coefficients (K + 1, S) and residuals (S, n).
    """
    coef, *_ = np.linalg.lstsq(B, yw.T, rcond=None)
    return coef, yw - (B @ coef).T


def fit_with_input(t: ArrayLike, y: ArrayLike, history: Profile, freqs: ArrayLike,
                   zetas: ArrayLike, delay: float | None = None,
                   delay_span: float = 0.05, clock_rate: bool = False) -> InputFit:
    """Refine modes on a record of the response to a known history from rest.

    Parameters
    ----------
    t : array_like
        Sample times (n,), s, on the clock of ``history`` (from rest at its start), or,
        with ``delay``, on the record's own clock.
    y : array_like
        Signals (S, n).
    history : Profile
        Every acceleration the axis had, from rest.
    freqs, zetas : array_like
        Starting modes (rad/s) and damping ratios (a free-response fit's).
    delay : float, optional
        Estimate the record's time of the history's t = 0 too, starting here (an
        alignment's, :func:`msic.plant.identification.clock_align.align_clock`) [the clocks are
        one].
    delay_span : float
        How far, s, the delay may move from its start.
    clock_rate : bool
        With ``delay``: estimate the record clock's rate error too (within +-2000 ppm).

    Returns
    -------
    InputFit

    Raises
    ------
    DesignError
        Fewer samples than unknowns, or a non-finite record.
    """
    tt = np.asarray(t, dtype=float)
    yy = np.atleast_2d(np.asarray(y, dtype=float))
    w0 = np.asarray(freqs, dtype=float)
    z0 = np.clip(np.broadcast_to(np.asarray(zetas, dtype=float), w0.shape), 0.0, ZETA_MAX)
    K, (S, n) = w0.size, yy.shape
    D = int(delay is not None)
    E = int(D and clock_rate)
    if K == 0:
        raise DesignError("freqs", "[]", "at least one mode to refine")
    if n != tt.size or not (np.all(np.isfinite(yy)) and np.all(np.isfinite(tt))):
        raise DesignError("record", f"{S} x {n} samples, {tt.size} times",
                          "finite signals on the record's sample times")
    if S * n < 2 * K + D + E + S * (K + 1) + 1:
        raise DesignError("record", f"{S * n} samples", f"more than "
                          f"{2 * K + D + E + S * (K + 1)} for {K} modes")
    d0 = [] if delay is None else [float(delay)]
    lo = np.concatenate((0.5 * w0, np.zeros(K), [d - delay_span for d in d0], [-2e-3] * E))
    hi = np.concatenate((1.5 * w0, np.full(K, ZETA_MAX), [d + delay_span for d in d0],
                         [2e-3] * E))
    x = np.concatenate((w0, np.clip(z0, 1e-6, ZETA_MAX - 1e-6), d0, [0.0] * E))
    scale = np.concatenate((w0, np.full(K, 0.01), [0.2 / w0.max()] * D, [1e-5] * E))

    def basis(theta: FloatArray) -> FloatArray:
        ts = tt
        if D:
            ts = (tt - theta[2 * K]) / (1.0 + theta[2 * K + 1]) if E else tt - theta[2 * K]
        return response_basis(ts, history, theta[:K], theta[K:2 * K])

    for _ in range(2):     # each signal weighted by 1 / its residual: at the start, then fitted
        _, r0 = project(basis(x), yy)
        # floor: an exact record (no noise) must not weigh a signal by 1 / 0
        floor = 1e-12 * np.max(np.abs(yy), axis=1) + 1e-300
        wt = 1.0 / np.maximum(np.sqrt(np.mean(r0**2, axis=1)), floor)

        def resid(theta: FloatArray, wt: FloatArray = wt) -> FloatArray:
            return project(basis(theta), yy * wt[:, None])[1].ravel()

        x = least_squares(resid, x, bounds=(lo, hi), x_scale=scale, xtol=1e-12, ftol=1e-12,
                          gtol=1e-12, max_nfev=200).x
    B = basis(x)
    coef, r = project(B, yy)
    rms = np.sqrt(np.mean(r**2, axis=1))
    std = _standard_errors(basis, x, K, coef, B, rms)
    return InputFit(x[:K], x[K:2 * K], std[:K], std[K:2 * K], coef[:K].T.copy(), rms,
                    float(x[2 * K]) if D else 0.0, float(std[2 * K]) if D else 0.0,
                    float(x[2 * K + 1]) if E else 0.0, float(std[2 * K + 1]) if E else 0.0)


def _standard_errors(basis: Callable[[FloatArray], FloatArray], x: FloatArray, K: int,
                     coef: FloatArray, B: FloatArray, rms: FloatArray) -> FloatArray:
    """1-sigma errors of the nonlinear parameters (w, zeta[, delay[, rate]]) from the Fisher matrix
    of every parameter.

    Their derivatives by central differences of the exact response; the linear ones are
    the basis itself.
    """
    m, S, n = x.size, coef.shape[1], B.shape[0]
    cols = []
    for j in range(m):
        h = 1e-6 * (x[j] if j < K else max(x[j], 1e-3) if j < 2 * K
                    else 1.0 / x[:K].max() if j == 2 * K else 1.0)
        h = max(h, 64 * float(np.spacing(abs(x[j]))))  # a delay of a large clock: no 0 / 0
        tp, tm = x.copy(), x.copy()
        tp[j] += h
        tm[j] = x[j] - h if j >= 2 * K else max(x[j] - h, 0.0)  # one-sided at zeta = 0
        cols.append((basis(tp) - basis(tm)) / (tp[j] - tm[j]) @ coef)      # (n, S)
    J = np.zeros((S, n, m + S * (K + 1)))
    sig = np.maximum(rms, 1e-300)
    for s in range(S):
        for j in range(m):
            J[s, :, j] = cols[j][:, s]
        J[s, :, m + s * (K + 1): m + (s + 1) * (K + 1)] = B
        J[s] /= sig[s]
    J2 = J.reshape(S * n, -1)
    cov = np.linalg.pinv(J2.T @ J2)
    return np.sqrt(np.maximum(np.diag(cov)[:m], 0.0))


def refine_identification(ident: Identification, t: ArrayLike, y: ArrayLike,
                          history: Profile, delay: float | None = None,
                          clock_rate: bool = False) -> tuple[Identification, bool, InputFit]:
    """A free-response identification refined by :func:`fit_with_input`, where it fits.

    Parameters
    ----------
    ident : Identification
        The free-response fit (its modes start the refinement; its residual is the
        noise the refined fit is held to, :data:`ACCEPT`).
    t, y, history, delay, clock_rate
        As :func:`fit_with_input` (the record from rest: the move and after).

    Returns
    -------
    (Identification, bool, InputFit)
        The modes refined (frequencies, damping, their errors; amplitudes, residual
        and the rest kept), ascending; or ``ident`` itself and False where the
        refined fit is worse than the noise allows or has no error estimate.  A mode
        closer than one Fourier bin (2 pi / the record's span) to another keeps the
        larger of the two fits' errors.  Then the fit itself (its delay, whether taken
        or not).
    """
    fit = fit_with_input(t, y, history, ident.freqs, ident.zetas, delay,
                         clock_rate=clock_rate)
    ok = (np.all(fit.residual_rms <= ACCEPT * ident.residual_rms)
          and np.all(np.isfinite(fit.freqs_std)) and np.all(np.isfinite(fit.zetas_std)))
    if not ok:
        return ident, False, fit
    o = np.argsort(fit.freqs)
    fs, zs = fit.freqs_std.copy(), fit.zetas_std.copy()
    # a pair closer than one Fourier bin of the record is fitted in the nonlinear regime,
    # where the local (Fisher) error is too small (seeded: 80 % coverage of its u90 for a
    # 7 % pair in one 4 s signal): there the free fit's wider error stands
    tt = np.asarray(t, dtype=float)
    gap = np.abs(fit.freqs[:, None] - fit.freqs[None, :]) + np.diag(np.full(fit.freqs.size,
                                                                          np.inf))
    close = np.min(gap, axis=1) < 2 * np.pi / (tt[-1] - tt[0])
    fs[close] = np.maximum(fs[close], ident.freqs_std[close])
    zs[close] = np.maximum(zs[close], ident.zetas_std[close])
    return replace(ident, freqs=fit.freqs[o], zetas=fit.zetas[o], freqs_std=fs[o],
                   zetas_std=zs[o], amplitudes=ident.amplitudes[:, o]), True, fit

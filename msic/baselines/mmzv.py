"""MMZV: the multimode zero-vibration shaper of N + 1 impulses (the paper's Eq. 9).

Sources: Hyde 1990 (multiple-mode vibration suppression by shaping; the
N + 1 impulse shaper solved directly instead of convolving single-mode ones),
Singer & Seering 1990 (the zero-vibration constraints), and section 4.3 of the
paper (Alshaya et al.), whose Eq. 9 is solved here:

    sum_k A_k exp(zeta_j w_j t_k) sin(w_dj t_k) = 0,   j = 1..N      (9a)
    sum_k A_k exp(zeta_j w_j t_k) cos(w_dj t_k) = 0,   j = 1..N      (9b)
    sum_k A_k = 1                                                     (9c)

with ``m = N + 1`` impulses and ``t_1 = 0``: 2N + 1 equations in 2N + 1
unknowns (the paper writes 9c as ``= a_max``; here the impulses are the
shaper, summing to 1, and the base command carries ``a_max``).  As in the
paper, the problem is "minimum duration subject to Eq. 9": since the system
is square its solutions are isolated points, so it is solved from several
starting points (bounded least squares, ``scipy.optimize.least_squares``,
with the gaps between impulses >= 0, then Newton's method,
``scipy.optimize.root``, to 1e-13) and the shortest valid solution kept -- or,
given the move's limits, the one whose shaped TORB is the fastest move.

Vocabulary as in :mod:`msic.baselines.shapers`: the result is a
:class:`~msic.baselines.shapers.Shaper`, applied to TORB by
:func:`msic.baselines.shapers.shaped_torb`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import least_squares, root

from msic.baselines.shapers import Shaper
from msic.core.modal import check_modes
from msic.errors import InfeasibleError, MsicError
from msic.types import FloatArray

__all__ = ["EQ_TOL", "MIN_GAP", "MMZVResult", "eq9_jacobian", "eq9_residual", "mmzv"]

EQ_TOL = 1e-11
"""Largest Eq. 9 residual (scaled as in :func:`eq9_residual`) accepted for a solution."""
MIN_GAP = 1e-6
"""Impulses closer than this fraction of the shortest period count as merged (invalid)."""


def eq9_residual(amplitudes: ArrayLike, times: ArrayLike, freqs: ArrayLike,
                 zetas: ArrayLike) -> FloatArray:
    """Left-hand sides of Eq. 9a, 9b (per mode) and 9c minus 1, in that order.

    The exponentials are taken relative to the last impulse, exp(zeta w (t_k - t_m)):
    the same equations divided by a positive constant, without overflow.

    Parameters
    ----------
    amplitudes : array_like
        Impulse amplitudes A_1..A_m.
    times : array_like
        Impulse times t_1..t_m, s (``t_1 = 0``).
    freqs : array_like
        Natural frequencies w_j, rad/s.
    zetas : array_like
        Damping ratios zeta_j, one per frequency.

    Returns
    -------
    ndarray
        Residuals, shape ``(2N + 1,)``.
    """
    a = np.asarray(amplitudes, float)
    t = np.asarray(times, float)
    w = np.asarray(freqs, float)
    z = np.asarray(zetas, float)
    wd = w * np.sqrt(1 - z**2)
    e = np.exp((z * w)[:, None] * (t - t[-1])[None, :])
    s = (e * np.sin(wd[:, None] * t[None, :])) @ a
    c = (e * np.cos(wd[:, None] * t[None, :])) @ a
    return np.concatenate((s, c, [a.sum() - 1.0]))


def eq9_jacobian(amplitudes: ArrayLike, times: ArrayLike, freqs: ArrayLike,
                 zetas: ArrayLike) -> FloatArray:
    """d(:func:`eq9_residual`)/d(A_1..A_m, t_2..t_m), analytic.

    With E = exp(zeta w (t_k - t_m)): dS/dA_k = E sin, dS/dt_k = A_k E (zeta w sin + w_d cos),
    and moving t_m also rescales every E, which adds -zeta w S to dS/dt_m (likewise for C).

    Parameters
    ----------
    amplitudes : array_like
        Impulse amplitudes A_1..A_m.
    times : array_like
        Impulse times t_1..t_m, s (``t_1 = 0``).
    freqs : array_like
        Natural frequencies w_j, rad/s.
    zetas : array_like
        Damping ratios zeta_j, one per frequency.

    Returns
    -------
    ndarray
        Jacobian, shape ``(2N + 1, 2m - 1)``.
    """
    a = np.asarray(amplitudes, float)
    t = np.asarray(times, float)
    w = np.asarray(freqs, float)
    z = np.asarray(zetas, float)
    zw = (z * w)[:, None]
    wd = (w * np.sqrt(1 - z**2))[:, None]
    e = np.exp(zw * (t - t[-1])[None, :])
    sn, cs = e * np.sin(wd * t), e * np.cos(wd * t)
    ds = a * (zw * sn + wd * cs)
    dc = a * (zw * cs - wd * sn)
    ds[:, -1] -= zw[:, 0] * (sn @ a)
    dc[:, -1] -= zw[:, 0] * (cs @ a)
    m = a.size
    top = np.hstack((sn, ds[:, 1:]))
    mid = np.hstack((cs, dc[:, 1:]))
    last = np.concatenate((np.ones(m), np.zeros(m - 1)))[None, :]
    return np.vstack((top, mid, last))


@dataclass(frozen=True)
class MMZVResult:
    """The chosen Eq. 9 solution and how the search went."""

    shaper: Shaper
    starts: int
    solutions: int
    """How many distinct valid (ordered, distinct, Eq. 9 to 1e-11) solutions were found."""
    max_residual: float
    candidates: tuple[Shaper, ...] = ()
    """Every distinct valid solution found, shortest first."""


def _unpack(x: FloatArray, n: int) -> tuple[FloatArray, FloatArray]:
    """x = (A_1..A_{N+1}, gaps t_{k+1} - t_k): the gaps keep the times ordered."""
    return x[: n + 1], np.concatenate(([0.0], np.cumsum(x[n + 1:])))


def mmzv(freqs: ArrayLike, zetas: ArrayLike | None = None, starts: int = 64,
         seed: int = 0, a_max: float | None = None, v_max: float | None = None,
         distance: float | None = None) -> MMZVResult:
    """N + 1 impulse shaper of Eq. 9 (module docstring): the shortest solution found.

    With ``a_max``, ``v_max`` and ``distance`` the solution kept is instead the one
    whose shaped TORB (:func:`msic.baselines.shapers.shaped_torb`) has the shortest move
    time: a shaper with negative impulses forces a lower base acceleration, so
    the shortest shaper need not give the fastest move (the paper's "maneuver
    time" is the cost).  Raises :class:`InfeasibleError` if no start converges.

    Parameters
    ----------
    freqs : array_like
        Natural frequencies w_j, rad/s.
    zetas : array_like, optional
        Damping ratios: one, or one per mode (default 0).
    starts : int
        Number of starting points tried.
    seed : int
        Seed of the random starting points.
    a_max, v_max, distance : float, optional
        Move limits (m/s^2, m/s) and distance (m); all three pick the fastest shaped TORB.

    Returns
    -------
    MMZVResult
        The chosen shaper and the search statistics.
    """
    w, z = check_modes(freqs, zetas)
    if not (isinstance(starts, int) and starts >= 1):
        raise InfeasibleError("starts", starts, "a positive number of starting points")
    n = w.size
    wd = w * np.sqrt(1 - z**2)
    half = np.pi / wd
    t_span = float(half.sum())           # the convolved ZV shaper's duration: a scale
    rng = np.random.default_rng(seed)
    lower = np.concatenate((np.full(n + 1, -np.inf), np.zeros(n)))
    cum = np.tril(np.ones((n, n)))

    def cons(x: FloatArray) -> FloatArray:
        a, t = _unpack(x, n)
        return eq9_residual(a, t, w, z)

    def jac(x: FloatArray) -> FloatArray:
        a, t = _unpack(x, n)
        J = eq9_jacobian(a, t, w, z)
        return np.hstack((J[:, : n + 1], J[:, n + 1:] @ cum))     # d/dgaps = d/dt @ cum

    found: list[tuple[float, FloatArray, float]] = []
    for k in range(starts):
        if k % 2 == 0:                    # equally spaced over a duration swept across the starts
            t0 = np.linspace(0.0, t_span * (0.3 + 1.2 * k / max(starts - 1, 1)), n + 1)
        else:
            t0 = np.concatenate(([0.0], np.sort(rng.uniform(0.05, 1.5, n)) * t_span))
        e = np.exp((z * w)[:, None] * (t0 - t0[-1])[None, :])
        M = np.vstack((e * np.sin(wd[:, None] * t0), e * np.cos(wd[:, None] * t0),
                       np.ones((1, n + 1))))
        rhs = np.zeros(2 * n + 1)
        rhs[-1] = 1.0
        a0 = np.linalg.lstsq(M, rhs, rcond=None)[0]    # amplitudes for these times
        x0 = np.concatenate((a0, np.diff(t0)))
        ls = least_squares(cons, x0, jac=jac, bounds=(lower, np.inf), method="trf",
                           xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=200)
        if ls.cost > 1e-10:
            continue
        sol = root(cons, ls.x, jac=jac, method="hybr", options={"xtol": 1e-15})
        x = sol.x if np.all(np.isfinite(sol.x)) and np.all(sol.x[n + 1:] >= 0) else ls.x
        err = float(np.max(np.abs(cons(x))))
        if not (err < EQ_TOL and np.all(x[n + 1:] > MIN_GAP * 2 * half.min())):
            continue
        dur = float(x[n + 1:].sum())
        if all(abs(dur - f[0]) > 1e-9 * max(dur, 1.0) for f in found):
            found.append((dur, x, err))
    if not found:
        raise InfeasibleError("freqs", list(w), "frequencies for which Eq. 9 has an "
                              f"{n + 1}-impulse solution", f"none of {starts} starts converged")
    found.sort(key=lambda f: f[0])
    shapers = tuple(Shaper("MMZV", _unpack(x, n)[1], _unpack(x, n)[0]) for _, x, _ in found)
    pick = 0
    if a_max is not None and v_max is not None and distance is not None:
        from msic.baselines.shapers import shaped_torb

        times = []
        for sh in shapers:
            try:
                times.append(shaped_torb(sh, a_max, v_max, distance).T)
            except MsicError:
                times.append(np.inf)
        pick = int(np.argmin(times))
    return MMZVResult(shapers[pick], starts, len(found), found[pick][2], shapers)

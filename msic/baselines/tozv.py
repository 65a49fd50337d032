"""TOZV: the time-optimal bang-bang zero-vibration acceleration stage (the paper's Eq. 10).

Sources: Singer & Seering 1992 and Singhose & Pao 1997 (time-optimal
flexible-body commands: full actuator effort with rapid switching), section 4.3
of the paper (Alshaya et al.), whose Eq. 10 writes the command in the form of
Eq. 2::

    u''(t) = a_max H(t - tau_1) + 2 a_max sum_{k=2}^{m} (-1)^(k-1) H(t - tau_k),

``tau_1 = 0``: +a_max, then switching between -a_max and +a_max, and ending
(at ``tau_a``) back at zero so the cruise can follow.  Vocabulary: ``m``
*intervals* of lengths ``d_k >= 0`` (so the switching times ``tau_k`` are
ordered by construction); ``tau_a = sum d_k``.  The conditions are

- every modelled mode at rest at ``tau_a`` (Eq. 3-4 set to zero, with
  damping: ``sum_k c_k exp(lambda_i (tau_a - tau_k)) = 0``, ``c_k`` the
  acceleration jumps and ``lambda_i = (-zeta_i + i sqrt(1 - zeta_i^2)) w_i``);
- the jib at ``v_f`` at ``tau_a`` (Eq. 5);

2N + 1 equations; with ``m = 2N + 1`` intervals the system is square.  Because
they are transcendental they may have no, one or many solutions (as the paper
says), so they are solved from several starts (bounded least squares,
``scipy.optimize.least_squares``, then Newton, ``scipy.optimize.root``) and the
shortest valid solution is kept ("minimum time subject to the conditions":
the square system's solutions are isolated points).  Optionally one more start
is *seeded* from a given piecewise-constant command (e.g. the optimal digital
command of :mod:`msic.grid.optimal`, whose sign pattern is that of the
time-optimal bang-bang command): it is turned into a bang-bang one (each
partial tick split into its +a_max and -a_max parts) and minimized in
``tau_a`` subject to the conditions by SLSQP (``scipy.optimize.minimize``),
intervals that shrink to zero being merged.  With four modes random starts on
the square system miss the shortest solution that the seed finds.

A solution is accepted only if the conditions hold to 1e-9 (residuals
normalized as in :mod:`msic.core.modal`).  ``|v| <= v_max`` is checked at every
switch (velocity is piecewise linear) within a stated tolerance: a bang-bang
command cannot coast at the limit, so a solution may pass ``v_f`` slightly on
the way (reported as ``v_peak``).  No accepted candidate raises
:class:`NoSolutionError`, never a wrong command.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import least_squares, minimize, root

from msic.core.modal import check_modes, mode_poles
from msic.core.move import StageMove
from msic.core.profile import Profile
from msic.errors import DesignError, InfeasibleError, check_positive
from msic.types import FloatArray

__all__ = [
    "NoSolutionError", "TOL", "TozvMove", "TozvStage", "ZERO_INTERVAL", "bang_bang_from",
    "tozv_conditions", "tozv_move", "tozv_stage",
]

TOL = 1e-9
"""The conditions (normalized residual, relative velocity error) a solution must meet."""
ZERO_INTERVAL = 1e-10
"""Intervals shorter than this (s) after the seeded minimization are merged away."""


class NoSolutionError(InfeasibleError):
    """No start of the TOZV search converged to a valid switching sequence."""


def _signs(m: int) -> FloatArray:
    """Acceleration sign on each of the ``m`` intervals: +, -, +, ..."""
    return np.where(np.arange(m) % 2 == 0, 1.0, -1.0)


def _jumps(m: int) -> FloatArray:
    """Jump sizes (per a_max) at tau_1..tau_m and at tau_a: 1, -2, 2, ..., then back to 0."""
    return np.diff(np.concatenate(([0.0], _signs(m), [0.0])))


def tozv_conditions(switch: ArrayLike, tau_a: float, freqs: ArrayLike, zetas: ArrayLike,
                    a_max: float, v_f: float) -> FloatArray:
    """Eq. 10's conditions as residuals: per mode Re and Im of the rest condition, then velocity.

    ``switch`` are tau_1 = 0, tau_2, ..., tau_m.  Mode rows are
    ``a_max / (w v_f) * sum_k c_k exp(lambda (tau_a - tau_k))``, whose modulus is the
    normalized residual for zeta = 0 (within 1/sqrt(1 - zeta^2) otherwise); the
    last row is ``(v(tau_a) - v_f) / v_f``.

    Parameters
    ----------
    switch : array_like
        Switching times tau_1 = 0, ..., tau_m, s.
    tau_a : float
        End of the stage, s.
    freqs, zetas : array_like
        Natural frequencies (rad/s) and their damping ratios, one per mode.
    a_max : float
        Acceleration magnitude of the bangs, m/s^2.
    v_f : float
        Velocity the stage must end at, m/s.

    Returns
    -------
    ndarray
        Residuals, shape ``(2N + 1,)``.
    """
    tau = np.concatenate((np.asarray(switch, float), [tau_a]))
    w = np.asarray(freqs, float)
    z = np.asarray(zetas, float)
    m = tau.size - 1
    lam = mode_poles(w, z)
    Z = np.exp(lam[:, None] * (tau_a - tau)[None, :]) @ _jumps(m)
    Zn = Z * a_max / (w * v_f)
    v = a_max * float(np.sum(_signs(m) * np.diff(tau)))
    return np.concatenate((Zn.real, Zn.imag, [(v - v_f) / v_f]))


@dataclass(frozen=True)
class TozvStage:
    """The bang-bang acceleration stage: switching times ``tau`` (tau_1 = 0) and its end."""

    tau: FloatArray
    tau_a: float
    a_max: float
    v_f: float
    freqs: FloatArray
    zetas: FloatArray
    starts: int
    solutions: int
    max_condition_error: float
    v_peak: float
    """Largest |velocity| during the stage or its negation (the deceleration, v_f - v):
    Eq. 10's form cannot coast, so it may pass v_f."""
    seeded: bool = False
    """True if the kept solution came from the seeded start."""

    @property
    def m(self) -> int:
        return int(self.tau.size)

    @cached_property
    def profile(self) -> Profile:
        edges = np.concatenate((self.tau, [self.tau_a]))
        return Profile(edges, self.a_max * _signs(self.tau.size))

    @property
    def conditions(self) -> FloatArray:
        return tozv_conditions(self.tau, self.tau_a, self.freqs, self.zetas, self.a_max,
                               self.v_f)

    @property
    def min_interval(self) -> float:
        return float(np.min(np.diff(np.concatenate((self.tau, [self.tau_a])))))


class _Problem:
    """Conditions and Jacobian in the interval lengths d (any m), for one set of modes."""

    def __init__(self, w: FloatArray, z: FloatArray, a_max: float, v_f: float) -> None:
        self.w, self.z, self.a_max, self.v_f = w, z, a_max, v_f
        self.lam = mode_poles(w, z)
        self.scale = a_max / (w * v_f)

    @staticmethod
    def times(d: FloatArray) -> tuple[FloatArray, float]:
        x = np.cumsum(d)
        return np.concatenate(([0.0], x[:-1])), float(x[-1])

    def cons(self, d: FloatArray) -> FloatArray:
        tau, ta = self.times(d)
        return tozv_conditions(tau, ta, self.w, self.z, self.a_max, self.v_f)

    def jac(self, d: FloatArray) -> FloatArray:
        m = d.size
        tau, ta = self.times(d)
        full = np.concatenate((tau, [ta]))
        c = _jumps(m)
        E = np.exp(self.lam[:, None] * (ta - full)[None, :]) * c[None, :]     # (N, m + 1)
        dZ_dtau = -self.lam[:, None] * E[:, 1:-1]                               # tau_2..tau_m
        dZ_dta = self.lam * E[:, :-1].sum(axis=1)
        dZ = np.hstack((dZ_dtau, dZ_dta[:, None])) * self.scale[:, None]
        cum = np.tril(np.ones((m, m)))                 # (tau_2..tau_m, tau_a) = cum @ d
        Jx = np.vstack((dZ.real, dZ.imag))
        return np.vstack((Jx @ cum, (self.a_max * _signs(m) / self.v_f)[None, :]))

    def v_peak(self, d: FloatArray) -> float:
        """Largest |v| of the stage and of its negation v_f - v (the deceleration)."""
        v = self.a_max * np.cumsum(_signs(d.size) * d)
        return float(max(np.max(np.abs(v)), np.max(np.abs(self.v_f - v))))


def _merge_zero(d: FloatArray) -> FloatArray:
    """Drop intervals of (near) zero length, merging their neighbours (same sign)."""
    d = np.asarray(d, float).copy()
    while True:
        small = np.flatnonzero(d[1:-1] < ZERO_INTERVAL) + 1 if d.size > 2 else np.array([], int)
        if not small.size:
            break
        k = int(small[0])
        d = np.concatenate((d[: k - 1], [d[k - 1] + d[k + 1]], d[k + 2:]))
    if d.size > 1 and d[-1] < ZERO_INTERVAL:
        d = d[:-2] if d.size > 2 else d[:1]
    return d


def bang_bang_from(profile: Profile, a_max: float) -> FloatArray | None:
    """Interval lengths (+ first) of a bang-bang command close to a piecewise-constant one.

    Each interval with |a| < a_max is split into its +a_max and -a_max parts (same
    integral), ordered to continue the current sign.  None if it starts negative.

    Parameters
    ----------
    profile : Profile
        Piecewise-constant acceleration, m/s^2, within +-a_max.
    a_max : float
        Bang magnitude, m/s^2.

    Returns
    -------
    ndarray or None
        Lengths of the alternating +a_max, -a_max, ... intervals, s.
    """
    segs: list[list[float]] = []
    for a, h in zip(profile.a, np.diff(profile.t), strict=True):
        f = float(np.clip((1 + a / a_max) / 2, 0.0, 1.0))
        parts = [(1.0, f * h), (-1.0, (1 - f) * h)]
        if segs and segs[-1][0] < 0:
            parts = parts[::-1]
        for sg, dd in parts:
            if dd <= 0:
                continue
            if segs and segs[-1][0] == sg:
                segs[-1][1] += dd
            else:
                segs.append([sg, dd])
    if not segs or segs[0][0] < 0:
        return None
    return np.array([s[1] for s in segs])


def tozv_stage(freqs: ArrayLike, a_max: float, v_f: float, zetas: ArrayLike | None = None,
               v_max: float | None = None, starts: int = 48, seed: int = 0,
               v_overshoot: float = 1e-3, seed_profile: Profile | None = None) -> TozvStage:
    """The shortest Eq. 10 stage found (module docstring); ``v_max`` defaults to ``v_f``.

    ``starts`` random starts on the square system (m = 2N + 1), plus one
    seeded from ``seed_profile`` if given.  A solution is accepted if its peak
    |v| is within ``v_overshoot`` (relative) of ``v_max``.

    Parameters
    ----------
    freqs : array_like
        Natural frequencies, rad/s.
    a_max : float
        Acceleration limit, m/s^2.
    v_f : float
        Velocity at the end of the stage, m/s.
    zetas : array_like, optional
        Damping ratios: one, or one per mode (default 0).
    v_max : float, optional
        Velocity limit during the stage, m/s.
    starts : int
        Number of random starting points.
    seed : int
        Seed of the random starting points.
    v_overshoot : float
        Tolerated relative overshoot of ``v_max``.
    seed_profile : Profile, optional
        A command (m/s^2) whose bang-bang approximation seeds one more start.

    Returns
    -------
    TozvStage
    """
    w, z = check_modes(freqs, zetas)
    a_max = check_positive("a_max", a_max, "m/s^2")
    v_f = check_positive("v_f", v_f, "m/s")
    v_lim = v_f if v_max is None else check_positive("v_max", v_max, "m/s")
    if v_f > v_lim * (1 + 1e-12):
        raise DesignError("v_f", v_f, f"at most v_max={v_lim:g} m/s")
    if not (isinstance(starts, int) and starts >= 0):
        raise DesignError("starts", starts, "a number of starting points >= 0")
    n = w.size
    m = 2 * n + 1
    pb = _Problem(w, z, a_max, v_f)
    rng = np.random.default_rng(seed)
    t_rigid = v_f / a_max
    t_extra = float(np.sum(np.pi / (w * np.sqrt(1 - z**2))))
    cap = 4.0 * (t_rigid + t_extra)
    n_pos = (m + 1) // 2
    best: tuple[float, FloatArray, float, bool] | None = None
    found = 0
    over = 0.0

    def consider(d: FloatArray, seeded: bool) -> None:
        nonlocal best, found, over
        if not (np.all(np.isfinite(d)) and np.all(d >= 0)):
            return
        err = float(np.max(np.abs(pb.cons(d))))
        if err > TOL * 1e-2:
            return
        found += 1
        if pb.v_peak(d) > v_lim * (1 + v_overshoot):
            over = max(over, pb.v_peak(d))
            return
        if best is None or d.sum() < best[0] - 1e-12:
            best = (float(d.sum()), d, err, seeded)

    for k in range(starts):
        # a total T0 split so that the + intervals exceed the - ones by v_f / a_max
        t0 = t_rigid + t_extra * (0.3 + 0.9 * k / max(starts - 1, 1))
        pos = rng.dirichlet(np.ones(n_pos)) * (t0 + t_rigid) / 2
        neg = rng.dirichlet(np.ones(m - n_pos)) * (t0 - t_rigid) / 2
        if k % 2 == 0:                                # symmetric starts (the undamped shape)
            pos = (pos + pos[::-1]) / 2
            neg = (neg + neg[::-1]) / 2
        d0 = np.empty(m)
        d0[0::2], d0[1::2] = pos, neg
        ls = least_squares(pb.cons, d0, jac=pb.jac, bounds=(0.0, cap), method="trf",
                           xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=200)
        if ls.cost > 1e-8:
            continue
        sol = root(pb.cons, ls.x, jac=pb.jac, method="hybr", options={"xtol": 1e-15})
        consider(sol.x if np.all(np.isfinite(sol.x)) and np.all(sol.x >= 0) else ls.x, False)
    n_starts = starts
    if seed_profile is not None:
        d0 = bang_bang_from(seed_profile, a_max)
        if d0 is not None:
            n_starts += 1
            consider(_seeded(pb, d0), True)
    if best is None:
        why = (f"{found} solution(s) found, but all exceed v_max={v_lim:g} m/s by more than "
               f"{100 * v_overshoot:g} % (up to {over:.6g} m/s)" if found else
               f"none of {n_starts} starts converged to switching times meeting Eq. 10's "
               f"conditions to {TOL:g}")
        raise NoSolutionError("freqs", list(w), "modes for which the TOZV search finds a "
                              "bang-bang stage", f"no TOZV solution found at "
                              f"a_max={a_max:g} m/s^2, v_f={v_f:g} m/s: {why}")
    tau, ta = pb.times(best[1])
    return TozvStage(tau, ta, a_max, v_f, w, z, n_starts, found, best[2],
                     pb.v_peak(best[1]), best[3])


def _seeded(pb: _Problem, d0: FloatArray) -> FloatArray:
    """Minimize tau_a = sum d from a bang-bang seed (SLSQP), merge empty intervals, polish."""
    res = minimize(lambda d: d.sum(), d0, jac=lambda d: np.ones_like(d), method="SLSQP",
                   bounds=[(0.0, None)] * d0.size,
                   constraints=[{"type": "eq", "fun": pb.cons, "jac": pb.jac}],
                   options={"maxiter": 500, "ftol": 1e-15})
    d = _merge_zero(np.maximum(res.x, 0.0))
    if d.size == 2 * pb.w.size + 1:                   # square again: Newton to rounding level
        sol = root(pb.cons, d, jac=pb.jac, method="hybr", options={"xtol": 1e-15})
        if np.all(np.isfinite(sol.x)) and np.all(sol.x >= 0) and (
                np.max(np.abs(pb.cons(sol.x))) <= np.max(np.abs(pb.cons(d)))):
            d = sol.x
    return d


@dataclass(frozen=True)
class TozvMove(StageMove):
    """Stage, cruise, negated stage (as :class:`msic.core.move.Move`)."""

    stage: TozvStage
    distance: float


def tozv_move(freqs: ArrayLike, a_max: float, v_max: float, distance: float,
              zetas: ArrayLike | None = None, starts: int = 48, seed: int = 0,
              seed_profile: Profile | None = None) -> TozvMove:
    """TOZV to ``v_max`` over ``distance``; a distance too short to cruise is refused.

    Parameters
    ----------
    freqs : array_like
        Natural frequencies, rad/s.
    a_max, v_max : float
        Acceleration (m/s^2) and velocity (m/s) limits.
    distance : float
        Move distance, m.
    zetas : array_like, optional
        Damping ratios: one, or one per mode (default 0).
    starts, seed, seed_profile
        As for :func:`tozv_stage`.

    Returns
    -------
    TozvMove
    """
    d = check_positive("distance", distance, "m")
    stage = tozv_stage(freqs, a_max, v_max, zetas, starts=starts, seed=seed,
                       seed_profile=seed_profile)
    if d < v_max * stage.tau_a * (1 - 1e-12):
        raise InfeasibleError("distance", d, f"at least v_max*tau_a = {v_max * stage.tau_a:.6g} m "
                              "for the TOZV stage (no cruise otherwise)")
    return TozvMove(stage, d)

"""The optimal digital command: per-tick accelerations from linear programs on the drive's grid.

A drive plays a command back on its tick grid ``t_j = j T_s`` (``T_s = 1 / rate``)
holding one acceleration ``a_j`` per tick.  With those ``a_j`` as the unknowns,
everything the paper asks of an acceleration stage is *linear* in them:

- rest of mode ``i`` at the end ``t_n = n T_s`` (Eq. 3-4 set to zero, with
  damping): with ``E_j = exp(lambda_i (t_n - t_j))``, ``lambda = (-zeta + i
  sqrt(1 - zeta^2)) w``, the mode's complex residual is
  ``Z_i = sum_j a_j (E_j - E_{j+1})`` -- the S and D step terms of each
  tick's rectangular pulse (Eq. 7a-b per tick: columns are ticks) -- and the
  normalized residual (:mod:`msic.core.modal`) is ``|Z_i| / (sqrt(1 - zeta^2) w v_f)``;
- the end velocity, ``T_s sum_j a_j = v_f`` (Eq. 5);
- ``|a_j| <= a_max`` (bounds) and ``|v| <= v_max`` at every tick -- for a
  stage, ``v_f - v_max <= v <= v_max``, so that the deceleration (the stage
  negated, ``v_f - v``) keeps the limit too;

and optionally

- ZVD: ``dZ_i / dw = 0`` (Eq. 12 on the grid), still linear;
- a robustness band: the residual at sampled frequencies ``r w_i`` (one band
  for all modes or one per mode) at most a tolerance.  ``|Z| <= R`` is convex
  but not linear: it is imposed by cutting planes ``Re(Z exp(-i phi)) <= R``,
  starting from a few directions per frequency (an outer polygon, so every LP
  is a relaxation) and adding the tangent at ``phi = arg Z`` wherever a
  solution still exceeds ``R``, until none does;
- a jerk limit ``|a_{j+1} - a_j| <= j_max T_s``, from rest and back to rest;
- a whole-move variant: rest to rest over ``d`` (end velocity 0, end position
  ``d``, ``|v| <= v_max``) with the modes at rest at the end of the move only.

Feasibility is monotone in ``n`` (a feasible command delayed by one idle tick is
still feasible), so the smallest feasible ``n`` is found by bisection between
the rigid-body bound ``n >= v_f / (a_max T_s)`` (or TORB's ticks for the whole
move) and an upper bound from the MSIC (Eq. 6) at a length whose steps lie
on the grid, which is feasible by construction and needs no LP.  For a stage
the relaxation without the velocity limit (dense, fast; infeasible there is
infeasible) is bisected first, the full LP (velocities as sparse variables)
only where the relaxation's vertex breaks the limit.  The whole move's upper
bound is the whole move at half the rate, each tick played twice (solved the
same way, down to a few hundred ticks): it is the answer or a tick or two
above it, so one to three LPs at the full rate prove it.  Each LP is solved by
``scipy.optimize.linprog`` (HiGHS) -- a feasibility problem; the stage's
objective is its distance, for a tidy vertex -- and the vertex is then
polished (bounds clipped, the equalities re-solved for the free ticks by
least squares) and verified with the closed-form modal response before it
is accepted.  The result is sample-exact by construction and, for
its constraints, time-optimal on the grid: a lower bound for every command
played back at that rate.

Sources: the paper's Eq. 3-7 and 12 (Alshaya et al.); the bang-bang time-optimal
commands it compares with (Singer & Seering 1992; Singhose & Pao 1997), which
this command approaches from above as the rate grows.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import sparse
from scipy.optimize import linprog

from msic.baselines.torb import torb
from msic.core.design import design_modes, design_steps
from msic.core.fastest import fastest_tau_a
from msic.core.modal import RESIDUAL_LIMIT, check_modes, modal_state
from msic.core.profile import Profile
from msic.errors import DesignError, InfeasibleError, MsicError, check_positive

FloatArray = NDArray[np.float64]

MAX_TICKS = 2_000_000
BAND_MARGIN = 1e-3
"""The band's rows impose tol (1 - BAND_MARGIN) and a command passes with |Z| <= tol
(1 - BAND_MARGIN / 2) at the checked frequencies, so between them (BAND_STEP apart in
phase, an overshoot of ~BAND_STEP^2 / 8 relative) it stays below tol."""
MAX_CUT_ROUNDS = 60
BAND_STEP = 0.05
"""Largest phase step (rad) of a band's residual between checked frequencies."""
CUT_SIDES = 8
"""Cuts added at a frequency found over the limit: the tangent and CUT_SIDES - 1 rotations."""
CUT_KEEP = 0.9
"""A cut whose value is below this fraction of the tolerance is dropped before the next LP."""
PRESOLVE_OFF_MARGIN = 1.0
"""Seconds left before the deadline below which the IPM keeps HiGHS's presolve (see _solve)."""
COARSE_TICKS = 250
"""The whole move is bracketed by itself at half the rate while TORB takes at least this
many ticks there (below it, a bisection's LPs take milliseconds)."""


class SolverTimeLimitError(DesignError):
    """HiGHS did not finish the bisection's linear programs within the time limit."""


@dataclass(frozen=True)
class OptimalOptions:
    """What the LP imposes beyond rest of the modes, the end velocity and |a| <= a_max."""

    zvd: bool = False
    band: tuple[float, float] | tuple[tuple[float, float], ...] | None = None
    """Fractional frequency variation (lo, hi), e.g. (-0.2, 0.3), for every mode, or one
    (lo, hi) per mode; None: no band."""
    band_tol: float = 0.05
    band_samples: int = 41
    """Frequencies per mode across its band (both ends included) at which the tolerance is
    imposed and checked."""
    band_sides: int = 4
    """Directions at each band's two ends the LP starts with (an outer polygon); tangent
    cuts are added wherever a solution's residual exceeds the tolerance."""
    j_max: float | None = None
    v_max: float | None = None
    """Velocity limit during the stage (default: v_f)."""
    time_limit: float = 30.0
    """Seconds for the whole bisection."""

    def __post_init__(self) -> None:
        if self.band is not None:
            for lo, hi in self.bands(None):
                if not (np.isfinite(lo) and np.isfinite(hi) and -1 < lo <= 0 <= hi
                        and hi > lo):
                    raise DesignError("band", [lo, hi],
                                      "fractions lo, hi with -1 < lo <= 0 <= hi")
            check_positive("band_tol", self.band_tol)
            if not (isinstance(self.band_samples, int) and self.band_samples >= 2):
                raise DesignError("band_samples", self.band_samples, "an integer >= 2")
            if not (isinstance(self.band_sides, int) and self.band_sides >= 3):
                raise DesignError("band_sides", self.band_sides, "an integer >= 3")
        if self.j_max is not None:
            check_positive("j_max", self.j_max, "m/s^3")
        if self.v_max is not None:
            check_positive("v_max", self.v_max, "m/s")
        check_positive("time_limit", self.time_limit, "s")

    def bands(self, n_modes: int | None) -> list[tuple[float, float]]:
        """The band of each mode (``n_modes`` of them; None: as given)."""
        if self.band is None:
            return []
        b = self.band
        try:
            if np.ndim(b) == 1 and len(b) == 2:
                pairs = [(float(b[0]), float(b[1]))] * (n_modes or 1)
            else:
                pairs = [(float(lo), float(hi)) for lo, hi in b]
        except (TypeError, ValueError):
            raise DesignError("band", b, "(lo, hi) fractions, or one (lo, hi) per mode") from None
        if n_modes is not None and len(pairs) != n_modes:
            raise DesignError("band", b, f"one (lo, hi) for all modes or one per mode ({n_modes})")
        return pairs


@dataclass(frozen=True)
class DigitalCommand:
    """Per-tick accelerations ``a[j]`` on ``[j T_s, (j + 1) T_s)``."""

    a: FloatArray
    rate: float
    omegas: FloatArray
    zetas: FloatArray
    v_f: float
    lp_solves: int
    n_lo: int
    """Largest tick count proved infeasible (the bisection's lower end)."""
    options: OptimalOptions = field(default_factory=OptimalOptions)

    @property
    def n(self) -> int:
        return int(self.a.size)

    @property
    def T_s(self) -> float:
        return 1.0 / self.rate

    @property
    def duration(self) -> float:
        return self.n / self.rate

    @cached_property
    def profile(self) -> Profile:
        return tick_profile(self.a, self.rate)

    def residual(self, omegas: ArrayLike | None = None,
                 zetas: ArrayLike | None = None) -> FloatArray:
        """Normalized residual (amplitude w / v_f) of each mode at the end."""
        w = self.omegas if omegas is None else np.asarray(omegas, float)
        z = self.zetas if zetas is None else np.asarray(zetas, float)
        st = modal_state(self.profile, w, z)
        return st.amplitude * w / self.v_f


def tick_profile(a: ArrayLike, rate: float, t0: float = 0.0) -> Profile:
    """A Profile with one interval per tick (lengths exactly ``1 / rate``)."""
    a = np.asarray(a, float)
    ts = 1.0 / rate
    return Profile(t0 + ts * np.arange(a.size + 1), a, h=np.full(a.size, ts))


# ---------------------------------------------------------------- constraint rows

def _pulse_terms(lam: FloatArray, n: int, ts: float) -> FloatArray:
    """E_j - E_{j+1} for j = 0..n-1 per frequency: (F, n) complex; E_j = exp(lam (n - j) ts)."""
    s = ts * np.arange(n, -1, -1, dtype=float)
    E = np.exp(lam[:, None] * s[None, :])
    return E[:, :-1] - E[:, 1:]


def _pulse_terms_dw(lam: FloatArray, n: int, ts: float) -> FloatArray:
    """w d/dw of the same: w dE/dw = lam s E."""
    s = ts * np.arange(n, -1, -1, dtype=float)
    E = lam[:, None] * s[None, :] * np.exp(lam[:, None] * s[None, :])
    return E[:, :-1] - E[:, 1:]


@dataclass(frozen=True)
class _LP:
    """One feasibility LP in HiGHS's form, plus its dense equalities in the ticks alone."""

    c: FloatArray
    A_eq: FloatArray | sparse.csr_array
    b_eq: FloatArray
    A_ub: sparse.csr_array | None
    b_ub: FloatArray | None
    bounds: FloatArray
    n_a: int
    G: FloatArray
    """Equalities on x = a / a_max only (rest, end velocity, end position): for the polish."""
    g: FloatArray


def _lam(w: FloatArray, z: FloatArray) -> FloatArray:
    return (-z + 1j * np.sqrt(1 - z**2)) * w


def _rest_rows(w: FloatArray, z: FloatArray, n: int, ts: float, a_max: float,
               v_ref: float, zvd: bool) -> FloatArray:
    """Re/Im rows whose values (at x = a / a_max) are the normalized residual's components."""
    lam = _lam(w, z)
    norm = (a_max / (np.sqrt(1 - z**2) * w * v_ref))[:, None]
    P = _pulse_terms(lam, n, ts) * norm
    blocks = [P.real, P.imag]
    if zvd:
        dP = _pulse_terms_dw(lam, n, ts) * norm
        blocks += [dP.real, dP.imag]
    return np.vstack(blocks)


def _band_grid(w: FloatArray, z: FloatArray, opts: OptimalOptions, duration: float = 0.0
               ) -> tuple[FloatArray, FloatArray]:
    """The sampled frequencies of every mode's band and their damping.

    At least ``band_samples`` per band, and dense enough for a command of this
    ``duration``: its residual turns by w' duration radians per unit of w', so
    the frequency step is kept below ``BAND_STEP / duration``.
    """
    wb, zb = [], []
    for wi, zi, (lo, hi) in zip(w, z, opts.bands(w.size), strict=True):
        k = max(opts.band_samples, int(np.ceil((hi - lo) * wi * duration / BAND_STEP)) + 1)
        wb.append(wi * (1.0 + np.linspace(lo, hi, k)))
        zb.append(np.full(k, zi))
    return np.concatenate(wb), np.concatenate(zb)


def _band_terms(wb: FloatArray, zb: FloatArray, n: int, ts: float, a_max: float,
                v_ref: float) -> FloatArray:
    """Complex rows: their value at x = a / a_max is the normalized residual vector at wb."""
    return _pulse_terms(_lam(wb, zb), n, ts) * (a_max / (np.sqrt(1 - zb**2) * wb
                                                         * v_ref))[:, None]


def _band_rows(cuts: FloatArray, n: int, ts: float, a_max: float, v_ref: float,
               tol: float) -> tuple[FloatArray, FloatArray]:
    """Cutting planes Re(Z(w') exp(-i phi)) <= tol, one per row (w', zeta', phi) of ``cuts``."""
    P = _band_terms(cuts[:, 0], cuts[:, 1], n, ts, a_max, v_ref)
    rows = np.cos(cuts[:, 2])[:, None] * P.real + np.sin(cuts[:, 2])[:, None] * P.imag
    return rows, np.full(rows.shape[0], tol)


def initial_cuts(w: FloatArray, z: FloatArray, opts: OptimalOptions) -> FloatArray:
    """``band_sides`` directions at both ends of every band: an outer polygon of the circle
    there (the rest of the band gets its cuts when a solution needs them)."""
    ends = np.array([(1.0 + lo, 1.0 + hi) for lo, hi in opts.bands(w.size)])
    wb, zb = (w[:, None] * ends).ravel(), np.repeat(z, 2)
    phi = 2 * np.pi * np.arange(opts.band_sides) / opts.band_sides
    return np.column_stack((np.repeat(wb, phi.size), np.repeat(zb, phi.size),
                            np.tile(phi, wb.size)))


def _jerk_rows(n: int, j_max: float, ts: float, a_max: float, offset: int = 0,
               width: int | None = None) -> tuple[sparse.csr_array, FloatArray]:
    """|x_{j+1} - x_j| <= j_max T_s / a_max, with x_{-1} = x_n = 0: 2 (n + 1) sparse rows."""
    width = n if width is None else width
    D = sparse.diags_array([np.ones(n), -np.ones(n)], offsets=[0, -1], shape=(n + 1, n))
    D = sparse.hstack([sparse.csr_array((n + 1, offset)), D,
                       sparse.csr_array((n + 1, width - offset - n))]).tocsr()
    lim = np.full(n + 1, j_max * ts / a_max)
    return sparse.vstack([D, -D]).tocsr(), np.concatenate((lim, lim))


def _build_lp(w: FloatArray, z: FloatArray, n: int, ts: float, a_max: float, v_ref: float,
              v_lim: float, opts: OptimalOptions, distance: float | None = None,
              velocity: bool = True, cuts: FloatArray | None = None) -> _LP:
    """The LP at ``n`` ticks; variables x = a / a_max and, with ``velocity``, y = v / v_lim.

    Dense rows on x: the rest conditions (scaled from normalized-residual units by
    v_ref / (a_max T_s), so their entries are O(1) for HiGHS), the end velocity
    ``sum x = v_end / (a_max T_s)`` and, for the whole move, the end position
    ``a_max T_s^2 sum_j x_j (n - j - 1/2) = d``.  With ``velocity`` the tick-edge
    velocities are variables too, tied by the sparse kinematics
    ``y_{j+1} - y_j = (a_max T_s / v_lim) x_j`` with ``y_0 = 0`` and bounds
    ``|y| <= 1``: the velocity limit without dense cumulative-sum rows.  Without
    it the LP is a relaxation (cheap, and its infeasibility is a proof).
    The stage's objective is its distance ``s_a`` (a tidy, canonical vertex
    that also keeps the velocity low); the whole move's is zero.
    """
    rest = _rest_rows(w, z, n, ts, a_max, v_ref, opts.zvd)
    scale = v_ref / (a_max * ts)
    G = [rest * scale, np.ones((1, n))]
    v_end = 0.0 if distance is not None else v_ref
    g = [np.zeros(rest.shape[0]), [v_end / (a_max * ts)]]
    lever = n - np.arange(n) - 0.5
    if distance is not None:
        G.append((a_max * ts**2 / distance * lever)[None, :])
        g.append([1.0])
    Gm, gv = np.vstack(G), np.concatenate(g)
    ubs: list = []
    bs: list = []
    if opts.band is not None:
        br, b = _band_rows(initial_cuts(w, z, opts) if cuts is None else cuts, n, ts, a_max,
                           v_ref, opts.band_tol * (1 - BAND_MARGIN))
        ubs.append(sparse.csr_array(br * scale))
        bs.append(b * scale)
    if opts.j_max is not None:
        J, b = _jerk_rows(n, opts.j_max, ts, a_max)
        ubs.append(J)
        bs.append(b)
    c = lever / n if distance is None else np.zeros(n)
    bounds = np.tile([-1.0, 1.0], (n, 1))
    if velocity:
        k = a_max * ts / v_lim
        kin = sparse.hstack([sparse.diags_array([-k * np.ones(n)], offsets=[0], shape=(n, n)),
                             sparse.diags_array([-np.ones(n), np.ones(n)], offsets=[0, 1],
                                                shape=(n, n + 1))]).tocsr()
        A_eq = sparse.vstack([sparse.hstack([sparse.csr_array(Gm),
                                             sparse.csr_array((Gm.shape[0], n + 1))]),
                              kin]).tocsr()
        b_eq = np.concatenate((gv, np.zeros(n)))
        ubs = [sparse.hstack([u, sparse.csr_array((u.shape[0], n + 1))]).tocsr() for u in ubs]
        yb = np.tile([-1.0, 1.0], (n + 1, 1))
        if distance is None:          # the negated stage, v_f - v, must keep |v| <= v_lim too
            yb[:, 0] = max(-1.0, (v_ref - v_lim) / v_lim)
        yb[0] = 0.0
        bounds = np.vstack((bounds, yb))
        c = np.concatenate((c, np.zeros(n + 1)))
    else:
        A_eq, b_eq = Gm, gv
    A_ub = sparse.vstack(ubs).tocsr() if ubs else None
    b_ub = np.concatenate(bs) if bs else None
    return _LP(c, A_eq, b_eq, A_ub, b_ub, bounds, n, Gm, gv)


def _solve(lp: _LP, deadline: float, limit: float | None = None) -> FloatArray | None:
    """HiGHS solve: x, or None if infeasible; the time limit raises SolverTimeLimitError.

    ``limit`` is the configured budget (for the message only).
    """
    remaining = deadline - time.perf_counter()
    shown = remaining if limit is None else limit
    if remaining <= 0:
        raise SolverTimeLimitError("time_limit", shown, "enough time for the LP bisection",
                                   f"the time limit ran out before the LP at {lp.n_a} ticks "
                                   "could start; raise --time-limit or lower --rate")
    # With velocities the IPM goes without presolve: it removes nothing here, and its
    # dependent-equations search alone took 0.2 s of a 0.6-0.9 s LP at 4300 ticks.  Not
    # near the deadline: without presolve, a limit spent before the IPM starts (~1 ms of
    # setup) is taken as none (HiGHS 1.12), while presolve checks it first.
    quick = remaining > PRESOLVE_OFF_MARGIN
    methods = ([("highs-ipm", not quick), ("highs-ds", True)] if lp.bounds.shape[0] > lp.n_a
               else [("highs", True), ("highs-ipm", True)])
    for method, presolve in methods:         # a numerical failure of one method: try the other
        res = linprog(lp.c, A_ub=lp.A_ub, b_ub=lp.b_ub, A_eq=lp.A_eq, b_eq=lp.b_eq,
                      bounds=lp.bounds, method=method,
                      options={"time_limit": max(deadline - time.perf_counter(), 1e-6),
                               "primal_feasibility_tolerance": 1e-9, "presolve": presolve})
        if res.status == 0:
            return np.asarray(res.x, float)
        if res.status == 2:
            return None
        if res.status == 1:
            raise SolverTimeLimitError("time_limit", shown, "enough time for HiGHS to "
                                       "finish the LP", f"HiGHS stopped at {lp.n_a} ticks: "
                                       f"{res.message}; raise --time-limit or lower --rate")
    raise InfeasibleError("ticks", lp.n_a, "an LP HiGHS can solve",
                          f"HiGHS failed on it ({res.message}); try another --rate")


def _polish(lp: _LP, x: FloatArray) -> FloatArray:
    """Clip the ticks to |x| <= 1 and re-solve the dense equalities for the free ones.

    HiGHS meets its rows to ~1e-9 of their O(1) scale; the least-squares
    correction (tiny, on the ticks not at a bound) takes them to rounding level.
    """
    x = np.clip(x[: lp.n_a], -1.0, 1.0)
    for _ in range(6):
        r = lp.g - lp.G @ x
        free = np.abs(x) < 1.0 - 1e-9
        if not free.any() or np.max(np.abs(r)) < 1e-13:
            break
        x[free] += np.linalg.lstsq(lp.G[:, free], r, rcond=None)[0]
        x = np.clip(x, -1.0, 1.0)
    return x


# ---------------------------------------------------------------- the stage

def _msic_upper_bound(w: FloatArray, z: FloatArray, a_max: float, v_f: float, ts: float,
                      opts: OptimalOptions, v_lim: float) -> tuple[int, FloatArray] | None:
    """An MSIC whose step length is a whole number of ticks and which meets every constraint.

    Returns its tick count and per-tick accelerations (each step repeated), a
    feasible point of the LP at that count found without solving one.  Lengths
    from the fastest MSIC up to twice it are tried (a band needs a longer one);
    with a jerk limit there is none (an MSIC jumps).
    """
    if opts.j_max is not None:
        return None
    dm = design_modes(w, z, "all" if opts.zvd else None)
    try:
        fast = fastest_tau_a(dm, a_max, v_f)
    except MsicError:
        return None
    m = dm.m
    k0 = int(np.ceil(fast.tau_a / (m * ts) - 1e-12))
    ks = np.unique(np.concatenate((np.arange(k0, k0 + 8),
                                   np.ceil(k0 * np.geomspace(1.0, 2.0, 41)).astype(int))))
    for kk in ks:
        try:
            cmd = design_steps(dm, kk * m * ts, v_f)
        except MsicError:
            continue
        v = cmd.profile.v_edges
        if cmd.a_peak > a_max or np.max(v) > v_lim or np.min(v) < min(v_f - v_lim, 0.0):
            continue
        a = np.repeat(cmd.amplitudes, kk)
        if opts.band is not None and band_excess(w, z, opts, a, ts, a_max, v_f)[0].size:
            continue
        return int(a.size), a
    return None


def band_excess(w: FloatArray, z: FloatArray, opts: OptimalOptions, a: FloatArray, ts: float,
                a_max: float, v_ref: float) -> tuple[FloatArray, FloatArray]:
    """Where per-tick accelerations ``a`` exceed the band's tolerance: cut rows (w', zeta', phi)
    at the sampled frequencies that do (phi = arg Z, the tangent there), and |Z| there."""
    wb, zb = _band_grid(w, z, opts, a.size * ts)
    Z = _band_terms(wb, zb, a.size, ts, a_max, v_ref) @ (a / a_max)
    bad = np.abs(Z) > opts.band_tol * (1 - 0.5 * BAND_MARGIN)
    # at each frequency over the limit: the tangent at arg Z, and a coarse polygon around it
    # so that the next vertex cannot simply turn past the single cut
    phi = np.angle(Z[bad])[:, None] + 2 * np.pi * np.arange(CUT_SIDES)[None, :] / CUT_SIDES
    return (np.column_stack((np.repeat(wb[bad], CUT_SIDES), np.repeat(zb[bad], CUT_SIDES),
                             phi.ravel())), np.abs(Z[bad]))


def _accept(lp: _LP, x: FloatArray, w: FloatArray, z: FloatArray, a_max: float,
            v_ref: float, v_lim: float, rate: float, v_end: float,
            distance: float | None) -> FloatArray | None:
    """Independent check of a polished vertex with the closed-form modal response.

    Returns the per-tick accelerations if every limit and condition holds, else None.
    """
    a = a_max * x[: lp.n_a]
    if np.max(np.abs(a)) > a_max * (1 + 1e-12):
        return None
    if lp.A_ub is not None and np.any(lp.A_ub[:, : lp.n_a] @ x
                                      > lp.b_ub + 1e-9 * np.maximum(1, lp.b_ub)):
        return None
    prof = tick_profile(a, rate)
    st = modal_state(prof, w, z)
    v = prof.v_edges
    # a stage (distance None) is also played negated as the deceleration: v_f - v in range
    v_low = -v_lim if distance is not None else max(-v_lim, v_end - v_lim)
    ok = (np.max(st.amplitude * w / v_ref) <= RESIDUAL_LIMIT
          and abs(prof.v_end - v_end) <= 1e-9 * v_ref
          and np.max(v) <= v_lim * (1 + 1e-9) and np.min(v) >= v_low - 1e-9 * v_lim
          and (distance is None or abs(prof.x_end - distance) <= 1e-9 * distance))
    return a if ok else None


@dataclass
class _Search:
    """The bisection over the tick count, with the time limit and an LP count."""

    w: FloatArray
    z: FloatArray
    a_max: float
    v_ref: float
    v_lim: float
    rate: float
    opts: OptimalOptions
    distance: float | None = None
    solves: int = 0
    deadline: float = 0.0

    def __post_init__(self) -> None:
        self.deadline = time.perf_counter() + self.opts.time_limit
        self._cache: dict[tuple[int, bool], tuple[bool, FloatArray | None]] = {}
        self.n_lo = 0
        self.cuts = (initial_cuts(self.w, self.z, self.opts) if self.opts.band is not None
                     else np.zeros((0, 3)))
        self._n_initial = self.cuts.shape[0]

    def _try(self, n: int, velocity: bool) -> tuple[bool, FloatArray | None]:
        """(LP feasible, verified accelerations or None) at ``n`` ticks.

        Without ``velocity`` this is the relaxation (no velocity limit): where
        the limit is not active it already gives the answer, and where it is
        infeasible the full problem is too.  (Adding the violated cumulative-sum
        rows lazily instead was tried: where the limit is active it is active on
        a long arc, and the rounds do not converge fast.)
        """
        key = (n, velocity)
        if key in self._cache:
            return self._cache[key]
        ts = 1.0 / self.rate
        result: tuple[bool, FloatArray | None] = (True, None)
        for _ in range(MAX_CUT_ROUNDS):
            lp = _build_lp(self.w, self.z, n, ts, self.a_max, self.v_ref, self.v_lim,
                           self.opts, self.distance, velocity, self.cuts)
            self.solves += 1
            x = _solve(lp, self.deadline, self.opts.time_limit)
            if x is None:
                result = (False, None)
                break
            xp = _polish(lp, x)
            if self.opts.band is not None:
                new, _ = band_excess(self.w, self.z, self.opts, self.a_max * xp, ts,
                                     self.a_max, self.v_ref)
                if new.size:
                    # tangent cuts, kept for later tick counts while they matter: a cut
                    # far from binding (value < CUT_KEEP tol) is dropped, the initial ones stay
                    rows, _ = _band_rows(self.cuts, n, ts, self.a_max, self.v_ref, 0.0)
                    keep = rows @ xp >= CUT_KEEP * self.opts.band_tol
                    keep[: self._n_initial] = True
                    self.cuts = np.vstack((self.cuts[keep], new))
                    continue
            result = (True, _accept(lp, xp, self.w, self.z, self.a_max, self.v_ref,
                                    self.v_lim, self.rate,
                                    0.0 if self.distance is not None else self.v_ref,
                                    self.distance))
            break
        else:
            raise InfeasibleError("band", list(self.opts.bands(self.w.size)),
                                  "a band the cutting planes settle on",
                                  f"{MAX_CUT_ROUNDS} rounds at {n} ticks did not")
        self._cache[key] = result
        return result

    def feasible(self, n: int) -> FloatArray | None:
        """Per-tick accelerations of a verified command of ``n`` ticks, or None."""
        if self.distance is None:
            ok, a = self._try(n, velocity=False)
            if not ok or a is not None:
                return a
        return self._try(n, velocity=True)[1]

    def check(self, a: FloatArray) -> FloatArray | None:
        """``a`` if a command found without an LP at this rate meets every constraint, else
        None: the same closed-form verification as an LP's polished vertex."""
        ts = 1.0 / self.rate
        if self.opts.band is not None and band_excess(self.w, self.z, self.opts, a, ts,
                                                      self.a_max, self.v_ref)[0].size:
            return None
        lp = _build_lp(self.w, self.z, a.size, ts, self.a_max, self.v_ref, self.v_lim,
                       self.opts, self.distance, velocity=False)
        return _accept(lp, a / self.a_max, self.w, self.z, self.a_max, self.v_ref, self.v_lim,
                       self.rate, 0.0 if self.distance is not None else self.v_ref,
                       self.distance)

    def known(self, n: int, a: FloatArray) -> None:
        """Record a command of ``n`` ticks known to be feasible (e.g. a grid MSIC)."""
        self._cache[(n, False)] = (True, a)
        self._cache[(n, True)] = (True, a)

    def _bisect(self, n_lo: int, n_hi: int | None, test, growth: float | None = None) -> int:
        """Smallest n in (n_lo, n_hi] with test(n) (``n_hi``, if given, is known to pass).

        With ``growth`` (or no ``n_hi``) the bracket is first found by galloping up
        from ``n_lo`` in steps of ``growth * n_lo`` (default 0.5), doubling.
        """
        if n_hi is None or growth is not None:
            step = max(int((growth or 0.5) * n_lo), 1)
            top = n_hi
            n_hi = n_lo + step
            while top is None or n_hi < top:
                if test(n_hi):
                    break
                n_lo = n_hi
                step *= 2
                n_hi = n_lo + step
                if n_hi > MAX_TICKS:
                    raise InfeasibleError("a_max", self.a_max, "limits some command of at "
                                          f"most {MAX_TICKS} ticks can meet at "
                                          f"rate={self.rate:g} Hz")
            else:
                n_hi = top
        while n_hi - n_lo > 1:
            mid = (n_lo + n_hi) // 2
            if test(mid):
                n_hi = mid
            else:
                n_lo = mid
        self.n_lo = n_lo
        return n_hi

    def _descend(self, n_lo: int, n_hi: int, test) -> int:
        """Smallest n in (n_lo, n_hi] with test(n), galloping down from ``n_hi`` (known to
        pass) to n_hi - 1, - 2, - 4, ..., then bisecting: one LP if the answer is ``n_hi``,
        two if it is one below (the usual cases from a half-rate move), ~2 log2(gap) else."""
        top, drop = n_hi, 1
        while top - drop > n_lo:
            if not test(top - drop):
                n_lo = top - drop
                break
            n_hi = top - drop
            drop *= 2
        return self._bisect(n_lo, n_hi, test)

    def smallest(self, n_lo: int, n_hi: int | None,
                 descend: bool = False) -> tuple[int, FloatArray]:
        """The fewest feasible ticks above ``n_lo`` (known infeasible); ``n_hi`` feasible.

        For the stage the relaxation without the velocity limit is bisected first
        (dense, fast, and infeasible there means infeasible); only if its
        vertex breaks the velocity limit does the full LP take over, galloping up
        from the relaxation's answer (steps of 0.5 %, doubling) and bisecting.
        With ``descend`` (a move; ``n_hi`` a few ticks above the answer) the
        search gallops down from ``n_hi`` instead (:meth:`_descend`).
        """
        if self.distance is None:
            n_r = self._bisect(n_lo, n_hi, lambda n: self._try(n, False)[0])
            a = self._try(n_r, False)[1]
            if a is not None:
                return n_r, a
            n = self._bisect(n_r - 1, n_hi, lambda k: self.feasible(k) is not None, 0.005)
        elif descend:
            n = self._descend(n_lo, n_hi, lambda k: self.feasible(k) is not None)
        else:
            n = self._bisect(n_lo, n_hi, lambda k: self.feasible(k) is not None)
        a = self.feasible(n)
        assert a is not None
        return n, a


def optimal_stage(omegas: ArrayLike, a_max: float, v_f: float, rate: float = 1000.0,
                  zetas: ArrayLike | None = None,
                  options: OptimalOptions | None = None) -> DigitalCommand:
    """The fewest ticks that take the jib from rest to ``v_f`` leaving every mode at rest."""
    w, z = check_modes(omegas, zetas)
    a_max = check_positive("a_max", a_max, "m/s^2")
    v_f = check_positive("v_f", v_f, "m/s")
    rate = check_positive("rate", rate, "Hz")
    opts = options or OptimalOptions()
    v_lim = v_f if opts.v_max is None else opts.v_max
    if v_f > v_lim * (1 + 1e-12):
        raise DesignError("v_f", v_f, f"at most v_max={v_lim:g} m/s")
    ts = 1.0 / rate
    search = _Search(w, z, a_max, v_f, v_lim, rate, opts)
    n_lo = int(np.ceil(v_f / (a_max * ts) - 1e-9)) - 1     # fewer ticks cannot reach v_f
    if n_lo > MAX_TICKS:                                     # before any LP is built
        raise DesignError("a_max", a_max, f"an acceleration that reaches v_f={v_f:g} m/s "
                          f"within {MAX_TICKS} ticks at {rate:g} Hz "
                          f"(>= {v_f * rate / MAX_TICKS:.3g} m/s^2)")
    if opts.band is not None or opts.j_max is not None:
        # fewer constraints, fewer ticks: the plain (ZV or ZVD) relaxation is a lower bound
        plain = _Search(w, z, a_max, v_f, v_lim, rate,
                        replace(opts, band=None, j_max=None,
                                time_limit=max(search.deadline - time.perf_counter(), 1e-3)))
        ub = _msic_upper_bound(w, z, a_max, v_f, ts, plain.opts, v_lim)
        n_lo = plain._bisect(n_lo, None if ub is None else ub[0],
                             lambda n: plain._try(n, False)[0]) - 1
        search.solves += plain.solves
    n_hi = None
    ub = _msic_upper_bound(w, z, a_max, v_f, ts, opts, v_lim)
    if ub is not None:
        n_hi = ub[0]
        search.known(n_hi, ub[1])
    n, a = search.smallest(n_lo, n_hi)
    return DigitalCommand(a, rate, w, z, v_f, search.solves, search.n_lo, opts)


# ---------------------------------------------------------------- the move

@dataclass(frozen=True)
class DigitalMove:
    """A rest-to-rest move on the tick grid: accelerations per tick for the whole move."""

    a: FloatArray
    rate: float
    distance: float
    v_cruise: float
    tau_a: float
    """Acceleration-stage length (the stage variant), or T - d / v_max (whole move)."""
    stage: DigitalCommand | None
    lp_solves: int
    whole: bool

    @property
    def n(self) -> int:
        return int(self.a.size)

    @property
    def T(self) -> float:
        return self.n / self.rate

    @cached_property
    def profile(self) -> Profile:
        return tick_profile(self.a, self.rate)


def optimal_move(omegas: ArrayLike, a_max: float, v_max: float, distance: float,
                 rate: float = 1000.0, zetas: ArrayLike | None = None,
                 options: OptimalOptions | None = None, whole: bool = False) -> DigitalMove:
    """Stage, whole ticks of cruise, negated stage; or (``whole``) one LP over the whole move.

    The stage variant rounds the cruise up to whole ticks and scales the stage to
    the slightly lower cruise velocity that then covers ``distance`` exactly, so
    every switch lies on the grid.
    """
    w, z = check_modes(omegas, zetas)
    d = check_positive("distance", distance, "m")
    v_max = check_positive("v_max", v_max, "m/s")
    rate = check_positive("rate", rate, "Hz")
    opts = options or OptimalOptions()
    if whole:
        return _whole_move(w, z, a_max, v_max, d, rate, opts)
    stage = optimal_stage(w, a_max, v_max, rate, z, opts)
    n = stage.n
    ts = 1.0 / rate
    n_c = int(np.ceil((d / v_max - n * ts) * rate - 1e-9))
    if n_c < 0:
        raise InfeasibleError("distance", d, f"at least v_max*tau_a = {v_max * n * ts:.6g} m "
                              "for the optimal stage (or use the whole-move variant)")
    v = d / ((n + n_c) * ts)
    up = stage.a * (v / v_max)
    a = np.concatenate((up, np.zeros(n_c), -up))
    return DigitalMove(a, rate, d, v, n * ts, stage, stage.lp_solves, False)


def _whole_move(w: FloatArray, z: FloatArray, a_max: float, v_max: float, d: float,
                rate: float, opts: OptimalOptions) -> DigitalMove:
    """The whole-move LP bisection, bracketed by the same move at half the rate.

    A command on the grid of ``2 T_s``, each tick played twice, is the same
    piecewise-constant acceleration on the grid of ``T_s``: the half-rate move
    is a feasible move here (re-verified at this rate), and in practice the
    answer or one or two ticks above it (the grid costs little of a 4 s move).
    Galloping down from it takes one or two LPs at this rate instead of the ~10
    of a bisection from TORB's ticks to the stage variant's (~20 % apart), and
    the half-rate LPs are about half the size.  A jerk limit per tick halves
    with the tick, so it is not nested: the stage variant bounds it instead.
    (Measured and not kept: the velocities as the only variables, |a| <= a_max
    as two-term rows, was no faster for the IPM and 3x slower without presolve;
    the IPM without crossover saved 20-30 % of a feasible LP but returns an
    interior point, a command that switches at every tick, not a vertex.)
    """
    a_max = check_positive("a_max", a_max, "m/s^2")
    search = _Search(w, z, a_max, v_max, v_max, rate, opts, d)
    base = torb(a_max, v_max, d)
    n_lo = int(np.ceil(base.T * rate - 1e-9)) - 1           # TORB is the rigid-body optimum
    sub_opts = replace(opts, v_max=v_max,
                       time_limit=max(search.deadline - time.perf_counter(), 1e-3))
    n_hi = None
    extra = 0
    if opts.j_max is None and n_lo >= 2 * COARSE_TICKS:
        try:
            half = _whole_move(w, z, a_max, v_max, d, rate / 2, sub_opts)
            extra = half.lp_solves
            a = search.check(np.repeat(half.a, 2))
            if a is not None:
                n_hi = a.size
                search.known(n_hi, a)
        except InfeasibleError:
            pass
    descend = n_hi is not None
    if n_hi is None:
        # the stage variant is a feasible whole move: an upper bound from one cheap bisection
        try:
            up = optimal_move(w, a_max, v_max, d, rate, z, sub_opts)
            n_hi, extra = up.n, extra + up.lp_solves
            search.known(n_hi, up.a)
        except InfeasibleError:
            pass
    n, a = search.smallest(n_lo, n_hi, descend)
    T = n / rate
    return DigitalMove(a, rate, d, v_max, T - d / v_max, None, search.solves + extra, True)

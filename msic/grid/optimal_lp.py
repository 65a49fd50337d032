"""One linear program of the optimal digital command: built, solved by HiGHS, polished, verified.

The unknowns are the per-tick accelerations as ``x = a / a_max`` (bounds
``|x| <= 1``) and, optionally, the tick-edge velocities as ``y = v / v_lim``.
The equalities are the rest rows of :mod:`msic.grid.optimal_rows` (the paper's
Eq. 3-4 at the end, Eq. 12 for ZVD), the end velocity ``T_s sum a_j = v_end``
(Eq. 5; ``v_f`` for a stage, 0 for a whole move) and, for a whole move over
``d``, the end position; the inequalities are the band's cutting planes and the
jerk rows.  ``scipy.optimize.linprog`` (HiGHS) finds a vertex, which is then
polished (bounds clipped, the equalities re-solved for the free ticks by least
squares) and verified with the closed-form modal response
(:func:`msic.core.modal.modal_state`) before it is accepted.  The bounded search keeps its
LP in HiGHS between tick counts instead (:class:`msic.grid.lp_warm.ShiftedModel`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import sparse
from scipy.optimize import linprog

from msic.core.modal import RESIDUAL_LIMIT, modal_state
from msic.errors import DesignError
from msic.grid.optimal_options import OptimalOptions, SpillBound
from msic.grid.optimal_rows import (
    BAND_MARGIN,
    band_rows,
    initial_cuts,
    jerk_rows,
    rest_rows,
    tick_profile,
)
from msic.types import FloatArray

__all__ = ["ATTEMPT_SHARE", "LOOSE_TOL", "LP_TOL", "PRESOLVE_OFF_MARGIN", "LinearProgram",
           "SolverFailedError", "SolverTimeLimitError", "accept_vertex", "build_lp", "lp_attempts",
           "polish", "solve_lp", "time_left"]


PRESOLVE_OFF_MARGIN = 1.0
"""Seconds left before the deadline below which the IPM keeps HiGHS's presolve (see solve_lp)."""


class SolverTimeLimitError(DesignError):
    """HiGHS did not finish the bisection's linear programs within the time limit."""


class SolverFailedError(DesignError):
    """HiGHS failed numerically with every method: neither a solution nor a proof it has none."""


LP_TOL = 1e-9
"""HiGHS's primal feasibility tolerance (the rows are O(1))."""
LOOSE_TOL = 1e-7
"""The last attempt's: the polish and the closed-form check decide afterwards."""
ATTEMPT_SHARE = 0.5
"""The share of the time left one retry may take while others remain to be tried (the first
attempt has it all)."""


@dataclass(frozen=True)
class LinearProgram:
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
    outputs: slice | None = None
    """Columns of the bounded outputs (eta, theta per tick: :mod:`msic.grid.optimal_spill`)."""


def build_lp(w: FloatArray, z: FloatArray, n: int, ts: float, a_max: float, v_ref: float,
             v_lim: float, opts: OptimalOptions, distance: float | None = None,
             velocity: bool = True, cuts: FloatArray | None = None) -> LinearProgram:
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

    Parameters
    ----------
    w, z : FloatArray
        Natural frequencies (rad/s) and damping ratios of the modes.
    n : int
        Ticks.
    ts, a_max : float
        Tick length T_s (s), acceleration limit (m/s^2).
    v_ref, v_lim : float
        End velocity of a stage / normalizing velocity, and the velocity limit (m/s).
    opts : OptimalOptions
        ZVD, band and jerk rows to add.
    distance : float or None
        Whole move over this distance (m); None: a stage.
    velocity : bool
        Add the velocities and their limit (else the relaxation).
    cuts : FloatArray or None
        The band's cut rows (w', zeta', phi); None: :func:`initial_cuts`.

    Returns
    -------
    LinearProgram
        The LP in ``linprog``'s form.
    """
    rest = rest_rows(w, z, n, ts, a_max, v_ref, opts.zvd)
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
        br, b = band_rows(initial_cuts(w, z, opts) if cuts is None else cuts, n, ts, a_max,
                          v_ref, opts.band_tol * (1 - BAND_MARGIN))
        ubs.append(sparse.csr_array(br * scale))
        bs.append(b * scale)
    if opts.j_max is not None:
        J, b = jerk_rows(n, opts.j_max, ts, a_max)
        ubs.append(J)
        bs.append(b)
    c = lever / n if distance is None else np.zeros(n)
    bounds = np.tile([-1.0, 1.0], (n, 1))
    if velocity:
        k = a_max * ts / v_lim
        kin = sparse.hstack([sparse.diags_array([-k * np.ones(n)], offsets=[0], shape=(n, n)),
                             sparse.diags_array([-np.ones(n), np.ones(n)], offsets=[0, 1],
                                                shape=(n, n + 1))]).tocsr()
        keep = np.arange(Gm.shape[0])
        if opts.spill is not None:
            # the output rows' states end at the modes' residuals and y_n is the end
            # velocity: rest and v_end become bounds (optimal_spill), no dense rows for
            # HiGHS; the ZVD rows and the end position stay
            keep = keep[rest.shape[0] // (2 if opts.zvd else 1):]
            keep = keep[keep != rest.shape[0]]
        A_eq = sparse.vstack([sparse.hstack([sparse.csr_array(Gm[keep]),
                                             sparse.csr_array((keep.size, n + 1))]),
                              kin]).tocsr()
        b_eq = np.concatenate((gv[keep], np.zeros(n)))
        ubs = [sparse.hstack([u, sparse.csr_array((u.shape[0], n + 1))]).tocsr() for u in ubs]
        yb = np.tile([-1.0, 1.0], (n + 1, 1))
        if distance is None:          # the negated stage, v_f - v, must keep |v| <= v_lim too
            yb[:, 0] = max(-1.0, (v_ref - v_lim) / v_lim)
        yb[0] = 0.0
        if opts.spill is not None:
            yb[n] = v_end / v_lim
        bounds = np.vstack((bounds, yb))
        c = np.concatenate((c, np.zeros(n + 1)))
    else:
        A_eq, b_eq = Gm, gv
    outputs = None
    if opts.spill is not None:
        from msic.grid.optimal_spill import spill_rows

        width = bounds.shape[0]
        S, sb, outputs = spill_rows(w, z, opts.spill, n, ts, a_max, width, rest=velocity)
        extra = S.shape[1] - width
        A_eq = sparse.vstack([sparse.hstack([sparse.csr_array(A_eq),
                                             sparse.csr_array((A_eq.shape[0], extra))]),
                              S]).tocsr()
        b_eq = np.concatenate((b_eq, np.zeros(S.shape[0])))
        ubs = [sparse.hstack([u, sparse.csr_array((u.shape[0], extra))]).tocsr() for u in ubs]
        bounds = np.vstack((bounds, sb))
        c = np.concatenate((c, np.zeros(extra)))
    A_ub = sparse.vstack(ubs).tocsr() if ubs else None
    b_ub = np.concatenate(bs) if bs else None
    return LinearProgram(c, A_eq, b_eq, A_ub, b_ub, bounds, n, Gm, gv, outputs)


def solve_lp(lp: LinearProgram, deadline: float, limit: float | None = None,
             retry: bool = True) -> FloatArray | None:
    """HiGHS's solution of ``lp``, or None if it is infeasible.

    Parameters
    ----------
    lp : LinearProgram
        The LP.
    deadline : float
        ``time.perf_counter()`` by which it must be solved.
    limit : float or None
        The configured budget, s (for the message only; default: the time left).
    retry : bool
        Try the other methods after a numerical failure (:func:`lp_attempts`); False: the
        first method only, for a caller with a better-posed LP to fall back on.

    Returns
    -------
    FloatArray or None
        The variables at HiGHS's vertex; None if the LP is infeasible.

    Raises
    ------
    SolverTimeLimitError
        The deadline passed before or during the solve.
    SolverFailedError
        HiGHS failed numerically with every method (:func:`lp_attempts`).
    """
    remaining, shown = time_left(deadline, limit, lp.n_a)
    # With velocities the IPM goes without presolve: it removes nothing here and its
    # dependent-equations search is a large part of the LP's time.  Near the deadline it
    # stays on: without presolve HiGHS (1.12) takes a limit spent before the IPM starts
    # (~1 ms of setup) as no limit, while presolve checks it first.
    quick = remaining > PRESOLVE_OFF_MARGIN
    # the output rows' states (optimal_spill) are a chain presolve shortens: keep it there
    first = ([("highs-ipm", not quick or lp.outputs is not None), ("highs-ds", True)]
             if lp.bounds.shape[0] > lp.n_a
             else [("highs", True), ("highs-ipm", True)])
    tried: list[str] = []
    message, timed_out = "", False
    attempts = lp_attempts(first) if retry else lp_attempts(first)[:1]
    for method, presolve, scaled, tol in attempts:
        # HiGHS's numerical failure (its status 4 'solve error', 15 'unknown') is no proof:
        # the next method, presolve setting, row scaling or tolerance is tried
        A_eq, b_eq, A_ub, b_ub = _scaled(lp) if scaled else (lp.A_eq, lp.b_eq, lp.A_ub, lp.b_ub)
        left = deadline - time.perf_counter()
        if left <= 0 and tried:
            break
        # the first method, which solves nearly every LP, has the whole budget (a share
        # of it would fail LPs it solves in time); once it has failed, a retry stuck on
        # the LP may not take all that is left while others remain to be tried
        share = left if not tried or len(tried) + 1 == len(attempts) else left * ATTEMPT_SHARE
        res = linprog(lp.c, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=b_eq,
                      bounds=lp.bounds, method=method,
                      options={"time_limit": max(share, 1e-6),
                               "primal_feasibility_tolerance": tol, "presolve": presolve})
        if res.status == 0:
            return np.asarray(res.x, float)
        if res.status == 2 and "HiGHS Status 2:" not in res.message:
            return None                    # proved infeasible (not HiGHS's 'model error')
        label = (f"{method}{'' if presolve else ' no presolve'}{' scaled' if scaled else ''}"
                 f"{f' tol {tol:g}' if tol != LP_TOL else ''}")
        if res.status == 1 and deadline - time.perf_counter() > PRESOLVE_OFF_MARGIN:
            tried.append(f"{label} out of its {share:.3g} s")
            message, timed_out = res.message, True
            continue
        if res.status == 1:
            raise SolverTimeLimitError("time_limit", shown, "enough time for HiGHS to "
                                       "finish the LP", f"HiGHS stopped at {lp.n_a} ticks: "
                                       f"{res.message}; raise --time-limit or lower --rate")
        tried.append(label)
        message = res.message
    if timed_out or deadline - time.perf_counter() <= 0:
        raise SolverTimeLimitError("time_limit", shown, "enough time for HiGHS to finish the "
                                   "LP", f"HiGHS stopped at {lp.n_a} ticks with every method "
                                   f"({', '.join(tried)}; last: {message}); raise --time-limit "
                                   "or lower --rate")
    raise SolverFailedError("ticks", lp.n_a, "an LP HiGHS can solve",
                            f"HiGHS failed numerically with every method ({', '.join(tried)}; "
                            f"last: {message}): no proof either way; try another --rate")


def time_left(deadline: float, limit: float | None, n: int) -> tuple[float, float]:
    """Seconds left before an LP of ``n`` ticks starts, and the figure an error shows.

    Parameters
    ----------
    deadline : float
        ``time.perf_counter()`` by which the search must be done.
    limit : float or None
        The configured budget, s (shown instead of what is left when given).
    n : int
        The LP's ticks (for the message).

    Returns
    -------
    (float, float)
        Seconds left, and the value an error names.

    Raises
    ------
    SolverTimeLimitError
        No time left.
    """
    remaining = deadline - time.perf_counter()
    shown = remaining if limit is None else limit
    if remaining <= 0:
        raise SolverTimeLimitError("time_limit", shown, "enough time for the LP search",
                                   f"the time limit ran out before the LP at {n} ticks could "
                                   "start; raise --time-limit or lower --rate")
    return remaining, shown


def lp_attempts(first: list[tuple[str, bool]]) -> list[tuple[str, bool, bool, float]]:
    """The order HiGHS is tried in: (method, presolve, rows scaled, feasibility tolerance).

    The usual methods first, then dual simplex and interior point (with crossover)
    with presolve on and off, the same on rows scaled to unit size, and the interior
    point at a looser tolerance (the vertex is verified on its own afterwards,
    :func:`accept_vertex`).

    Parameters
    ----------
    first : list of (str, bool)
        The usual (method, presolve) pairs for this LP.

    Returns
    -------
    list of (str, bool, bool, float)
        Each distinct attempt once.
    """
    more = [("highs-ds", True), ("highs-ds", False), ("highs-ipm", True), ("highs-ipm", False)]
    out: list[tuple[str, bool, bool, float]] = []
    for scaled in (False, True):
        for method, presolve in (first + more):
            item = (method, presolve, scaled, LP_TOL)
            if item not in out:
                out.append(item)
    out.append(("highs-ipm", True, True, LOOSE_TOL))
    return out


def _scaled(lp: LinearProgram) -> tuple[Any, FloatArray, Any, FloatArray | None]:
    """The LP's rows scaled to unit max-norm (the same feasible set, better conditioned)."""
    def rows(A: Any, b: FloatArray) -> tuple[Any, FloatArray]:
        M = sparse.csr_array(A)
        norm = np.asarray(abs(M).max(axis=1).todense()).ravel()
        d = 1.0 / np.where(norm > 0, norm, 1.0)
        return sparse.diags_array(d) @ M, b * d

    A_eq, b_eq = rows(lp.A_eq, lp.b_eq)
    if lp.A_ub is None or lp.b_ub is None:
        return A_eq, b_eq, None, None
    A_ub, b_ub = rows(lp.A_ub, lp.b_ub)
    return A_eq, b_eq, A_ub, b_ub


def polish(lp: LinearProgram, x: FloatArray) -> FloatArray:
    """Clip the ticks to |x| <= 1 and re-solve the dense equalities for the free ones.

    HiGHS meets its rows to ~1e-9 of their O(1) scale; the least-squares
    correction (tiny, on the ticks not at a bound) takes them to rounding level.

    Parameters
    ----------
    lp : LinearProgram
        The LP ``x`` solves.
    x : FloatArray
        HiGHS's variables (the ticks first).

    Returns
    -------
    FloatArray
        The ticks, x = a / a_max.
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


def accept_vertex(lp: LinearProgram, x: FloatArray, w: FloatArray, z: FloatArray,
                  a_max: float, v_ref: float, v_lim: float, rate: float, v_end: float,
                  distance: float | None, spill: SpillBound | None = None
                  ) -> FloatArray | None:
    """Independent check of a polished vertex with the closed-form modal response.

    Parameters
    ----------
    lp : LinearProgram
        The LP (its bounds and inequalities are checked too).
    x : FloatArray
        Polished ticks, x = a / a_max.
    w, z : FloatArray
        Natural frequencies (rad/s) and damping ratios of the modes.
    a_max, v_ref, v_lim : float
        Acceleration limit (m/s^2), normalizing velocity and velocity limit (m/s).
    rate : float
        Tick rate, Hz.
    v_end : float
        End velocity, m/s.
    distance : float or None
        End position of a whole move (m); None: a stage, also played negated.
    spill : SpillBound or None
        Bounds on eta and theta at every tick, checked by direct convolution.

    Returns
    -------
    FloatArray or None
        The per-tick accelerations if every limit and condition holds, else None.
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
    if ok and spill is not None:
        from msic.grid.optimal_spill import spill_ok

        ok = spill_ok(w, z, spill, a, 1.0 / rate)
    return a if ok else None

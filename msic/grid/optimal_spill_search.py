"""The fewest ticks within the bounds on eta and theta: a search on the tightest bound per count.

For ``n`` ticks, :func:`tightest` solves the LP that minimizes the common
fraction lambda of the bounds (``|eta_k| <= lambda eta_max``, ``|theta_k| <= lambda
theta_max`` at every tick, with every other row of the command:
:mod:`msic.grid.optimal_spill`); a command of ``n`` ticks within the bounds
exists exactly when lambda(n) <= 1, and lambda is non-increasing in ``n`` (a
command delayed by an idle tick keeps its outputs).  Each LP so gives more than
a yes or no: the outputs scale with the acceleration, so ``1 / lambda`` grows
about linearly in ``n``, and the search (:func:`spill_smallest`) steps to
``n lambda(n)`` from below and interpolates ``1 / lambda`` inside a bracket
(bisecting when that does not halve it) -- a handful of LPs instead of a
bisection's dozen.  Every lambda is the exact peak of the LP's polished command
(direct convolution), not the LP's own value.

Every count is asked for its lambda, also the one below a known feasible count where
a yes or no would do: the plain feasibility LP (the outputs bounded, no lambda) is the
same size, but near a count where the bounds are all but tight HiGHS's interior point
leaves it undecided after many times the lambda LP's time (issue 24, 2000 Hz, 2403
ticks: status 4 / 15; issue 27, 500 Hz, 717 ticks at 0.6 mm: status 4 after 8.4 s
where the lambda LP takes 0.9 s), while minimizing the bounds' fraction is well posed
everywhere.  The answer at half the rate, each tick played twice, is the same
continuous command, so when it passes the checks at this rate it is a known feasible
count with no LP at all (:mod:`msic.grid.optimal`).

The LPs of one search share a model: a command whose first ticks are idle is the command
of fewer ticks delayed, so the LP of ``n`` ticks with its first ``k`` fixed to zero is the
LP of ``n - k`` (:class:`~msic.grid.lp_warm.ShiftedModel`).  A count up to
:data:`~msic.grid.lp_warm.WARM_SHIFT` below the kept model's (or back up to it) is HiGHS's
dual simplex from the last optimal basis, some 0.05 s at 1 kHz where a new model's interior
point takes 2-4 s; a new model is built :data:`WARM_HEADROOM` tick above the count asked.

Any bound > 0 is met by a slow enough command, so the search stops at a tick
count ``n_cap`` (``SpillBound.tick_factor`` times the unbounded optimum, or the
longest stage the distance allows) and a tighter bound is refused with the
tightest one found there.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from scipy import sparse

from msic.errors import DesignError
from msic.grid.lp_warm import ShiftedModel
from msic.grid.optimal_lp import (
    LinearProgram,
    SolverFailedError,
    accept_vertex,
    build_lp,
    polish,
    solve_lp,
)
from msic.grid.optimal_search import TickSearch
from msic.grid.optimal_spill import spill_peaks, tightest_program
from msic.types import FloatArray

__all__ = ["WARM_HEADROOM", "lambda_program", "spill_smallest", "tightest"]

WARM_HEADROOM = 1
"""Ticks a new kept model is built beyond the count asked (its first ticks fixed to zero):
the search's next count is often one above (a hint one short)."""


def tightest(search: TickSearch, n: int) -> tuple[float, FloatArray | None]:
    """The smallest fraction of the bounds a command of ``n`` ticks meets, and that command.

    Parameters
    ----------
    search : TickSearch
        Modes, limits, rate and options (``opts.spill`` set); its LP count and
        deadline are used.
    n : int
        Ticks.

    Returns
    -------
    lam : float
        max over the bounded outputs of (peak over the ticks / bound) of the LP's
        command (inf if no command of ``n`` ticks meets the other rows).
    a : FloatArray or None
        Its accelerations per tick (m/s^2) if it is within the bounds and passes
        every check (:func:`msic.grid.optimal_lp.accept_vertex`), else None.

    Raises
    ------
    SolverTimeLimitError
        The time limit ran out.
    """
    spill = search.opts.spill
    assert spill is not None
    ts = 1.0 / search.rate
    lp2 = lambda_program(search, n)
    search.solves += 1
    x = _warm_solve(search, n, lp2)
    if x is None:
        return np.inf, None
    xp = polish(lp2, x)
    peaks = spill_peaks(search.w, search.z, spill, search.a_max * xp, ts)
    lam = max(peaks[name] / bound for name, _, bound in spill.outputs())
    v_end = 0.0 if search.distance is not None else search.v_ref
    a = accept_vertex(lp2, xp, search.w, search.z, search.a_max, search.v_ref, search.v_lim,
                      search.rate, v_end, search.distance, spill)
    return float(lam), a


def lambda_program(search: TickSearch, n: int) -> LinearProgram:
    """The LP of :func:`tightest` at ``n`` ticks: the bounded LP minimizing lambda.

    Parameters
    ----------
    search : TickSearch
        Modes, limits, rate and options (``opts.spill`` set).
    n : int
        Ticks.

    Returns
    -------
    LinearProgram
        Lambda its last column.
    """
    lp = build_lp(search.w, search.z, n, 1.0 / search.rate, search.a_max, search.v_ref,
                  search.v_lim, search.opts, search.distance, True)
    assert lp.outputs is not None
    c, A_ub, b_ub, bounds = tightest_program(lp.c, lp.A_ub, lp.b_ub, lp.bounds, lp.outputs)
    A_eq = sparse.hstack([sparse.csr_array(lp.A_eq),
                          sparse.csr_array((lp.A_eq.shape[0], 1))]).tocsr()
    return replace(lp, c=c, A_eq=A_eq, A_ub=A_ub, b_ub=b_ub, bounds=bounds)


def _warm_solve(search: TickSearch, n: int, lp: LinearProgram) -> FloatArray | None:
    """HiGHS's vertex of ``lp`` (:func:`lambda_program` at ``n``), from the search's kept
    model where it covers ``n`` (:class:`~msic.grid.lp_warm.ShiftedModel`), else from a
    new one built :data:`WARM_HEADROOM` ticks longer (so the count above is warm too); where
    HiGHS fails there, :func:`~msic.grid.optimal_lp.solve_lp` on ``lp`` afresh."""
    try:
        if search.model is None or not search.model.covers(n):
            search.model = None
            search.model = ShiftedModel(lambda_program(search, n + WARM_HEADROOM))
        return search.model.solve(n, search.deadline, search.opts.time_limit)
    except (SolverFailedError, AttributeError, TypeError):
        # (HiGHS's object is scipy's own: another scipy's may differ; afresh is the same LP)
        search.model = None
        return solve_lp(lp, search.deadline, search.opts.time_limit)


def _refuse(search: TickSearch, n_cap: int, lam: float, by_distance: bool) -> DesignError:
    spill = search.opts.spill
    assert spill is not None
    parts = [f"{name}_max >= {lam * bound:.6g} {'m' if name == 'eta' else 'rad'}"
             for name, _, bound in spill.outputs() if not name.endswith("_guard")]
    first = spill.outputs()[0]
    why = (f"the longest stage the distance allows ({n_cap} ticks, d / v_max; the "
           "whole-move variant or a lower v_max can go further)" if by_distance else
           f"any command of at most {n_cap} ticks ({spill.tick_factor:g} x the unbounded "
           "optimum)")
    return DesignError(f"{first[0]}_max", first[2],
                       "a bound some command meets: " + " and ".join(parts),
                       f"the tightest bound found: {lam:.6g} x the bounds given, by {why} at "
                       f"{search.rate:g} Hz")


def _secant(seen: dict[int, float]) -> float | None:
    """Where the line through the two evaluations nearest lam = 1 reaches 1; None without
    two finite ones of distinct lam."""
    pts = sorted(((abs(v - 1.0), k, v) for k, v in seen.items() if np.isfinite(v)))[:2]
    if len(pts) < 2 or pts[0][2] == pts[1][2]:
        return None
    (_, n1, l1), (_, n2, l2) = pts
    return n1 + (1.0 - l1) * (n2 - n1) / (l2 - l1)


def spill_smallest(search: TickSearch, n_lo: int, n_cap: int, by_distance: bool = False,
                   start: int | None = None,
                   known: tuple[int, FloatArray] | None = None) -> tuple[int, FloatArray]:
    """The fewest ticks above ``n_lo`` (known infeasible) within the bounds, at most ``n_cap``.

    Parameters
    ----------
    search : TickSearch
        With ``opts.spill`` set.
    n_lo : int
        A tick count known to be infeasible (the unbounded optimum's, less one).
    n_cap : int
        Most ticks to look at.
    by_distance : bool
        ``n_cap`` is the longest stage the distance allows (for the message).
    start : int or None
        A first guess (the answer at half the rate, doubled); None: ``n_lo + 1``.
    known : (int, FloatArray) or None
        A tick count known to be feasible and its verified command (the half-rate
        answer played twice), above ``n_lo``.

    Returns
    -------
    (int, FloatArray)
        The tick count and the command's accelerations per tick (m/s^2); the
        search's ``n_lo`` is left one below it.

    Raises
    ------
    DesignError
        No command of at most ``n_cap`` ticks within the bounds: the tightest bound
        found at ``n_cap`` in the message.
    SolverTimeLimitError
        The time limit ran out.
    """
    lo, lo_lam = n_lo, np.inf
    hi, hi_a = (-1, None) if known is None else known
    seen: dict[int, float] = {}
    n = n_lo + 1 if start is None else max(start, n_lo + 1)
    n, width, stalls, edge, down = min(n, n_cap), np.inf, 0, False, 0
    if hi_a is not None and n >= hi:
        n = hi - 1
    while hi_a is None or hi - lo > 1:
        lam, a = tightest(search, n)
        seen[n] = lam
        if a is not None:
            hi, hi_a = n, a
        else:
            lo, lo_lam = n, lam
        if hi_a is not None and hi - lo <= 1:
            break
        if hi_a is None and lo >= n_cap:
            raise _refuse(search, n_cap, lo_lam, by_distance)
        if hi_a is not None and not np.isfinite(lo_lam):
            # from above (a guess that was feasible): one below, then the secant through
            # the feasible points, which falls short of the root where lam is convex
            # (galloping: at least 1, 2, 4, ... below, so a flat lam cannot walk tick by tick)
            guess, step, down = _secant(seen), 2 ** down, down + 1
            n = hi - step if guess is None else int(min(np.floor(guess), hi - step))
            n = max(n, lo + 1)
            continue
        if hi_a is None and start is not None and lo == start < n_cap:
            n = start + 1               # the guess was one short: its other likely value
            continue
        if hi_a is None:
            # not bracketed: a small first step, then the secant through the two nearest
            # lam = 1 a little beyond its root (larger LPs cost more: at most doubling)
            guess = _secant(seen)
            far = lo + max(lo // 25, 1) if guess is None else int(np.ceil(guess * 1.01)) + 1
            n = int(min(max(far, lo + max(lo // 50, 1)), 2 * lo, n_cap))
            continue
        stalls = stalls + 1 if hi - lo > width / 2 else 0
        width = hi - lo
        # regula falsi between the bracket's ends (lam is about linear in n near its
        # root), on its feasible side; bisect when it stalls (a curved lam)
        hi_lam = seen.get(hi, np.inf)        # the half-rate answer has no lambda: bisect
        guess = (lo + (lo_lam - 1.0) * width / (lo_lam - hi_lam)
                 if np.isfinite(lo_lam) and lo_lam > hi_lam else (lo + hi) / 2)
        n = int(np.clip(np.ceil(guess - 1e-9), lo + 1, hi - 1))
        if stalls >= 2 and not (n == hi - 1 and not edge):
            n, stalls = (lo + hi) // 2, 0
        edge = n == hi - 1
    search.n_lo = lo
    return hi, hi_a

"""The bounded optimal command (--eta-max / --theta-max): the stage and the whole move.

Both start from the unbounded optimum (:mod:`msic.grid.optimal_unbounded`): if its peaks
pass the bounds it is the answer; else the fewest ticks above it are searched
(:func:`msic.grid.optimal_spill_search.spill_smallest`).  Above ``2 SPILL_COARSE_TICKS``
ticks the same search runs at half the rate first (LPs of half the ticks, a few times
cheaper; recursively, down to 60-120 Hz from 1 kHz): its count doubled less one is the
likeliest answer here, and its command with each tick played twice is the same continuous
command, so where it passes this rate's checks (the bounds at every tick in between too)
it is a feasible count with no LP, and one yes-or-no LP below it ends the search.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from msic.errors import DesignError, InfeasibleError, check_positive
from msic.grid.optimal_options import OptimalOptions, SpillBound
from msic.grid.optimal_search import TickSearch
from msic.grid.optimal_spill import WallBound, bound_modes_of, spill_ok
from msic.grid.optimal_spill_search import spill_smallest
from msic.grid.optimal_unbounded import (
    DigitalCommand,
    DigitalMove,
    unbounded_stage,
    unbounded_whole,
)
from msic.types import FloatArray

__all__ = ["HINT_SHARE", "SPILL_COARSE_TICKS", "hint_budget", "spill_stage", "spill_whole"]

SPILL_COARSE_TICKS = 64
"""The bounded search starts from its own answer at half the rate while the unbounded
optimum there takes at least this many ticks: the search from the unbounded optimum up
takes 6-10 LPs, one from the half-rate answer 1-2, each of them a few times the time of
the half rate's (250, as the unbounded whole move's ``COARSE_TICKS``, left that search
at 250 Hz for a 1 kHz stage: 1.5-3 s of a 5-9 s design)."""


def check_spill(w: FloatArray, opts: OptimalOptions) -> SpillBound:
    """The options' bound, refused where it cannot serve the modes or a band goes with it."""
    spill = opts.spill
    assert spill is not None
    if isinstance(spill, WallBound):
        bound_modes_of(w, _zetas(w, spill), spill)     # its first modes are w
    elif len(spill.p) != w.size:
        raise DesignError("spill", len(spill.p), f"participation and output coefficients for "
                          f"each of the {w.size} designed modes")
    if opts.band is not None:
        raise DesignError("band", list(opts.bands(w.size)), "no band with --eta-max / "
                          "--theta-max (ZVD rows and a jerk limit go with them)")
    return spill


def _zetas(w: FloatArray, spill: WallBound) -> FloatArray:
    """The bound's own damping of the designed modes (the check is on the frequencies)."""
    return np.asarray(spill.zetas, float)[:w.size]


HINT_SHARE = 0.5
"""The share of the time left that the half-rate hint may take (recursively: its own hint
a share of that).  A hint that runs out is dropped and the search at this rate goes on to
the one deadline of the whole command, so ``--time-limit`` is the whole budget."""


def hint_budget(left: float) -> float:
    """Seconds of the ``left`` of this level's budget that its half-rate hint may take.

    Parameters
    ----------
    left : float
        Seconds left to this level's deadline.

    Returns
    -------
    float
    """
    return max(HINT_SHARE * left, 1e-3)


def _from_half_rate(search: TickSearch, half: Callable[[], DigitalCommand | DigitalMove],
                    cap: int) -> tuple[int | None, tuple[int, FloatArray] | None]:
    """The half-rate answer as the search's start: (its count doubled less one, and
    (its count doubled, its ticks played twice) where that passes the checks here)."""
    try:
        h = half()
    except DesignError:      # infeasible, refused or out of its share of the time: no hint
        return None, None
    search.solves += h.lp_solves
    twice = search.check(np.repeat(h.a, 2))
    known = (2 * h.n, twice) if twice is not None and 2 * h.n <= cap else None
    return 2 * h.n - 1, known


def spill_stage(w: FloatArray, z: FloatArray, a_max: float, v_f: float, rate: float,
                opts: OptimalOptions) -> DigitalCommand:
    """The fewest-tick stage within the bounds (see the module docstring).

    Over the whole move the stage's bound holds too: every designed mode is at rest
    after the stage, so the cruise adds nothing and the deceleration is the stage
    negated and scaled by at most 1.

    Parameters
    ----------
    w, z : FloatArray
        Designed modes (rad/s) and damping ratios.
    a_max, v_f : float
        Acceleration limit (m/s^2) and the stage's end velocity (m/s).
    rate : float
        Ticks per second.
    opts : OptimalOptions
        With ``spill`` set (``v_max``, ``time_limit`` as for the unbounded stage).

    Returns
    -------
    DigitalCommand
    """
    spill = check_spill(w, opts)
    if isinstance(spill, WallBound) and not spill.through_cruise:
        # the stage's rows hold |output| + the undesigned modes' free swing: the bound then
        # holds through any cruise and the deceleration (msic.grid.optimal_spill)
        spill = replace(spill, through_cruise=True)
        opts = replace(opts, spill=spill)
    t0 = time.perf_counter()
    base = unbounded_stage(w, z, a_max, v_f, rate, replace(opts, spill=None))
    if spill_ok(w, z, spill, base.a, 1.0 / rate):
        return replace(base, options=opts)
    left = max(opts.time_limit - (time.perf_counter() - t0), 1e-3)
    v_lim = v_f if opts.v_max is None else opts.v_max
    search = TickSearch(w, z, a_max, v_f, v_lim, rate, replace(opts, time_limit=left))
    if spill.max_ticks is not None and base.n > spill.max_ticks:
        # no bounded stage is shorter than the unbounded one: none fits the distance (the
        # unbounded move's own error, not a bound "tightest" at a length that cannot cruise)
        raise InfeasibleError("distance", spill.distance if spill.distance is not None
                              else spill.max_ticks * v_f / rate,
                              f"at least v_max*tau_a = {v_f * base.n / rate:.6g} m for the "
                              "optimal stage (or use the whole-move variant)")
    cap = int(np.ceil(spill.tick_factor * base.n))
    by_distance = spill.max_ticks is not None and spill.max_ticks < cap
    if by_distance:
        cap = max(int(spill.max_ticks or 0), base.n)
    hint, known = None, None
    if base.n >= 2 * SPILL_COARSE_TICKS:
        half_spill = replace(spill, max_ticks=None if spill.max_ticks is None
                             else spill.max_ticks // 2)
        hint, known = _from_half_rate(search, lambda: spill_stage(
            w, z, a_max, v_f, rate / 2,
            replace(opts, spill=half_spill, time_limit=hint_budget(left))), cap)
    n, a = spill_smallest(search, base.n - 1, cap, by_distance, hint, known)
    return DigitalCommand(a, rate, w, z, v_f, base.lp_solves + search.solves, search.n_lo,
                          opts)


def spill_whole(w: FloatArray, z: FloatArray, a_max: float, v_max: float, d: float,
                rate: float, opts: OptimalOptions) -> DigitalMove:
    """The fewest-tick whole move over ``d`` within the bounds (see the module docstring).

    Parameters
    ----------
    w, z : FloatArray
        Designed modes (rad/s) and damping ratios.
    a_max, v_max : float
        Limits, m/s^2 and m/s.
    d : float
        Distance, m.
    rate : float
        Ticks per second.
    opts : OptimalOptions
        With ``spill`` set.

    Returns
    -------
    DigitalMove
    """
    spill = check_spill(w, opts)
    if isinstance(spill, WallBound) and spill.through_cruise:
        spill = replace(spill, through_cruise=False)      # the rows cover the whole move
        opts = replace(opts, spill=spill)
    t0 = time.perf_counter()
    base = unbounded_whole(w, z, a_max, v_max, d, rate, replace(opts, spill=None))
    if spill_ok(w, z, spill, base.a, 1.0 / rate):
        return base
    left = max(opts.time_limit - (time.perf_counter() - t0), 1e-3)
    search = TickSearch(w, z, check_positive("a_max", a_max, "m/s^2"), v_max, v_max, rate,
                        replace(opts, time_limit=left), d)
    cap = int(np.ceil(spill.tick_factor * base.n))
    hint, known = None, None
    if base.n >= 2 * SPILL_COARSE_TICKS:
        hint, known = _from_half_rate(search, lambda: spill_whole(
            w, z, a_max, v_max, d, rate / 2, replace(opts, time_limit=hint_budget(left))), cap)
    n, a = spill_smallest(search, base.n - 1, cap, False, hint, known)
    T = n / rate
    return DigitalMove(a, rate, d, v_max, T - d / v_max, None,
                       base.lp_solves + search.solves, True)

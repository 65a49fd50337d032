"""The optimal digital command: per-tick accelerations from linear programs on the drive's grid.

A drive plays a command back on its tick grid ``t_j = j T_s`` (``T_s = 1 / rate``)
holding one acceleration ``a_j`` per tick.  With those ``a_j`` as the unknowns,
everything the paper asks of an acceleration stage of length ``tau_a`` is
*linear* in them (:mod:`msic.grid.optimal_rows`): rest of every mode at the end
(Eq. 3-4 set to zero, per tick Eq. 7a-b; with damping ``zeta``), the end
velocity ``T_s sum_j a_j = v_f`` (Eq. 5), ``|a_j| <= a_max`` and
``v_f - v_max <= v <= v_max`` at every tick (so that the deceleration, the stage
negated, keeps the limit too); and optionally (:mod:`msic.grid.optimal_options`)
ZVD rows (Eq. 12 on the grid), a robustness band by cutting planes, a jerk limit
``j_max``, or the whole rest-to-rest move over ``d`` as one LP (end velocity 0,
end position ``d``, the modes at rest at the end of the move only); or bounds on
the crane model's wall elevation and swing at every tick of the move
(:class:`~msic.grid.optimal_options.SpillBound`: ``|eta_k| <= eta_max``,
``|theta_k| <= theta_max``, rows of :mod:`msic.grid.optimal_spill`, the fewest
ticks found by :mod:`msic.grid.optimal_spill_search` above the unbounded optimum,
stage and whole move in :mod:`msic.grid.optimal_spill_move`).  Without bounds the stage
and the whole move are :mod:`msic.grid.optimal_unbounded`'s; this module checks the inputs
and picks one or the other.

Each LP (:mod:`msic.grid.optimal_lp`) is solved by HiGHS, polished and verified
with the closed-form modal response; the fewest ticks are found by bisection
(:mod:`msic.grid.optimal_search`) between a bound proved infeasible and an MSIC
(Eq. 6) on the grid.  The whole move's upper bound is the whole move at half the
rate, each tick played twice.  The result is sample-exact by construction and,
for its constraints, time-optimal on the grid: a lower bound for every command
played back at that rate.

Sources: the paper's Eq. 3-7 and 12 (Alshaya et al.); the bang-bang time-optimal
commands it compares with (Singer & Seering 1992; Singhose & Pao 1997), which
this command approaches from above as the rate grows; TORB, the time-optimal
rigid-body move (:mod:`msic.baselines.torb`), bounds the whole move from below.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from numpy.typing import ArrayLike

from msic.core.modal import check_modes
from msic.errors import DesignError, check_positive
from msic.grid import optimal_spill_move
from msic.grid.optimal_lp import SolverTimeLimitError
from msic.grid.optimal_options import OptimalOptions, SpillBound
from msic.grid.optimal_rows import tick_profile
from msic.grid.optimal_search import MAX_LP_TICKS
from msic.grid.optimal_unbounded import (
    COARSE_TICKS,
    DigitalCommand,
    DigitalMove,
    stage_move,
    unbounded_stage,
    unbounded_whole,
)

__all__ = ["COARSE_TICKS", "MAX_LP_TICKS", "DigitalCommand", "DigitalMove", "OptimalOptions",
           "SolverTimeLimitError", "SpillBound", "optimal_move", "optimal_stage",
           "tick_profile"]


def optimal_stage(freqs: ArrayLike, a_max: float, v_f: float, rate: float = 1000.0,
                  zetas: ArrayLike | None = None,
                  options: OptimalOptions | None = None) -> DigitalCommand:
    """The fewest ticks that take the jib from rest to ``v_f`` leaving every mode at rest.

    Parameters
    ----------
    freqs : array_like
        Natural frequencies, rad/s.
    a_max, v_f : float
        Acceleration limit (m/s^2) and end velocity of the stage (m/s).
    rate : float
        Tick rate, Hz.
    zetas : array_like or None
        Damping ratios (default 0).
    options : OptimalOptions or None
        ZVD, band, jerk and velocity limits, bounds on eta and theta, time limit.

    Returns
    -------
    DigitalCommand
        The stage with its LP count and the largest tick count proved infeasible.

    Raises
    ------
    InputError
        A limit or the rate not positive.
    DesignError
        ``v_f`` above ``v_max``, or ``a_max`` too low to reach ``v_f`` within
        ``MAX_LP_TICKS`` ticks; a bound on eta or theta no command of at most
        ``SpillBound.tick_factor`` times the unbounded optimum's ticks meets (the
        tightest one found in the message), or with a band.
    InfeasibleError
        No command of at most ``MAX_LP_TICKS`` ticks, or the band's cuts do not settle.
    SolverTimeLimitError
        HiGHS did not finish within ``options.time_limit``.
    """
    w, z = check_modes(freqs, zetas)
    a_max = check_positive("a_max", a_max, "m/s^2")
    v_f = check_positive("v_f", v_f, "m/s")
    rate = check_positive("rate", rate, "Hz")
    opts = options or OptimalOptions()
    v_lim = v_f if opts.v_max is None else opts.v_max
    if v_f > v_lim * (1 + 1e-12):
        raise DesignError("v_f", v_f, f"at most v_max={v_lim:g} m/s")
    if opts.spill is not None:
        return optimal_spill_move.spill_stage(w, z, a_max, v_f, rate, opts)
    return unbounded_stage(w, z, a_max, v_f, rate, opts)


def optimal_move(freqs: ArrayLike, a_max: float, v_max: float, distance: float,
                 rate: float = 1000.0, zetas: ArrayLike | None = None,
                 options: OptimalOptions | None = None, whole: bool = False) -> DigitalMove:
    """Stage, whole ticks of cruise, negated stage; or (``whole``) one LP over the whole move.

    The stage variant rounds the cruise up to whole ticks and scales the stage to
    the slightly lower cruise velocity that then covers ``distance`` exactly, so
    every switch lies on the grid.

    Parameters
    ----------
    freqs : array_like
        Natural frequencies, rad/s.
    a_max, v_max, distance : float
        Acceleration limit (m/s^2), velocity limit (m/s), distance (m).
    rate : float
        Tick rate, Hz.
    zetas : array_like or None
        Damping ratios (default 0).
    options : OptimalOptions or None
        As for :func:`optimal_stage`.
    whole : bool
        One LP over the whole move instead of stage, cruise, negated stage.

    Returns
    -------
    DigitalMove
        The move (with its stage for the stage variant) and its LP count.

    Raises
    ------
    InputError
        A limit, the distance or the rate not positive.
    InfeasibleError
        A distance shorter than the optimal stage covers (stage variant), or as
        :func:`optimal_stage`.
    DesignError, SolverTimeLimitError
        As :func:`optimal_stage`.
    """
    w, z = check_modes(freqs, zetas)
    d = check_positive("distance", distance, "m")
    v_max = check_positive("v_max", v_max, "m/s")
    rate = check_positive("rate", rate, "Hz")
    opts = options or OptimalOptions()
    if whole:
        if opts.spill is not None:
            return optimal_spill_move.spill_whole(w, z, a_max, v_max, d, rate, opts)
        return unbounded_whole(w, z, a_max, v_max, d, rate, opts, COARSE_TICKS)
    if opts.spill is not None:   # the stage may be at most d / v_max long (cruise >= 0)
        opts = replace(opts, spill=replace(opts.spill, max_ticks=int(np.floor(
            d / v_max * rate + 1e-9)), distance=d))
    return stage_move(optimal_stage(w, a_max, v_max, rate, z, opts), d, v_max, rate)

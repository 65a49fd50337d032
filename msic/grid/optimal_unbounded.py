"""The optimal command without bounds on eta and theta: the stage, the whole move, their types.

:func:`unbounded_stage` is the fewest-tick stage of :func:`msic.grid.optimal.optimal_stage`
and :func:`unbounded_whole` the whole move of :func:`msic.grid.optimal.optimal_move`,
both on inputs already checked there; :func:`stage_move` puts a stage, whole ticks of
cruise and the stage negated together.  The bounded searches
(:mod:`msic.grid.optimal_spill_move`) start from these, and :mod:`msic.grid.optimal`, the
public front, picks one or the other.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike

from msic.baselines.torb import torb
from msic.core.modal import modal_state
from msic.core.profile import Profile
from msic.errors import DesignError, InfeasibleError, check_positive
from msic.grid.optimal_lp import SolverFailedError
from msic.grid.optimal_options import OptimalOptions
from msic.grid.optimal_rows import tick_profile
from msic.grid.optimal_search import MAX_LP_TICKS, TickSearch, msic_upper_bound
from msic.types import FloatArray

__all__ = ["COARSE_TICKS", "DigitalCommand", "DigitalMove", "stage_move", "unbounded_stage",
           "unbounded_whole"]

COARSE_TICKS = 250
"""The whole move is bracketed by itself at half the rate while TORB takes at least this
many ticks there (below it, a bisection's LPs take milliseconds)."""


@dataclass(frozen=True)
class DigitalCommand:
    """Per-tick accelerations ``a[j]`` on ``[j T_s, (j + 1) T_s)``."""

    a: FloatArray
    rate: float
    freqs: FloatArray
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

    def residual(self, freqs: ArrayLike | None = None,
                 zetas: ArrayLike | None = None) -> FloatArray:
        """Normalized residual (amplitude w / v_f) of each mode at the end.

        Parameters
        ----------
        freqs, zetas : array_like or None
            Natural frequencies (rad/s) and damping ratios; None: the design's.

        Returns
        -------
        FloatArray
            One residual per mode.
        """
        w = self.freqs if freqs is None else np.asarray(freqs, float)
        z = self.zetas if zetas is None else np.asarray(zetas, float)
        st = modal_state(self.profile, w, z)
        return st.amplitude * w / self.v_f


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


def unbounded_stage(w: FloatArray, z: FloatArray, a_max: float, v_f: float, rate: float,
                    opts: OptimalOptions) -> DigitalCommand:
    """The fewest ticks that take the jib from rest to ``v_f`` leaving every mode at rest.

    Parameters
    ----------
    w, z : FloatArray
        Natural frequencies (rad/s) and damping ratios, checked.
    a_max, v_f : float
        Acceleration limit (m/s^2) and end velocity of the stage (m/s), positive.
    rate : float
        Tick rate, Hz, positive.
    opts : OptimalOptions
        ZVD, band, jerk and velocity limits, time limit (``spill`` is not read).

    Returns
    -------
    DigitalCommand
        The stage with its LP count and the largest tick count proved infeasible.

    Raises
    ------
    DesignError, InfeasibleError, SolverTimeLimitError
        As :func:`msic.grid.optimal.optimal_stage`.
    """
    v_lim = v_f if opts.v_max is None else opts.v_max
    ts = 1.0 / rate
    search = TickSearch(w, z, a_max, v_f, v_lim, rate, opts)
    n_lo = int(np.ceil(v_f / (a_max * ts) - 1e-9)) - 1     # fewer ticks cannot reach v_f
    if n_lo > MAX_LP_TICKS:                                  # before any LP is built
        raise DesignError("a_max", a_max, f"an acceleration that reaches v_f={v_f:g} m/s "
                          f"within {MAX_LP_TICKS} ticks at {rate:g} Hz "
                          f"(>= {v_f * rate / MAX_LP_TICKS:.3g} m/s^2)")
    if opts.band is not None or opts.j_max is not None:
        # fewer constraints, fewer ticks: the plain (ZV or ZVD) relaxation is a lower bound
        plain = TickSearch(w, z, a_max, v_f, v_lim, rate,
                           replace(opts, band=None, j_max=None,
                                   time_limit=max(search.deadline - time.perf_counter(), 1e-3)))
        ub = msic_upper_bound(w, z, a_max, v_f, ts, plain.opts, v_lim)
        n_lo = plain.bisect(n_lo, None if ub is None else ub[0],
                            lambda n: plain.attempt(n, False)[0]) - 1
        search.solves += plain.solves
    n_hi = None
    ub = msic_upper_bound(w, z, a_max, v_f, ts, opts, v_lim)
    if ub is not None:
        n_hi = ub[0]
        search.known(n_hi, ub[1])
    n, a = search.smallest(n_lo, n_hi)
    return DigitalCommand(a, rate, w, z, v_f, search.solves, search.n_lo, opts)


def stage_move(stage: DigitalCommand, d: float, v_max: float, rate: float) -> DigitalMove:
    """The stage, whole ticks of cruise, the stage negated: rest to rest over ``d``.

    The cruise is rounded up to whole ticks and the stage scaled to the slightly lower
    cruise velocity that then covers ``d`` exactly, so every switch lies on the grid.

    Parameters
    ----------
    stage : DigitalCommand
        The acceleration stage to ``v_max``.
    d, v_max : float
        Distance (m) and velocity limit (m/s).
    rate : float
        Tick rate, Hz.

    Returns
    -------
    DigitalMove

    Raises
    ------
    InfeasibleError
        A distance shorter than the stage covers.
    """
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


def unbounded_whole(w: FloatArray, z: FloatArray, a_max: float, v_max: float, d: float,
                    rate: float, opts: OptimalOptions,
                    coarse: int = COARSE_TICKS) -> DigitalMove:
    """The whole-move LP bisection, bracketed by the same move at half the rate.

    A command on the grid of ``2 T_s``, each tick played twice, is the same
    piecewise-constant acceleration on the grid of ``T_s``: the half-rate move
    is a feasible move here (re-verified at this rate), and in practice the
    answer or one or two ticks above it (the coarser grid costs little of a
    whole move).  Galloping down from it takes one or two LPs at this rate
    instead of a bisection from TORB's ticks to the stage variant's, and the
    half-rate LPs are about half the size.  A jerk limit per tick halves with
    the tick, so it is not nested: the stage variant bounds it instead.  The
    LPs keep HiGHS's crossover: an interior point is a command that switches at
    every tick, not a vertex.

    Parameters
    ----------
    w, z : FloatArray
        Natural frequencies (rad/s) and damping ratios, checked.
    a_max, v_max, d : float
        Limits (m/s^2, m/s) and the distance (m); ``v_max``, ``d`` positive.
    rate : float
        Tick rate, Hz, positive.
    opts : OptimalOptions
        As for :func:`unbounded_stage`.
    coarse : int
        The half-rate bracket is tried while TORB takes at least twice this many ticks
        (``COARSE_TICKS``).

    Returns
    -------
    DigitalMove
    """
    a_max = check_positive("a_max", a_max, "m/s^2")
    search = TickSearch(w, z, a_max, v_max, v_max, rate, opts, d)
    base = torb(a_max, v_max, d)
    n_lo = int(np.ceil(base.T * rate - 1e-9)) - 1           # TORB is the rigid-body optimum
    sub_opts = replace(opts, v_max=v_max,
                       time_limit=max(search.deadline - time.perf_counter(), 1e-3))
    n_hi = None
    extra = 0
    if opts.j_max is None and n_lo >= 2 * coarse:
        try:
            half = unbounded_whole(w, z, a_max, v_max, d, rate / 2, sub_opts, coarse)
            extra = half.lp_solves
            a = search.check(np.repeat(half.a, 2))
            if a is not None:
                n_hi = a.size
                search.known(n_hi, a)
        except (InfeasibleError, SolverFailedError):    # a bound lost, not the answer
            pass
    descend = n_hi is not None
    if n_hi is None:
        # the stage variant is a feasible whole move: an upper bound from one cheap bisection
        try:
            up = stage_move(unbounded_stage(w, z, a_max, v_max, rate, sub_opts), d, v_max, rate)
            n_hi, extra = up.n, extra + up.lp_solves
            search.known(n_hi, up.a)
        except (InfeasibleError, SolverFailedError):    # a bound lost, not the answer
            pass
    n, a = search.smallest(n_lo, n_hi, descend)
    T = n / rate
    return DigitalMove(a, rate, d, v_max, T - d / v_max, None, search.solves + extra, True)

"""The search for the fewest ticks ``n`` of the optimal digital command.

Feasibility is monotone in ``n`` (a feasible command delayed by one idle tick
is still feasible), so the smallest feasible ``n`` is found by bisection.  The
lower end is a tick count proved infeasible (the rigid-body bound
``n >= v_f / (a_max T_s)``, or the time-optimal rigid-body move TORB's ticks);
the upper end a command known to be feasible: the MSIC (the paper's Eq. 6) at a
step length of whole ticks (:func:`msic_upper_bound`), feasible by construction
and found without an LP.  For a stage the relaxation without the velocity
limit (dense, fast; infeasible there is infeasible) is bisected first, the full
LP only where the relaxation's vertex breaks the limit.  A band's cutting
planes are added round by round at each tick count and kept for the next while
they bind.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from msic.core.design import design_modes, design_steps
from msic.core.fastest import fastest_tau_a
from msic.errors import InfeasibleError, MsicError
from msic.grid.lp_warm import ShiftedModel
from msic.grid.optimal_lp import accept_vertex, build_lp, polish, solve_lp
from msic.grid.optimal_options import OptimalOptions
from msic.grid.optimal_rows import band_excess, band_rows, initial_cuts
from msic.types import FloatArray

__all__ = ["CUT_KEEP", "MAX_CUT_ROUNDS", "MAX_LP_TICKS", "TickSearch", "msic_upper_bound"]

MAX_LP_TICKS = 2_000_000
"""Most ticks an LP is built for: the bisection gives up above it."""
MAX_CUT_ROUNDS = 60
"""Rounds of band cuts at one tick count before the band is reported unsettled."""
CUT_KEEP = 0.9
"""A cut whose value is below this fraction of the tolerance is dropped before the next LP."""


def msic_upper_bound(w: FloatArray, z: FloatArray, a_max: float, v_f: float, ts: float,
                     opts: OptimalOptions, v_lim: float) -> tuple[int, FloatArray] | None:
    """An MSIC whose step length is a whole number of ticks and which meets every constraint.

    Lengths from the fastest MSIC up to twice it are tried (a band needs a
    longer one); with a jerk limit there is none (an MSIC jumps).

    Parameters
    ----------
    w, z : FloatArray
        Natural frequencies (rad/s) and damping ratios of the modes.
    a_max, v_f : float
        Acceleration limit (m/s^2), end velocity of the stage (m/s).
    ts : float
        Tick length T_s, s.
    opts : OptimalOptions
        ZVD (an MSIC-ZVD), band and jerk limit.
    v_lim : float
        Velocity limit, m/s.

    Returns
    -------
    (int, FloatArray) or None
        Its tick count and per-tick accelerations (each step repeated): a
        feasible point of the LP at that count; None if none was found.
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


@dataclass
class TickSearch:
    """The bisection over the tick count, with the time limit and an LP count.

    ``v_ref`` is the stage's end velocity (the normalizing velocity of the
    residual), ``v_lim`` the velocity limit; with ``distance`` the LPs are of a
    whole rest-to-rest move over it.  ``solves`` counts the LPs, ``n_lo`` is the
    largest tick count the last bisection proved infeasible; ``model`` is the bounded
    search's last LP kept in HiGHS for the next counts
    (:func:`msic.grid.optimal_spill_search.tightest`).
    """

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
        self.model: ShiftedModel | None = None

    def attempt(self, n: int, velocity: bool) -> tuple[bool, FloatArray | None]:
        """Solve (cached) the LP at ``n`` ticks, with or without the velocity limit.

        Without ``velocity`` this is the relaxation (no velocity limit): where
        the limit is not active it already gives the answer, and where it is
        infeasible the full problem is too.  The limit is not added lazily as
        violated cumulative-sum rows: where it is active it is active on a long
        arc, and such rounds converge slowly.

        Parameters
        ----------
        n : int
            Ticks.
        velocity : bool
            With the velocity limit (the full LP).

        Returns
        -------
        (bool, FloatArray or None)
            Whether the LP is feasible, and the verified accelerations (None
            where its vertex fails the closed-form check).

        Raises
        ------
        InfeasibleError
            The band's cuts did not settle within ``MAX_CUT_ROUNDS`` rounds.
        SolverTimeLimitError
            The time limit ran out.
        """
        key = (n, velocity)
        if key in self._cache:
            return self._cache[key]
        ts = 1.0 / self.rate
        result: tuple[bool, FloatArray | None] = (True, None)
        for _ in range(MAX_CUT_ROUNDS):
            lp = build_lp(self.w, self.z, n, ts, self.a_max, self.v_ref, self.v_lim,
                          self.opts, self.distance, velocity, self.cuts)
            self.solves += 1
            x = solve_lp(lp, self.deadline, self.opts.time_limit)
            if x is None:
                result = (False, None)
                break
            xp = polish(lp, x)
            if self.opts.band is not None:
                new, _ = band_excess(self.w, self.z, self.opts, self.a_max * xp, ts,
                                     self.a_max, self.v_ref)
                if new.size:
                    # tangent cuts are kept for later tick counts while they matter: a cut
                    # far from binding (value < CUT_KEEP tol) is dropped, the initial ones stay
                    rows, _ = band_rows(self.cuts, n, ts, self.a_max, self.v_ref, 0.0)
                    keep = rows @ xp >= CUT_KEEP * self.opts.band_tol
                    keep[: self._n_initial] = True
                    self.cuts = np.vstack((self.cuts[keep], new))
                    continue
            result = (True, accept_vertex(lp, xp, self.w, self.z, self.a_max, self.v_ref,
                                          self.v_lim, self.rate,
                                          0.0 if self.distance is not None else self.v_ref,
                                          self.distance, self.opts.spill))
            break
        else:
            raise InfeasibleError("band", list(self.opts.bands(self.w.size)),
                                  "a band the cutting planes settle on",
                                  f"{MAX_CUT_ROUNDS} rounds at {n} ticks did not")
        self._cache[key] = result
        return result

    def feasible(self, n: int) -> FloatArray | None:
        """Per-tick accelerations of a verified command of ``n`` ticks, or None.

        Parameters
        ----------
        n : int
            Ticks.

        Returns
        -------
        FloatArray or None
            Accelerations (m/s^2) per tick; None if there is no such command.

        Raises
        ------
        InfeasibleError, SolverTimeLimitError
            As :meth:`attempt`.
        """
        if self.distance is None:
            ok, a = self.attempt(n, velocity=False)
            if not ok or a is not None:
                return a
        return self.attempt(n, velocity=True)[1]

    def check(self, a: FloatArray) -> FloatArray | None:
        """``a`` if a command found without an LP at this rate meets every constraint.

        The same closed-form verification as an LP's polished vertex.

        Parameters
        ----------
        a : FloatArray
            Accelerations per tick, m/s^2.

        Returns
        -------
        FloatArray or None
            ``a`` if it passes, else None.
        """
        ts = 1.0 / self.rate
        if self.opts.band is not None and band_excess(self.w, self.z, self.opts, a, ts,
                                                      self.a_max, self.v_ref)[0].size:
            return None
        lp = build_lp(self.w, self.z, a.size, ts, self.a_max, self.v_ref, self.v_lim,
                      self.opts, self.distance, velocity=False)
        return accept_vertex(lp, a / self.a_max, self.w, self.z, self.a_max, self.v_ref,
                             self.v_lim, self.rate,
                             0.0 if self.distance is not None else self.v_ref, self.distance,
                             self.opts.spill)

    def known(self, n: int, a: FloatArray) -> None:
        """Record a command of ``n`` ticks known to be feasible (e.g. a grid MSIC).

        Parameters
        ----------
        n : int
            Ticks.
        a : FloatArray
            Its accelerations per tick, m/s^2.
        """
        self._cache[(n, False)] = (True, a)
        self._cache[(n, True)] = (True, a)

    def bisect(self, n_lo: int, n_hi: int | None, test: Callable[[int], bool],
               growth: float | None = None) -> int:
        """Smallest n in (n_lo, n_hi] with test(n) (``n_hi``, if given, is known to pass).

        With ``growth`` (or no ``n_hi``) the bracket is first found by galloping up
        from ``n_lo`` in steps of ``growth * n_lo`` (default 0.5), doubling.

        Parameters
        ----------
        n_lo : int
            A tick count known to fail.
        n_hi : int or None
            A tick count known to pass, or None.
        test : callable
            Whether a tick count is feasible.
        growth : float or None
            First galloping step as a fraction of ``n_lo``.

        Returns
        -------
        int
            The smallest passing tick count; ``n_lo`` is left one below it.

        Raises
        ------
        InfeasibleError
            Galloping went past ``MAX_LP_TICKS``.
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
                if n_hi > MAX_LP_TICKS:
                    raise InfeasibleError("a_max", self.a_max, "limits some command of at "
                                          f"most {MAX_LP_TICKS} ticks can meet at "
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

    def _descend(self, n_lo: int, n_hi: int, test: Callable[[int], bool]) -> int:
        """Smallest n in (n_lo, n_hi] with test(n), galloping down from ``n_hi``.

        From ``n_hi`` (known to pass) to n_hi - 1, - 2, - 4, ..., then bisecting:
        one LP if the answer is ``n_hi``, two if it is one below (the usual
        cases from a half-rate move), ~2 log2(gap) else.
        """
        top, drop = n_hi, 1
        while top - drop > n_lo:
            if not test(top - drop):
                n_lo = top - drop
                break
            n_hi = top - drop
            drop *= 2
        return self.bisect(n_lo, n_hi, test)

    def smallest(self, n_lo: int, n_hi: int | None,
                 descend: bool = False) -> tuple[int, FloatArray]:
        """The fewest feasible ticks above ``n_lo`` (known infeasible); ``n_hi`` feasible.

        For the stage the relaxation without the velocity limit is bisected first;
        only if its vertex breaks the velocity limit does the full LP take over,
        galloping up from the relaxation's answer (steps of 0.5 %, doubling) and
        bisecting.  With ``descend`` (a move; ``n_hi`` a few ticks above the
        answer) the search gallops down from ``n_hi`` instead.

        Parameters
        ----------
        n_lo : int
            A tick count known to be infeasible.
        n_hi : int or None
            A tick count known to be feasible, or None.
        descend : bool
            Gallop down from ``n_hi``.

        Returns
        -------
        (int, FloatArray)
            The tick count and the command's accelerations per tick (m/s^2).

        Raises
        ------
        InfeasibleError, SolverTimeLimitError
            As :meth:`bisect` and :meth:`attempt`.
        """
        if self.distance is None:
            n_r = self.bisect(n_lo, n_hi, lambda n: self.attempt(n, False)[0])
            a = self.attempt(n_r, False)[1]
            if a is not None:
                return n_r, a
            n = self.bisect(n_r - 1, n_hi, lambda k: self.feasible(k) is not None, 0.005)
        elif descend:
            n = self._descend(n_lo, n_hi, lambda k: self.feasible(k) is not None)
        else:
            n = self.bisect(n_lo, n_hi, lambda k: self.feasible(k) is not None)
        a = self.feasible(n)
        assert a is not None
        return n, a

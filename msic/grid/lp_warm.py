"""One LP kept in HiGHS between tick counts: the bounded search's warm start.

The bounded search (:mod:`msic.grid.optimal_spill_search`) asks the LP of
:mod:`msic.grid.optimal_spill` at neighbouring tick counts.  Built afresh, each is an
interior point of seconds at 1 kHz; kept, a count a few ticks away is HiGHS's dual simplex
from the last basis, tens of iterations (:class:`ShiftedModel`).  HiGHS's object is the one
``scipy.optimize.linprog`` drives (``scipy.optimize._highspy``, scipy >= 1.15): the same
solver and version as the LPs built afresh, no second copy of HiGHS; where it cannot be
imported or used, the search solves each LP afresh (:func:`msic.grid.optimal_lp.solve_lp`).
"""

from __future__ import annotations

import numpy as np
from scipy import sparse

from msic.grid.optimal_lp import (
    LP_TOL,
    LinearProgram,
    SolverFailedError,
    SolverTimeLimitError,
    time_left,
)
from msic.types import FloatArray

try:                       # HiGHS's own object, the one linprog drives (scipy >= 1.15)
    from scipy.optimize._highspy import _core as _highs
except ImportError:        # pragma: no cover - older scipy: every LP through linprog
    _highs = None

__all__ = ["WARM_SHIFT", "ShiftedModel"]


WARM_SHIFT = 32
"""Most ticks a :class:`ShiftedModel` is moved by from the count it was built for (its dual
simplex takes some 10-20 iterations a tick; a new model's interior point, seconds)."""


class ShiftedModel:
    """One LP kept in HiGHS and solved again for fewer ticks: its first ticks fixed to zero.

    The system starts at rest and every row of the bounded LP (:mod:`msic.grid.optimal_spill`)
    is either at a tick edge relative to the tick before it or at the end (rest and the end
    velocity or position at ``t_n``, the free swing after it, the outputs at every tick
    edge), so a command whose first ``k`` ticks are idle is the command of ``n - k`` ticks
    delayed by ``k``: the LP of ``size`` ticks with ``x_0 .. x_(k-1) = 0`` is the LP of
    ``size - k`` ticks.  The first solve is HiGHS's interior point (with crossover: a basis);
    every later count, down or back up, only changes those bounds and is HiGHS's dual simplex
    from the last optimal basis (Devex pricing: the steepest-edge weights of a basis it did not
    build take a solve per row to set up), tens of iterations where a new interior point
    takes seconds.

    Parameters
    ----------
    lp : LinearProgram
        The LP at ``size = lp.n_a`` ticks, ticks first.

    Raises
    ------
    SolverFailedError
        No HiGHS object to keep (scipy before 1.15): the caller solves with :func:`solve_lp`.
    """

    def __init__(self, lp: LinearProgram) -> None:
        if _highs is None:
            raise SolverFailedError("scipy", "< 1.15", "scipy's HiGHS object for warm starts")
        A = sparse.vstack([sparse.csr_array(lp.A_eq)]
                          + ([] if lp.A_ub is None else [sparse.csr_array(lp.A_ub)])).tocsc()
        A.sort_indices()
        n_eq = lp.b_eq.size
        upper = np.concatenate((lp.b_eq, [] if lp.b_ub is None else lp.b_ub))
        lower = upper.copy()
        lower[n_eq:] = -np.inf
        model = _highs.HighsLp()
        model.num_col_, model.num_row_ = A.shape[1], A.shape[0]
        model.col_cost_ = np.asarray(lp.c, float)
        model.col_lower_ = np.asarray(lp.bounds[:, 0], float)
        model.col_upper_ = np.asarray(lp.bounds[:, 1], float)
        model.row_lower_, model.row_upper_ = lower, upper
        model.a_matrix_.format_ = _highs.MatrixFormat.kColwise
        model.a_matrix_.num_col_, model.a_matrix_.num_row_ = A.shape[1], A.shape[0]
        model.a_matrix_.start_ = A.indptr.astype(np.int32)
        model.a_matrix_.index_ = A.indices.astype(np.int32)
        model.a_matrix_.value_ = A.data.astype(float)
        self.highs = _highs._Highs()
        for key, value in (("output_flag", False), ("solver", "ipm"),
                           ("primal_feasibility_tolerance", LP_TOL),
                           ("simplex_dual_edge_weight_strategy", 1)):
            self.highs.setOptionValue(key, value)
        self.highs.passModel(model)
        self.size = lp.n_a
        self._tick_bounds = np.asarray(lp.bounds[: lp.n_a], float).copy()
        self._fixed = 0
        self._basis = False

    def covers(self, n: int) -> bool:
        """Whether ``n`` ticks are this model's count less at most :data:`WARM_SHIFT`.

        Parameters
        ----------
        n : int
            Ticks.

        Returns
        -------
        bool
        """
        return 0 <= self.size - n <= WARM_SHIFT

    def solve(self, n: int, deadline: float, limit: float | None = None) -> FloatArray | None:
        """The ticks (x = a / a_max) of HiGHS's vertex at ``n`` ticks, or None if infeasible.

        Parameters
        ----------
        n : int
            Ticks, at most ``size`` (:meth:`covers`).
        deadline : float
            ``time.perf_counter()`` by which it must be solved.
        limit : float or None
            The configured budget, s (for the message only).

        Returns
        -------
        FloatArray or None
            ``n`` values: the LP's ticks ``size - n`` on.

        Raises
        ------
        SolverTimeLimitError
            The deadline passed before or during the solve.
        SolverFailedError
            Any other outcome (the caller solves the LP afresh: :func:`solve_lp`).
        """
        k = self.size - n
        remaining, shown = time_left(deadline, limit, n)
        span = max(k, self._fixed)
        if span:
            idx = np.arange(span)
            b = self._tick_bounds[:span].copy()
            b[:k] = 0.0
            self.highs.changeColsBounds(span, idx.astype(np.int32), b[:, 0], b[:, 1])
        self._fixed = k
        if self._basis:
            self.highs.setOptionValue("solver", "simplex")
            self.highs.setOptionValue("simplex_strategy", 1)       # dual
        # HiGHS's run clock goes on across the runs of one object: its limit is on the total
        self.highs.setOptionValue("time_limit", self.highs.getRunTime() + remaining)
        self.highs.run()
        status = self.highs.getModelStatus()
        if status == _highs.HighsModelStatus.kOptimal:
            self._basis = True
            return np.asarray(self.highs.getSolution().col_value, float)[k: self.size]
        if status == _highs.HighsModelStatus.kInfeasible:
            return None
        text = self.highs.modelStatusToString(status)
        if status == _highs.HighsModelStatus.kTimeLimit:
            raise SolverTimeLimitError("time_limit", shown, "enough time for HiGHS to finish "
                                       "the LP", f"HiGHS stopped at {n} ticks: {text}; raise "
                                       "--time-limit or lower --rate")
        raise SolverFailedError("ticks", n, "an LP HiGHS can solve", f"HiGHS: {text}")

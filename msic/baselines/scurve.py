"""The jerk-limited S-curve of industrial motion control (ruckig), as a baseline.

"Smooth it and hope": the time-optimal jerk-limited rest-to-rest move from
``ruckig`` (Berscheid & Kroeger 2021, "Jerk-limited real-time trajectory
generation with arbitrary target states"), at the same ``v_max`` and ``a_max``
as every other command, with the jerk set from the first mode so that the
acceleration's rise time is one period::

    j_max = a_max / (2 pi / w_1)

(a ramp of exactly one period is a notch at ``w_1``; where ``a_max`` is not
reached the ramps are shorter and the notch is lost -- which is the point of
the baseline: nothing here looks at the modes' residuals).

Vocabulary as in :mod:`msic.baselines.shapers`.  Ruckig's acceleration is piecewise
linear; it is represented here as a :class:`~msic.core.profile.Profile` on a fine
grid (default 10 kHz), each interval holding the mean acceleration of the
exact trajectory over it (exact velocity at every grid point, from ruckig's
phase polynomials), so residuals and simulation are shared with the other
commands.  The modal residual of that representation differs from the exact
piecewise-linear one by O((w T_fine)^2) relative (checked in the tests by
refining the grid).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from msic.core.profile import Profile
from msic.errors import DesignError, check_positive
from msic.types import FloatArray

__all__ = ["FINE_RATE", "SCurve", "jerk_from_first_mode", "scurve"]

FINE_RATE = 10_000.0


@dataclass(frozen=True)
class SCurve:
    """A ruckig trajectory: its phases (durations, jerks, and the state at each phase start)."""

    durations: FloatArray
    jerks: FloatArray
    a0: FloatArray
    v0: FloatArray
    p0: FloatArray
    a_max: float
    v_max: float
    j_max: float
    distance: float
    fine_rate: float

    @property
    def T(self) -> float:
        return float(self.durations.sum())

    @property
    def phase_starts(self) -> FloatArray:
        return np.concatenate(([0.0], np.cumsum(self.durations)))

    @property
    def switch_times(self) -> FloatArray:
        """Instants where the jerk changes (phase boundaries of nonzero length, ends included)."""
        keep = self.durations > 1e-12
        edges = self.phase_starts
        t = np.concatenate(([edges[0]], edges[1:][keep]))
        return np.unique(t)

    @property
    def v_peak(self) -> float:
        return float(np.max(np.abs(self.velocity(np.linspace(0, self.T, 2001)))))

    @property
    def a_peak(self) -> float:
        return float(np.max(np.abs(self.a0)))

    def velocity(self, t: FloatArray) -> FloatArray:
        """Exact velocity from the phase polynomials (constant outside [0, T])."""
        tt = np.clip(np.asarray(t, float), 0.0, self.T)
        k = np.clip(np.searchsorted(self.phase_starts, tt, side="right") - 1, 0,
                    self.durations.size - 1)
        s = tt - self.phase_starts[k]
        return self.v0[k] + self.a0[k] * s + 0.5 * self.jerks[k] * s**2

    @cached_property
    def profile(self) -> Profile:
        """Mean acceleration per interval of the fine grid (the last interval ends at T)."""
        n = int(np.ceil(self.T * self.fine_rate - 1e-9))
        edges = np.minimum(np.arange(n + 1) / self.fine_rate, self.T)
        edges[-1] = self.T
        v = self.velocity(edges)
        h = np.diff(edges)
        return Profile(edges, np.diff(v) / h, h=h)


def jerk_from_first_mode(a_max: float, omega_1: float) -> float:
    """j_max with a rise time 0 -> a_max of one period 2 pi / w_1.

    Parameters
    ----------
    a_max : float
        Acceleration limit, m/s^2.
    omega_1 : float
        First natural frequency w_1, rad/s.

    Returns
    -------
    float
        Jerk limit j_max, m/s^3.
    """
    return check_positive("a_max", a_max, "m/s^2") * check_positive("omega", omega_1,
                                                                     "rad/s") / (2 * np.pi)


def scurve(a_max: float, v_max: float, distance: float, j_max: float,
           fine_rate: float = FINE_RATE) -> SCurve:
    """Ruckig's time-optimal jerk-limited move from rest at 0 to rest at ``distance``.

    Parameters
    ----------
    a_max : float
        Acceleration limit, m/s^2.
    v_max : float
        Velocity limit, m/s.
    distance : float
        Move distance, m.
    j_max : float
        Jerk limit, m/s^3.
    fine_rate : float
        Rate of the grid the acceleration profile is averaged on, Hz.

    Returns
    -------
    SCurve
        The planned move.
    """
    from ruckig import InputParameter, Result, Ruckig, Trajectory

    a_max = check_positive("a_max", a_max, "m/s^2")
    v_max = check_positive("v_max", v_max, "m/s")
    d = check_positive("distance", distance, "m")
    j_max = check_positive("j_max", j_max, "m/s^3")
    fine_rate = check_positive("fine_rate", fine_rate, "Hz")
    inp = InputParameter(1)
    inp.current_position = [0.0]
    inp.current_velocity = [0.0]
    inp.current_acceleration = [0.0]
    inp.target_position = [d]
    inp.target_velocity = [0.0]
    inp.target_acceleration = [0.0]
    inp.max_velocity = [v_max]
    inp.max_acceleration = [a_max]
    inp.max_jerk = [j_max]
    traj = Trajectory(1)
    res = Ruckig(1).calculate(inp, traj)
    if res != Result.Working:
        raise DesignError("j_max", j_max, "limits ruckig can plan a move with",
                          f"ruckig returned {res}")
    prof = traj.profiles[0][0]
    return SCurve(np.asarray(prof.t, float), np.asarray(prof.j, float),
                  np.asarray(prof.a[:-1], float), np.asarray(prof.v[:-1], float),
                  np.asarray(prof.p[:-1], float), a_max, v_max, j_max, d, fine_rate)

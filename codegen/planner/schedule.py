"""The planner's gain schedule in the header: grid axes, each point's modes, the stated bound.

``--schedule H_LO,H_HI,POINTS`` (and ``--schedule-l``) stores one stage set per
operating point (:func:`msic.studies.schedule.build_schedule`) in the planner's
stage arrays, point p's from ``SCHED_FIRST[p]``; ``<p>_schedule_point`` picks the
nearest grid value on each axis of a measured h/W and l/H in 1/65536
(:func:`msic.studies.schedule.nearest`), ``<p>_plan_at`` plans on that point's
stages.  ``SCHED_RESIDUAL`` states the worst residual any planned move leaves
between grid points (amplitude * w / v, 1: an unshaped move's): the worst of the
float and the header's own integer stages on the crane model (``recheck_residual``),
rounded up to two significant digits (never above ``--schedule-bound``); ``validate``
computes it again from the integer stages on a grid twice as fine.  Designing the
schedule and bounding it on the crane model is :mod:`msic_codegen.design.schedule`'s.

Pure functions and frozen dataclasses; nothing here does I/O.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from msic.grid.stages import StageSet
from msic.studies.schedule import CELL_SAMPLES, Q16, Schedule, SchedulePoint
from msic.types import FloatArray
from msic_codegen.planner.stages import StageTables

__all__ = ["RECHECK_SAMPLES", "ScheduleTables", "round_up", "schedule_tables", "stage_sets",
           "stated_residual"]

RECHECK_SAMPLES = 2 * CELL_SAMPLES
"""``validate`` samples each interval twice as finely as the generator did."""


@dataclass(frozen=True)
class ScheduleTables:
    """The schedule as the header stores it (``freqs``/``zetas`` row-major, points x modes)."""

    h_q16: tuple[int, ...]
    l_q16: tuple[int, ...]
    n_modes: int
    freqs: tuple[float, ...]
    zetas: tuple[float, ...]
    residual: float
    default: int

    @property
    def points(self) -> int:
        """Grid points, h major."""
        return len(self.h_q16) * len(self.l_q16)

    @property
    def h_axis(self) -> tuple[float, ...]:
        """h/W of the grid."""
        return tuple(x / Q16 for x in self.h_q16)

    @property
    def l_axis(self) -> tuple[float, ...]:
        """l/H of the grid."""
        return tuple(x / Q16 for x in self.l_q16)

    def modes(self, point: int) -> tuple[FloatArray, FloatArray]:
        """The plant's modes point ``point`` was designed for: (freqs rad/s, zetas)."""
        sl = slice(point * self.n_modes, (point + 1) * self.n_modes)
        return np.asarray(self.freqs[sl]), np.asarray(self.zetas[sl])


def round_up(x: float, digits: int = 2) -> float:
    """``x`` rounded up to ``digits`` significant digits (a bound stays a bound).

    Parameters
    ----------
    x : float
        Positive.
    digits : int
        Significant digits.

    Returns
    -------
    float
    """
    if x <= 0:
        return 0.0
    e = math.floor(math.log10(x)) - digits + 1
    return math.ceil(x / 10.0**e * (1 - 1e-12)) * 10.0**e


def schedule_tables(s: Schedule, n_modes: int, default: int,
                    residual: float | None = None) -> ScheduleTables:
    """The header's schedule of ``s``.

    Parameters
    ----------
    s : Schedule
        The designed schedule.
    n_modes : int
        Plant modes per point.
    default : int
        The point ``<p>_plan`` uses.
    residual : float, optional
        The bound the header states (default: ``s.residual`` rounded up).

    Returns
    -------
    ScheduleTables
    """
    return ScheduleTables(
        tuple(round(h * Q16) for h in s.h_axis), tuple(round(x * Q16) for x in s.l_axis),
        n_modes, tuple(float(w) for p in s.points for w in p.freqs),
        tuple(float(z) for p in s.points for z in p.zetas),
        round_up(s.residual) if residual is None else residual, default)


def stated_residual(worst: float, bound: float) -> float:
    """The bound a header states for a worst residual ``worst`` within ``bound``: rounded up
    to two digits, but never above ``bound`` (which ``worst`` meets): a bound stays a bound
    and the header never states more than was asked.

    Parameters
    ----------
    worst : float
        The worst residual, at most ``bound``.
    bound : float
        ``--schedule-bound``.

    Returns
    -------
    float
    """
    return max(worst, min(round_up(worst), bound))


def stage_sets(st: StageTables, sch: ScheduleTables, rate: int) -> tuple[SchedulePoint, ...]:
    """Each point's integer stages as shapes per unit end velocity, for the bound.

    Parameters
    ----------
    st : StageTables
        The planner's stages (every point's).
    sch : ScheduleTables
        The schedule.
    rate : int
        Hz.

    Returns
    -------
    tuple of SchedulePoint
        One per grid point, h major.
    """
    from msic.core.design import design_modes

    pts = []
    for p in range(sch.points):
        js = list(st.stage_range(p))
        shapes = np.array([np.asarray(st.shape(j), float) * rate / (st.bsum(j)) for j in js])
        w, z = sch.modes(p)
        ss = StageSet(rate, design_modes(w, z), tuple(st.ns[j] for j in js), shapes,
                      np.zeros(len(js)), 0.0, 0.0, 0, 0.0)
        pts.append(SchedulePoint(sch.h_axis[p // len(sch.l_q16)],
                                 sch.l_axis[p % len(sch.l_q16)], w, z, ss))
    return tuple(pts)

"""The planner's gain schedule designed: a stage set per operating point on the crane model,
the grid searched when it misses its bound, the bound checked on the integer stages.

The tables it fills and their header form are :mod:`msic_codegen.planner.schedule`'s.
"""

from __future__ import annotations

import functools
from collections.abc import Callable

from msic.grid.stages import StageSet
from msic.studies.schedule import CELL_SAMPLES, Q16, schedule_residual
from msic.types import FloatArray
from msic_codegen.planner.schedule import (
    RECHECK_SAMPLES,
    ScheduleTables,
    schedule_tables,
    stage_sets,
    stated_residual,
)
from msic_codegen.planner.stages import StageTables
from msic_codegen.spec.table_spec import PlantModes, TableSpec

__all__ = ["MAX_POINTS_SEARCHED", "design_schedule", "recheck_residual"]

MAX_POINTS_SEARCHED = 64
"""A grid that misses its bound: the error names a count of h points up to this that meets
it (bisected between the grid's and this), or says that none does."""

def recheck_residual(st: StageTables, sch: ScheduleTables, rate: int,
                     per_cell: int = RECHECK_SAMPLES,
                     model_at: Callable[[float, float], tuple[FloatArray, FloatArray]] | None = None
                     ) -> tuple[float, tuple[float, float]]:
    """The worst residual between grid points from the header's integer stages, the crane model.

    Parameters
    ----------
    st : StageTables
        The planner's stages (every point's).
    sch : ScheduleTables
        The schedule.
    rate : int
        Hz.
    per_cell : int
        Samples per interval.
    model_at : callable, optional
        (h/W, l/H) -> the crane model's modes (default: computed; the generator passes
        the ones it already has).

    Returns
    -------
    (float, (float, float))
        The bound and its (h/W, l/H).
    """
    def plant_at(h: float, lv: float) -> tuple[FloatArray, FloatArray]:
        m = PlantModes(h, lv, sch.n_modes).model()
        return m.freqs, m.zetas

    return schedule_residual(stage_sets(st, sch, rate), sch.h_axis, sch.l_axis,
                             model_at or plant_at, per_cell)


def _fewer_points(spec: TableSpec, have: int, residual: Callable[[int], float],
                  say: Callable[[str], None]) -> str:
    """The hint of a grid that misses its bound: a number of h points up to
    :data:`MAX_POINTS_SEARCHED` that meets it (the largest tried first, then bisected:
    a handful of builds, not one per count), or that none does."""
    assert spec.schedule is not None
    lo, hi, bound = spec.schedule[0], spec.schedule[1], spec.schedule_bound
    if have >= MAX_POINTS_SEARCHED:
        return "; a denser grid, a robust variant (--robust zvd) or a lower --stage-gain helps"
    top = residual(MAX_POINTS_SEARCHED)
    say(f"schedule: {MAX_POINTS_SEARCHED} points leave {top:.3g}")
    if top > bound:
        return (f"; no grid of up to {MAX_POINTS_SEARCHED} points does ({MAX_POINTS_SEARCHED} "
                f"leave {top:.3g}): a robust variant (--robust zvd) or a lower --stage-gain "
                "helps")
    fail, ok, ok_res = have, MAX_POINTS_SEARCHED, top
    while ok - fail > 1:
        k = (fail + ok) // 2
        r = residual(k)
        say(f"schedule: {k} points leave {r:.3g}")
        if r <= bound:
            ok, ok_res = k, r
        else:
            fail = k
    return f"; {ok} points over h/W {lo:g}..{hi:g} leave {ok_res:.3g}"


def design_schedule(spec: TableSpec, progress: Callable[[str], None] | None = None
                    ) -> tuple[StageSet, StageTables, ScheduleTables]:
    """The planner's stages at every grid point of ``spec.schedule`` / ``spec.schedule_l``.

    Parameters
    ----------
    spec : TableSpec
        With ``distance_range`` and a schedule.
    progress : callable, optional
        Told of each grid built while a grid that misses its bound is searched.

    Returns
    -------
    (StageSet, StageTables, ScheduleTables)
        The default point's stage set (for the summary), every point's stages
        joined, the schedule.

    Raises
    ------
    InputError
        An axis out of the crane model's range, or a grid whose worst residual
        between points is above ``spec.schedule_bound`` (the message names the
        h points that meet it, where some up to :data:`MAX_POINTS_SEARCHED` do).
    """
    from msic.errors import InputError
    from msic.io.spec import DesignSpec
    from msic.plant.model.crane import RATIOS
    from msic.studies.schedule import build_schedule, grid_axis, nearest
    from msic_codegen.planner.stages import encode_stages, join_stages

    assert spec.distance_range is not None
    pm = spec.plant
    say = progress or (lambda _: None)

    @functools.cache
    def model_at(h: float, lv: float) -> tuple[FloatArray, FloatArray]:
        # kept: the integer stages' bound below samples the same points again
        m = PlantModes(h, lv, pm.n_modes).model()
        return m.freqs, m.zetas

    def design(w: FloatArray, z: FloatArray) -> object:
        return DesignSpec(tuple(float(x) for x in w), tuple(float(x) for x in z), spec.robust,
                          spec.zvd_modes, spec.band, spec.ei_modes).modes()

    def axis(name: str, given: tuple[float, float, int] | None, nominal: float,
             key: str) -> tuple[float, ...]:
        if given is None:
            return (round(nominal * Q16) / Q16,)
        return grid_axis(name, given[0], given[1], int(given[2]), RATIOS[key])

    h_axis = axis("schedule", spec.schedule, pm.h_over_w, "h_over_w")
    l_axis = axis("schedule_l", spec.schedule_l, pm.l_over_h, "l_over_h")
    args = (spec.rate, spec.a_max, spec.v_max, *spec.distance_range)
    sched = build_schedule(design, model_at, h_axis, l_axis, *args,  # type: ignore[arg-type]
                           gain_max=spec.stage_gain)
    if sched.residual > spec.schedule_bound:
        say(f"schedule: {len(h_axis)}x{len(l_axis)} points leave {sched.residual:.3g} > "
            f"--schedule-bound {spec.schedule_bound:g}; looking for a grid that meets it")
        hint = ""
        if spec.schedule is not None and len(l_axis) == 1:
            hint = _fewer_points(spec, len(h_axis), lambda k: build_schedule(
                design, model_at, grid_axis("schedule", spec.schedule[0], spec.schedule[1], k,
                                            RATIOS["h_over_w"]),  # type: ignore[arg-type]
                l_axis, *args, gain_max=spec.stage_gain).residual, say)
        h, lv = sched.worst_at
        raise InputError("schedule", f"{len(h_axis)}x{len(l_axis)} points", "a grid whose worst "
                         f"residual between points is at most --schedule-bound "
                         f"{spec.schedule_bound:g}", f"this one leaves {sched.residual:.3g} of an "
                         f"unshaped move's at h/W={h:.4g}, l/H={lv:.4g}{hint}")
    c = spec.counts_per_m
    parts = [encode_stages(p.stages, c, spec.a_max, spec.v_max) for p in sched.points]
    default = nearest(h_axis, pm.h_over_w) * len(l_axis) + nearest(l_axis, pm.l_over_h)
    joined = join_stages(parts)
    # the bound the header states holds for its integer stages too, which validate samples
    # (a one-point grid: 1.4e-15 from the float stages, 3.5e-13 from the integer ones)
    tables = schedule_tables(sched, pm.n_modes, default)
    worst, (h, lv) = recheck_residual(joined, tables, spec.rate, CELL_SAMPLES, model_at)
    worst = max(worst, sched.residual)
    if worst > spec.schedule_bound:
        raise InputError("schedule", f"{len(h_axis)}x{len(l_axis)} points", "a grid whose worst "
                         f"residual between points is at most --schedule-bound "
                         f"{spec.schedule_bound:g}", f"its integer stages leave {worst:.3g} of "
                         f"an unshaped move's at h/W={h:.4g}, l/H={lv:.4g}")
    tables = schedule_tables(sched, pm.n_modes, default,
                             stated_residual(worst, spec.schedule_bound))
    return sched.points[default].stages, joined, tables

"""The C harness ``validate --compile`` and ``--target`` build: it prints what the header plays.

``templates/harness.c.j2``: the header's CRC as C computes it, every setpoint
of the table's player and per-tick tables, and, with a planner
(``--distance-range``), the moves of :func:`msic_codegen.verify.planner_check.planner_distances`
as :mod:`msic_codegen.verify.planner_check` reads them.

``templates/planner_safety.c.j2`` (:func:`render_safety_harness`): the planner on
zeroed, random, corrupted and raced states under a loop budget per call
(:func:`msic_codegen.verify.safety_check.check_safety` judges it; issue 28 item 1).

Pure functions; nothing here does I/O.
"""

from __future__ import annotations

from msic_codegen.header.render import c_int, c_lines, header_context, jinja_template
from msic_codegen.spec.table import DriveTable

__all__ = ["SAFETY_SPIN_CAP", "render_harness", "render_safety_harness"]


def render_harness(tab: DriveTable, header_path: str) -> str:
    """A C program that prints the header's CRC and every setpoint, for --compile.

    Parameters
    ----------
    tab : DriveTable
        The table the header holds.
    header_path : str
        Where the program includes it from.

    Returns
    -------
    str
        The C source.
    """
    ctx = header_context(tab, [])
    ctx["header_path"] = header_path.replace("\\", "/").replace('"', '\\"')
    ctx["images"] = []                   # (a planner without a schedule: below)
    if tab.stages is not None:
        from msic_codegen.planner import stages as pl
        from msic_codegen.verify.planner_check import (
            FULL_MOVES,
            min_ticks_cases,
            planner_distances,
        )
        from msic_codegen.verify.stop_check import stop_cases

        inside, outside = planner_distances(tab.stages)
        ctx.update(planner_inside=inside, planner_outside=outside, full_moves=FULL_MOVES,
                   min_ticks=min_ticks_cases(tab.stages), stops=stop_cases(tab.stages),
                   hash_seed=pl.HASH_SEED, hash_mul=pl.HASH_MUL,
                   planner_lines=c_lines([f"(-{-d - 1} - 1)" if d == -2**31 else c_int(d)
                                         for d in inside + outside], 8))
        if tab.schedule is not None:
            from msic_codegen.verify.planner_check import schedule_probes

            ctx["probes"] = schedule_probes(tab.schedule)
        else:
            from msic_codegen.verify.image_check import image_cases, image_distances

            ctx["images"] = [{"size": len(data), "lines": c_lines(
                [f"0x{x:02X}" for x in data], 16)} for _, data, _ in image_cases(tab)]
            ctx["image_d"] = [c_int(d) for d in image_distances(tab.stages)]
    return jinja_template("harness.c.j2").render(ctx)


SAFETY_SPIN_CAP = 100_000
"""Loop iterations one call of the header may make in the safety harness (then: hung)."""


def render_safety_harness(tab: DriveTable, header_path: str, random_n: int, flips_n: int,
                          race_n: int, has_axis: bool = True) -> str:
    """A C program that plays the planner on zeroed, random, corrupted and raced states.

    ``templates/planner_safety.c.j2``: every loop of the header counts against
    :data:`SAFETY_SPIN_CAP` iterations per call (a call past it is reported hung,
    not waited for), and what it prints is judged by
    :func:`msic_codegen.verify.safety_check.check_safety`.

    Parameters
    ----------
    tab : DriveTable
        The table the header holds (with a planner).
    header_path : str
        Where the program includes it from.
    random_n : int
        Moves (and axes) of random bytes, and bit flips of a playing move.
    flips_n : int
        Playing moves with one bit flipped.
    race_n : int
        Seeds of each race (a plan into the played move; plan_spare and commit).
    has_axis : bool
        Whether the header has the double-buffered handover (``<p>_commit``).

    Returns
    -------
    str
        The C source.
    """
    ctx = header_context(tab, [])
    ctx.update(header_path=header_path.replace("\\", "/").replace('"', '\\"'),
               random_n=int(random_n), flips_n=int(flips_n), race_n=int(race_n),
               has_axis=has_axis, spin_cap=SAFETY_SPIN_CAP)
    return jinja_template("planner_safety.c.j2").render(ctx)

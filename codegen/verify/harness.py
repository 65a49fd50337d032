"""The C harness ``validate --compile`` and ``--target`` build: it prints what the header plays.

``templates/harness.c.j2``: the header's CRC as C computes it, every setpoint
of the table's player and per-tick tables, and, with a planner
(``--distance-range``), the moves of :func:`msic_codegen.verify.planner_check.planner_distances`
as :mod:`msic_codegen.verify.planner_check` reads them.

Pure functions; nothing here does I/O.
"""

from __future__ import annotations

from msic_codegen.header.render import c_int, c_lines, header_context, jinja_template
from msic_codegen.spec.table import DriveTable

__all__ = ["render_harness"]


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
    if tab.stages is not None:
        from msic_codegen.planner import stages as pl
        from msic_codegen.verify.planner_check import FULL_MOVES, planner_distances

        inside, outside = planner_distances(tab.stages)
        ctx.update(planner_inside=inside, planner_outside=outside, full_moves=FULL_MOVES,
                   hash_seed=pl.HASH_SEED, hash_mul=pl.HASH_MUL,
                   planner_lines=c_lines([f"(-{-d - 1} - 1)" if d == -2**31 else c_int(d)
                                         for d in inside + outside], 8))
        if tab.schedule is not None:
            from msic_codegen.verify.planner_check import schedule_probes

            ctx["probes"] = schedule_probes(tab.schedule)
    return jinja_template("harness.c.j2").render(ctx)

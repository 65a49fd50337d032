"""The planner's part of the header: its macros and arrays (``templates/planner.h.j2`` plays them).

Pure functions; nothing here does I/O.
"""

from __future__ import annotations

from msic_codegen.planner.schedule import ScheduleTables
from msic_codegen.planner.stages import VLIM_SHIFT, StageTables

__all__ = ["schedule_entries", "stage_entries"]


def _lines(values: list[str], per_line: int) -> list[str]:
    return [", ".join(values[i:i + per_line]) + "," for i in range(0, len(values), per_line)]


def stage_entries(st: StageTables, P: str) -> tuple[list[dict[str, str]], list[dict[str, object]]]:
    """The macros and arrays of the planner's stages, as :func:`header_context` lists them.

    Parameters
    ----------
    st : StageTables
        The stages.
    P : str
        The upper-case prefix.

    Returns
    -------
    (list of dict, list of dict)
        Macros (name, value, comment) and arrays (ctype, name, size, comment, lines).
    """
    macros = [
        {"name": "STAGES", "value": str(len(st.ns)), "comment": "stored stages"},
        {"name": "DIST_MIN", "value": str(st.dist_min),
         "comment": "smallest |distance| the planner takes, counts"},
        {"name": "DIST_MAX", "value": str(st.dist_max),
         "comment": "largest |distance| the planner takes, counts"},
        {"name": "VLIM_SHIFT", "value": str(VLIM_SHIFT),
         "comment": "STAGE_VLIM in 2^-VLIM_SHIFT count/tick"},
    ]
    arrays: list[dict[str, object]] = [
        {"ctype": "int32_t", "name": "STAGE_N", "size": f"{P}_STAGES",
         "comment": "ticks per step of each stage", "lines": _lines([str(n) for n in st.ns], 8)},
        {"ctype": "int64_t", "name": "STAGE_B", "size": f"{P}_STAGES * {P}_M",
         "comment": "stage shapes, row by row (steps per unit end velocity, scaled)",
         "lines": _lines([f"INT64_C({x})" for x in st.shapes], 3)},
        {"ctype": "int64_t", "name": "STAGE_VLIM", "size": f"{P}_STAGES",
         "comment": "end-velocity limit of each stage, 2^-VLIM_SHIFT count/tick",
         "lines": _lines([f"INT64_C({x})" for x in st.vlim], 3)},
    ]
    return macros, arrays


def schedule_entries(sc: ScheduleTables, first: tuple[int, ...],
                     P: str) -> tuple[list[dict[str, str]], list[dict[str, object]]]:
    """The macros and arrays of the planner's schedule (``--schedule``).

    Parameters
    ----------
    sc : ScheduleTables
        The schedule.
    first : tuple of int
        Each point's first stage (and the end).
    P : str
        The upper-case prefix.

    Returns
    -------
    (list of dict, list of dict)
        As :func:`stage_entries`.
    """
    macros = [
        {"name": "SCHED_NH", "value": str(len(sc.h_q16)), "comment": "grid values of h/W"},
        {"name": "SCHED_NL", "value": str(len(sc.l_q16)), "comment": "grid values of l/H"},
        {"name": "SCHED_POINTS", "value": f"({P}_SCHED_NH * {P}_SCHED_NL)",
         "comment": "operating points, h major"},
        {"name": "SCHED_MODES", "value": str(sc.n_modes),
         "comment": "plant modes per point (SCHED_FREQS)"},
        {"name": "SCHED_DEFAULT", "value": str(sc.default),
         "comment": "the point <p>_plan() uses (nearest the nominal h/W, l/H)"},
        {"name": "SCHED_RESIDUAL", "value": repr(sc.residual),
         "comment": "worst residual of any planned move between grid points (1: unshaped)"},
    ]
    n = f"({P}_SCHED_POINTS * {P}_SCHED_MODES)"
    arrays: list[dict[str, object]] = [
        {"ctype": "int32_t", "name": "SCHED_H_Q16", "size": f"{P}_SCHED_NH",
         "comment": "grid values of h/W, 1/65536", "lines": _lines([str(x) for x in sc.h_q16], 8)},
        {"ctype": "int32_t", "name": "SCHED_L_Q16", "size": f"{P}_SCHED_NL",
         "comment": "grid values of l/H, 1/65536", "lines": _lines([str(x) for x in sc.l_q16], 8)},
        {"ctype": "int32_t", "name": "SCHED_FIRST", "size": f"({P}_SCHED_POINTS + 1)",
         "comment": "first stage of each point (and the end)",
         "lines": _lines([str(x) for x in first], 8)},
        {"ctype": "double", "name": "SCHED_FREQS", "size": n,
         "comment": "the plant's modes at each point, rad/s", "lines":
         _lines([repr(x) for x in sc.freqs], 4)},
        {"ctype": "double", "name": "SCHED_ZETAS", "size": n,
         "comment": "their damping ratios", "lines": _lines([repr(x) for x in sc.zetas], 4)},
    ]
    return macros, arrays

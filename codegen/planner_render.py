"""The planner's part of the header: its macros and arrays (``templates/planner.h.j2`` plays them).

Pure functions; nothing here does I/O.
"""

from __future__ import annotations

from msic_codegen.planner import VLIM_SHIFT, StageTables

__all__ = ["stage_entries"]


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

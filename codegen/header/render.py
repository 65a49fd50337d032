"""The drive table as a C header, from the jinja2 templates in ``templates/``.

Floats are written with Python's ``repr`` (shortest text that reads back as the
same double), so a C compiler and :mod:`msic_codegen.header.reader` both recover every bit;
nothing time- or machine-dependent goes in, so the same inputs give the same bytes.
"""

from __future__ import annotations

from functools import cache
from typing import Any

import jinja2
import numpy as np

from msic.errors import TableError
from msic_codegen.header.planner_render import schedule_entries, stage_entries
from msic_codegen.planner.image import prefix_hash
from msic_codegen.spec.choices import QUANTIZE_MODES, UNITS, header_note, quantize_mode
from msic_codegen.spec.table import DriveTable, bound_items
from msic_codegen.spec.version import __version__

__all__ = ["END_MARKER", "OPTIONS_LABEL", "c_double", "c_int", "c_lines", "command_name",
           "comment_block", "header_context", "jinja_template", "render_header", "render_library",
           "template_text"]

END_MARKER = "/* end of msic drive table */"
OPTIONS_LABEL = "other options"
"""The comment line of the options no macro carries (``service.recorded_options``)."""


def template_text(name: str) -> str:
    """A template's source, from the package ``msic_codegen.templates`` (``templates/``).

    Parameters
    ----------
    name : str
        File name in ``templates/``.

    Returns
    -------
    str
        Its text.
    """
    from importlib.resources import files

    return files("msic_codegen.templates").joinpath(name).read_text(encoding="utf-8")


@cache
def jinja_template(name: str) -> jinja2.Template:
    """The template ``name`` of ``templates/`` (strict: an undefined variable is an error).

    Parameters
    ----------
    name : str
        File name.

    Returns
    -------
    jinja2.Template
    """
    env = jinja2.Environment(loader=jinja2.FunctionLoader(lambda n: template_text(n)),
                             undefined=jinja2.StrictUndefined, autoescape=False,
                             trim_blocks=True, lstrip_blocks=True, keep_trailing_newline=True)
    return env.get_template(name)


def c_double(x: float) -> str:
    """Exact double literal (repr round-trips; always has '.' or 'e').

    Parameters
    ----------
    x : float
        The value.

    Returns
    -------
    str
        C source, negative values parenthesized.

    Raises
    ------
    TableError
        ``x`` is not finite.
    """
    s = repr(float(x))
    if s in ("inf", "-inf", "nan"):
        raise TableError("value", s, "a finite number (a drive table holds no inf or nan)")
    return f"({s})" if s.startswith("-") else s


def c_int(x: int) -> str:
    """An integer literal, negative values parenthesized (safe inside any macro).

    Parameters
    ----------
    x : int
        The value.

    Returns
    -------
    str
        Its C literal, e.g. ``"42"`` or ``"(-3)"``.
    """
    return f"({int(x)})" if int(x) < 0 else str(int(x))


def c_lines(values: list[str], per_line: int) -> list[str]:
    """Initializer lines of ``per_line`` values each (``["0"]`` for none).

    Parameters
    ----------
    values : list of str
        C literals.
    per_line : int
        Values per line.

    Returns
    -------
    list of str
    """
    return [", ".join(values[i:i + per_line]) + ","
            for i in range(0, len(values), per_line)] or ["0"]


def _float_list(a: Any) -> list[str]:
    return [repr(v) for v in np.asarray(a, dtype=float).tolist()]


def _int_list(a: Any) -> list[str]:
    return [str(v) for v in np.asarray(a, dtype=np.int64).tolist()]


def _units_text(tab: DriveTable) -> dict[str, str]:
    if tab.units == "counts":
        return {"pos_unit": "counts", "vel_unit": "counts/s", "acc_unit": "counts/s^2"}
    return {"pos_unit": "m", "vel_unit": "m/s", "acc_unit": "m/s^2"}


def header_context(tab: DriveTable, comment_lines: list[str]) -> dict[str, Any]:
    """Everything the template needs; macro and array names match :meth:`DriveTable.crc_items`.

    Parameters
    ----------
    tab : DriveTable
        The table.
    comment_lines : list of str
        The design record for the header's top comment (:func:`comment_block`).

    Returns
    -------
    dict
        The template's variables.
    """
    P, p = tab.prefix.upper(), tab.prefix.lower()
    u = _units_text(tab)
    is_int = tab.dtype == "int32"
    macros: list[dict[str, str]] = [
        {"name": "GENERATOR", "value": f'"msic-codegen {tab.version}"', "comment": ""},
        {"name": "UNITS", "value": f'"{tab.units}"', "comment": header_note(UNITS)},
        {"name": "TYPE", "value": f'"{tab.dtype}"', "comment": ""},
        {"name": "FORMAT", "value": f'"{tab.format}"', "comment": ""},
        {"name": "QUANTIZE", "value": f'"{tab.quantize}"', "comment": header_note(QUANTIZE_MODES)},
        {"name": "ROBUST", "value": f'"{tab.robust}"', "comment": ""},
        {"name": "RATE_HZ", "value": c_int(tab.rate), "comment": "drive sample rate, Hz"},
        {"name": "TICK_S", "value": c_double(1.0 / tab.rate), "comment": "1 / RATE_HZ, s"},
        {"name": "M", "value": c_int(tab.m), "comment": "number of steps"},
        {"name": "N_MODES", "value": c_int(len(tab.freqs)),
         "comment": "modes of the system (the first N_MODES of FREQS)"},
        {"name": "N_FREQS", "value": c_int(len(tab.all_freqs)),
         "comment": "design frequencies (modes, then EI's virtual ones)"},
        {"name": "STEP_TICKS", "value": c_int(tab.step_ticks),
         "comment": "ticks per step (0: unequal steps, see STEP_LEN)"},
        {"name": "TICKS_ACCEL", "value": c_int(tab.ticks_accel),
         "comment": "acceleration stage (and deceleration stage), ticks"},
        {"name": "TICKS_CRUISE", "value": c_int(tab.ticks_cruise), "comment": "cruise, ticks"},
        {"name": "TICKS_TOTAL", "value": c_int(tab.ticks_total),
         "comment": "whole move, ticks; setpoints k = 0..TICKS_TOTAL"},
        {"name": "TAU_A_S", "value": c_double(tab.tau_a), "comment": "TICKS_ACCEL / RATE_HZ, s"},
        {"name": "T_S", "value": c_double(tab.T), "comment": "TICKS_TOTAL / RATE_HZ, s"},
        {"name": "A_MAX", "value": c_double(tab.a_max), "comment": "acceleration limit, m/s^2"},
        {"name": "V_MAX", "value": c_double(tab.v_max), "comment": "velocity limit, m/s"},
        {"name": "DISTANCE", "value": c_double(tab.distance), "comment": "move distance, m"},
        {"name": "V_CRUISE", "value": c_double(tab.v_cruise), "comment": "cruise velocity, m/s"},
        {"name": "COUNTS_PER_M", "value": c_double(tab.counts_per_m),
         "comment": "drive counts per metre"},
    ]
    if is_int:
        macros += [
            {"name": "Q_SCALE", "value": f"INT64_C({tab.q_scale})",
             "comment": "Q: ACCEL_Q in 1/Q count/tick^2, velocity 1/Q count/tick"},
            {"name": "TARGET_COUNTS", "value": c_int(tab.target_counts),
             "comment": "final position setpoint, counts"},
        ]
    macros += [{"name": k, "value": c_double(v), "comment": c} for k, v, c in bound_items(tab)]
    if tab.samples is not None and is_int:
        macros += [
            {"name": "VEL_DIV", "value": c_int(tab.samples.vel_div),
             "comment": "VEL[k] / VEL_DIV = velocity feed-forward, count/s"},
            {"name": "ACC_DIV", "value": c_int(tab.samples.acc_div),
             "comment": "ACC[k] / ACC_DIV = acceleration feed-forward, count/s^2"},
        ]
    st = tab.stages
    stage_macros, stage_arrays = stage_entries(st, P) if st is not None else ([], [])
    if st is not None and tab.schedule is not None:
        more = schedule_entries(tab.schedule, st.first, P)
        stage_macros, stage_arrays = stage_macros + more[0], stage_arrays + more[1]
    macros += stage_macros
    macros.append({"name": "CRC32", "value": f"0x{tab.crc32():08X}u",
                   "comment": "CRC-32 of the table data; check with "
                              f"{p}_table_crc32() at boot"})

    arrays = [
        {"ctype": "double", "name": "FREQS", "size": f"{P}_N_FREQS",
         "comment": "design frequencies, rad/s", "lines": c_lines(_float_list(tab.all_freqs), 4)},
        {"ctype": "double", "name": "ZETAS", "size": f"{P}_N_FREQS",
         "comment": "their damping ratios", "lines": c_lines(_float_list(tab.all_zetas), 4)},
        {"ctype": "int32_t", "name": "STEP_LEN", "size": f"{P}_M",
         "comment": "ticks per step", "lines": c_lines(_int_list(tab.step_lengths), 8)},
    ]
    if is_int:
        arrays.append({"ctype": "int32_t", "name": "ACCEL_Q", "size": f"{P}_M",
                       "comment": "step accelerations, 1/Q_SCALE count/tick^2 (Eq. 2's A_k)",
                       "lines": c_lines(_int_list(tab.accel_table), 4)})
    else:
        arrays.append({"ctype": "double", "name": "ACCEL", "size": f"{P}_M",
                       "comment": f"step accelerations, {u['acc_unit']} (Eq. 2's A_k)",
                       "lines": c_lines(_float_list(tab.accel_table), 4)})
    arrays += stage_arrays
    if tab.samples is not None:
        n = f"({P}_TICKS_TOTAL + 1)"
        if is_int:
            specs = [("POS", "position setpoints, counts", tab.samples.pos),
                     ("VEL", "velocity feed-forward, 1/VEL_DIV count/s", tab.samples.vel),
                     ("ACC", "acceleration feed-forward, 1/ACC_DIV count/s^2", tab.samples.acc)]
            for name, com, arr in specs:
                arrays.append({"ctype": "int32_t", "name": name, "size": n, "comment": com,
                               "lines": c_lines(_int_list(arr), 10)})
        else:
            specs = [("POS", f"position setpoints, {u['pos_unit']}", tab.samples.pos),
                     ("VEL", f"velocity feed-forward, {u['vel_unit']}", tab.samples.vel),
                     ("ACC", f"acceleration (held over the tick), {u['acc_unit']}",
                      tab.samples.acc)]
            for name, com, arr in specs:
                arrays.append({"ctype": "double", "name": name, "size": n, "comment": com,
                               "lines": c_lines(_float_list(arr), 4)})
    for m in macros:
        head = f"#define {P}_{m['name']} {m['value']}"
        m["line"] = f"{head:<44} /* {m['comment']} */" if m["comment"] else head
    sizes = {a["name"]: a["size"] for a in arrays}
    crc_items = [{"kind": k, "name": name, "size": sizes.get(name, "")}
                 for k, name, _ in tab.crc_items()]
    return {
        "P": P, "p": p, "guard": f"{P}_DRIVE_TABLE_H", "version": tab.version,
        "comment_lines": comment_lines, "macros": macros, "arrays": arrays,
        "crc_items": crc_items, "dtype": tab.dtype, "quantize": tab.quantize,
        "title": quantize_mode(tab.quantize).title,
        "ends_exactly": quantize_mode(tab.quantize).ends_exactly,
        "has_steps": tab.format in ("steps", "both"),
        "has_samples": tab.samples is not None,
        "has_planner": st is not None,
        "has_schedule": tab.schedule is not None,
        "image_prefix_hash": f"0x{prefix_hash(tab.prefix):08X}",
        "accel_name": "ACCEL_Q" if is_int else "ACCEL",
        "acc_ctype": "int32_t" if is_int else "double",
        "acc_zero": "0" if is_int else "0.0",
        "sample_ctype": "int32_t" if is_int else "double",
        "units_text": f"positions in {u['pos_unit']}",
        "split_source": None,
        **u,
    }


def render_header(tab: DriveTable, comment_lines: list[str] | None = None) -> str:
    """The header text (deterministic: same table and comments, same bytes).

    Parameters
    ----------
    tab : DriveTable
        The table.
    comment_lines : list of str, optional
        The design record for its top comment.

    Returns
    -------
    str
        The C header.
    """
    return jinja_template("drive_table.h.j2").render(header_context(tab, comment_lines or []))


def render_library(tab: DriveTable, comment_lines: list[str] | None, header_name: str,
                   source_name: str) -> tuple[str, str]:
    """The split form: a header that declares the tables ``extern`` and a source that
    defines them once (two files including the header share one copy).

    Parameters
    ----------
    tab : DriveTable
        The table.
    comment_lines : list of str or None
        The design record for the header's top comment.
    header_name, source_name : str
        The two files' names (the source includes the header by name; the header
        names the source in ``<PREFIX>_TABLES_SOURCE``).

    Returns
    -------
    (str, str)
        The header text and the source text.
    """
    ctx = header_context(tab, comment_lines or [])
    ctx.update(split_source=source_name, header_name=header_name)
    return (jinja_template("drive_table.h.j2").render(ctx),
            jinja_template("drive_table.c.j2").render(ctx))


def command_name(quantize: str, robust: str) -> str:
    """What the table plays: 'MSIC-ZV', or 'optimal digital (ZVD rows)'.

    Parameters
    ----------
    quantize, robust : str
        :data:`msic_codegen.spec.choices.QUANTIZE_MODES` and robust variant names.

    Returns
    -------
    str
        The command's name.
    """
    return quantize_mode(quantize).command.format(robust=robust.upper())


def comment_block(tab: DriveTable, record: dict[str, Any]) -> list[str]:
    """The human-readable design record written at the top of the header.

    Parameters
    ----------
    tab : DriveTable
        The table.
    record : dict
        Figures beyond the table itself (continuous design, residuals,
        quantization cost, notes), as :func:`msic_codegen.design.service.generate` computes them.

    Returns
    -------
    list of str
        The comment's lines.
    """
    f = ", ".join(f"{w:.10g}" for w in tab.freqs)
    z = ", ".join(f"{x:.6g}" for x in tab.zetas)
    lines = [
        "Design inputs",
        f"  modes (rad/s)        {f}",
        f"  damping ratios       {z}",
    ]
    if tab.virtual:
        lines.append("  EI virtual (rad/s)   " + ", ".join(f"{w:.10g}" for w in tab.virtual))
    mode = quantize_mode(tab.quantize)
    lines += [
        f"  {mode.command_label:<21}{command_name(tab.quantize, tab.robust)} ({tab.m} steps)",
        f"  a_max, v_max         {tab.a_max:.10g} m/s^2, {tab.v_max:.10g} m/s",
        f"  distance             {tab.distance:.10g} m"
        + (f" ({tab.target_counts} counts at {tab.counts_per_m:.10g} counts/m)"
           if tab.units == "counts" or tab.dtype == "int32" else ""),
        f"  drive rate           {tab.rate} Hz; units {tab.units}, type {tab.dtype}, "
        f"format {tab.format}, quantize {tab.quantize}",
    ]
    if record.get("options"):
        # what the macros do not carry: msic_codegen.design.regenerate reads it back
        lines.append(f"  {OPTIONS_LABEL:<21}{record['options']}")
    lines += [
        "",
        "Design results",
        f"  steps                {tab.m} x {tab.step_ticks} ticks" if tab.step_ticks else
        "  steps                " + ", ".join(str(x) for x in tab.step_lengths) + " ticks",
        f"  tau_a                {tab.tau_a:.10g} s ({tab.ticks_accel} ticks)",
        f"  cruise               {tab.ticks_cruise / tab.rate:.10g} s ({tab.ticks_cruise} "
        f"ticks) at v_cruise = {tab.v_cruise:.12g} m/s",
        f"  T                    {tab.T:.10g} s ({tab.ticks_total} ticks)",
    ]
    amps = [f"{a:.9f}" for a in tab.accel]
    for i in range(0, len(amps), 5):
        lines.append(("  A_k (m/s^2)          " if i == 0 else " " * 23)
                     + ", ".join(amps[i:i + 5]) + ("," if i + 5 < len(amps) else ""))
    if "tau_a_continuous" in record:
        lines.append(f"  continuous MSIC      tau_a = {record['tau_a_continuous']:.10g} s, "
                     f"T = {record['T_continuous']:.10g} s")
        lines.append(
            f"  against it           {record['cost_ticks']:+.4f} ticks (the optimal digital "
            "command is the shortest at rest on this grid)" if mode.shortest else
            f"  grid cost            {record['cost_ticks']:.4f} ticks "
            f"(bound: {tab.m} steps -> at most ceil(T rate) + {tab.m})")
    if "residual" in record:
        lines += ["", "Predicted residual per mode after the move (amplitude * w / v_cruise: the",
                  "fraction of an unshaped velocity step's; modal model at the table's rate)",
                  "  w (rad/s)        this table     " + (f"{record['alt_name']} version"
                                                         if "residual_alt" in record else "")]
        rr = record.get("residual_alt") or [None] * len(tab.freqs)
        for w, r, r2 in zip(tab.freqs, record["residual"], rr, strict=True):
            lines.append(f"  {w:<14.8g}  {r:.3e}      " + ("" if r2 is None else f"{r2:.3e}"))
    lines += record.get("notes", [])
    lines += ["", f"Generator: msic-codegen {__version__} ({mode.source})"]
    return lines

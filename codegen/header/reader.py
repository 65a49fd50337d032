"""Read a generated header back, without a compiler, and verify it.

The header's macros and ``static const`` arrays are parsed with regular
expressions (the generator writes one construct per line, floats as exact
``repr`` literals), rebuilt into a :class:`msic_codegen.spec.table.DriveTable`, and
checked: the end marker (truncation), the CRC-32 of the table data against
``<P>_CRC32``, and that the tick counts agree with each other.
"""

from __future__ import annotations

import re
from collections.abc import Collection
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from msic.core.robust import ROBUST_VARIANTS
from msic.errors import TableError
from msic.grid.tick_timing import MAX_PLAYBACK_TICKS
from msic_codegen.encoding.counts import INT32_MAX
from msic_codegen.header.render import END_MARKER
from msic_codegen.planner.schedule import ScheduleTables
from msic_codegen.planner.stages import VLIM_SHIFT, StageTables
from msic_codegen.spec.choices import QUANTIZE_MODES, TABLE_FORMATS, TABLE_TYPES, UNITS
from msic_codegen.spec.table import DriveTable, SampleTables, replace_table

__all__ = ["HEADER_ALLOWED", "header_text", "merge_source", "parse_header", "read_header",
           "tables_source"]

HEADER_ALLOWED = "a complete, unmodified msic-codegen header"
"""What every :class:`~msic.errors.TableError` of the reader says is allowed."""


def _bad(problem: str, source: str = "<text>") -> TableError:
    """The reader's error: ``header=<source>: <allowed> (<problem>)``; ``hint`` is the problem."""
    return TableError("header", source, HEADER_ALLOWED, problem)


_GEN = re.compile(r'^#define (\w+)_GENERATOR "msic-codegen ([^"]*)"', re.M)


def _macro_re(P: str) -> re.Pattern[str]:
    return re.compile(rf"^#define {P}_(\w+) (.*?)\s*(?:/\*.*\*/)?\s*$", re.M)


def _array_re(P: str) -> re.Pattern[str]:
    return re.compile(rf"^static const (\w+) {P}_(\w+)\[[^\]]*\] = \{{(.*?)\}};", re.M | re.S)


def _int(name: str, text: str) -> int:
    t = text.strip()
    while t.startswith("(") and t.endswith(")"):
        t = t[1:-1].strip()
    m = re.fullmatch(r"INT64_C\((.*)\)", t)
    if m:
        t = m.group(1).strip()
    try:
        if re.fullmatch(r"0[xX][0-9a-fA-F]+[uU]?", t):
            return int(t.rstrip("uU"), 16)
        return int(t)
    except ValueError:
        raise _bad(f"macro {name} = {text!r} is not an integer") from None


def _float(name: str, text: str) -> float:
    t = text.strip()
    while t.startswith("(") and t.endswith(")"):
        t = t[1:-1].strip()
    try:
        return float(t)
    except ValueError:
        raise _bad(f"macro {name} = {text!r} is not a number") from None


def _str(name: str, text: str, allowed: Collection[str]) -> str:
    m = re.fullmatch(r'"([^"]*)"', text.strip())
    if not m or m.group(1) not in allowed:
        raise _bad(f"macro {name} = {text.strip()} is not one of {', '.join(allowed)}")
    return m.group(1)


def _values(name: str, body: str, kind: str) -> np.ndarray:
    parts = [s for s in (x.strip() for x in body.split(",")) if s]
    try:
        if kind == "int":
            return np.array([int(re.sub(r"^INT64_C\((.*)\)$", r"\1", s)) for s in parts],
                            dtype=np.int64)
        vals = np.array([float(s) for s in parts], dtype=np.float64)
    except ValueError:
        raise _bad(f"array {name} has a value that is not a number") from None
    bad = np.flatnonzero(~np.isfinite(vals))
    if bad.size:        # float("nan") parses: a NaN or inf table is broken, not bad input
        raise _bad(f"array {name} has a non-finite value ({parts[bad[0]]} at index "
                   f"{int(bad[0])})")
    return vals


def parse_header(text: str) -> tuple[DriveTable, int, list[str]]:
    """The drive table in a header's text, and what is wrong with it short of unreadable.

    Parameters
    ----------
    text : str
        The header.

    Returns
    -------
    (DriveTable, int, list of str)
        The table, the CRC the header declares, and the softer problems (CRC
        mismatch, tick counts that disagree) for the validator to report.

    Raises
    ------
    TableError
        The text cannot be a drive table at all (truncated, a macro or array
        missing or malformed); its ``hint`` says what is wrong.
    """
    if END_MARKER not in text:
        raise _bad("the file is truncated: it does not end with the end-of-table "
                   f"marker {END_MARKER!r} (incomplete copy, or not an msic-codegen header)")
    gens = list(_GEN.finditer(text))
    if text.count(END_MARKER) > 1 or len(gens) > 1:
        # a C compiler would take the first table and a stream the last: refuse both
        raise _bad(f"the file holds {max(text.count(END_MARKER), len(gens))} tables "
                   "(headers concatenated?): one header, one table")
    if text[text.index(END_MARKER) + len(END_MARKER):].strip():
        raise _bad(f"text after the end-of-table marker {END_MARKER!r}: a header ends "
                   "there")
    g = gens[0] if gens else None
    if not g:
        raise _bad("no <PREFIX>_GENERATOR \"msic-codegen ...\" line: not an msic-codegen "
                   "header")
    P, version = g.group(1), g.group(2)
    macros = {m.group(1): m.group(2) for m in _macro_re(P).finditer(text)}
    arrays = {m.group(2): (m.group(1), m.group(3)) for m in _array_re(P).finditer(text)}

    def mac(name: str) -> str:
        if name not in macros:
            raise _bad(f"macro {P}_{name} is missing")
        return macros[name]

    def arr(name: str, ctype: str) -> np.ndarray:
        if name not in arrays:
            raise _bad(f"array {P}_{name} is missing")
        t, body = arrays[name]
        if t != ctype:
            raise _bad(f"array {P}_{name} is {t}, expected {ctype}")
        return _values(f"{P}_{name}", body, "int" if ctype.startswith("int") else "float")

    units = _str("UNITS", mac("UNITS"), UNITS)
    dtype = _str("TYPE", mac("TYPE"), TABLE_TYPES)
    fmt = _str("FORMAT", mac("FORMAT"), TABLE_FORMATS)
    quantize = _str("QUANTIZE", mac("QUANTIZE"), QUANTIZE_MODES)
    robust = _str("ROBUST", mac("ROBUST"), ROBUST_VARIANTS)
    ints = {k: _int(k, mac(k)) for k in ("RATE_HZ", "M", "N_MODES", "N_FREQS", "STEP_TICKS",
                                         "TICKS_ACCEL", "TICKS_CRUISE", "TICKS_TOTAL")}
    flts = {k: _float(k, mac(k)) for k in ("TICK_S", "TAU_A_S", "T_S", "A_MAX", "V_MAX",
                                           "DISTANCE", "V_CRUISE", "COUNTS_PER_M")}
    declared = _int("CRC32", mac("CRC32"))
    is_int = dtype == "int32"
    freqs = arr("FREQS", "double")
    zetas = arr("ZETAS", "double")
    lengths = arr("STEP_LEN", "int32_t")
    acc = arr("ACCEL_Q", "int32_t") if is_int else arr("ACCEL", "double")
    nm, nf, m = ints["N_MODES"], ints["N_FREQS"], ints["M"]
    if freqs.size != nf or zetas.size != nf or not 1 <= nm <= nf:
        raise _bad(f"FREQS/ZETAS hold {freqs.size}/{zetas.size} values, N_FREQS={nf}, "
                   f"N_MODES={nm}: the arrays were cut or edited")
    if lengths.size != m or acc.size != m:
        raise _bad(f"STEP_LEN/{'ACCEL_Q' if is_int else 'ACCEL'} hold {lengths.size}/"
                   f"{acc.size} values for M={m} steps: the arrays were cut or edited")
    if ints["RATE_HZ"] < 1 or np.any(lengths < 0) or ints["TICKS_CRUISE"] < 0:
        raise _bad("RATE_HZ, STEP_LEN or TICKS_CRUISE is not a non-negative whole number")
    total = 2 * int(lengths.sum()) + ints["TICKS_CRUISE"]
    if total > MAX_PLAYBACK_TICKS:
        raise _bad(f"the steps and cruise add up to {total} ticks, more than any table "
                   f"msic-codegen writes ({MAX_PLAYBACK_TICKS})")
    kw: dict[str, Any] = {}
    for key in ("J_MAX", "ETA_MAX", "THETA_MAX", "PLANT_H_OVER_W", "PLANT_L_OVER_H"):
        if key in macros:
            kw[key.lower()] = _float(key, mac(key))
    if is_int:
        kw["q_scale"] = _int("Q_SCALE", mac("Q_SCALE"))
        kw["target_counts"] = _int("TARGET_COUNTS", mac("TARGET_COUNTS"))
        if kw["q_scale"] < 1:
            raise _bad(f"Q_SCALE = {kw['q_scale']} is not a positive integer")
    tab = DriveTable(
        P.lower(), ints["RATE_HZ"], units, flts["COUNTS_PER_M"], dtype, fmt, quantize, robust,
        tuple(freqs[:nm].tolist()), tuple(zetas[:nm].tolist()), tuple(freqs[nm:].tolist()),
        tuple(zetas[nm:].tolist()), flts["A_MAX"], flts["V_MAX"], flts["DISTANCE"],
        flts["V_CRUISE"], tuple(int(x) for x in lengths), ints["TICKS_CRUISE"],
        tuple(int(x) for x in acc) if is_int else tuple(float(x) for x in acc),
        version=version, **kw)
    if not is_int:
        kw["target_counts"] = int(round(tab.distance * tab.counts_per_m))
        tab = replace_table(tab, target_counts=kw["target_counts"])
    if fmt in ("samples", "both"):
        n = tab.ticks_total + 1
        ct = "int32_t" if is_int else "double"
        pos, vel, ac = arr("POS", ct), arr("VEL", ct), arr("ACC", ct)
        if not pos.size == vel.size == ac.size == n:
            raise _bad(f"POS/VEL/ACC hold {pos.size}/{vel.size}/{ac.size} setpoints, the "
                       f"steps and cruise {n}: the tables were cut or edited")
        divs = ((_int("VEL_DIV", mac("VEL_DIV")), _int("ACC_DIV", mac("ACC_DIV")))
                if is_int else (1, 1))
        tab = replace_table(tab, samples=SampleTables(pos, vel, ac, *divs))
    if "STAGES" in macros:
        tab = replace_table(tab, stages=_stages(mac, arr, m))
        if "SCHED_NH" in macros:
            tab = _schedule(tab, mac, arr)
    problems: list[str] = []
    actual = tab.crc32()
    if actual != declared:
        problems.append(f"CRC mismatch: {P}_CRC32 says 0x{declared:08X} but the table data "
                        f"hashes to 0x{actual:08X}: a table value or the CRC line was edited "
                        "after generation")
    problems += _consistency(tab, ints, flts, P)
    return tab, declared, problems


def _stages(mac: Any, arr: Any, m: int) -> StageTables:
    """The planner's stages (``--distance-range``), checked for shape."""
    count = _int("STAGES", mac("STAGES"))
    ns, b, vl = arr("STAGE_N", "int32_t"), arr("STAGE_B", "int64_t"), arr("STAGE_VLIM", "int64_t")
    lo, hi = _int("DIST_MIN", mac("DIST_MIN")), _int("DIST_MAX", mac("DIST_MAX"))
    if not (count >= 1 and ns.size == vl.size == count and b.size == count * m):
        raise _bad(f"STAGE_N/STAGE_B/STAGE_VLIM hold {ns.size}/{b.size}/{vl.size} values for "
                   f"STAGES={count}, M={m}: the arrays were cut or edited")
    if _int("VLIM_SHIFT", mac("VLIM_SHIFT")) != VLIM_SHIFT or np.any(ns < 1) or np.any(vl < 1) \
            or not 1 <= lo <= hi <= INT32_MAX:
        raise _bad("VLIM_SHIFT, STAGE_N, STAGE_VLIM or DIST_MIN/DIST_MAX out of range")
    return StageTables(m, tuple(int(x) for x in ns), tuple(int(x) for x in b),
                       tuple(int(x) for x in vl), lo, hi)


def _schedule(tab: DriveTable, mac: Any, arr: Any) -> DriveTable:
    """The planner's operating points (``--schedule``), checked for shape."""
    assert tab.stages is not None
    nh, nl, nm = (_int(k, mac(k)) for k in ("SCHED_NH", "SCHED_NL", "SCHED_MODES"))
    hq, lq, first = arr("SCHED_H_Q16", "int32_t"), arr("SCHED_L_Q16", "int32_t"), \
        arr("SCHED_FIRST", "int32_t")
    w, z = arr("SCHED_FREQS", "double"), arr("SCHED_ZETAS", "double")
    pts = nh * nl
    if not (hq.size == nh >= 1 and lq.size == nl >= 1 and first.size == pts + 1
            and w.size == z.size == pts * nm and first[0] == 0
            and first[-1] == len(tab.stages.ns) and np.all(np.diff(first) >= 1)):
        raise _bad("SCHED_H_Q16/SCHED_L_Q16/SCHED_FIRST/SCHED_FREQS do not fit SCHED_NH, "
                   "SCHED_NL, SCHED_MODES and STAGES: the arrays were cut or edited")
    default = _int("SCHED_DEFAULT", mac("SCHED_DEFAULT"))
    if not 0 <= default < pts:
        raise _bad(f"SCHED_DEFAULT = {default} is not one of the {pts} points")
    stages = replace(tab.stages, first=tuple(int(x) for x in first))
    sched = ScheduleTables(tuple(int(x) for x in hq), tuple(int(x) for x in lq), nm,
                           tuple(float(x) for x in w), tuple(float(x) for x in z),
                           _float("SCHED_RESIDUAL", mac("SCHED_RESIDUAL")), default)
    return replace_table(tab, stages=stages, schedule=sched)


def _consistency(tab: DriveTable, ints: dict[str, int], flts: dict[str, float],
                 P: str) -> list[str]:
    """Tick counts and times that must agree (all whole ticks on the same grid)."""
    out = []
    if ints["TICKS_ACCEL"] != tab.ticks_accel:
        out.append(f"{P}_TICKS_ACCEL = {ints['TICKS_ACCEL']} but the steps add up to "
                   f"{tab.ticks_accel} ticks")
    if ints["TICKS_TOTAL"] != tab.ticks_total:
        out.append(f"{P}_TICKS_TOTAL = {ints['TICKS_TOTAL']} but 2 x {tab.ticks_accel} + "
                   f"{tab.ticks_cruise} = {tab.ticks_total}")
    if ints["STEP_TICKS"] != tab.step_ticks:
        out.append(f"{P}_STEP_TICKS = {ints['STEP_TICKS']} disagrees with STEP_LEN")
    for name, ticks in (("TAU_A_S", tab.ticks_accel), ("T_S", tab.ticks_total)):
        if abs(flts[name] * tab.rate - ticks) > 1e-9 * max(ticks, 1):
            out.append(f"{P}_{name} = {flts[name]!r} s is not {ticks} whole ticks at "
                       f"{tab.rate} Hz")
    if flts["TICK_S"] != 1.0 / tab.rate:
        out.append(f"{P}_TICK_S = {flts['TICK_S']!r} is not 1 / {tab.rate} s")
    return out


def read_header(path: str | Path) -> DriveTable:
    """The drive table in a generated header, verified (CRC, completeness, tick counts).

    Parameters
    ----------
    path : str or Path
        The header file.

    Returns
    -------
    DriveTable
        The table.

    Raises
    ------
    TableError
        ``header=<path>``: a tampered, truncated or foreign file, or one that cannot
        be read; its ``hint`` says what is wrong.
    """
    p = Path(path)
    text = header_text(p)
    try:
        tab, _declared, problems = parse_header(text)
    except TableError as exc:
        raise _bad(exc.hint, str(p)) from None
    if problems:
        raise _bad("; ".join(problems), str(p))
    return tab


_SOURCE = re.compile(r'^#define (\w+)_TABLES_SOURCE "([^"/\\]+)"', re.M)


def tables_source(path: str | Path, text: str | None = None) -> Path | None:
    """The source file beside a split header that defines its tables (None: header-only).

    Parameters
    ----------
    path : str or Path
        The header.
    text : str, optional
        Its text, if already read.

    Returns
    -------
    Path or None
        ``<PREFIX>_TABLES_SOURCE``, in the header's folder.
    """
    p = Path(path)
    m = _SOURCE.search(p.read_text(encoding="utf-8") if text is None else text)
    return p.with_name(m.group(2)) if m else None


def header_text(path: str | Path) -> str:
    """A header's text; for the split form, with the source's definitions put in place of
    the ``extern`` declarations, so that one parser and one CRC check serve both forms.

    Parameters
    ----------
    path : str or Path
        The header.

    Returns
    -------
    str

    Raises
    ------
    TableError
        The header or its source cannot be read, or the source lacks a declared table.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
        src = tables_source(p, text)
        body = src.read_text(encoding="utf-8") if src is not None else None
    except (OSError, UnicodeDecodeError) as exc:
        raise _bad(f"cannot read it ({getattr(exc, 'strerror', None) or exc})", str(p)
                   ) from None
    if body is None or src is None:
        return text
    try:
        return merge_source(text, body, src.name)
    except TableError as exc:
        raise _bad(exc.hint, str(p)) from None


def merge_source(text: str, body: str, source_name: str = "source") -> str:
    """A split header's text with its source's definitions in place of its ``extern``
    declarations (one parser and one CRC check serve both forms).

    Parameters
    ----------
    text : str
        The header.
    body : str
        The source that defines its tables.
    source_name : str
        The source's name, for the error.

    Returns
    -------
    str

    Raises
    ------
    TableError
        The source lacks a declared table.
    """
    def define(m: re.Match[str]) -> str:
        ctype, name = m.group(1), m.group(2)
        d = re.search(rf"^const {ctype} {re.escape(name)}\[[^\]]*\] = \{{.*?\}};", body,
                      re.M | re.S)
        if d is None:
            raise _bad(f"{source_name} does not define {name}, which the header declares")
        return "static " + d.group(0)

    return re.sub(r"^extern const (\w+) (\w+)\[[^\]]*\];", define, text, flags=re.M)

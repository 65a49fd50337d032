"""``validate --compile``: build the header into a small C harness, run it, compare.

The harness (``templates/harness.c.j2``) prints the header's CRC as the C code
computes it, then every setpoint of the C playback (and of the per-tick
tables).  Each is compared with :meth:`msic_codegen.spec.table.DriveTable.playback`:
int32 tables must agree exactly; float tables are compiled without FMA
contraction, so they agree to the bit too (the figure reports the largest
difference, should a toolchain differ).

:func:`safety_check` builds the planner's safety harness
(:func:`msic_codegen.verify.harness.render_safety_harness`) the same way and judges it.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from msic.errors import InputError
from msic_codegen.header.reader import tables_source
from msic_codegen.spec.table import DriveTable
from msic_codegen.verify.harness import render_harness, render_safety_harness

if TYPE_CHECKING:
    from msic_codegen.verify.safety_check import SafetyCheck

__all__ = ["C_FLAGS", "FLOAT_REL_TOL", "CompileResult", "check_output", "compile_check",
           "find_compiler", "safety_check"]

C_FLAGS = ("-std=c99", "-O1", "-ffp-contract=off", "-Wall", "-Wextra", "-Wpedantic",
           "-Wconversion", "-Werror")
FLOAT_REL_TOL = 1e-12
"""Largest relative float difference still reported as agreement (a toolchain that differs)."""


def find_compiler() -> str:
    """``$CC``, else ``cc`` or ``gcc`` from PATH.

    Returns
    -------
    str
        The compiler's path.

    Raises
    ------
    InputError
        No compiler (``--compile`` cannot be honoured).
    """
    cc = os.environ.get("CC")
    if cc:
        path = shutil.which(cc.split()[0])
        if path:
            return path
    for name in ("cc", "gcc"):
        path = shutil.which(name)
        if path:
            return path
    raise InputError("--compile", "cc", "a C compiler on PATH (cc or gcc), or set CC")


@dataclass
class CompileResult:
    """What the compiled harness printed, compared with the Python playback."""

    ok: bool
    compiler: str
    command: list[str]
    reason: str = ""
    crc_declared: int | None = None
    crc_c: int | None = None
    ticks_compared: int = 0
    steps_identical: bool | None = None
    samples_identical: bool | None = None
    max_diff: float = 0.0
    first_mismatch: int | None = None
    notes: list[str] = field(default_factory=list)
    planner: dict[str, Any] | None = None
    """The planner's moves as the harness played them (:mod:`msic_codegen.verify.planner_check`)."""


def _compare(c: np.ndarray, py: list[np.ndarray], exact: bool) -> tuple[bool, float, int | None]:
    """(ok, largest difference, first differing tick) of C columns against Python arrays."""
    ref = np.column_stack([np.asarray(a, dtype=float) if not exact else np.asarray(a)
                           for a in py])
    if c.shape != ref.shape:
        return False, float("inf"), min(c.shape[0], ref.shape[0])
    if exact:
        bad = np.flatnonzero(np.any(c != ref, axis=1))
        diff = float(np.max(np.abs(c - ref))) if c.size else 0.0
        return bad.size == 0, diff, int(bad[0]) if bad.size else None
    d = np.abs(c - ref)
    scale = np.maximum(np.max(np.abs(ref), axis=0), 1e-300)
    rel = d / scale
    bad = np.flatnonzero(np.any(rel > FLOAT_REL_TOL, axis=1))
    return bad.size == 0, float(np.max(d)) if d.size else 0.0, int(bad[0]) if bad.size else None


def compile_check(header: str | Path, tab: DriveTable, timeout: float = 120.0) -> CompileResult:
    """Compile ``header`` into the harness with the system compiler, run it, compare.

    Parameters
    ----------
    header : str or Path
        The generated header.
    tab : DriveTable
        Its table, read back (the reference playback).
    timeout : float
        Seconds the compiler and the harness may each take.

    Returns
    -------
    CompileResult
        ``ok`` and, when not, the reason.

    Raises
    ------
    InputError
        No C compiler.
    """
    cc = find_compiler()
    hdr = Path(header).resolve()
    with tempfile.TemporaryDirectory(prefix="msic-codegen-") as tmp:
        src = Path(tmp) / "harness.c"
        exe = Path(tmp) / "harness"
        src.write_text(render_harness(tab, str(hdr)), encoding="utf-8")
        only = Path(tmp) / "header_only.c"
        only.write_text(f'#include "{hdr.as_posix()}"\nint msic_header_only;\n', encoding="utf-8")
        cross = _is_cross(cc, timeout)
        tables = tables_source(hdr)
        # the header alone first (then a split header's source), so a failure says which
        # part does not compile; the harness links with the source
        steps = [("the header", [only], ["-c"], Path(tmp) / "header_only.o")]
        if tables is not None:
            steps.append((f"the tables source {tables.name}", [tables], ["-c"],
                          Path(tmp) / "tables.o"))
        steps.append(("the harness", [src] if cross or tables is None else [src, tables],
                      ["-c"] if cross else [], exe))
        for what, c_srcs, flags, out in steps:
            cmd = [cc, *C_FLAGS, *map(str, c_srcs), *flags, "-o", str(out)]
            res = CompileResult(False, cc, cmd)
            try:
                comp = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
            except (OSError, subprocess.TimeoutExpired) as exc:
                res.reason = f"the compiler did not run: {exc}"
                return res
            if comp.returncode != 0:
                res.reason = f"{what} does not compile with {cc}: " + " ".join(
                    comp.stderr.strip().splitlines()[:6])
                return res
        if cross:
            res.ok = True
            res.notes.append(f"{cc} is a cross compiler ({cross}): the header and the harness "
                             "compile; run them on the emulated board with --target")
            return res
        try:
            run = subprocess.run([str(exe)], capture_output=True, text=True, timeout=timeout)
        except (OSError, subprocess.TimeoutExpired) as exc:
            res.reason = f"the harness did not run: {exc}"
            return res
        if run.returncode != 0:
            res.reason = f"the harness exited with status {run.returncode}"
            return res
    return check_output(run.stdout, tab, res)


def check_output(out: str, tab: DriveTable, res: CompileResult) -> CompileResult:
    """What a harness printed, compared with the Python playback, into ``res``.

    Parameters
    ----------
    out : str
        The harness's standard output.
    tab : DriveTable
        The table (the reference playback).
    res : CompileResult
        Filled in and returned.

    Returns
    -------
    CompileResult
        ``ok`` when the CRC and every setpoint agree.
    """
    lines = out.splitlines()
    if not lines or not lines[0].startswith("crc "):
        res.reason = "the harness printed no CRC line"
        return res
    _, declared, computed = lines[0].split()
    res.crc_declared, res.crc_c = int(declared, 16), int(computed, 16)
    reasons = []
    if res.crc_c != tab.crc32():
        reasons.append(f"the C CRC 0x{res.crc_c:08X} differs from the Python CRC "
                       f"0x{tab.crc32():08X}")
    exact = tab.dtype == "int32"
    n = tab.ticks_total + 1

    def rows(tag: str) -> np.ndarray:
        body = [ln[2:] for ln in lines[1:] if ln.startswith(tag + " ")]
        if not body:
            return np.zeros((0, 3))
        flat = " ".join(body).split()
        # hex tokens are 64-bit two's complement (the harness prints them in halves)
        arr = np.array([(v - (1 << 64) if v >= 1 << 63 else v) for v in map(
            lambda x: int(x, 0), flat)], dtype=np.int64) if exact else np.array(flat, dtype=float)
        return arr.reshape(-1, 3)

    pb = tab.playback()
    if tab.format in ("steps", "both"):
        c = rows("s")
        if exact:
            py = [pb.position_counts, pb.raw_velocity, pb.raw_accel]
        else:
            py = [pb.raw_position, pb.raw_velocity, pb.raw_accel]
        ok, diff, first = _compare(c, py, exact)
        res.steps_identical = bool(ok and (exact or diff == 0.0))
        res.max_diff = max(res.max_diff, diff)
        res.ticks_compared = int(c.shape[0])
        if c.shape[0] != n:
            reasons.append(f"the C player gave {c.shape[0]} setpoints, expected {n}")
        elif not ok:
            res.first_mismatch = first
            reasons.append(f"the C player differs from the Python playback from tick {first} "
                           f"(largest difference {diff:.3g})")
    if tab.samples is not None:
        c = rows("t")
        s = tab.samples
        ok, diff, first = _compare(c, [s.pos, s.vel, s.acc], True)
        res.samples_identical = bool(ok)
        res.ticks_compared = max(res.ticks_compared, int(c.shape[0]))
        if not ok:
            res.first_mismatch = first if res.first_mismatch is None else res.first_mismatch
            reasons.append(f"the C per-tick tables differ from the header's values from tick "
                           f"{first}")
    if tab.stages is not None:
        from msic_codegen.verify.planner_check import check_planner

        pc = check_planner(lines, tab)
        if tab.schedule is None:
            from msic_codegen.verify.image_check import check_images, image_cases

            pc.reasons += check_images(lines, tab)
            pc.images = len(image_cases(tab))
            pc.ok = not pc.reasons
        res.planner = pc.figures()
        reasons += pc.reasons
    res.ok = not reasons
    res.reason = "; ".join(reasons)
    return res


def safety_check(header: str | Path, tab: DriveTable, random_n: int = 1000,
                 flips_n: int = 1000, race_n: int = 96, timeout: float = 120.0) -> SafetyCheck:
    """Build the planner safety harness against ``header`` with the host compiler, run, judge.

    Parameters
    ----------
    header : str or Path
        A generated header with a planner.
    tab : DriveTable
        Its table, read back.
    random_n, flips_n, race_n : int
        As :func:`msic_codegen.verify.harness.render_safety_harness`.
    timeout : float
        Seconds the compiler and the harness may each take (a guard only: a hang is caught
        by the harness's loop budget).

    Returns
    -------
    SafetyCheck
        ``ok``, the reasons and the figures.

    Raises
    ------
    InputError
        No C compiler.
    """
    from msic_codegen.verify.safety_check import SafetyCheck, check_safety

    cc = find_compiler()
    hdr = Path(header).resolve()
    has_axis = "_commit(" in hdr.read_text(encoding="utf-8")
    with tempfile.TemporaryDirectory(prefix="msic-safety-") as tmp:
        src, exe = Path(tmp) / "safety.c", Path(tmp) / "safety"
        src.write_text(render_safety_harness(tab, str(hdr), random_n, flips_n, race_n,
                                             has_axis), encoding="utf-8")
        tables = tables_source(hdr)
        cmd = [cc, *C_FLAGS, str(src), *([str(tables)] if tables is not None else []),
               "-o", str(exe)]
        try:
            comp = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
            if comp.returncode != 0:
                return SafetyCheck(reasons=["the safety harness does not compile: " + " ".join(
                    comp.stderr.strip().splitlines()[:6])])
            run = subprocess.run([str(exe)], capture_output=True, text=True, timeout=timeout)
        except (OSError, subprocess.TimeoutExpired) as exc:
            return SafetyCheck(reasons=[f"the safety harness did not run: {exc}"])
    chk = check_safety(run.stdout.splitlines(), tab, has_axis)
    if run.returncode != 0:
        chk.ok = False
        chk.reasons.append(f"the safety harness exited with status {run.returncode}")
    return chk


def _is_cross(cc: str, timeout: float) -> str:
    """The compiler's target triple if it builds for another machine than this one, else ''."""
    import platform

    try:
        triple = subprocess.run([cc, "-dumpmachine"], capture_output=True, text=True,
                                timeout=timeout).stdout.strip()
    except (OSError, subprocess.TimeoutExpired):
        return ""
    host = platform.machine().lower().replace("amd64", "x86_64").replace("arm64", "aarch64")
    return "" if not triple or triple.split("-")[0] == host else triple

"""``validate --target``: the table played on an emulated Cortex-M, compared setpoint by setpoint.

The same harness as ``--compile`` (``templates/harness.c.j2``: the header's
CRC, then every setpoint of the C player and of the per-tick tables) is
cross-compiled with ``arm-none-eabi-gcc`` for a bare board
(``templates/target_startup.c``, ``templates/target.ld.j2``, newlib-nano with
the rdimon semihosting console), run in ``qemu-system-arm``, and what it
prints is compared with the Python playback exactly as the host check does
(:func:`msic_codegen.verify.compile.check_output`: int32 exact, double to the bit).
Flash and RAM come from ``arm-none-eabi-size`` (harness included: the table's
own share is the difference between two runs, which the bench reports).

:func:`safety_target` runs the planner's safety harness on a board the same way.

:data:`TARGETS` is the one registry of boards that ``--target`` offers.
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from msic.errors import InputError, check_choice
from msic_codegen.header.reader import tables_source
from msic_codegen.header.render import template_text
from msic_codegen.spec.table import DriveTable
from msic_codegen.verify.compile import C_FLAGS, CompileResult, check_output
from msic_codegen.verify.harness import render_harness, render_safety_harness

if TYPE_CHECKING:
    from msic_codegen.verify.report import ValidationReport
    from msic_codegen.verify.safety_check import SafetyCheck

__all__ = ["TARGETS", "TOOLS", "Target", "TargetResult", "check_target", "linker_script",
           "report_targets", "safety_target", "target_check"]


@dataclass(frozen=True)
class Target:
    """A Cortex-M core, the qemu board that emulates it and the memory the harness links to."""

    machine: str
    cpu_flags: tuple[str, ...]
    flash: int
    ram: int
    description: str


TARGETS: dict[str, Target] = {
    "cortex-m4": Target("mps2-an386", ("-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16",
                                       "-mfloat-abi=hard"), 0x400000, 0x400000,
                        "Cortex-M4F, single-precision FPU (qemu -M mps2-an386)"),
    "cortex-m0": Target("microbit", ("-mcpu=cortex-m0", "-mthumb", "-mfloat-abi=soft"),
                        0x40000, 0x4000, "Cortex-M0, no FPU, 256 KiB flash, 16 KiB RAM "
                                         "(qemu -M microbit, nRF51)"),
}
TOOLS = ("arm-none-eabi-gcc", "arm-none-eabi-size", "qemu-system-arm")
TARGET_FLAGS = ("-O2", "-Wdouble-promotion", "--specs=nano.specs", "--specs=rdimon.specs",
                "-u", "_printf_float", "-nostartfiles")
"""Beyond the host check's flags: newlib-nano with floats in printf, semihosting, our reset."""


@dataclass
class TargetResult:
    """The emulated run, compared; ``text``/``data``/``bss`` bytes of the linked harness."""

    ok: bool
    target: str
    reason: str = ""
    compare: CompileResult | None = None
    text: int = 0
    data: int = 0
    bss: int = 0
    command: list[str] = field(default_factory=list)


def check_target(name: str) -> Target:
    """The board ``name`` names, with its toolchain present.

    Parameters
    ----------
    name : str
        A key of :data:`TARGETS`.

    Returns
    -------
    Target

    Raises
    ------
    InputError
        An unknown target, or a tool of :data:`TOOLS` not on PATH.
    """
    check_choice("target", name, TARGETS)
    missing = [t for t in TOOLS if shutil.which(t) is None]
    if missing:
        raise InputError("target", name, "a cross toolchain and emulator on PATH (missing: "
                         + ", ".join(missing) + ")", "Debian: apt-get install gcc-arm-none-eabi "
                         "libnewlib-arm-none-eabi qemu-system-arm")
    return TARGETS[name]


def linker_script(name: str) -> str:
    """The bare-board linker script for ``name`` (``templates/target.ld.j2``).

    Parameters
    ----------
    name : str
        A key of :data:`TARGETS`.

    Returns
    -------
    str
    """
    import jinja2

    tgt = TARGETS[name]
    return jinja2.Template(template_text("target.ld.j2"), keep_trailing_newline=True).render(
        name=name, description=tgt.description, flash=hex(tgt.flash), ram=hex(tgt.ram))


def target_check(header: str | Path, tab: DriveTable, name: str,
                 timeout: float = 120.0) -> TargetResult:
    """Cross-compile ``header`` into the harness, run it on the emulated board, compare.

    Parameters
    ----------
    header : str or Path
        The generated header.
    tab : DriveTable
        Its table, read back (the reference playback).
    name : str
        The board (:data:`TARGETS`).
    timeout : float
        Seconds the compiler and the emulator may each take.

    Returns
    -------
    TargetResult
        ``ok`` and, when not, what failed: the build, the run or the comparison.

    Raises
    ------
    InputError
        As :func:`check_target`.
    """
    res, out = _build_run(render_harness(tab, str(Path(header).resolve())), header, name,
                          timeout)
    if out is None:
        return res
    res.compare = check_output(out, tab, CompileResult(False, name, res.command))
    res.ok, res.reason = res.compare.ok, res.compare.reason
    return res


def _build_run(source: str, header: str | Path, name: str,
               timeout: float) -> tuple[TargetResult, str | None]:
    """Cross-compile the C ``source`` (which includes ``header``) for board ``name`` and run it
    in qemu: the result (sizes, or why not) and what it printed (None when it did not run)."""
    tgt = check_target(name)
    with tempfile.TemporaryDirectory(prefix="msic-target-") as tmp:
        d = Path(tmp)
        (d / "harness.c").write_text(source, encoding="utf-8")
        (d / "startup.c").write_text(template_text("target_startup.c"), encoding="utf-8")
        (d / "target.ld").write_text(linker_script(name), encoding="utf-8")
        elf = d / "harness.elf"
        tables = tables_source(header)              # a split header links its source
        cmd = ["arm-none-eabi-gcc", *C_FLAGS, *TARGET_FLAGS, *tgt.cpu_flags, "-T",
               str(d / "target.ld"), str(d / "startup.c"), str(d / "harness.c"),
               *([str(tables)] if tables is not None else []), "-o", str(elf)]
        res = TargetResult(False, name, command=cmd)
        step = _run(cmd, timeout)
        if isinstance(step, str) or step.returncode != 0:
            res.reason = (f"the build did not run: {step}" if isinstance(step, str) else
                          "the harness does not build for " + name + ": "
                          + " ".join(step.stderr.strip().splitlines()[:6]))
            return res, None
        size = _run(["arm-none-eabi-size", str(elf)], timeout)
        if not isinstance(size, str) and size.returncode == 0:
            res.text, res.data, res.bss = (int(x) for x in size.stdout.splitlines()[1].split()[:3])
        run = _run(["qemu-system-arm", "-M", tgt.machine, "-nographic", "-monitor", "none",
                    "-semihosting-config", "enable=on,target=native", "-kernel", str(elf)],
                   timeout)
        if isinstance(run, str) or run.returncode != 0:
            res.reason = (f"the emulator did not run: {run}" if isinstance(run, str) else
                          f"the harness exited with status {run.returncode} on {tgt.machine}: "
                          + " ".join(run.stderr.strip().splitlines()[:3]))
            return res, None
    return res, run.stdout


def safety_target(header: str | Path, tab: DriveTable, name: str, random_n: int = 1000,
                  flips_n: int = 1000, race_n: int = 48,
                  timeout: float = 120.0) -> tuple[TargetResult, SafetyCheck]:
    """The planner safety harness (:func:`msic_codegen.verify.harness.render_safety_harness`)
    cross-compiled for board ``name``, run in qemu and judged.

    Parameters
    ----------
    header : str or Path
        A generated header with a planner.
    tab : DriveTable
        Its table, read back.
    name : str
        The board (:data:`TARGETS`).
    random_n, flips_n, race_n : int
        As :func:`msic_codegen.verify.harness.render_safety_harness` (half the host's races:
        each plays two whole moves, some 10^4 ticks, in the emulator).
    timeout : float
        Seconds the compiler and the emulator may each take (a guard only: a hang is caught
        by the harness's loop budget).

    Returns
    -------
    (TargetResult, SafetyCheck)
        The build and run (sizes, or why not), and the judged lines.

    Raises
    ------
    InputError
        As :func:`check_target`.
    """
    from msic_codegen.verify.safety_check import SafetyCheck, check_safety

    hdr = Path(header).resolve()
    has_axis = "_commit(" in hdr.read_text(encoding="utf-8")
    res, out = _build_run(render_safety_harness(tab, str(hdr), random_n, flips_n, race_n,
                                                has_axis), hdr, name, timeout)
    if out is None:
        return res, SafetyCheck(reasons=[res.reason])
    chk = check_safety(out.splitlines(), tab, has_axis)
    res.ok, res.reason = chk.ok, "; ".join(chk.reasons)
    return res, chk


def report_targets(rep: ValidationReport, header: str | Path, tab: DriveTable,
                   targets: Sequence[str]) -> None:
    """One ``target[NAME]`` check per board in the validation report.

    Parameters
    ----------
    rep : ValidationReport
        The report the checks go to.
    header : str or Path
        The header.
    tab : DriveTable
        Its table.
    targets : sequence of str
        Board names (:data:`TARGETS`).
    """
    for name in targets:
        r = target_check(header, tab, name)
        n = r.compare.ticks_compared if r.compare is not None else 0
        what = "int32: exact" if tab.dtype == "int32" else "double: bitwise"
        rep.add(f"target[{name}]", r.ok, n, tab.ticks_total + 1, r.reason or (
            f"{TARGETS[name].description}: C playback identical to the Python playback tick "
            f"for tick ({what}); flash {r.text + r.data} B, RAM {r.data + r.bss} B with the "
            "harness and newlib-nano" + (
                f"; {r.compare.planner['moves']} planned moves identical to the Python "
                "planner, every setpoint" if r.compare is not None and r.compare.planner
                else "")))
        rep.design.setdefault("targets", {})[name] = {
            "ok": r.ok, "text": r.text, "data": r.data, "bss": r.bss,
            "flash_bytes": r.text + r.data, "ram_bytes": r.data + r.bss}
        if r.compare is not None and r.compare.planner is not None:
            rep.design["targets"][name]["planner"] = r.compare.planner
            rep.design.setdefault("planner", {})[f"target[{name}]"] = r.compare.planner


def _run(cmd: list[str], timeout: float) -> subprocess.CompletedProcess[str] | str:
    try:
        return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return str(exc)

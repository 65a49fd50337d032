"""Software in the loop: a generated header built into a shared object the drive calls.

:func:`build_firmware` writes the header text (header-only, or a split library
merged by :func:`msic_codegen.header.reader.header_text`) and the shim
``templates/firmware_shim.c.j2`` (plain functions over ``<p>_plan``,
``<p>_move_next`` and the table player, for ``ctypes``) into a folder and
compiles them with the host's C compiler (:func:`msic_codegen.verify.compile.find_compiler`,
the flags of ``validate --compile`` plus ``-fPIC -shared``, in the build folder, no include
paths added by the environment).  Only a header that is byte for byte what msic-codegen
writes for its values is built (:mod:`msic_codegen.design.regenerate`).  The header must
have a planner (``--distance-range``, int32 counts).
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

from msic.errors import TableError
from msic_codegen.header.reader import parse_header
from msic_codegen.header.render import header_context, jinja_template
from msic_codegen.verify.compile import C_FLAGS, find_compiler

__all__ = ["COMPILER_ENV_DROPPED", "build_firmware", "compiler_env"]

COMPILER_ENV_DROPPED = ("CPATH", "C_INCLUDE_PATH", "CPLUS_INCLUDE_PATH", "OBJC_INCLUDE_PATH",
                        "GCC_EXEC_PREFIX", "COMPILER_PATH", "LIBRARY_PATH",
                        "DEPENDENCIES_OUTPUT", "SUNPRO_DEPENDENCIES", "GCC_COMPARE_DEBUG")
"""Variables that add include or tool paths to gcc: the firmware build runs without them."""


def compiler_env() -> dict[str, str]:
    """The environment the firmware is compiled in: no extra include or tool paths.

    Returns
    -------
    dict of str to str
        ``os.environ`` less :data:`COMPILER_ENV_DROPPED`.
    """
    return {k: v for k, v in os.environ.items() if k not in COMPILER_ENV_DROPPED}


def build_firmware(text: str, folder: str | Path, timeout: float = 120.0) -> Path:
    """Compile the header ``text`` and the shim into ``folder/libmsic_fw.so``.

    Parameters
    ----------
    text : str
        A generated header (one text: header-only, or split and merged).
    folder : str or Path
        Where the sources and the library go (the caller owns it).
    timeout : float
        Seconds the compiler may take.

    Returns
    -------
    Path
        The shared object.

    Raises
    ------
    TableError
        Not a drive table, a table without a planner, or one that does not compile.
    InputError
        No C compiler.
    """
    from msic_codegen.design.regenerate import regenerated_problem

    # the real guard: only C that msic-codegen writes for these values is ever built
    foreign = regenerated_problem(text, header_name="image")
    if foreign is not None:
        raise TableError("table", "image", "a header byte for byte as msic-codegen writes it "
                         "(nothing is compiled otherwise)", foreign)
    tab, _, problems = parse_header(text)
    if problems:
        raise TableError("table", "image", "a table whose CRC and tick counts agree",
                         problems[0])
    if tab.stages is None:
        raise TableError("table", "image", "a table with a run-time planner (msic-codegen "
                         "--units counts --distance-range MIN,MAX)")
    d = Path(folder).resolve()
    (d / "drive_table.h").write_text(text, encoding="utf-8")
    ctx = header_context(tab, [])
    ctx["header_name"] = "drive_table.h"
    (d / "shim.c").write_text(jinja_template("firmware_shim.c.j2").render(ctx),
                              encoding="utf-8")
    lib = d / "libmsic_fw.so"
    cmd = [find_compiler(), *C_FLAGS, "-fPIC", "-shared", str(d / "shim.c"), "-o", str(lib)]
    try:
        res = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout,
                             cwd=d, env=compiler_env())
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise TableError("table", "image", "a table the host compiler builds",
                         f"the compiler did not run: {exc}") from None
    if res.returncode != 0:
        raise TableError("table", "image", "a table the host compiler builds",
                         " ".join(res.stderr.strip().splitlines()[:4]))
    return lib

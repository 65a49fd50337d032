"""click's own usage errors come out in the project's one format: ``error: ...``, exit 2."""

from __future__ import annotations

import subprocess
import sys

import pytest

CLIS = {"msic": "msic.cli", "msic-codegen": "msic_codegen.cli.main", "msic-hil": "msic_hil.cli.hil",
        "msic-drive": "msic_hil.cli.drive"}


@pytest.mark.parametrize("cli,args,want", [
    ("msic-codegen", ("--rate", "abc"), "error: rate=abc: "),
    ("msic", ("design", "--robust", "zz"), "error: robust=zz: 'zz' is not one of"),
    ("msic-hil", ("stream", "x.h", "--bogus"), "error: --bogus: no such option"),
    ("msic-hil", ("stream",), "error: table: missing"),
    ("msic-drive", ("--node", "x"), "error: node=x: 'x' is not a valid integer"),
    ("msic-drive", ("--node=x",), "error: node=x: "),
    # an empty mode list is no list, never "all modes" (it was designed for every mode)
    ("msic", ("design", "--robust", "zvd", "--zvd-modes="), "error: zvd_modes=: at least one"),
    ("msic", ("design", "--robust", "ei", "--ei-modes="), "error: ei_modes=: at least one"),
])
def test_usage_errors_are_one_line_exit_2(cli: str, args: tuple[str, ...], want: str) -> None:
    p = subprocess.run([sys.executable, "-c", f"from {CLIS[cli]} import main; main()", *args],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2, p.stderr
    assert p.stderr.startswith(want), p.stderr
    assert "Usage:" not in p.stderr and "Traceback" not in p.stderr
    assert p.stderr.count("\n") == 1


@pytest.mark.parametrize("cli", sorted(CLIS))
def test_help_still_exits_0(cli: str) -> None:
    p = subprocess.run([sys.executable, "-c", f"from {CLIS[cli]} import main; main()",
                        "--help"], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0 and "Usage:" in p.stdout

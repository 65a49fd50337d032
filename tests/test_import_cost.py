"""The ``msic`` command line starts without the numerics it does not need yet.

``msic --help`` (and every command's option parsing) must not import scipy or
matplotlib: they are imported inside the commands that use them.  Checked on
the modules imported, never on wall-clock time.
"""

from __future__ import annotations

import subprocess
import sys

import pytest

HEAVY = ("scipy", "matplotlib")


def imported_modules(statement: str) -> set[str]:
    """Top-level package names ``python -X importtime -c statement`` imports."""
    res = subprocess.run([sys.executable, "-X", "importtime", "-c", statement],
                         capture_output=True, text=True, check=True)
    names = set()
    for line in res.stderr.splitlines():
        if line.startswith("import time:") and "|" in line:
            names.add(line.rsplit("|", 1)[1].strip().split(".")[0])
    return names


@pytest.mark.parametrize("statement", ["import msic.cli", "import msic",
                                       "from msic.cli.main import main"])
def test_cli_import_pulls_no_scipy_or_matplotlib(statement):
    names = imported_modules(statement)
    assert "msic" in names                  # the parse saw the import at all
    assert not names & set(HEAVY), sorted(names & set(HEAVY))


HELP_SCRIPT = """
import sys
from msic.cli.main import main
for args in ([], ["design"], ["simulate"], ["sweep"], ["identify"], ["compare"]):
    try:
        main([*args, "--help"], prog_name="msic")
    except SystemExit:
        pass
print("heavy:", *sorted(m for m in sys.modules if m.split(".")[0] in HEAVY))
"""


def test_help_pulls_no_scipy_or_matplotlib():
    res = subprocess.run([sys.executable, "-c", f"HEAVY = {HEAVY!r}\n{HELP_SCRIPT}"],
                         capture_output=True, text=True, check=True)
    assert "Usage: msic compare" in res.stdout
    assert res.stdout.splitlines()[-1] == "heavy:", res.stdout[-500:]

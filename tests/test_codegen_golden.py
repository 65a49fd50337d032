"""Golden headers: ``msic-codegen`` output compared byte for byte with ``tests/golden/*.h``.

Each case runs the command line with a fixed set of options and compares the
header it writes with the stored one.  The headers embed no date or time (only
the generator's version, ``msic_codegen.spec.version``), so any difference is a change of
the design, its rendering or the template.

When a change is intended, regenerate every golden header and review the diff::

    MSIC_UPDATE_GOLDEN=1 python -m pytest tests/test_codegen_golden.py
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from click.testing import CliRunner

from msic_codegen.cli.main import main

GOLDEN = Path(__file__).resolve().parent / "golden"
UPDATE = os.environ.get("MSIC_UPDATE_GOLDEN") == "1"

CASES: dict[str, tuple[str, ...]] = {
    "default": ("--rate", "1000"),
    "counts_int32": ("--rate", "1000", "--units", "counts", "--type", "int32"),
    "both_counts": ("--rate", "200", "--format", "both", "--units", "counts",
                    "--distance", "0.5"),
    "samples_si": ("--rate", "100", "--format", "samples", "--robust", "zvd",
                   "--distance", "0.5"),
    "optimal": ("--rate", "1000", "--quantize", "optimal"),
    "optimal_jerk_counts": ("--rate", "250", "--quantize", "optimal", "--j-max", "50",
                            "--units", "counts"),
    "ei_round": ("--rate", "500", "--robust", "ei", "--quantize", "round",
                 "--freqs", "4.707,6.275,10.98"),
    "planner_counts": ("--rate", "1000", "--units", "counts", "--distance-range", "0.005,1.5"),
    "schedule_zvd": ("--rate", "500", "--units", "counts", "--robust", "zvd",
                     "--distance-range", "0.01,1", "--schedule", "0.1,0.4,8"),
}
"""Golden file stem -> options (besides ``-o``)."""


@pytest.mark.parametrize("name", sorted(CASES))
def test_header_matches_golden(name: str, tmp_path: Path) -> None:
    out = tmp_path / f"{name}.h"
    res = CliRunner().invoke(main, [*CASES[name], "-o", str(out)], catch_exceptions=False)
    assert res.exit_code == 0, res.output
    got = out.read_bytes()
    golden = GOLDEN / f"{name}.h"
    if UPDATE:
        golden.parent.mkdir(exist_ok=True)
        golden.write_bytes(got)
    assert golden.is_file(), f"no {golden}: run with MSIC_UPDATE_GOLDEN=1"
    assert got == golden.read_bytes(), f"{name}.h differs from {golden} (options {CASES[name]})"

"""msic-codegen and msic design under random finite, non-finite and extreme option values:
every run ends in bounded time with exit 0 or 2, and never a traceback."""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from msic.cli.main import main as msic_main
from msic_codegen.cli.main import main as codegen_main

WILD = st.one_of(
    st.sampled_from(["nan", "inf", "-inf", "0", "-1", "1e-300", "1e300", "1e-12", "1e12",
                     "abc", "", "1,", ",", "3,5,", "1e5", "1e-3"]),
    st.floats(allow_nan=False, allow_infinity=False, min_value=-1e6, max_value=1e6)
    .map(lambda x: f"{x:g}"),
)
EXAMPLES = int(os.environ.get("MSIC_FUZZ_EXAMPLES", "60"))
"""Examples per run (CI: 60; MSIC_FUZZ_EXAMPLES=400 for a longer hunt)."""
BOUND_S = 60.0
"""A hang detector, not a speed check: a run takes well under a second; the bound is
the issue's "ends within a bounded time" with a margin no loaded host reaches."""


def _args(draw: st.DrawFn, options: tuple[str, ...]) -> list[str]:
    chosen = draw(st.lists(st.sampled_from(options), min_size=1, max_size=3, unique=True))
    out: list[str] = []
    for opt in chosen:
        out += [opt, draw(WILD)]
    return out


@st.composite
def codegen_args(draw: st.DrawFn) -> list[str]:
    return _args(draw, ("--rate", "--a-max", "--v-max", "--distance", "--freqs", "--zeta",
                        "--counts-per-m", "--h-over-w", "--l-over-h", "--plant-modes"))


@st.composite
def design_args(draw: st.DrawFn) -> list[str]:
    return _args(draw, ("--freqs", "--zeta", "--a-max", "--v-max", "--distance", "--tau-a"))


def _check(cli: object, args: list[str]) -> None:
    t = time.monotonic()
    r = CliRunner().invoke(cli, args)   # type: ignore[arg-type]
    took = time.monotonic() - t
    assert r.exception is None or isinstance(r.exception, SystemExit), (args, r.exception)
    assert r.exit_code in (0, 2), (args, r.exit_code, r.output)
    assert "Traceback" not in r.output and took < BOUND_S, (args, took)
    if r.exit_code == 2:
        assert r.stderr.startswith("error: ") and r.stderr.count("\n") == 1, (args, r.stderr)


@settings(max_examples=EXAMPLES, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(args=codegen_args())
def test_msic_codegen_under_wild_options(tmp_path: Path, args: list[str]) -> None:
    _check(codegen_main, ["-o", str(tmp_path / "t.h"), *args])


@settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(args=design_args())
def test_msic_design_under_wild_options(args: list[str]) -> None:
    _check(msic_main, ["design", *args])


@pytest.mark.parametrize("args", [["--freqs", "1e-8"], ["--freqs", "1e20"],
                                  ["--freqs", "1e300"], ["--a-max", "1e-12"],
                                  ["--a-max", "1e12"], ["--v-max", "1e-12"]])
def test_inputs_that_used_to_hang_are_refused_quickly(args: list[str], tmp_path: Path) -> None:
    for cli, pre in ((msic_main, ["design"]), (codegen_main, ["-o", str(tmp_path / "x.h")])):
        t = time.monotonic()
        r = CliRunner().invoke(cli, [*pre, *args])   # type: ignore[arg-type]
        assert r.exit_code == 2 and r.stderr.startswith("error: "), (args, r.output)
        assert time.monotonic() - t < BOUND_S


@pytest.mark.parametrize("args,want", [
    (["simulate", "--dt", "1e-9"], "error: dt=1e-09: "),            # was a 60 GiB MemoryError
    (["simulate", "--t-end", "1e9"], "error: dt=0.01: "),
    (["simulate", "--dt", "10", "--t-end", "1"], "error: dt=10: "),  # was accepted silently
    (["compare", "--a-max", "1e-12"], "error: a_max=1e-12: "),         # was a 183 GiB array
    (["design", "--distance", "2.1e-269"], "error: distance=2.1e-269: "),  # was ZeroDivisionError
])
def test_records_and_comparisons_too_big_are_refused_before_allocating(
        args: list[str], want: str) -> None:
    t = time.monotonic()
    r = CliRunner().invoke(msic_main, args)
    assert r.exit_code == 2 and r.stderr.startswith(want), r.output
    assert time.monotonic() - t < BOUND_S


@pytest.mark.parametrize("cli,args,want", [
    (codegen_main, ["--freqs", "3,5,"], "error: freqs=3,5,: comma-separated numbers with none"),
    (codegen_main, ["--time-limit", "5"], "error: time_limit=5: a time limit only with"),
    (msic_main, ["compare", "--rows", ""], "error: rows=: one or more row names"),
    (msic_main, ["compare", "--design-zeta", "0.01"], "error: design-zeta=0.01: only with"),
    (codegen_main, ["--counts-per-m", "1e300"], "error: counts_per_m=1e+300: at most"),
    (codegen_main, ["--h-over-w", "1e-300"], "error: h-over-w=1e-300: a ratio from"),
])
def test_values_once_accepted_silently_are_refused(cli: object, args: list[str], want: str,
                                                   tmp_path: Path) -> None:
    pre = ["-o", str(tmp_path / "t.h")] if cli is codegen_main else []
    r = CliRunner().invoke(cli, [*pre, *args])   # type: ignore[arg-type]
    assert r.exit_code == 2 and r.stderr.startswith(want), r.output


def test_a_command_beyond_the_model_is_refused_not_printed_as_inf(tmp_path: Path) -> None:
    import json

    path = tmp_path / "c.json"
    path.write_text(json.dumps({"t": [0, 1, 2], "a": [1e300, -1e300]}))
    r = CliRunner().invoke(msic_main, ["simulate", "--command", str(path)])
    assert r.exit_code == 2 and r.stderr.startswith("error: command=|a| up to 1e+300")
    path.write_text(json.dumps({"t": [0, 1, 2], "a": [0.5, -0.5]}))
    r = CliRunner().invoke(msic_main, ["simulate", "--command", str(path)])
    assert r.exit_code == 0 and "inf" not in r.output

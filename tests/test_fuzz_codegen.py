"""msic-codegen's planner, schedule, split, spill-bound and optimal options under random
values (issue 24): every run ends in exit 0 with a header ``msic-codegen validate`` passes,
every option given doing what it says, or in exit 2 with one ``error:`` line; never a
traceback, a NaN, or a hang.

Each example is kept cheap (low rates, few schedule points, short LP time limits), the
examples are derandomized (the same on every machine and every run) and not shrunk (a
failure is reported as generated; ``MSIC_FUZZ_SHRINK=1`` shrinks it), so the file runs in
well under a minute on one core; ``MSIC_FUZZ_EXAMPLES=400`` (per 60) hunts longer.
"""

from __future__ import annotations

import json
import re
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from click.testing import CliRunner, Result
from hypothesis import (
    HealthCheck,
    example,
    given,
    settings,
)
from hypothesis import strategies as st

sys.path.insert(0, str(Path(__file__).parent))
from fuzz_strategies import EXAMPLES, PHASES, mostly, num, tally  # noqa: E402

from msic_codegen.cli.main import main as codegen_main

BOUND_S = 60.0
"""A hang detector, not a speed check: an example takes a few seconds at most."""
CPU_BOUND_S = 30.0
"""The same on this process's CPU time, which a loaded host does not stretch: a refusal
that searches for 30 s of CPU (issue 24: ``--schedule 0.1,0.4,10`` ran 38 s before
refusing) hangs as far as its user can tell."""
NON_FINITE = re.compile(r"(?i)(?<![\w.])[-+]?(nan|inf|infinity)(?![\w(])")
"""A NaN or infinity printed as a number (not a word such as "information")."""

PROGRESS = re.compile(r"(warning|schedule|planner): ")
"""What may precede a refusal's error line on stderr: a warning, or a long search's progress."""

WILD = st.one_of(
    st.sampled_from(["nan", "inf", "-inf", "0", "-1", "1e-300", "1e300", "1e-12", "1e12",
                     "abc", "", "1,", ",", "3,5,", "1e5", "1e-3"]),
    st.floats(allow_nan=False, allow_infinity=False, min_value=-1e6, max_value=1e6)
    .map(lambda x: f"{x:g}"),
)
"""Values any option may meet (as ``tests/test_cli_fuzz.py``)."""


def _fuzz_settings(base: int) -> settings:
    """``base`` examples at CI's scale, derandomized, no database, no deadline."""
    return settings(max_examples=max(1, base * EXAMPLES // 60), deadline=None,
                    derandomize=True, database=None, phases=PHASES,
                    suppress_health_check=[HealthCheck.too_slow,
                                           HealthCheck.function_scoped_fixture,
                                           HealthCheck.filter_too_much])


def _mostly(good: st.SearchStrategy[str], bad: st.SearchStrategy[str] = WILD
            ) -> st.SearchStrategy[str]:
    """``good`` three times in four, else ``bad`` (:func:`fuzz_strategies.mostly`)."""
    return mostly(good, bad)


_event, _num = tally, num


def _pair(lo: float, hi: float) -> st.SearchStrategy[str]:
    return st.tuples(_num(lo, hi), _num(lo, hi)).map(lambda p: ",".join(p))


def _grid(lo: float, hi: float) -> st.SearchStrategy[str]:
    """LO,HI,POINTS: mostly a small grid (cheap), sometimes a malformed or reversed one."""
    small = st.tuples(_num(lo, hi), _num(lo, hi), st.integers(1, 3)).map(
        lambda t: f"{min(t[0], t[1], key=float)},{max(t[0], t[1], key=float)},{t[2]}")
    odd = st.sampled_from([f"{hi},{lo},2", f"{lo},{hi},0", f"{lo},{hi},1", f"{lo},{lo},1",
                           f"{lo},{hi},2.5", f"{lo},{hi},1e9", f"{lo},{hi}", f"{lo},nan,2",
                           f"{lo},{hi},-2", f"{lo * 1e-3},{hi},2", f"{lo},{hi * 1e3},2",
                           f"{lo},{hi},2,", f"{lo},inf,2"])
    return st.one_of(small, small, odd, WILD)


def _options(draw: st.DrawFn, table: dict[str, st.SearchStrategy[str]], lo: int,
             hi: int) -> list[str]:
    chosen = draw(st.lists(st.sampled_from(sorted(table)), min_size=lo, max_size=hi,
                           unique=True))
    out: list[str] = []
    for opt in chosen:
        out += [opt, draw(table[opt])]
    return out


RATES = _mostly(st.sampled_from(["10", "25", "50", "100", "200"]),
                st.sampled_from(["0", "-1", "abc", "nan", "inf", "1e-3", "99.5", ""]))
"""Low rates (cheap to plan and validate) and a few a drive cannot have."""

PLANNER = {
    "--distance-range": st.one_of(_pair(0.01, 3.0), _pair(0.01, 3.0), WILD,
                                  st.sampled_from(["1,0.5", "0.5,", "0.5,1,2", "0,1",
                                                   "-1,1", "0.5,inf", "1e-9,1", "1,1"])),
    "--stage-gain": _mostly(_num(0.3, 5.0)),
    "--schedule": _grid(0.05, 0.45),
    "--schedule-l": _grid(1.0, 6.0),
    "--schedule-bound": _mostly(_num(0.3, 1.0)),
    "--robust": st.sampled_from(["zv", "zvd", "ei"]),
    "--plant-modes": st.sampled_from(["1", "2", "3", "0", "8"]),
    "--distance": _mostly(_num(0.05, 2.0)),
    "--a-max": _mostly(_num(0.3, 3.0)),
    "--v-max": _mostly(_num(0.1, 1.0)),
    "--counts-per-m": _mostly(st.sampled_from(["1e3", "1e4", "1e6", "1e8"])),
}
"""The planner's options (``--units counts`` with ``--distance-range``)."""

OPTIMAL = {
    "--eta-max": _mostly(_num(1e-4, 0.05)),
    "--theta-max": _mostly(_num(1e-3, 0.2)),
    "--j-max": _mostly(_num(1.0, 200.0)),
    "--time-limit": st.one_of(st.sampled_from(["2", "5"]), WILD.filter(
        lambda s: not _finite_above(s, 5.0))),
    "--robust": st.sampled_from(["zv", "zvd", "ei"]),
    "--plant-modes": st.sampled_from(["1", "2", "3"]),
    "--freqs": st.sampled_from(["4.7,6.3", "5"]),
    "--units": st.sampled_from(["si", "counts"]),
    "--format": st.sampled_from(["steps", "samples", "both"]),
    "--distance": _mostly(_num(0.05, 2.0)),
    "--v-max": _mostly(_num(0.1, 1.0)),
}
"""The optimal digital command's options, spill bounds (``--eta-max``, ``--theta-max``) and
jerk limit among them."""

LAYOUT = {
    "--format": st.sampled_from(["steps", "samples", "both"]),
    "--units": st.sampled_from(["si", "counts"]),
    "--type": st.sampled_from(["float", "int32"]),
    "--prefix": st.one_of(st.sampled_from(["msic", "a", "_x", "x" * 31, "x" * 32, "9a",
                                           "a-b", "", "int", "a b", "a\u00e9", "__", "A_1"]),
                          st.from_regex(r"\A[A-Za-z_][A-Za-z0-9_]{0,40}\Z")),
    "--counts-per-m": _mostly(st.sampled_from(["1", "10", "1e3", "1e6", "1e9"])),
    "--quantize": st.sampled_from(["exact", "round", "optimal"]),
    "--robust": st.sampled_from(["zv", "zvd", "ei"]),
    "--zvd-modes": st.sampled_from(["1", "1,2", "2,1", "0", "4", "1,1", "", "x", "1.5"]),
    "--ei-modes": st.sampled_from(["1", "1,3", "0", "9", "", "-1"]),
    "--band": st.one_of(_pair(-0.6, 0.6), st.sampled_from(["-0.3", "0.5,-0.3", "-1,0.5",
                                                           "-0.3,0.5,1", "0,0"]), WILD),
    "--freqs": _mostly(st.sampled_from(["4.707,6.275,10.98", "5,5", "5,5.000001", "5",
                                          "0.5", "300", "5,-5", "5,nan"])),
    "--zeta": _mostly(st.sampled_from(["0", "0.05", "0.05,0.1", "0.99", "1", "-0.1"])),
    "--h-over-w": _mostly(_num(0.02, 0.45)),
    "--l-over-h": _mostly(_num(0.5, 10.0)),
    "--plant-modes": st.sampled_from(["1", "2", "3", "7", "0", "8"]),
}
"""The table's layout and design options, beside ``--split``."""


def _is(opt: str, *values: str) -> Callable[[list[str]], bool]:
    return lambda args: _given(args, opt) in values


def _has(*opts: str) -> Callable[[list[str]], bool]:
    return lambda args: any(o in args for o in opts)


def _not(*opts: str) -> Callable[[list[str]], bool]:
    return lambda args: not any(o in args for o in opts)


ONLY_WITH: dict[str, tuple[str, Callable[[list[str]], bool]]] = {
    "--stage-gain": ("--distance-range", _has("--distance-range")),
    "--schedule": ("--distance-range", _has("--distance-range")),
    "--schedule-l": ("--distance-range", _has("--distance-range")),
    "--schedule-bound": ("--schedule or --schedule-l", _has("--schedule", "--schedule-l")),
    "--zvd-modes": ("--robust zvd or ei", _is("--robust", "zvd", "ei")),
    "--band": ("--robust ei", _is("--robust", "ei")),
    "--ei-modes": ("--robust ei", _is("--robust", "ei")),
    "--time-limit": ("--quantize optimal", _is("--quantize", "optimal")),
    "--j-max": ("--quantize optimal", _is("--quantize", "optimal")),
    "--eta-max": ("--quantize optimal", _is("--quantize", "optimal")),
    "--theta-max": ("--quantize optimal", _is("--quantize", "optimal")),
    "--h-over-w": ("the crane model's modes (no --freqs)", _not("--freqs", "--from")),
    "--l-over-h": ("the crane model's modes (no --freqs)", _not("--freqs", "--from")),
    "--plant-modes": ("the crane model's modes (no --freqs)", _not("--freqs", "--from")),
}
"""Options that act only with another: accepted alone they would do nothing (issue 24:
"accepted options that do nothing are errors")."""

ROUND_MAY_FAIL = {"v_max", "end_position", "end_velocity", "residual"}
"""The checks a ``--quantize round`` table (rounded step times) may fail."""


def _finite_above(text: str, limit: float) -> bool:
    try:
        return float(text) > limit
    except ValueError:
        return False


def _invoke(args: list[str]) -> tuple[Result, tuple[float, float]]:
    """The run and its (wall, CPU) seconds."""
    t, c = time.monotonic(), time.process_time()
    r = CliRunner().invoke(codegen_main, args)
    return r, (time.monotonic() - t, time.process_time() - c)


def _refused_or_written(args: list[str], r: Result, took: tuple[float, float]) -> bool:
    """The common property: a clean refusal (False) or a run that wrote something (True)."""
    assert r.exception is None or isinstance(r.exception, SystemExit), (args, repr(r.exception))
    assert took[0] < BOUND_S and took[1] < CPU_BOUND_S, (args, "wall, CPU s", took)
    assert "Traceback" not in r.output, (args, r.output)
    assert r.exit_code in (0, 2), (args, r.exit_code, r.output)
    if r.exit_code == 2:
        # one error line, last; before it at most what a long search said it was doing
        *before, last = r.stderr.splitlines() or [""]
        assert re.match(r"error: [\w\-/. ]+(=|: )", last), (args, r.stderr)
        assert all(PROGRESS.match(x) for x in before), (args, r.stderr)
        _event(f"refused: {last.split('=')[0].split(':')[1].strip()}")
        return False
    _event("written")
    assert not NON_FINITE.search(r.stdout), (args, r.stdout)
    return True


def _given(args: list[str], opt: str) -> str | None:
    return args[args.index(opt) + 1] if opt in args else None


def _summary(r: Result) -> dict[str, Any]:
    def refuse(token: str) -> None:
        raise AssertionError(f"{token} in the --json summary")

    return json.loads(r.stdout, parse_constant=refuse)   # type: ignore[arg-type]


def _check_written(args: list[str], r: Result, header: Path) -> dict[str, Any]:
    """The header passes ``validate``, holds no NaN, and every option given shows in it; the
    same run without ``--json`` prints its summary."""
    s = _summary(r)
    t, _ = _invoke(["-o", str(header), *args])
    assert t.exit_code == 0 and t.stdout.startswith("wrote "), (args, t.output, t.exception)
    assert not NON_FINITE.search(t.stdout), (args, t.stdout)
    text = header.read_text()
    assert not NON_FINITE.search(text), (args, NON_FINITE.search(text))
    v = CliRunner().invoke(codegen_main, ["validate", "--json", str(header)])
    rep = _summary(v)
    failed = {c["name"].split("[")[0] for c in rep["checks"] if c["verdict"] == "fail"}
    if s["quantize"] == "round":
        # for comparison only: off the distance and not at rest, but read back intact
        assert v.exit_code in (0, 1) and failed <= ROUND_MAY_FAIL, (args, failed)
    else:
        assert v.exit_code == 0 and rep["pass"] and not failed, (args, failed, v.output)
    # an option accepted is an option used (issue 24: nothing silently ignored)
    if "--distance-range" in args:
        assert "planner" in s and "_plan" in text, args
    for opt, key in (("--schedule", "h_over_w"), ("--schedule-l", "l_over_h")):
        if opt in args:
            assert "schedule" in s, args
            lo, hi, n = (float(x) for x in _given(args, opt).split(","))   # type: ignore[union-attr]
            axis = s["schedule"][key]
            assert len(axis) == n and abs(axis[0] - lo) <= 2**-16 and \
                abs(axis[-1] - hi) <= 2**-16, (args, axis)
    # an empty value is no value: never quietly the default (issue 24: --distance-range '')
    assert "" not in args, (args, "an empty value accepted")
    for opt, (needs, holds) in ONLY_WITH.items():
        assert opt not in args or holds(args), (args, f"{opt} accepted without {needs}")
    if "schedule" in s:
        assert s["schedule"]["residual_bound"] <= s["schedule"]["bound_asked"] * 1.01, (args, s)
    for opt, key in (("--eta-max", "eta_max"), ("--theta-max", "theta_max"),
                     ("--j-max", "j_max")):
        if opt in args:
            assert s[key] is not None and s[key] == float(_given(args, opt)), (args, key)  # type: ignore[arg-type]
    if "--j-max" in args:
        assert s["jerk_peak"] <= s["j_max"] * (1 + 1e-6), (args, s["jerk_peak"])
    return s


@st.composite
def planner_args(draw: st.DrawFn) -> list[str]:
    base = ["--units", "counts", "--rate", draw(RATES)]
    if draw(st.integers(0, 5)):            # mostly with a range; without it the options fail
        base += ["--distance-range", draw(st.sampled_from(["0.2,1.5", "0.05,2", "1,1"]))]
    return base + _options(draw, PLANNER, 1, 3)


def _last_wins(args: list[str]) -> list[str]:
    """Each option once (the later value), so the checks read what click used."""
    seen: dict[str, str] = {}
    for i in range(0, len(args), 2):
        seen[args[i]] = args[i + 1]
    return [x for kv in seen.items() for x in kv]


@_fuzz_settings(14)
@given(args=planner_args())
def test_msic_codegen_planner_and_schedule_under_wild_options(tmp_path: Path,
                                                              args: list[str]) -> None:
    _check_planner(tmp_path / "p.h", _last_wins(args))


@pytest.mark.parametrize("args", [
    ["--units", "counts", "--rate", "100", "--distance-range", ""],    # wrote no planner
    ["--units", "counts", "--rate", "100", "--stage-gain", "1.5"],     # ignored
    ["--units", "counts", "--rate", "100", "--schedule-bound", "0.5"],  # ignored
    ["--units", "counts", "--rate", "50", "--distance-range", "0.2,1.5", "--robust", "zvd",
     "--schedule", "0.1,0.4,8", "--schedule-l", "0.5,100,4"],          # ValueError traceback
])
def test_planner_options_the_campaign_found_ignored_or_crashing(tmp_path: Path,
                                                                args: list[str]) -> None:
    _check_planner(tmp_path / "p.h", args)


@pytest.mark.parametrize("args", [
    # a one-point schedule states a bound (1.4e-15) below what its own integer stages
    # leave (3.5e-13): validate fails the header msic-codegen wrote
    ["--units", "counts", "--rate", "100", "--distance-range", "0.2,1.5",
     "--schedule", "0.1,0.1,1"],
    ["--units", "counts", "--rate", "100", "--distance-range", "0.2,1.5",
     "--schedule-l", "3,3,1"],
    ["--rate", "100", "--robust", "zvd", "--zvd-modes", ""],           # taken as "all modes"
    ["--rate", "100", "--robust", "ei", "--ei-modes", ""],
    # an infinite stage gain: accepted, recorded as "--stage-gain inf" in the header
    ["--units", "counts", "--rate", "25", "--distance-range", "0.05,2", "--plant-modes", "3",
     "--stage-gain", "inf"],
])
def test_codegen_options_the_fuzz_found_written_wrong_or_ignored(tmp_path: Path,
                                                                 args: list[str]) -> None:
    _check_planner(tmp_path / "p.h", args)


def _check_planner(header: Path, args: list[str]) -> None:
    r, took = _invoke(["-o", str(header), "--json", *args])
    if _refused_or_written(args, r, took):
        _check_written(args, r, header)


@st.composite
def optimal_args(draw: st.DrawFn) -> list[str]:
    base = ["--quantize", "optimal", "--rate", draw(RATES), "--time-limit", "5"]
    return _last_wins(base + _options(draw, OPTIMAL, 1, 3))


@_fuzz_settings(20)
@given(args=optimal_args())
def test_msic_codegen_optimal_and_spill_bounds_under_wild_options(tmp_path: Path,
                                                                  args: list[str]) -> None:
    _check_optimal(tmp_path / "o.h", args)


def _check_optimal(header: Path, args: list[str]) -> None:
    r, took = _invoke(["-o", str(header), "--json", *args])
    if _refused_or_written(args, r, took):
        s = _check_written(args, r, header)
        assert s["quantize"] == "optimal" and s["ticks_total"] > 0, args


@st.composite
def split_args(draw: st.DrawFn) -> tuple[str, list[str]]:
    name = draw(st.sampled_from(["t.h", "t.h", "t.h", "t.c", "t", "t.H", ".h", "a.b.h",
                                 "missing/t.h", "dir", "dir/t.h"]))
    base = ["--split"] if draw(st.integers(0, 3)) else []
    rate = draw(st.sampled_from(["50", "100", "200"]))
    opts = _last_wins(_options(draw, LAYOUT, 1, 3))
    if "--quantize" in opts and _given(opts, "--quantize") == "optimal":
        opts += ["--time-limit", "5"]
    return name, [*base, "--rate", rate, *opts]


@_fuzz_settings(40)
@given(case=split_args())
@example(case=("t.h", ["--split", "--rate", "100", "--units", "counts",
                       "--distance-range", "0.2,1.5"]))
@example(case=("t.h", ["--split", "--rate", "100", "--quantize", "optimal", "--time-limit",
                       "5", "--eta-max", "0.002"]))
def test_msic_codegen_split_and_layout_under_wild_options(tmp_path: Path,
                                                          case: tuple[str, list[str]]) -> None:
    _check_split(tmp_path, *case)


def _check_split(tmp_path: Path, name: str, args: list[str]) -> None:
    work = tmp_path / f"run{time.monotonic_ns()}"     # a fresh directory per example
    (work / "dir").mkdir(parents=True)
    header = work / name
    r, took = _invoke(["-o", str(header), "--json", *args])
    if not _refused_or_written(args, r, took):
        # a refusal writes nothing: neither file of the pair
        assert not header.is_file() and not header.with_suffix(".c").is_file(), (name, args)
        return
    s = _check_written(args, r, header)
    c_file = header.with_suffix(".c")
    if "--split" in args:
        assert header.suffix == ".h" and c_file.is_file() and s["source"] == str(c_file), \
            (name, args)
        assert s["source_bytes"] == len(c_file.read_bytes()), (name, args)
    else:
        assert "source" not in s and (c_file == header or not c_file.exists()), (name, args)
    assert s["bytes"] == len(header.read_bytes()), (name, args)

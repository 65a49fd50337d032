"""``msic-hil calibrate``'s options under random values (issue 24): parsing and validation,
everything it does before the bus, ends in exit 2 with one ``error:`` line (with ``--json``
also one JSON object on stdout), or in a session whose every option is bounded: a table
rate a drive can have, ``--fmax`` below the rate's Nyquist, a session of bounded length;
never a traceback, never a hang.

The in-process drive is replaced by a stub that stops the run where the bus would open,
so no example moves anything; examples are derandomized and not shrunk (as in
``tests/test_fuzz_codegen.py``; ``MSIC_FUZZ_SHRINK=1`` shrinks).
"""

from __future__ import annotations

import json
import math
import re
import sys
import time
from pathlib import Path
from typing import Any
from unittest import mock

import pytest
from click.testing import CliRunner, Result
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

sys.path.insert(0, str(Path(__file__).parent))
from fuzz_strategies import EXAMPLES, PHASES, mostly, num, tally  # noqa: E402

import msic_hil
from msic.grid.tick_timing import MAX_RATE
from msic_hil.cli.hil import main as hil_main
from msic_hil.drive import embedded

BOUND_S = 60.0
"""A hang detector, not a speed check: validating the options takes well under a second."""
SESSION_MAX_S = 3600.0
"""What no accepted calibration may exceed, in drive time or wall time: an hour."""
CHIRP_S = 10.0
"""The chirp excitation's sweep (``--excitation chirp``: 2-30 rad/s in 10 s)."""

WILD = st.one_of(
    st.sampled_from(["nan", "inf", "-inf", "0", "-1", "1e-300", "1e300", "1e-12", "1e12",
                     "abc", "", "1,", ",", "1e5", "1e6", "1e-3"]),
    st.floats(allow_nan=False, allow_infinity=False, min_value=-1e6, max_value=1e6)
    .map(lambda x: f"{x:g}"),
)
"""Values any option may meet (as ``tests/test_cli_fuzz.py``)."""


def _mostly(good: st.SearchStrategy[str], bad: st.SearchStrategy[str] = WILD
            ) -> st.SearchStrategy[str]:
    """``good`` three times in four, else ``bad`` (:func:`fuzz_strategies.mostly`)."""
    return mostly(good, bad)


_event, _num = tally, num


FILES = {
    "log.csv": "t,theta,eta\n0,0,0\n0.004,0,0\n",
    "header_only.csv": "t,theta,eta\n",
    "no_time.csv": "a,b\n1,2\n",
    "empty.csv": "",
    "binary.csv": "\x00\x01\x02\xff\n",
    "one_column.csv": "t\n0\n",
    "garbage.eds": "[DeviceInfo]\nthis is not an EDS\n",
}
"""Files an example may name (written into its own directory); ``missing.*`` never exist."""

PATHS = st.sampled_from([*FILES, "missing.csv", "missing.eds", "dir", "dir/", "missing/x"])

CALIBRATE = {
    "--rate": _mostly(st.sampled_from(["100", "250", "1000", "2000"]),
                      st.sampled_from(["0", "-1", "nan", "inf", "99.5", "1e9", "1e300", "5"])),
    "--record": _mostly(_num(6.3, 20.0)),
    "--fmin": _mostly(_num(0.7, 5.0)),
    "--fmax": _mostly(st.one_of(_num(10.0, 100.0), st.sampled_from(["1000", "3000", "1e5"]))),
    "--a-max": _mostly(_num(0.2, 2.0)),
    "--v-max": _mostly(_num(0.05, 0.6)),
    "--distance": _mostly(_num(0.05, 2.0)),
    "--counts-per-m": _mostly(st.sampled_from(["1e3", "1e6", "1e9"])),
    "--window": _mostly(_num(0.5, 5.0)),
    "--sync-period": _mostly(st.sampled_from(["0.001", "0.0005", "0.01", "1", "100"])),
    "--response-timeout": _mostly(_num(0.5, 10.0)),
    "--csv-lag": _mostly(_num(0.1, 3.0)),
    "--max-modes": st.sampled_from(["1", "2", "4", "0", "-1", "1000000", "x"]),
    "--node": st.sampled_from(["1", "5", "127", "0", "128", "-1", "x"]),
    "--excitation": st.sampled_from(["trapezoid", "chirp"]),
    "--robust": st.sampled_from(["auto", "zv", "zvd", "ei"]),
    "--signal": st.sampled_from(["theta", "eta", "0x2000", "0x2001", "0x6064", "0x1000",
                                 "0xZZZZ", "0x12345", "theta,eta", "", "t", "a"]),
    "--csv": PATHS,
    "--csv-time": st.sampled_from(["t", "time", "", "theta", "a"]),
    "--eds": _mostly(st.sampled_from(["msic_drive.eds"]), PATHS),
    "--drive-a-max": _mostly(_num(0.2, 3.0)),
    "--drive-v-max": _mostly(_num(0.05, 1.0)),
    "--drive-bandwidth": _mostly(_num(5.0, 200.0)),
    "--drive-sensor-noise": st.sampled_from(["1e-4,1e-5", "0,0", "nan,0", "1", "-1,0",
                                             "1e300,0", "a,b", ""]),
    "--drive-sensor-log": st.sampled_from(["sensor.csv", "dir", "missing/x.csv"]),
    "--drive-sensor-log-rate": _mostly(_num(50.0, 1000.0)),
    "--drive-sensor-log-clock": _mostly(_num(0.0, 2e9)),
    "--drive-sensor-log-noise": st.sampled_from(["1e-4,1e-5", "0,0", "nan,0", "1", "-1,0"]),
    "--drive-sensor-log-drift": _mostly(_num(-200.0, 200.0)),
    "--drive-sensor-log-jitter": _mostly(_num(0.0, 0.5)),
    "--crane": st.sampled_from(["h=0.03", "h=-1", "h=nan", "x=1", "h", "=", "h=1e300",
                                "l=100", "h=0.03,l=1"]),
    "--n-slosh": st.sampled_from(["1", "3", "6", "0", "-1", "1000000"]),
    "--zeta": st.sampled_from(["0", "0.01", "0.01,0.02", "-0.1", "1.5", "nan", ""]),
    "--freqs": st.sampled_from(["4.7,6.3", "5", "0", "-5", "1e9", "nan", "", "4.7,4.7"]),
    "-o": st.sampled_from(["t.h", "dir", "missing/t.h", "t.c", ""]),
    "--plot": st.sampled_from(["p.png", "dir", "missing/p.png"]),
}
"""``msic-hil calibrate``'s options: mostly plausible values, sometimes wild ones."""
PATH_OPTIONS = ("--csv", "--eds", "--drive-sensor-log", "-o", "--plot")


ONLY_WITH = {
    "--csv-time": "--csv", "--csv-lag": "--csv",
    **{f"--drive-sensor-log-{k}": "--drive-sensor-log"
       for k in ("rate", "clock", "noise", "drift", "jitter")},
}
"""Options that act only with another: accepted alone they would do nothing (issue 24:
"accepted options that do nothing are errors")."""


class _BusReached(Exception):
    """Raised where the in-process drive would start: every check before the bus passed."""


class _NoDrive:
    def __init__(self, *args: Any, **kwargs: Any) -> None:
        raise _BusReached(args, kwargs)


@st.composite
def calibrate_args(draw: st.DrawFn) -> list[str]:
    chosen = draw(st.lists(st.sampled_from(sorted(CALIBRATE)), min_size=1, max_size=4,
                           unique=True))
    out = []
    for opt in chosen:
        out += [opt, draw(CALIBRATE[opt])]
    if draw(st.booleans()):
        out.append("--json")
    return out


def _value(args: list[str], opt: str, default: float) -> float:
    return float(args[args.index(opt) + 1]) if opt in args else default


def _move_s(d: float, a: float, v: float) -> float:
    """A rest-to-rest move's length: trapezoid, or triangle when v is not reached."""
    return d / v + v / a if d >= v * v / a else 2 * math.sqrt(d / a)


def _run(work: Path, args: list[str]) -> tuple[Result, float, list[str]]:
    """``msic-hil calibrate`` in ``work`` with the drive stubbed out; the args as run."""
    (work / "dir").mkdir(parents=True, exist_ok=True)
    for name, text in FILES.items():
        (work / name).write_text(text, encoding="latin-1")
    eds = Path(msic_hil.__file__).with_name("msic_drive.eds")
    assert eds.is_file(), eds
    real = []
    for i, a in enumerate(args):
        if i and args[i - 1] in PATH_OPTIONS and a:
            a = str(eds) if a == "msic_drive.eds" else str(work / a)
        real.append(a)
    if "-o" not in args:
        real = ["-o", str(work / "t.h"), *real]
    t = time.monotonic()
    with mock.patch.object(embedded, "EmbeddedDrive", _NoDrive):
        r = CliRunner().invoke(hil_main, ["calibrate", *real])
    return r, time.monotonic() - t, real


def _check(work: Path, args: list[str]) -> None:
    r, took, real = _run(work, args)
    assert took < BOUND_S, (real, took)
    assert "Traceback" not in r.output, (real, r.output)
    if isinstance(r.exception, _BusReached):
        _event("reached the bus")
        _check_accepted(args, real, r)
        return
    assert r.exception is None or isinstance(r.exception, SystemExit), (real, repr(r.exception))
    assert r.exit_code == 2, (real, r.exit_code, r.output)
    lines = r.stderr.splitlines()
    assert len(lines) == 1 and re.match(r"error: [\w\-/. ]+(=|: )", lines[0]), (real, r.stderr)
    _event(f"refused: {lines[0].split('=')[0].split(':')[1].strip()}")
    if "--json" in args:
        got = json.loads(r.stdout)   # issue 24: --json prints one object on a refusal too
        assert isinstance(got, dict), (real, r.stdout)


def _check_accepted(args: list[str], real: list[str], r: Result) -> None:
    """What an accepted command line may ask for: a rate a table can have, modes below its
    Nyquist, a session of bounded length, a drive configured with finite numbers."""
    assert "" not in args, (real, "an empty value accepted")
    for opt, needs in ONLY_WITH.items():
        assert opt not in args or needs in args, (real, f"{opt} accepted without {needs}")
    rate = _value(args, "--rate", 1000.0)
    assert 1 <= rate <= MAX_RATE and rate == round(rate), (real, "rate")
    if "--csv" not in args:
        assert _value(args, "--fmax", 60.0) < math.pi * rate, (real, "fmax above Nyquist")
    a, v, d = (_value(args, o, x) for o, x in (("--a-max", 1.0), ("--v-max", 0.4),
                                                ("--distance", 1.5)))
    excite = CHIRP_S if "chirp" in args else _move_s(d, a, v)
    # at least: the excitation, the record, the shaped move and a window after each move
    session = excite + _value(args, "--record", 8.0) + 2 * _value(args, "--window", 0.0) \
        + _move_s(d, a, v)
    assert session <= SESSION_MAX_S, (real, f"a session of {session:.3g} s")
    if "--sync-period" in args:
        wall = session * rate * _value(args, "--sync-period", 0.0)
        assert wall <= SESSION_MAX_S, (real, f"{wall:.3g} s of wall time")
    drive_args, drive_kwargs = r.exception.args   # type: ignore[union-attr]
    cfg = drive_args[0]
    for name in ("rate", "counts_per_m", "a_max", "v_max"):
        assert math.isfinite(getattr(cfg, name)), (real, name)
    assert all(math.isfinite(x) for x in cfg.sensor_noise), (real, "sensor_noise")
    assert cfg.bandwidth is None or math.isfinite(cfg.bandwidth), (real, "bandwidth")


@settings(max_examples=max(1, 200 * EXAMPLES // 60), deadline=None, derandomize=True,
          database=None, phases=PHASES,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(args=calibrate_args())
def test_msic_hil_calibrate_under_wild_options(tmp_path: Path, args: list[str]) -> None:
    _check(tmp_path / f"run{time.monotonic_ns()}", args)


@pytest.mark.parametrize("args", [
    ["--record", "1e6"],                     # accepted, still running at 60 s
    ["--rate", "100", "--fmax", "1000"],     # above Nyquist (314 rad/s), accepted silently
    ["--json", "--node", "0"],               # --json printed nothing on a refusal
])
def test_calibrate_options_the_campaign_found_unbounded_or_silent(tmp_path: Path,
                                                                  args: list[str]) -> None:
    _check(tmp_path, args)

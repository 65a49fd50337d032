"""The run-time planner's C never hangs and never jumps (issue 28 item 1).

The safety harness (``templates/planner_safety.c.j2``, judged by
:func:`msic_codegen.verify.safety_check.check_safety`) counts every loop iteration of
the header against a budget per call, so a call that would spin forever is reported, not
waited for.  It plays a zeroed move, 1000 moves of seeded random bytes, 1000 playing moves
with one bit flipped, a zeroed axis and 1000 random axes: nothing may be written or played.
It races a plan into the move being played (its stores replayed byte by byte in seeded
orders, a tick after each) and ``<p>_plan_spare`` + ``<p>_commit`` against the tick (their
stores replayed word by word, a tick after each, from seeded tick offsets into the old move,
0 included): the first plays the old move's setpoints, then nothing, then the new move
whole; the second the old move whole, then the new one whole, within the limits.

On the host always; on the Cortex-M4F (qemu -M mps2-an386) and the Cortex-M0 (qemu -M
microbit) when the toolchain is there or ``MSIC_REQUIRE_TARGET`` is set, with the same
1000 random and flipped states and 48 seeds per race (half the host's 96: each race plays
two whole moves, ~10^4 ticks, in the emulator; the whole file stays within ~20 s).
Without the checks (the C as it was before issue 28, reproduced by cutting them out of the
generated text) every line fails: a zeroed move hangs, random and flipped moves play,
a cut commit jumps.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest
from click.testing import CliRunner

from msic_codegen.cli.main import main
from msic_codegen.header.reader import read_header
from msic_codegen.verify.compile import safety_check
from msic_codegen.verify.harness import SAFETY_SPIN_CAP
from msic_codegen.verify.safety_check import check_safety
from msic_codegen.verify.target import TARGETS, TOOLS, safety_target

HAVE = all(shutil.which(t) for t in TOOLS)
REQUIRE = bool(os.environ.get("MSIC_REQUIRE_TARGET"))
on_boards = pytest.mark.skipif(
    not HAVE and not REQUIRE, reason="no " + ", ".join(t for t in TOOLS if not shutil.which(t))
    + " (apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm)")

KINDS = {"plain": ("--distance-range", "0.005,1.5"),
         "schedule": ("--distance-range", "0.005,1.5", "--robust", "zvd",
                      "--schedule", "0.1,0.4,10")}
def loop_bound(m: int) -> int:
    """Most loop iterations any call may make: the header's loops run over its M steps (a
    plan's three passes over them, 3 M + 1 seen) or the stages, never over state, and the
    feed-forward's fixed 32-step shift-subtract at a step change (3 M + 35 seen), and a
    plan's mask of the shaped stop's starts (M^2 + M)."""
    return 5 * m + 33 + m * m


@pytest.fixture(scope="module")
def headers(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("safety")
    out = {}
    for kind, args in KINDS.items():
        out[kind] = d / f"{kind}.h"
        r = CliRunner().invoke(main, ["--rate", "1000", "--units", "counts", *args,
                                      "-o", str(out[kind])])
        assert r.exit_code == 0, r.output
    return out


def assert_safe(fig: dict[str, dict[str, int]], random_n: int, race_n: int, m: int) -> None:
    assert fig["sz"]["calls"] == 3 and fig["sa"]["calls"] == 3
    assert fig["sr"]["calls"] == fig["sf"]["calls"] == 3 * random_n
    assert fig["sx"]["calls"] == 6 * random_n
    assert fig["st"]["calls"] >= 4 * random_n        # a stop and a tick per zeroed/random/flipped
    for tag in ("sz", "sr", "sf", "st", "sa", "sx"):
        assert fig[tag]["hung"] == fig[tag]["written"] == fig[tag]["played"] == 0, tag
    assert fig["rd"]["new_whole"] == race_n and fig["rd"]["bad"] == 0
    assert fig["ra"]["whole"] == race_n and fig["ra"]["bad"] == 0
    assert 0 < fig["ra"]["max_dpos"] <= 401 and fig["ra"]["max_d2pos"] <= 3
    assert max(f["most_loop_iterations"] for f in fig.values()) <= loop_bound(m) < SAFETY_SPIN_CAP


@pytest.mark.parametrize("kind", list(KINDS))
def test_host_zeroed_random_flipped_and_raced_states(headers: dict[str, Path],
                                                     kind: str) -> None:
    tab = read_header(headers[kind])
    chk = safety_check(headers[kind], tab)
    assert chk.ok, chk.reasons
    assert_safe(chk.figures, 1000, 96, tab.m)


@on_boards
@pytest.mark.parametrize("target", list(TARGETS))
@pytest.mark.parametrize("kind", list(KINDS))
def test_both_boards_zeroed_random_flipped_and_raced_states(headers: dict[str, Path],
                                                            kind: str, target: str) -> None:
    tab = read_header(headers[kind])
    res, chk = safety_target(headers[kind], tab, target)
    assert res.ok and chk.ok, chk.reasons
    assert_safe(chk.figures, 1000, 48, tab.m)


def cut(text: str, old: str, new: str) -> str:
    assert old in text
    return text.replace(old, new)


def test_the_harness_fails_the_planner_without_its_checks(headers: dict[str, Path],
                                                          tmp_path: Path) -> None:
    # the player as before issue 28: no magic, check or bounds -> a zeroed move spins (the
    # loop budget catches it), random and flipped moves play; the tick taking a commit up
    # mid-move -> the old move is cut, the stream jumps
    text = headers["plain"].read_text()
    text = cut(text, "    if (st <= 0) {\n        return st;\n    }\n    sp->pos",
               "    (void)st;\n    if (mv->k > mv->ticks) {\n        return 0;\n    }\n    sp->pos")
    text = cut(text, "        if (st <= 0) {\n            if (st == 0) {",
               "        if (st <= 1) {\n            if (st == 0) {")
    bad = tmp_path / "unchecked.h"
    bad.write_text(text)
    tab = read_header(headers["plain"])
    chk = safety_check(bad, tab, random_n=200, flips_n=200, race_n=24)
    fig = chk.figures
    assert not chk.ok
    assert fig["sz"]["hung"] > 0
    assert fig["sr"]["played"] > 0 and fig["sf"]["played"] > 0
    assert fig["ra"]["bad"] > 0


def test_the_judge_reads_a_missing_or_failing_line() -> None:
    class Tab:
        v_max, a_max, counts_per_m, rate = 0.4, 1.0, 1e6, 1000
    ok = ["sz 3 0 0 0 7", "sr 30 0 0 0 7", "sf 30 0 0 0 27", "st 62 0 0 0 40",
          "rd 4 0 0 4 0 27", "sa 3 0 0 0 7", "sx 60 0 0 0 27", "ra 4 0 0 4 400 2 18", "end"]
    assert check_safety(ok, Tab()).ok  # type: ignore[arg-type]
    assert not check_safety(ok[:-1], Tab()).ok  # type: ignore[arg-type]
    # a stop that accepted a corrupted move, or no stop line at all
    bad_stop = [*ok[:3], "st 62 0 0 1 40", *ok[4:]]
    assert "a stop" in " ".join(check_safety(bad_stop, Tab()).reasons)  # type: ignore[arg-type]
    assert not check_safety([*ok[:3], *ok[4:]], Tab()).ok  # type: ignore[arg-type]
    jump = [*ok[:7], "ra 4 0 0 4 402 2 18", "end"]
    assert "jumps" in " ".join(check_safety(jump, Tab()).reasons)  # type: ignore[arg-type]
    no_axis = [*ok[:5], "end"]
    assert check_safety(no_axis, Tab(), has_axis=False).ok  # type: ignore[arg-type]
    assert not check_safety(no_axis, Tab()).ok  # type: ignore[arg-type]
